//! `companion plan`: every vehicle's agent coordinates the valve mission in this
//! process, over an in-memory bus; no vehicle is needed.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, ValueEnum};
use world::scenario::Override;
use world::Scenario;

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
    match plan::plan(&scenario, &tree, &criteria, &geometry::default_plan_options()) {
        Ok(p) => {
            match args.format {
                Format::Text => write_stdout(&plan::to_text(&p)),
                Format::Json => match serde_json::to_string_pretty(&p) {
                    Ok(j) => write_stdout(&format!("{j}\n")),
                    Err(e) => {
                        eprintln!("error: cannot write JSON: {e}");
                        return ExitCode::FAILURE;
                    }
                },
            }
            ExitCode::SUCCESS
        }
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

/// Writes to stdout; a reader that went away (`| head`) is not an error worth a panic.
fn write_stdout(text: &str) {
    use std::io::Write;
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
}
