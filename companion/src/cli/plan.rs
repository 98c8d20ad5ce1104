//! `companion plan`: every vehicle's agent coordinates the valve mission in this
//! process, over an in-memory bus; no vehicle is needed. A scenario with more
//! vehicles or valves than the paper's is planned as a fleet (`crate::fleet`).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, ValueEnum};
use world::scenario::Override;
use world::Scenario;

use crate::fleet;
use crate::mission::{self, geometry, plan};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    Text,
    Json,
}

/// `companion plan` arguments.
#[derive(Debug, Clone, Args)]
pub struct PlanArgs {
    /// Scenario file (default: the built-in valve_yard).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Override a scenario key before planning, e.g. --set uav.energy_per_m_carrying=20 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<Override>,
    /// TÆMS mission file (native .toml or classic .taems; default: the built-in valve mission).
    #[arg(long, value_name = "FILE")]
    pub mission: Option<PathBuf>,
    /// Design-to-Criteria criteria file (default: the cheapest plan that turns the valve).
    #[arg(long, value_name = "FILE")]
    pub criteria: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// Write the fleet mission generated from the scenario (native TÆMS) to FILE and
    /// plan with it; works for the paper's scenario too.
    #[arg(long, value_name = "FILE")]
    pub emit_mission: Option<PathBuf>,
    /// Longest time the fleet search may take, in seconds; then it answers with its
    /// best plan so far and says it is not proven.
    #[arg(long, value_name = "SECONDS", default_value_t = fleet::plan::DEFAULT_SEARCH_TIME.as_secs_f64())]
    pub search_s: f64,
}

/// Entry point of `companion plan`: exit 0 with the plan, 2 on bad input (an
/// unreachable valve included), 1 when the agents cannot agree.
pub fn main(args: PlanArgs) -> ExitCode {
    super::init_tracing_or("error");
    let loaded = (|| -> Result<_, mission::MissionError> {
        let scenario = Scenario::load_or_builtin(args.scenario.as_deref(), &args.overrides)?;
        let tree = mission::load_mission(args.mission.as_deref())?;
        let criteria = mission::load_criteria(args.criteria.as_deref())?;
        Ok((scenario, tree, criteria))
    })();
    let (scenario, tree, criteria) = match loaded {
        Ok(x) => x,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    if args.emit_mission.is_some() || (args.mission.is_none() && fleet::is_fleet(&scenario)) {
        return plan_fleet(&args, &scenario, &criteria);
    }
    match plan::plan(&scenario, &tree, &criteria, &geometry::default_plan_options()) {
        Ok(p) => print(args.format, &p, plan::to_text),
        Err(e @ (mission::MissionError::Geometry(_) | mission::MissionError::NoVehicle { .. } | mission::MissionError::Unreachable(_))) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Plans `scenario` as a fleet, writing the generated mission if asked.
fn plan_fleet(args: &PlanArgs, scenario: &Scenario, criteria: &taems::dtc::Criteria) -> ExitCode {
    if !(args.search_s.is_finite() && args.search_s > 0.0) {
        eprintln!("error: --search-s must be a positive number of seconds, not {}", args.search_s);
        return ExitCode::from(2);
    }
    let search_time = std::time::Duration::from_secs_f64(args.search_s.min(86_400.0));
    let report = match fleet::plan::plan_fleet(scenario, criteria, &geometry::default_plan_options(), search_time) {
        Ok(r) => r,
        Err(e @ (fleet::plan::FleetPlanError::Fleet(_) | fleet::plan::FleetPlanError::Mission(_))) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    if let Some(path) = &args.emit_mission {
        if let Err(e) = std::fs::write(path, &report.mission) {
            eprintln!("error: cannot write {}: {e}", path.display());
            return ExitCode::FAILURE;
        }
    }
    print(args.format, &report, fleet::plan::to_text)
}

/// Prints a result as text or JSON: exit 0, or 1 if it cannot be written as JSON.
fn print<T: serde::Serialize>(format: Format, value: &T, text: fn(&T) -> String) -> ExitCode {
    match format {
        Format::Text => write_stdout(&text(value)),
        Format::Json => match serde_json::to_string_pretty(value) {
            Ok(j) => write_stdout(&format!("{j}\n")),
            Err(e) => {
                eprintln!("error: cannot write JSON: {e}");
                return ExitCode::FAILURE;
            }
        },
    }
    ExitCode::SUCCESS
}

/// Writes to stdout; a reader that went away (`| head`) is not an error worth a panic.
fn write_stdout(text: &str) {
    use std::io::Write;
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
}
