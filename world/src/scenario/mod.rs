//! Scenario files: the yard, its valves and the vehicles (TOML, local ENU metres).
//!
//! The schema is documented in `world/scenarios/README.md`. [`model`] holds
//! the validated data ([`Scenario`] is plain data). Parsing goes through a raw
//! layer ([`raw`]) that keeps source spans, so every error names the file, line
//! and column; `--set` overrides ([`overrides`]) edit the TOML text before it
//! is parsed.

mod model;
mod overrides;
mod raw;
#[cfg(test)]
mod tests;

use std::path::Path;

pub use model::{
    line_column, Bounds, Manipulation, Obstacle, Scenario, ScenarioError, Shape, Valve, Vehicle, VehicleKind,
    DEFAULT_BATTERY_ENERGY, DEFAULT_SENSING_RANGE_M, DEFAULT_VALVE_NAME,
};
pub use overrides::Override;

/// The reference yard, embedded so the binaries run with no file at hand.
pub const VALVE_YARD_TOML: &str = include_str!("../../scenarios/valve_yard.toml");
/// The fleet yard: two UAVs, two UGVs and three named valves.
pub const FLEET_YARD_TOML: &str = include_str!("../../scenarios/fleet_yard.toml");

impl Scenario {
    /// The embedded reference yard (`valve_yard`).
    pub fn builtin() -> Scenario {
        Scenario::parse(VALVE_YARD_TOML, "valve_yard.toml (built in)")
            .expect("the embedded scenario is valid: checked by a unit test")
    }

    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        Scenario::load_with(path, &[])
    }

    /// Reads a scenario file and applies `--set` overrides before validating.
    pub fn load_with(path: &Path, overrides: &[Override]) -> Result<Scenario, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|reason| ScenarioError::Io { file: file.clone(), reason })?;
        Scenario::parse_with(&text, &file, overrides)
    }

    /// The file at `path`, or the built-in yard when `None`, with overrides applied.
    pub fn load_or_builtin(path: Option<&Path>, overrides: &[Override]) -> Result<Scenario, ScenarioError> {
        match path {
            Some(p) => Scenario::load_with(p, overrides),
            None => Scenario::parse_with(VALVE_YARD_TOML, "valve_yard.toml (built in)", overrides),
        }
    }

    /// Parses scenario text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
        Scenario::parse_with(text, file, &[])
    }

    /// Parses scenario text after applying overrides.
    pub fn parse_with(text: &str, file: &str, overrides: &[Override]) -> Result<Scenario, ScenarioError> {
        if overrides.is_empty() {
            return Scenario::parse_raw(text, file);
        }
        let edited = overrides::apply_overrides(text, file, overrides)?;
        Scenario::parse_raw(&edited, file).map_err(|e| match Scenario::parse_raw(text, file) {
            // The file alone is fine, so an override broke it: say which.
            Ok(_) => ScenarioError::Override {
                key: overrides.iter().map(|o| format!("{}={}", o.key, o.value)).collect::<Vec<_>>().join(" "),
                message: match e {
                    ScenarioError::Invalid { message, .. } => message,
                    other => other.to_string(),
                },
            },
            Err(original) => original,
        })
    }

    fn parse_raw(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
        let src = raw::Source { file, text };
        let raw: raw::RawScenario = toml::from_str(text).map_err(|e| {
            let span = e.span().unwrap_or(0..0);
            src.at(span, e.message().trim().to_string())
        })?;
        raw.validate(&src)
    }
}
