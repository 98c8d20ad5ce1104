//! `companion path`: one planning query from the command line, its defaults and
//! its text and JSON reports. The CLI file only parses arguments into a
//! [`PathRequest`].

use std::time::Duration;

use nalgebra::Vector3;

use crate::collision::{RobotKind, World};
use crate::plan::{plan_path, PlanError, PlanOptions, PlannedPath};
use crate::scenario::{Scenario, VehicleKind};

/// Which vehicle moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PathVehicle {
    Uav,
    Ugv,
}

impl std::str::FromStr for PathVehicle {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "uav" => Ok(PathVehicle::Uav),
            "ugv" => Ok(PathVehicle::Ugv),
            other => Err(format!("unknown vehicle `{other}` (expected uav or ugv)")),
        }
    }
}

/// The UAV's default start: its start on the ground lifted to this height.
pub const UAV_DEFAULT_START_Z_M: f64 = 1.0;

/// One `companion path` query.
#[derive(Debug, Clone, PartialEq)]
pub struct PathRequest {
    pub vehicle: PathVehicle,
    /// Default: the vehicle's start (the UAV's lifted to 1 m; when carrying, the UAV over the UGV's start).
    pub from: Option<Vector3<f64>>,
    /// Default: the UAV's `grip_point` or the UGV's `ugv_goal`.
    pub to: Option<Vector3<f64>>,
    /// The UAV with the UGV hanging below it, or the UGV with the UAV on its deck.
    pub carrying: bool,
    pub planner: Option<String>,
    pub seed: u64,
    pub budget_ms: u64,
    pub clearance_m: f64,
}

/// Why a query failed (one line each).
#[derive(Debug, thiserror::Error)]
pub enum PathQueryError {
    #[error("the scenario has no {0} vehicle")]
    NoVehicle(VehicleKind),
    #[error(transparent)]
    Plan(#[from] PlanError),
}

/// A planned path and how it was checked.
#[derive(Debug, Clone, PartialEq)]
pub struct PathReport {
    pub robot: RobotKind,
    pub path: PlannedPath,
    pub collision_free: bool,
}

/// Parses `X,Y,Z` (metres).
pub fn parse_point(s: &str) -> Result<Vector3<f64>, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("expected X,Y,Z in metres, got `{s}`"));
    }
    let mut v = [0.0; 3];
    for (i, p) in parts.iter().enumerate() {
        v[i] = p.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| format!("`{p}` in `{s}` is not a finite number"))?;
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

/// Plans the requested path on `scenario`.
pub fn run(scenario: &Scenario, request: &PathRequest) -> Result<PathReport, PathQueryError> {
    let kind = match (request.vehicle, request.carrying) {
        (PathVehicle::Ugv, true) => RobotKind::UgvWithRider,
        (PathVehicle::Ugv, false) => RobotKind::Ugv,
        (PathVehicle::Uav, false) => RobotKind::Uav,
        (PathVehicle::Uav, true) => RobotKind::UavCarryingUgv,
    };
    let need = |k: VehicleKind| scenario.first_of_kind(k).ok_or(PathQueryError::NoVehicle(k));
    let world = World::new(scenario);
    let from = match (request.from, kind) {
        (Some(p), _) => p,
        (None, RobotKind::Ugv | RobotKind::UgvWithRider) => need(VehicleKind::Ugv)?.start,
        (None, RobotKind::Uav) => {
            let s = need(VehicleKind::Multicopter)?.start;
            Vector3::new(s.x, s.y, UAV_DEFAULT_START_Z_M)
        }
        (None, RobotKind::UavCarryingUgv) => crate::lift::carry_point_over(&world, need(VehicleKind::Ugv)?.start)?,
    };
    let to = match (request.to, kind) {
        (Some(p), _) => p,
        (None, RobotKind::Ugv | RobotKind::UgvWithRider) => scenario.valve().ugv_goal,
        (None, RobotKind::Uav) => scenario.valve().grip_point,
        (None, RobotKind::UavCarryingUgv) => crate::lift::carry_point_over(&world, scenario.valve().ugv_goal)?,
    };
    let options = PlanOptions {
        planner: request.planner.clone(),
        seed: request.seed,
        budget: Duration::from_millis(request.budget_ms),
        max_iterations: None,
        clearance_m: request.clearance_m,
    };
    let path = plan_path(&world, kind, from, to, &options)?;
    let robot = world.robot(kind).map_err(PlanError::from)?;
    let collision_free = world.path_valid(robot, &path.waypoints, request.clearance_m);
    Ok(PathReport { robot: kind, path, collision_free })
}

impl PathReport {
    /// `{"length_m": ..., "waypoints": [[x,y,z], ...], "planning_ms": ..., "planner": "...", "collision_free": true}`
    pub fn to_json(&self) -> String {
        let waypoints: Vec<[f64; 3]> = self.path.waypoints.iter().map(|p| [p.x, p.y, p.z]).collect();
        serde_json::json!({
            "length_m": self.path.length_m,
            "waypoints": waypoints,
            "planning_ms": self.path.planning_ms,
            "planner": self.path.planner,
            "collision_free": self.collision_free,
        })
        .to_string()
    }

    /// A short human-readable report.
    pub fn to_text(&self) -> String {
        let mut out = format!(
            "{}: {:.3} m, {} waypoints, planner {}, {:.2} ms, collision-free: {}\n",
            self.robot.name(),
            self.path.length_m,
            self.path.waypoints.len(),
            self.path.planner,
            self.path.planning_ms,
            if self.collision_free { "yes" } else { "NO" }
        );
        for p in &self.path.waypoints {
            out.push_str(&format!("  {:8.3} {:8.3} {:8.3}\n", p.x, p.y, p.z));
        }
        out
    }
}
