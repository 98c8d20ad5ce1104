//! Costs of the mission's primitives, in the scenario's energy units: motion is
//! path length × energy per metre of the mode; manipulation costs are fixed.

use crate::scenario::Vehicle;

/// How a vehicle moves along a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionMode {
    /// The UAV flying alone, or the UGV driving (each at its `energy_per_m`).
    Alone,
    /// The UAV flying with the UGV hanging below it (`energy_per_m_carrying`).
    Carrying,
}

/// Energy of moving `length_m` metres.
pub fn motion_cost(vehicle: &Vehicle, length_m: f64, mode: MotionMode) -> f64 {
    let per_m = match mode {
        MotionMode::Alone => vehicle.energy_per_m,
        MotionMode::Carrying => vehicle.energy_per_m_carrying,
    };
    length_m * per_m
}

/// The multicopter's manipulation primitives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Manipulation {
    Perch,
    Release,
    Grip,
    Turn,
}

/// A primitive's fixed energy and duration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedCost {
    pub energy: f64,
    pub duration_s: f64,
}

/// The scenario's fixed cost and duration of `primitive` for `vehicle`.
pub fn manipulation_cost(vehicle: &Vehicle, primitive: Manipulation) -> FixedCost {
    let m = &vehicle.manipulation;
    let (energy, duration_s) = match primitive {
        Manipulation::Perch => (m.perch_cost, m.perch_duration_s),
        Manipulation::Release => (m.release_cost, m.release_duration_s),
        Manipulation::Grip => (m.grip_cost, m.grip_duration_s),
        Manipulation::Turn => (m.turn_cost, m.turn_duration_s),
    };
    FixedCost { energy, duration_s }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{Scenario, VehicleKind};

    #[test]
    fn costs_follow_the_scenario() {
        let s = Scenario::builtin();
        let uav = s.first_of_kind(VehicleKind::Multicopter).unwrap();
        let ugv = s.first_of_kind(VehicleKind::Ugv).unwrap();
        assert_eq!(motion_cost(uav, 2.0, MotionMode::Alone), 30.0);
        assert_eq!(motion_cost(uav, 2.0, MotionMode::Carrying), 300.0);
        assert_eq!(motion_cost(ugv, 147.5, MotionMode::Alone), 147.5);
        assert_eq!(manipulation_cost(uav, Manipulation::Turn), FixedCost { energy: 15.0, duration_s: 15.0 });
        assert_eq!(manipulation_cost(uav, Manipulation::Perch), FixedCost { energy: 5.0, duration_s: 1.0 });
    }
}
