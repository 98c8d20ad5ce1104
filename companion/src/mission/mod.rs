//! The valve mission: its TÆMS tree, how each method is costed from the world,
//! the in-process coordination (`companion plan`), execution and the demo.

pub mod behaviour;
pub mod demo;
pub mod evaluate;
pub mod execute;
pub mod geometry;
pub mod methods;
pub mod monitor;
pub mod plan;

pub mod plots;
pub mod replay;
pub mod report;
pub mod run;
pub mod situation;
pub mod team_state;
pub mod transfer;

use std::path::Path;

/// The mission shipped with the project (`companion/missions/valve.toml`).
pub const VALVE_MISSION_TOML: &str = include_str!("../../missions/valve.toml");
/// The default criteria: the cheapest plan that turns the valve.
pub const CHEAPEST_CRITERIA_TOML: &str = include_str!("../../missions/cheapest.toml");

/// Why a mission or its criteria could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    #[error("cannot read {file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{0}")]
    Parse(#[from] taems::format::ParseError),
    #[error("{0}")]
    Scenario(#[from] world::ScenarioError),
    #[error("{0}")]
    Geometry(#[from] geometry::GeometryError),
    #[error("mission {mission}: agent `{agent}` has no vehicle of that name in the scenario (vehicles: {vehicles})")]
    NoVehicle { mission: String, agent: String, vehicles: String },
    #[error("mission {mission}: method `{label}` names no behaviour the companion knows")]
    UnknownBehaviour { mission: String, label: String },
    #[error("coordination failed: {0}")]
    Coordination(String),
    /// No alternative of the mission can be done in this scenario.
    #[error("the valve cannot be reached: {0}")]
    Unreachable(String),
}

fn read(path: &Path) -> Result<String, MissionError> {
    std::fs::read_to_string(path).map_err(|source| MissionError::Io { file: path.display().to_string(), source })
}

/// The mission tree from `path`, or the built-in valve mission; every method must
/// name a behaviour.
pub fn load_mission(path: Option<&Path>) -> Result<taems::Tree, MissionError> {
    let tree = match path {
        Some(p) => taems::format::parse_file_contents(&p.display().to_string(), &read(p)?)?,
        None => taems::format::parse_toml("valve.toml (built in)", VALVE_MISSION_TOML)?,
    };
    for id in tree.methods_in_order() {
        let label = &tree.node(id).label;
        if behaviour::Behaviour::of_label(label).is_none() {
            return Err(MissionError::UnknownBehaviour { mission: tree.mission.clone(), label: label.clone() });
        }
    }
    Ok(tree)
}

/// Criteria from `path`, or the built-in cheapest-plan criteria.
pub fn load_criteria(path: Option<&Path>) -> Result<taems::dtc::Criteria, MissionError> {
    Ok(match path {
        Some(p) => taems::dtc::Criteria::from_toml(&p.display().to_string(), &read(p)?)?,
        None => taems::dtc::Criteria::from_toml("cheapest.toml (built in)", CHEAPEST_CRITERIA_TOML)?,
    })
}
