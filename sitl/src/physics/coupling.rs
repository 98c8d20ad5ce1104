//! The mission's couplings between bodies: the gripper (perch on a UGV's deck,
//! hold a valve), and the valves themselves.

use std::fmt;

/// What a gripper holds or reaches for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GripTarget {
    /// The UGV with this vehicle index (perched on its deck).
    Ugv(usize),
    /// The valve with this index in the scenario's `valves`.
    Valve(usize),
}

impl fmt::Display for GripTarget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GripTarget::Ugv(_) => f.write_str("UGV"),
            GripTarget::Valve(_) => f.write_str("valve"),
        }
    }
}

/// The gripper's state; closing and opening take the scenario's durations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gripper {
    Open,
    Closing { target: GripTarget, done_us: u64 },
    Holding(GripTarget),
    Opening { target: GripTarget, done_us: u64 },
}

impl Gripper {
    pub fn holding(&self) -> Option<GripTarget> {
        match *self {
            Gripper::Holding(t) | Gripper::Opening { target: t, .. } => Some(t),
            _ => None,
        }
    }

    pub fn busy(&self) -> bool {
        matches!(self, Gripper::Closing { .. } | Gripper::Opening { .. })
    }

    /// The value streamed as NAMED_VALUE_FLOAT "grip": 0 open, 1 closing or
    /// opening, 2 holding a UGV, 3 holding a valve.
    pub fn code(&self) -> f32 {
        match self {
            Gripper::Open => 0.0,
            Gripper::Closing { .. } | Gripper::Opening { .. } => 1.0,
            Gripper::Holding(GripTarget::Ugv(_)) => 2.0,
            Gripper::Holding(GripTarget::Valve(_)) => 3.0,
        }
    }
}

/// Why a gripper or valve request was refused; the text goes out as STATUSTEXT,
/// so each fits its 50 characters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CouplingError {
    #[error("Gripper: busy")]
    Busy,
    /// Neither landed on a deck nor within this many metres of a valve's grip point.
    #[error("Gripper: nothing to grip here")]
    NothingToGrip(f64),
    #[error("Gripper: set the UGV down before release")]
    UgvNotOnGround,
    #[error("Valve: not gripped")]
    ValveNotGripped,
    #[error("Valve: already turning")]
    ValveTurning,
    #[error("Vehicle has no gripper")]
    NoGripper,
    #[error("Vehicle crashed")]
    Crashed,
}

/// A turn in progress: the angle moves linearly from `from_deg` to `to_deg`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Turn {
    pub by_vehicle: usize,
    pub from_deg: f64,
    pub to_deg: f64,
    pub start_us: u64,
    pub end_us: u64,
}

/// One valve of the scenario: its angle, a turn in progress, who turned it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ValveState {
    /// Positive = turned left (counter-clockwise seen from the UAV).
    pub angle_deg: f64,
    pub turn: Option<Turn>,
    /// At least one turn has been completed.
    pub turned: bool,
    /// The vehicle (index) that completed the last turn.
    pub turned_by: Option<usize>,
}

impl ValveState {
    /// Advances a turn in progress; returns the turn if it just completed.
    pub fn advance(&mut self, now_us: u64) -> Option<Turn> {
        let turn = self.turn?;
        if now_us >= turn.end_us {
            self.angle_deg = turn.to_deg;
            self.turn = None;
            self.turned = true;
            self.turned_by = Some(turn.by_vehicle);
            return Some(turn);
        }
        let span = (turn.end_us - turn.start_us).max(1) as f64;
        let k = (now_us.saturating_sub(turn.start_us)) as f64 / span;
        self.angle_deg = turn.from_deg + (turn.to_deg - turn.from_deg) * k;
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_refusal_fits_a_statustext() {
        use CouplingError::*;
        for e in [Busy, NothingToGrip(0.3), UgvNotOnGround, ValveNotGripped, ValveTurning, NoGripper, Crashed] {
            assert!(e.to_string().len() <= 50, "{e}");
        }
    }

    #[test]
    fn a_turn_moves_linearly_and_completes_once() {
        let mut v = ValveState::default();
        v.turn = Some(Turn { by_vehicle: 0, from_deg: 0.0, to_deg: 90.0, start_us: 1_000_000, end_us: 3_000_000 });
        assert_eq!(v.advance(2_000_000), None);
        assert!((v.angle_deg - 45.0).abs() < 1e-9);
        assert!(v.advance(3_000_000).is_some());
        assert_eq!(v.angle_deg, 90.0);
        assert!(v.turned);
        assert_eq!(v.turned_by, Some(0));
        assert_eq!(v.advance(4_000_000), None);
    }

    #[test]
    fn each_valve_keeps_its_own_angle_and_turner() {
        let mut valves = vec![ValveState::default(), ValveState::default()];
        valves[1].turn = Some(Turn { by_vehicle: 2, from_deg: 0.0, to_deg: -45.0, start_us: 0, end_us: 1_000_000 });
        for v in &mut valves {
            v.advance(1_000_000);
        }
        assert_eq!(valves[0], ValveState::default(), "the other valve is untouched");
        assert!(valves[1].turned && valves[1].turned_by == Some(2) && valves[1].angle_deg == -45.0);
    }
}
