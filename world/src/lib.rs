//! The mission's world, shared by the companion and the SITL: the scenario
//! (bounds, obstacles, valve, vehicles and their energy figures), the frames
//! (local ENU, NED, geodetic) and, built on them, collision checking, path
//! planning, trajectories and the costs of motion.
//!
//! Everything here is in local ENU metres (x east, y north, z up) unless a
//! name says otherwise; [`frame`] is the one place that converts to NED and to
//! latitude/longitude.

pub mod collision;
pub mod cost;
pub mod frame;
pub mod generate;
pub mod lift;
pub mod path_query;
pub mod plan;
pub mod scenario;
pub mod scenario_faults;
pub mod trajectory;

pub use collision::{Robot, RobotKind, World};
pub use plan::{plan_path, PlanError, PlanOptions, PlannedPath, PlannerStatus, Termination};
pub use trajectory::Trajectory;
pub use scenario::{Obstacle, Scenario, ScenarioError, Shape, Valve, Vehicle, VehicleKind};
