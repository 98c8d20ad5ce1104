//! `random_yard`: writes a seeded random plant yard (world::generate) as a scenario TOML file.

use std::process::ExitCode;

const HELP: &str = "random_yard: write a seeded random 200 x 200 x 30 m yard as a scenario file

Usage: random_yard [--seed N] [--obstacles N] [--out FILE]

  --seed N        random seed (default 1); the same seed gives the same yard
  --obstacles N   number of obstacles: boxes, upright tanks, lying pipes (default 300)
  --out FILE      where to write the TOML (default: standard output)
  -h, --help      this text";

fn main() -> ExitCode {
    let mut seed = 1u64;
    let mut obstacles = 300usize;
    let mut out: Option<String> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = |name: &str| args.next().ok_or_else(|| format!("{name} needs a value"));
        let r: Result<(), String> = match a.as_str() {
            "-h" | "--help" => {
                println!("{HELP}");
                return ExitCode::SUCCESS;
            }
            "--seed" => value("--seed").and_then(|v| v.parse().map(|n| seed = n).map_err(|e| format!("--seed {v}: {e}"))),
            "--obstacles" => value("--obstacles").and_then(|v| v.parse().map(|n| obstacles = n).map_err(|e| format!("--obstacles {v}: {e}"))),
            "--out" => value("--out").map(|v| out = Some(v)),
            other => Err(format!("unknown argument `{other}` (see --help)")),
        };
        if let Err(e) = r {
            eprintln!("random_yard: {e}");
            return ExitCode::from(2);
        }
    }
    let text = world::generate::random_yard(seed, obstacles).to_toml();
    match out {
        None => print!("{text}"),
        Some(path) => {
            if let Err(e) = std::fs::write(&path, text) {
                eprintln!("random_yard: cannot write {path}: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    ExitCode::SUCCESS
}
