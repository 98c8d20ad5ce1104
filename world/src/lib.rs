//! The mission's world, shared by the companion and the SITL: the scenario
//! (bounds, obstacles, valve, vehicles and their energy figures), the frames
//! (local ENU, NED, geodetic) and, built on them, collision checking and path
//! planning.
//!
//! Everything here is in local ENU metres (x east, y north, z up) unless a
//! name says otherwise; [`frame`] is the one place that converts to NED and to
//! latitude/longitude.

pub mod frame;
pub mod scenario;

pub use scenario::{Obstacle, Scenario, ScenarioError, Shape, Valve, Vehicle, VehicleKind};
