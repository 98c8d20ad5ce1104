//! `companion path`: plan one path with the world's planner and print it.
//! The logic is in `world::path_query`; this file only parses arguments.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, ValueEnum};
use world::path_query::{self, PathRequest, PathVehicle};
use world::scenario::Override;
use world::Scenario;

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum VehicleArg {
    Uav,
    Ugv,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Format {
    Text,
    Json,
}

/// Plan a path for one vehicle (default: from its start to its goal at the valve).
#[derive(Debug, Clone, Args)]
pub struct PathArgs {
    /// Scenario file (default: the built-in valve_yard).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Override a scenario key, e.g. --set ugv.radius=0.5 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<Override>,
    #[arg(long, value_enum)]
    pub vehicle: VehicleArg,
    /// Start X,Y,Z in metres, local ENU (default: the vehicle's start; the UAV's lifted to 1 m).
    #[arg(long, value_parser = path_query::parse_point, allow_hyphen_values = true)]
    pub from: Option<nalgebra::Vector3<f64>>,
    /// Goal X,Y,Z (default: the UAV's grip_point or the UGV's ugv_goal).
    #[arg(long, value_parser = path_query::parse_point, allow_hyphen_values = true)]
    pub to: Option<nalgebra::Vector3<f64>>,
    /// With the other vehicle: the UAV carries the UGV hanging below it, or the
    /// UGV drives with the UAV standing on its deck.
    #[arg(long)]
    pub carrying: bool,
    /// visibility (default), rrt_star or informed_rrt_star.
    #[arg(long)]
    pub planner: Option<String>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Planning budget in milliseconds.
    #[arg(long, default_value_t = 200)]
    pub budget_ms: u64,
    /// Extra distance to keep from obstacles, metres.
    #[arg(long, default_value_t = 0.0)]
    pub clearance: f64,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
}

pub fn main(args: PathArgs) -> ExitCode {
    super::init_tracing_or("error");
    let scenario = match Scenario::load_or_builtin(args.scenario.as_deref(), &args.overrides) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let request = PathRequest {
        vehicle: match args.vehicle {
            VehicleArg::Uav => PathVehicle::Uav,
            VehicleArg::Ugv => PathVehicle::Ugv,
        },
        from: args.from,
        to: args.to,
        carrying: args.carrying,
        planner: args.planner,
        seed: args.seed,
        budget_ms: args.budget_ms,
        clearance_m: args.clearance,
    };
    match path_query::run(&scenario, &request) {
        Ok(report) => {
            let p = &report.path;
            match args.format {
                Format::Json => {
                    // The shared report, with whether the length is proven shortest and the bracket's lower end.
                    let mut json: serde_json::Value = serde_json::from_str(&report.to_json()).unwrap_or_default();
                    if let Some(o) = json.as_object_mut() {
                        o.insert("optimal".into(), p.optimal.into());
                        o.insert("lower_bound_m".into(), p.lower_bound_m.into());
                    }
                    println!("{json}");
                }
                Format::Text => {
                    print!("{}", report.to_text());
                    let gap = 100.0 * (p.length_m / p.lower_bound_m.max(1e-12) - 1.0);
                    if p.optimal {
                        println!("proven shortest");
                    } else {
                        println!("not proven shortest: {:.3} m <= shortest <= {:.3} m (at most {gap:.2} % over)", p.lower_bound_m, p.length_m);
                    }
                }
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
