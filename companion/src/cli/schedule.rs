//! `companion schedule`: coordinate a mission's agents in-process and print their
//! schedules. The logic is in `taems::command`; this file only parses arguments.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, ValueEnum};
use taems::command::{self, OutputFormat};

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Format {
    Text,
    Json,
}

/// Coordinate the agents of a TÆMS mission (native .toml or classic textual) and print
/// each agent's initial and final schedule.
#[derive(Debug, Clone, Args)]
pub struct ScheduleArgs {
    /// Mission file: `.toml` (native) or the classic textual format.
    pub file: PathBuf,
    /// Criteria file (TOML); default: equal weights on quality, cost and duration.
    #[arg(long)]
    pub criteria: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// Also rate every alternative.
    #[arg(long)]
    pub alternatives: bool,
}

fn read(path: &PathBuf) -> Result<String, String> {
    std::fs::read_to_string(path).map_err(|e| format!("{}:1:1: cannot read: {e}", path.display()))
}

pub fn main(args: ScheduleArgs) -> ExitCode {
    super::init_tracing_or("error");
    let mission = match read(&args.file) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let criteria = match args.criteria.as_ref().map(read).transpose() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let criteria_name = args.criteria.as_ref().map(|p| p.display().to_string()).unwrap_or_default();
    let format = match args.format {
        Format::Text => OutputFormat::Text,
        Format::Json => OutputFormat::Json,
    };
    let file = args.file.display().to_string();
    match command::schedule(&file, &mission, criteria.as_deref().map(|c| (criteria_name.as_str(), c)), format, args.alternatives) {
        Ok(out) => {
            print!("{out}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
