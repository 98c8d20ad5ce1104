//! The outcome of one planner run.

use std::fmt;

use nalgebra::Vector3;

/// How a planner run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum PlannerStatus {
    /// A valid path from the start to the goal.
    Exact(Vec<Vector3<f64>>),
    /// No path to the goal was found; this valid path ends `gap_m` short of it.
    Approximate { waypoints: Vec<Vector3<f64>>, gap_m: f64 },
    /// The planner proved, or gave up before finding, that the goal cannot be reached.
    NoPath { reason: String },
    /// The start is in collision or out of reach.
    InvalidStart,
    /// The goal is in collision or out of reach.
    InvalidGoal,
}

impl PlannerStatus {
    /// The exact path, if any.
    pub fn exact(&self) -> Option<&[Vector3<f64>]> {
        match self {
            PlannerStatus::Exact(w) => Some(w),
            _ => None,
        }
    }
}

impl fmt::Display for PlannerStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlannerStatus::Exact(w) => write!(f, "exact path with {} waypoints", w.len()),
            PlannerStatus::Approximate { gap_m, .. } => write!(f, "approximate path ending {gap_m:.3} m short of the goal"),
            PlannerStatus::NoPath { reason } => write!(f, "no path: {reason}"),
            PlannerStatus::InvalidStart => f.write_str("the start is inside an obstacle or out of bounds"),
            PlannerStatus::InvalidGoal => f.write_str("the goal is inside an obstacle or out of bounds"),
        }
    }
}
