//! `companion`: the program that runs on each vehicle's companion computer.

use clap::{Parser, Subcommand};

/// MAVLink companion computer for a UAV and a UGV that plan and turn a valve together.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    match cli.command {}
}
