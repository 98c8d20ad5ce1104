//! Fleets: any number of UAVs and UGVs and several valves, each vehicle its own agent.
//!
//! - [`jobs`]: one valve reached, gripped and turned by given vehicles from where
//!   they are, in one of the paper's three ways, with its transfer points chosen.
//! - [`search`]: the least-energy plan over every assignment and order (branch and
//!   bound), the exhaustive check and the greedy baseline.
//! - [`tree`]: the plan's choices as a native TÆMS mission, for the agents to
//!   coordinate on and for a user to read.
//! - [`execute`]: a vehicle's part of a fleet mission in `companion run`: each
//!   method run on its job's points.
//! - [`plan`]: `companion plan` on a fleet: the search, the tree, and every agent
//!   agreeing on it over an in-memory bus.

pub mod execute;
pub mod jobs;
pub mod plan;
pub mod search;
pub mod tree;

pub use jobs::{Fleet, FleetError, Job, Pick, Place, Way, WayKind};
pub use search::{FleetPlan, exhaustive, greedy, solve};

/// Whether `scenario` needs a fleet mission: anything but the paper's one UAV,
/// one UGV and one valve.
pub fn is_fleet(scenario: &world::Scenario) -> bool {
    let count = |k: world::VehicleKind| scenario.vehicles.iter().filter(|v| v.kind == k).count();
    scenario.valves.len() != 1 || count(world::VehicleKind::Multicopter) != 1 || count(world::VehicleKind::Ugv) != 1
}

#[cfg(test)]
mod tests;
