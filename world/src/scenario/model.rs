//! The validated scenario: plain data (the yard, its valves, the vehicles),
//! the errors that refuse a file, and the lookups the rest of the workspace uses.

use std::fmt;

use nalgebra::Vector3;
use serde::Deserialize;

use crate::frame::GeoOrigin;

/// Defaults of the keys the fault scenarios added (documented in `world/scenarios/README.md`).
pub const DEFAULT_BATTERY_ENERGY: f64 = 2000.0;
pub const DEFAULT_SENSING_RANGE_M: f64 = 8.0;
/// The name of a valve given by a single `[valve]` table without `name`.
pub const DEFAULT_VALVE_NAME: &str = "valve";

/// A whole scenario, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub bounds: Bounds,
    pub obstacles: Vec<Obstacle>,
    /// In file order, never empty, names unique. The first is the one the
    /// single-valve mission turns ([`Scenario::valve`]).
    pub valves: Vec<Valve>,
    /// In file order: vehicle i has MAVLink system id i + 1.
    pub vehicles: Vec<Vehicle>,
    /// Where local ENU (0, 0, 0) is on the Earth.
    pub origin: GeoOrigin,
}

/// The box the vehicles must stay in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub min: Vector3<f64>,
    pub max: Vector3<f64>,
}

impl Bounds {
    /// Whether `p` lies in the box (faces included).
    pub fn contains(&self, p: Vector3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] - 1e-9 && p[i] <= self.max[i] + 1e-9)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    pub name: String,
    pub shape: Shape,
    /// Marked `hidden = true`: in the world (the SITL collides with it) but not on the
    /// maps the companions start from (see [`Scenario::known_map`]).
    pub hidden: bool,
}

/// An obstacle's solid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// An axis-aligned box.
    Box { min: Vector3<f64>, max: Vector3<f64> },
    /// A cylinder of `radius` around the axis segment `from`–`to` (flat caps).
    Cylinder { from: Vector3<f64>, to: Vector3<f64>, radius: f64 },
}

impl Shape {
    /// The axis-aligned box that encloses the solid.
    pub fn aabb(&self) -> (Vector3<f64>, Vector3<f64>) {
        match *self {
            Shape::Box { min, max } => (min, max),
            Shape::Cylinder { from, to, radius } => {
                // Exact for the caps' discs: extent along axis i is r·sqrt(1 - d_i²).
                let d = (to - from).normalize();
                let ext = Vector3::from_fn(|i, _| radius * (1.0 - d[i] * d[i]).max(0.0).sqrt());
                (from.inf(&to) - ext, from.sup(&to) + ext)
            }
        }
    }

    /// Euclidean distance from `p` to the solid (0 inside).
    pub fn distance(&self, p: Vector3<f64>) -> f64 {
        match *self {
            Shape::Box { min, max } => {
                let outside = Vector3::from_fn(|i, _| (min[i] - p[i]).max(p[i] - max[i]).max(0.0));
                outside.norm()
            }
            Shape::Cylinder { from, to, radius } => {
                let axis = to - from;
                let len = axis.norm();
                let d = axis / len;
                let t = (p - from).dot(&d);
                let radial = ((p - from) - d * t).norm();
                let along = (t - len).max(-t).max(0.0);
                let across = (radial - radius).max(0.0);
                (along * along + across * across).sqrt()
            }
        }
    }
}

/// A valve and the points the mission needs near it.
#[derive(Debug, Clone, PartialEq)]
pub struct Valve {
    /// Unique in its scenario: `[[valve]]` entries name it, a single `[valve]`
    /// table may ([`DEFAULT_VALVE_NAME`] if it does not).
    pub name: String,
    pub handle: Vector3<f64>,
    /// Where the UAV holds position to grip and turn it.
    pub grip_point: Vector3<f64>,
    /// Where the UGV can bring the UAV, next to the valve.
    pub ugv_goal: Vector3<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VehicleKind {
    Multicopter,
    Ugv,
}

impl fmt::Display for VehicleKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            VehicleKind::Multicopter => "multicopter",
            VehicleKind::Ugv => "ugv",
        })
    }
}

/// One vehicle and its energy figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    pub name: String,
    pub kind: VehicleKind,
    /// Start position, on the ground.
    pub start: Vector3<f64>,
    /// Horizontal extent for collision checks, metres.
    pub radius: f64,
    pub max_speed_m_s: f64,
    /// Acceleration limit for trajectories and the SITL's controllers.
    pub max_accel_m_s2: f64,
    /// E_UAV for a multicopter, E_UGV for a UGV.
    pub energy_per_m: f64,
    /// E'_UAV: energy per metre while carrying a UGV (multicopter only).
    pub energy_per_m_carrying: f64,
    /// Height of the deck a UAV lands on (UGV only; 0 for a multicopter).
    pub deck_height_m: f64,
    /// Mass used by the SITL's physics.
    pub mass_kg: f64,
    pub manipulation: Manipulation,
    /// The battery's capacity in the scenario's energy units (as `energy_per_m` × metres):
    /// the SITL's BATTERY_STATUS counts down from it.
    pub battery_energy: f64,
    /// How far the vehicle's obstacle sensor sees, metres (its companion uses it; 0 = blind).
    pub sensing_range_m: f64,
}

/// Fixed costs and durations of the multicopter's manipulation primitives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Manipulation {
    pub perch_cost: f64,
    pub release_cost: f64,
    pub grip_cost: f64,
    pub turn_cost: f64,
    pub perch_duration_s: f64,
    pub release_duration_s: f64,
    pub grip_duration_s: f64,
    pub turn_duration_s: f64,
}

/// Why a scenario was refused.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The reason is in the message (not a `source`), so it is printed once.
    #[error("cannot read {file}: {reason}")]
    Io { file: String, reason: std::io::Error },
    /// A syntax or schema error, or a value that makes no sense, at a place in the file.
    #[error("{file}:{line}:{column}: {message}")]
    Invalid { file: String, line: usize, column: usize, message: String },
    /// A `--set KEY=VALUE` override that names no key or has a bad value.
    #[error("--set {key}: {message}")]
    Override { key: String, message: String },
}

/// 1-based line and column (in characters) of a byte offset.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..text.floor_char_boundary(offset)];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

impl Scenario {
    /// The first valve: the one the paper's single-valve mission turns.
    ///
    /// Every scenario has at least one valve (the parser refuses a file without
    /// one, and [`crate::generate`] always places one); a `Scenario` built by
    /// hand with an empty `valves` breaks that rule and makes this panic.
    pub fn valve(&self) -> &Valve {
        &self.valves[0]
    }

    /// The valve called `name`.
    pub fn valve_named(&self, name: &str) -> Option<&Valve> {
        self.valves.iter().find(|v| v.name == name)
    }

    /// The valves' names, in file order.
    pub fn valve_names(&self) -> Vec<&str> {
        self.valves.iter().map(|v| v.name.as_str()).collect()
    }

    /// The vehicle called `name`.
    pub fn vehicle(&self, name: &str) -> Option<&Vehicle> {
        self.vehicles.iter().find(|v| v.name == name)
    }

    /// Vehicle index in file order (MAVLink system id − 1).
    pub fn vehicle_index(&self, name: &str) -> Option<usize> {
        self.vehicles.iter().position(|v| v.name == name)
    }

    /// The first vehicle of a kind.
    pub fn first_of_kind(&self, kind: VehicleKind) -> Option<&Vehicle> {
        self.vehicles.iter().find(|v| v.kind == kind)
    }

    /// Distance from `p` to the nearest obstacle (infinite in an empty yard).
    pub fn obstacle_distance(&self, p: Vector3<f64>) -> f64 {
        self.obstacles.iter().map(|o| o.shape.distance(p)).fold(f64::INFINITY, f64::min)
    }
}
