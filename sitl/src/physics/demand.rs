//! What the autopilot asks of a vehicle's controllers (local ENU, metres, radians).

use nalgebra::Vector3;

/// How the heading is controlled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum YawDemand {
    /// Keep the heading the controller already aims at.
    Hold,
    /// Turn to this ENU yaw (counter-clockwise from east).
    Angle(f64),
    /// Turn at this ENU rate (counter-clockwise positive).
    Rate(f64),
}

/// The motion a controller cascade tracks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// Motors off (copter) or brakes on (UGV).
    Idle,
    /// Go to and hold a position.
    Position { pos_m: Vector3<f64>, yaw: YawDemand },
    /// Follow a moving point: go to `pos_m` with `vel_m_s` fed forward.
    Track { pos_m: Vector3<f64>, vel_m_s: Vector3<f64>, yaw: YawDemand },
    /// Move at a velocity (the UGV ignores z).
    Velocity { vel_m_s: Vector3<f64>, yaw: YawDemand },
    /// Hold x, y and sink at `speed_m_s` until something is touched (copter).
    Descend { x_m: f64, y_m: f64, speed_m_s: f64 },
}

/// One step's demand: a motion and the speed limits the autopilot's parameters set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Demand {
    pub motion: Motion,
    /// Horizontal speed limit.
    pub speed_limit_m_s: f64,
    pub climb_limit_m_s: f64,
    pub descent_limit_m_s: f64,
}

impl Demand {
    pub fn idle() -> Demand {
        Demand { motion: Motion::Idle, speed_limit_m_s: 1.0, climb_limit_m_s: 1.0, descent_limit_m_s: 1.0 }
    }
}
