//! ArduPilot's custom_mode numbers and what each mode does here.

use world::VehicleKind;

/// Copter modes (ArduCopter mode.h numbering).
pub mod copter {
    pub const STABILIZE: u32 = 0;
    pub const ACRO: u32 = 1;
    pub const ALT_HOLD: u32 = 2;
    pub const AUTO: u32 = 3;
    pub const GUIDED: u32 = 4;
    pub const LOITER: u32 = 5;
    pub const RTL: u32 = 6;
    pub const LAND: u32 = 9;
    pub const POSHOLD: u32 = 16;
    pub const BRAKE: u32 = 17;
}

/// Rover modes (Rover mode.h numbering).
pub mod rover {
    pub const MANUAL: u32 = 0;
    pub const ACRO: u32 = 1;
    pub const HOLD: u32 = 4;
    pub const AUTO: u32 = 10;
    pub const LOITER: u32 = 5;
    pub const RTL: u32 = 11;
    pub const SMART_RTL: u32 = 12;
    pub const GUIDED: u32 = 15;
    pub const INITIALISING: u32 = 16;
}

/// What the emulator does in a mode: the behaviour, not ArduPilot's whole
/// flight-mode logic (there are no RC sticks, so manual modes hold still).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Behaviour {
    /// Follow guided setpoints (and take off on command).
    Guided,
    /// Hold the position where the mode was entered.
    Hold,
    /// Copter: descend and land where the mode was entered.
    Land,
    /// Go home (copter: climb to RTL_ALT, fly home, land).
    ReturnHome,
    /// Rover: stop and stay stopped.
    Stop,
    /// Fly (drive) the stored mission (`auto`).
    Auto,
}

/// The behaviour of a mode, or `None` if this emulator does not offer it.
pub fn behaviour(kind: VehicleKind, mode: u32) -> Option<Behaviour> {
    match kind {
        VehicleKind::Multicopter => match mode {
            copter::GUIDED => Some(Behaviour::Guided),
            copter::STABILIZE | copter::ACRO | copter::ALT_HOLD | copter::LOITER | copter::POSHOLD | copter::BRAKE => {
                Some(Behaviour::Hold)
            }
            copter::LAND => Some(Behaviour::Land),
            copter::RTL => Some(Behaviour::ReturnHome),
            copter::AUTO => Some(Behaviour::Auto),
            _ => None,
        },
        VehicleKind::Ugv => match mode {
            rover::GUIDED => Some(Behaviour::Guided),
            rover::MANUAL | rover::ACRO | rover::HOLD => Some(Behaviour::Stop),
            rover::LOITER => Some(Behaviour::Hold),
            rover::RTL | rover::SMART_RTL => Some(Behaviour::ReturnHome),
            rover::AUTO => Some(Behaviour::Auto),
            _ => None,
        },
    }
}

/// The mode a vehicle boots in (Copter STABILIZE, Rover MANUAL, as ArduPilot).
pub fn boot_mode(kind: VehicleKind) -> u32 {
    match kind {
        VehicleKind::Multicopter => copter::STABILIZE,
        VehicleKind::Ugv => rover::MANUAL,
    }
}

/// The AUTO mode number of a vehicle kind.
pub fn auto(kind: VehicleKind) -> u32 {
    match kind {
        VehicleKind::Multicopter => copter::AUTO,
        VehicleKind::Ugv => rover::AUTO,
    }
}

/// The GUIDED mode number of a vehicle kind.
pub fn guided(kind: VehicleKind) -> u32 {
    match kind {
        VehicleKind::Multicopter => copter::GUIDED,
        VehicleKind::Ugv => rover::GUIDED,
    }
}

/// Whether arming is allowed in a mode (Copter refuses the autopilot modes).
pub fn armable(kind: VehicleKind, mode: u32) -> bool {
    match kind {
        VehicleKind::Multicopter => !matches!(mode, copter::AUTO | copter::RTL | copter::LAND),
        VehicleKind::Ugv => mode != rover::INITIALISING,
    }
}

/// Whether the mode controls horizontal position (HEARTBEAT GUIDED_ENABLED).
pub fn uses_position_control(kind: VehicleKind, mode: u32) -> bool {
    match kind {
        VehicleKind::Multicopter => {
            matches!(mode, copter::AUTO | copter::GUIDED | copter::LOITER | copter::RTL | copter::POSHOLD | copter::BRAKE)
        }
        VehicleKind::Ugv => matches!(mode, rover::GUIDED | rover::LOITER | rover::RTL | rover::SMART_RTL | rover::AUTO),
    }
}

/// Short ArduPilot-style name, for STATUSTEXT.
pub fn name(kind: VehicleKind, mode: u32) -> &'static str {
    match (kind, mode) {
        (VehicleKind::Multicopter, copter::STABILIZE) => "STABILIZE",
        (VehicleKind::Multicopter, copter::ACRO) => "ACRO",
        (VehicleKind::Multicopter, copter::ALT_HOLD) => "ALT_HOLD",
        (VehicleKind::Multicopter, copter::AUTO) => "AUTO",
        (VehicleKind::Multicopter, copter::GUIDED) => "GUIDED",
        (VehicleKind::Multicopter, copter::LOITER) => "LOITER",
        (VehicleKind::Multicopter, copter::RTL) => "RTL",
        (VehicleKind::Multicopter, copter::LAND) => "LAND",
        (VehicleKind::Multicopter, copter::POSHOLD) => "POSHOLD",
        (VehicleKind::Multicopter, copter::BRAKE) => "BRAKE",
        (VehicleKind::Ugv, rover::MANUAL) => "MANUAL",
        (VehicleKind::Ugv, rover::ACRO) => "ACRO",
        (VehicleKind::Ugv, rover::HOLD) => "HOLD",
        (VehicleKind::Ugv, rover::LOITER) => "LOITER",
        (VehicleKind::Ugv, rover::AUTO) => "AUTO",
        (VehicleKind::Ugv, rover::RTL) => "RTL",
        (VehicleKind::Ugv, rover::SMART_RTL) => "SMART_RTL",
        (VehicleKind::Ugv, rover::GUIDED) => "GUIDED",
        (VehicleKind::Ugv, rover::INITIALISING) => "INITIALISING",
        _ => "UNKNOWN",
    }
}

/// Whether a mode needs a position estimate (Copter's requires_GPS, Rover's
/// requires_position): armed, it cannot be entered without one, and the EKF
/// failsafe acts in it.
pub fn requires_position(kind: VehicleKind, mode: u32) -> bool {
    match kind {
        VehicleKind::Multicopter => {
            matches!(mode, copter::AUTO | copter::GUIDED | copter::LOITER | copter::RTL | copter::POSHOLD | copter::BRAKE)
        }
        VehicleKind::Ugv => matches!(mode, rover::GUIDED | rover::LOITER | rover::RTL | rover::SMART_RTL | rover::AUTO),
    }
}
