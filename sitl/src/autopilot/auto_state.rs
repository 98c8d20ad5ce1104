//! AUTO's state, apart from its logic (`auto`) so that the autopilot's struct can
//! hold it without importing the module that imports the autopilot: the item being
//! flown and what it still needs, whether the mission is done, the yaw held, and a
//! CONDITION_YAW turn in progress.

use nalgebra::Vector3;

/// What the current item still needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Leg {
    Takeoff { z_m: f64 },
    Waypoint { pos_m: Vector3<f64>, hold_s: f64, arrived_us: Option<u64> },
    Land { x_m: f64, y_m: f64 },
    ReturnHome,
    Loiter { pos_m: Vector3<f64>, until_us: Option<u64> },
}

/// A CONDITION_YAW turn in progress: from `from_rad` by `delta_rad` (ENU) at `rate_rad_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct YawTurn {
    pub from_rad: f64,
    pub delta_rad: f64,
    pub rate_rad_s: f64,
    pub start_us: u64,
}

/// AUTO's progress through the mission, and the yaw it holds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AutoState {
    pub(super) leg: Option<Leg>,
    /// The last item is done: hold there until a new mission, MISSION_START or a jump.
    pub(super) complete: bool,
    pub(super) yaw_rad: Option<f64>,
    pub(super) turn: Option<YawTurn>,
}

