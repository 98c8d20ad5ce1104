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
enum Command {
    /// Connect to the vehicle, identify as its onboard computer, record and route MAVLink.
    Run(companion::cli::run::RunArgs),
    /// Plan a path to a point with the world's planner and fly (or drive) it.
    Fly(companion::cli::fly::FlyArgs),
    /// Plan one path with the world's planner and print it (text or JSON).
    Path(companion::cli::path::PathArgs),
    /// Coordinate a TÆMS mission's agents in-process and print their schedules.
    Schedule(companion::cli::schedule::ScheduleArgs),
    /// Coordinate the valve mission among every vehicle's agent in-process (no vehicles) and print the plan.
    Plan(companion::cli::plan::PlanArgs),
    /// The main job: start the SITL and one companion per vehicle, coordinate, fly the mission, write plots.
    Demo(companion::cli::demo::DemoArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run(args) => companion::cli::run::main(args),
        Command::Fly(args) => companion::cli::fly::main(args),
        Command::Path(args) => companion::cli::path::main(args),
        Command::Schedule(args) => companion::cli::schedule::main(args),
        Command::Plan(args) => companion::cli::plan::main(args),
        Command::Demo(args) => companion::cli::demo::main(args),
    }
}
