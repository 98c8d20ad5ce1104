//! The logic behind `companion schedule`: read a mission (and criteria), coordinate its
//! agents in-process, and render the report as text or JSON.

use crate::dtc::{Criteria, Stats};
use crate::format::{parse_file_contents, ParseError};
use crate::schedule::ScheduleEntry;
use crate::sim::{self, BusConfig, Report};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Alternatives rated at most by `--alternatives`.
const ALTERNATIVES_LIMIT: usize = 10_000;

/// Output format of the report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputFormat {
    /// The paper's tuples, one agent per line.
    Text,
    /// The JSON report.
    Json,
}

/// What went wrong; `exit_code` tells the CLI what to return.
#[derive(Debug, thiserror::Error)]
pub enum CommandError {
    /// Bad input file (exit code 2).
    #[error("{0}")]
    Input(#[from] ParseError),
    /// Coordination failed (exit code 1).
    #[error("{0}")]
    Run(String),
}

impl CommandError {
    /// 2 for bad input, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            CommandError::Input(_) => 2,
            CommandError::Run(_) => 1,
        }
    }
}

/// Parses the mission (`file` names it in errors) and optional criteria, coordinates
/// and renders. `rate_all` adds every alternative to the report.
pub fn schedule(
    file: &str,
    src: &str,
    criteria: Option<(&str, &str)>,
    format: OutputFormat,
    rate_all: bool,
) -> Result<String, CommandError> {
    let tree = parse_file_contents(file, src)?;
    let criteria = match criteria {
        Some((name, text)) => Criteria::from_toml(name, text)?,
        None => Criteria::default(),
    };
    let mut report = sim::coordinate(&tree, &criteria, BTreeMap::new(), BusConfig::default())
        .map_err(|e| CommandError::Run(e.to_string()))?;
    if rate_all {
        let stats = Stats::from_tree(&tree);
        let all = sim::rate_alternatives(&tree, &stats, &criteria, ALTERNATIVES_LIMIT).map_err(|e| CommandError::Run(e.to_string()))?;
        report.alternatives = Some(all);
    }
    Ok(match format {
        OutputFormat::Json => serde_json::to_string_pretty(&report).map_err(|e| CommandError::Run(e.to_string()))? + "\n",
        OutputFormat::Text => render_text(&report),
    })
}

fn tuples(entries: &[ScheduleEntry]) -> String {
    entries.iter().map(|e| format!("({}, {}, {})", e.name, e.start_s, e.end_s)).collect::<Vec<_>>().join(", ")
}

/// The report as text: each agent's initial and final schedule as `(name, start, end)`
/// tuples, then the chosen alternative and its values.
pub fn render_text(report: &Report) -> String {
    let mut out = String::new();
    for (agent, entries) in &report.initial {
        let _ = writeln!(out, "initial {agent}: {}", tuples(entries));
    }
    for (agent, entries) in &report.final_ {
        let _ = writeln!(out, "final {agent}: {}", tuples(entries));
    }
    for (task, child) in &report.alternative {
        let _ = writeln!(out, "alternative {task}: {child}");
    }
    let _ = writeln!(out, "quality {} cost {} duration {}", report.quality, report.cost, report.duration);
    if let Some(all) = &report.alternatives {
        for a in all {
            let choice: Vec<String> = a.alternative.iter().map(|(t, c)| format!("{t}={c}")).collect();
            let _ = writeln!(out, "rated [{}]: quality {} cost {} duration {}", choice.join(", "), a.quality, a.cost, a.duration);
        }
    }
    out
}
