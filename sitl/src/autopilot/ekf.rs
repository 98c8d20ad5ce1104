//! The autopilot's navigation start-up, as ArduPilot's: no GPS fix at first,
//! then the EKF origin at the boot point, the zero of the vehicle's local NED
//! frame (announced, and once more a few seconds later), then an estimate good
//! enough to arm. A state machine of simulated time; `navigation.rs` turns its
//! events into messages.

use nalgebra::Vector3;
use world::frame::LocalFrame;

use crate::boot::BootTimes;

/// The origin is announced again this long after it is set, or when the
/// estimate becomes usable if that is later (ArduPilot sent it twice).
const ORIGIN_REPEAT_US: u64 = 3_000_000;

/// What the start-up did at a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EkfEvent {
    /// The EKF origin was set: announce it (GPS_GLOBAL_ORIGIN, HOME_POSITION).
    OriginSet,
    /// Time to announce the origin once more.
    RepeatOrigin,
    /// The estimate is good enough to arm.
    UsingGps,
    /// The vehicle armed with the origin set: home moved.
    Armed,
}

/// One vehicle's navigation state.
#[derive(Debug, Clone)]
pub struct Ekf {
    /// Local NED from the boot point: LOCAL_POSITION_NED and local targets.
    frame: LocalFrame,
    fix_us: u64,
    origin_us: u64,
    armable_us: u64,
    fix: bool,
    origin: bool,
    armable: bool,
    repeat_origin_us: Option<u64>,
    was_armed: bool,
}

fn us(s: f64) -> u64 {
    crate::physics::secs_to_us(s)
}

impl Ekf {
    /// Booted at `boot_enu` (scenario ENU), starting up on `times`.
    pub fn new(boot_enu: Vector3<f64>, times: BootTimes) -> Ekf {
        let fix_us = us(times.fix_s);
        let origin_us = us(times.origin_s).max(fix_us);
        let armable_us = us(times.armable_s).max(origin_us);
        Ekf {
            frame: LocalFrame { origin_enu: boot_enu },
            fix_us,
            origin_us,
            armable_us,
            fix: false,
            origin: false,
            armable: false,
            repeat_origin_us: None,
            was_armed: false,
        }
    }

    /// The vehicle's local NED frame (its EKF origin is where it booted).
    pub fn frame(&self) -> LocalFrame {
        self.frame
    }

    /// Whether the GPS has a 3D fix.
    pub fn has_fix(&self) -> bool {
        self.fix
    }

    /// Whether the EKF origin is set (GPS_GLOBAL_ORIGIN, LOCAL_POSITION_NED).
    pub fn origin_set(&self) -> bool {
        self.origin
    }

    /// Whether the position estimate is good enough to arm.
    pub fn position_ok(&self) -> bool {
        self.armable
    }

    /// The next simulated time at which the start-up has something to say.
    pub fn next_event_us(&self) -> u64 {
        let next = [(!self.fix).then_some(self.fix_us), (!self.origin).then_some(self.origin_us), (!self.armable).then_some(self.armable_us), self.repeat_origin_us];
        next.into_iter().flatten().min().unwrap_or(u64::MAX)
    }

    /// The same boot point, starting up on other timings.
    pub fn with_times(&self, times: BootTimes) -> Ekf {
        Ekf::new(self.frame.origin_enu, times)
    }

    /// The start-up's steps due at `now_us` (`armed`: the vehicle's state now).
    pub fn update(&mut self, now_us: u64, armed: bool) -> Vec<EkfEvent> {
        let mut events = Vec::new();
        self.fix |= now_us >= self.fix_us;
        if !self.origin && now_us >= self.origin_us {
            self.origin = true;
            self.repeat_origin_us = Some((now_us + ORIGIN_REPEAT_US).max(self.armable_us));
            events.push(EkfEvent::OriginSet);
        }
        if self.repeat_origin_us.is_some_and(|t| now_us >= t) {
            self.repeat_origin_us = None;
            events.push(EkfEvent::RepeatOrigin);
        }
        if !self.armable && self.origin && now_us >= self.armable_us {
            self.armable = true;
            events.push(EkfEvent::UsingGps);
        }
        if armed && !self.was_armed && self.origin {
            events.push(EkfEvent::Armed);
        }
        self.was_armed = armed;
        events
    }
}
