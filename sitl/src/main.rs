fn main() {
    eprintln!("sitl: not built yet");
    std::process::exit(1);
}
