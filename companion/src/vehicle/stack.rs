//! Flight-stack adapters: what differs between autopilots (mode numbers, which
//! mode takes companion setpoints, setpoint masks, take-off), behind one trait.
//!
//! ArduPilot Copter and Rover are implemented. The trait is shaped so PX4 fits
//! later: its OFFBOARD mode needs a setpoint stream running before the switch
//! ([`FlightStack::needs_setpoints_before_offboard`]) and encodes modes as
//! main/sub mode ([`FlightStack::set_mode_command`]).

use mavlink::dialects::ardupilotmega::{MavAutopilot, MavCmd, MavType};

use super::command::Command;

/// Type-mask bits of SET_POSITION_TARGET_* (a set bit = ignore that field).
pub mod mask {
    pub const IGNORE_X: u16 = 1;
    pub const IGNORE_Y: u16 = 2;
    pub const IGNORE_Z: u16 = 4;
    pub const IGNORE_VX: u16 = 8;
    pub const IGNORE_VY: u16 = 16;
    pub const IGNORE_VZ: u16 = 32;
    pub const IGNORE_ACCEL: u16 = 64 | 128 | 256;
    pub const IGNORE_YAW: u16 = 1024;
    pub const IGNORE_YAW_RATE: u16 = 2048;
    /// Position only (x, y, z): 3576.
    pub const POSITION: u16 = IGNORE_VX | IGNORE_VY | IGNORE_VZ | IGNORE_ACCEL | IGNORE_YAW | IGNORE_YAW_RATE;
    /// Velocity only (vx, vy, vz): 3527.
    pub const VELOCITY: u16 = IGNORE_X | IGNORE_Y | IGNORE_Z | IGNORE_ACCEL | IGNORE_YAW | IGNORE_YAW_RATE;
}

/// What kind of vehicle the autopilot flies or drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VehicleClass {
    Multicopter,
    GroundRover,
}

/// The differences between autopilots that the vehicle API needs.
pub trait FlightStack: std::fmt::Debug + Send + Sync {
    /// A short name for logs ("ArduCopter").
    fn name(&self) -> &'static str;
    fn class(&self) -> VehicleClass;
    /// The mode name for a HEARTBEAT custom_mode.
    fn mode_name(&self, custom_mode: u32) -> Option<&'static str>;
    /// The custom_mode for a mode name (upper case, as the autopilot's GCS shows it).
    fn mode_number(&self, name: &str) -> Option<u32>;
    /// The command that switches to `name`.
    fn set_mode_command(&self, name: &str) -> Option<Command> {
        let n = self.mode_number(name)?;
        // param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 = the custom mode.
        Some(Command::long(MavCmd::MAV_CMD_DO_SET_MODE, [1.0, n as f32, 0.0, 0.0, 0.0, 0.0, 0.0]))
    }
    /// The mode in which the autopilot follows companion setpoints (GUIDED, or PX4's OFFBOARD).
    fn offboard_mode(&self) -> &'static str;
    /// The mode that lands, if the vehicle can land.
    fn land_mode(&self) -> Option<&'static str>;
    /// Whether the vehicle takes off with MAV_CMD_NAV_TAKEOFF.
    fn can_take_off(&self) -> bool;
    /// Whether setpoints must already stream before switching to the offboard mode (PX4).
    fn needs_setpoints_before_offboard(&self) -> bool {
        false
    }
    /// The type mask for a position-only local target.
    fn position_mask(&self) -> u16;
    /// The type mask for a velocity-only local target.
    fn velocity_mask(&self) -> u16;
    /// Whether the ground vehicle can move sideways in the offboard mode (our SITL's UGV can;
    /// a real ArduPilot Rover turns and drives instead).
    fn holonomic(&self) -> bool {
        false
    }
    /// The auto-disarm parameter and the value that keeps the vehicle armed on the ground.
    fn keep_armed_param(&self) -> Option<(&'static str, f32)> {
        None
    }
}

/// ArduPilot Copter mode numbers (pymavlink's mode_mapping_acm).
const COPTER_MODES: &[(&str, u32)] = &[
    ("STABILIZE", 0),
    ("ACRO", 1),
    ("ALT_HOLD", 2),
    ("AUTO", 3),
    ("GUIDED", 4),
    ("LOITER", 5),
    ("RTL", 6),
    ("CIRCLE", 7),
    ("LAND", 9),
    ("DRIFT", 11),
    ("SPORT", 13),
    ("FLIP", 14),
    ("AUTOTUNE", 15),
    ("POSHOLD", 16),
    ("BRAKE", 17),
    ("THROW", 18),
    ("AVOID_ADSB", 19),
    ("GUIDED_NOGPS", 20),
    ("SMART_RTL", 21),
    ("FLOWHOLD", 22),
    ("FOLLOW", 23),
    ("ZIGZAG", 24),
    ("SYSTEMID", 25),
    ("AUTOROTATE", 26),
    ("AUTO_RTL", 27),
    ("TURTLE", 28),
];

/// ArduPilot Rover mode numbers (pymavlink's mode_mapping_rover).
const ROVER_MODES: &[(&str, u32)] = &[
    ("MANUAL", 0),
    ("ACRO", 1),
    ("STEERING", 3),
    ("HOLD", 4),
    ("LOITER", 5),
    ("FOLLOW", 6),
    ("SIMPLE", 7),
    ("DOCK", 8),
    ("CIRCLE", 9),
    ("AUTO", 10),
    ("RTL", 11),
    ("SMART_RTL", 12),
    ("GUIDED", 15),
    ("INITIALISING", 16),
];

fn lookup_name(table: &'static [(&'static str, u32)], n: u32) -> Option<&'static str> {
    table.iter().find(|(_, m)| *m == n).map(|(s, _)| *s)
}

fn lookup_number(table: &[(&str, u32)], name: &str) -> Option<u32> {
    table.iter().find(|(s, _)| s.eq_ignore_ascii_case(name)).map(|(_, m)| *m)
}

/// ArduPilot Copter.
#[derive(Debug, Clone, Copy, Default)]
pub struct ArduCopter;

impl FlightStack for ArduCopter {
    fn name(&self) -> &'static str {
        "ArduCopter"
    }
    fn class(&self) -> VehicleClass {
        VehicleClass::Multicopter
    }
    fn mode_name(&self, custom_mode: u32) -> Option<&'static str> {
        lookup_name(COPTER_MODES, custom_mode)
    }
    fn mode_number(&self, name: &str) -> Option<u32> {
        lookup_number(COPTER_MODES, name)
    }
    fn offboard_mode(&self) -> &'static str {
        "GUIDED"
    }
    fn land_mode(&self) -> Option<&'static str> {
        Some("LAND")
    }
    fn can_take_off(&self) -> bool {
        true
    }
    fn position_mask(&self) -> u16 {
        mask::POSITION
    }
    fn velocity_mask(&self) -> u16 {
        mask::VELOCITY
    }
    fn keep_armed_param(&self) -> Option<(&'static str, f32)> {
        // 0 keeps a landed copter armed (needed while it sits on the UGV's deck).
        Some(("DISARM_DELAY", 0.0))
    }
}

/// ArduPilot Rover; `holonomic` when the autopilot accepts lateral velocity (our SITL).
#[derive(Debug, Clone, Copy, Default)]
pub struct ArduRover {
    pub holonomic: bool,
}

impl FlightStack for ArduRover {
    fn name(&self) -> &'static str {
        "ArduRover"
    }
    fn class(&self) -> VehicleClass {
        VehicleClass::GroundRover
    }
    fn mode_name(&self, custom_mode: u32) -> Option<&'static str> {
        lookup_name(ROVER_MODES, custom_mode)
    }
    fn mode_number(&self, name: &str) -> Option<u32> {
        lookup_number(ROVER_MODES, name)
    }
    fn offboard_mode(&self) -> &'static str {
        "GUIDED"
    }
    fn land_mode(&self) -> Option<&'static str> {
        None
    }
    fn can_take_off(&self) -> bool {
        false
    }
    fn position_mask(&self) -> u16 {
        // Rover ignores z: 3580.
        mask::POSITION | mask::IGNORE_Z
    }
    fn velocity_mask(&self) -> u16 {
        // Rover: 3559 (vx, vy; no vz).
        mask::VELOCITY | mask::IGNORE_VZ
    }
    fn holonomic(&self) -> bool {
        self.holonomic
    }
}

/// The adapter for an autopilot's HEARTBEAT, or `None` if none fits yet (e.g. PX4).
pub fn stack_for(autopilot: MavAutopilot, mavtype: MavType, holonomic_ugv: bool) -> Option<Box<dyn FlightStack>> {
    use MavType::*;
    if autopilot != MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA {
        return None;
    }
    match mavtype {
        MAV_TYPE_QUADROTOR | MAV_TYPE_HEXAROTOR | MAV_TYPE_OCTOROTOR | MAV_TYPE_TRICOPTER | MAV_TYPE_COAXIAL
        | MAV_TYPE_HELICOPTER | MAV_TYPE_DODECAROTOR | MAV_TYPE_DECAROTOR => Some(Box::new(ArduCopter)),
        MAV_TYPE_GROUND_ROVER | MAV_TYPE_SURFACE_BOAT => Some(Box::new(ArduRover { holonomic: holonomic_ugv })),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masks_match_ardupilot_documentation() {
        assert_eq!(mask::POSITION, 3576);
        assert_eq!(mask::VELOCITY, 3527);
        assert_eq!(ArduRover::default().position_mask(), 3580);
        assert_eq!(ArduRover::default().velocity_mask(), 3559);
    }

    #[test]
    fn modes_round_trip_and_set_mode_uses_do_set_mode() {
        let c = ArduCopter;
        for (name, n) in COPTER_MODES {
            assert_eq!(c.mode_number(name), Some(*n));
            assert_eq!(c.mode_name(*n), Some(*name));
        }
        assert_eq!(ArduRover::default().mode_number("guided"), Some(15));
        let cmd = c.set_mode_command("GUIDED").unwrap();
        assert_eq!(cmd.command, MavCmd::MAV_CMD_DO_SET_MODE);
        assert_eq!(&cmd.params[..2], &[1.0, 4.0]);
        assert!(c.set_mode_command("WARP").is_none());
    }

    #[test]
    fn adapters_are_chosen_from_the_heartbeat() {
        let ap = MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA;
        assert_eq!(stack_for(ap, MavType::MAV_TYPE_QUADROTOR, false).unwrap().class(), VehicleClass::Multicopter);
        assert_eq!(stack_for(ap, MavType::MAV_TYPE_GROUND_ROVER, true).unwrap().class(), VehicleClass::GroundRover);
        assert!(stack_for(MavAutopilot::MAV_AUTOPILOT_PX4, MavType::MAV_TYPE_QUADROTOR, false).is_none());
    }
}
