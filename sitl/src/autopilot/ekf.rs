//! The autopilot's navigation start-up, as ArduPilot's: no GPS fix at first,
//! then the EKF origin at the boot point, the zero of the vehicle's local NED
//! frame (announced, and once more a few seconds later), then an estimate good
//! enough to arm. A state machine of simulated time; `navigation.rs` turns its
//! events into messages.
//!
//! GPS loss (SIM_GPS1_ENABLE = 0), in ArduPilot's terms made simple: the receiver
//! reports its last fix for [`GPS_TIMEOUT_US`] more (AP_GPS's 4 s driver timeout),
//! then no GPS at all; the estimate dead-reckons (here: perfectly) until
//! [`POS_AID_LOSS_US`] without a position measurement (EKF3's 7 s), then "stops
//! aiding": the horizontal position is frozen at the last one known and is no
//! longer good for the position modes. When the GPS returns the estimate uses it at once.

use nalgebra::Vector3;
use world::frame::LocalFrame;

use crate::boot::BootTimes;

/// The origin is announced again this long after it is set, or when the
/// estimate becomes usable if that is later (ArduPilot sent it twice).
const ORIGIN_REPEAT_US: u64 = 3_000_000;
/// AP_GPS's GPS_TIMEOUT_MS: a silent receiver is dropped (NO_GPS) after this.
pub const GPS_TIMEOUT_US: u64 = 4_000_000;
/// EKF3's posRetryTimeNoVel_ms: with neither position nor velocity fused for this
/// long, the filter stops aiding and holds the last known position.
pub const POS_AID_LOSS_US: u64 = 7_000_000;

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
    /// The GPS has been lost for [`POS_AID_LOSS_US`]: the estimate stopped aiding.
    StoppedAiding,
}

/// What the GPS receiver reports now (GPS_RAW_INT).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GpsReport {
    /// No fix yet (boot) or again (NO_FIX).
    NoFix,
    /// A 3D fix of where the vehicle is.
    Fix,
    /// Lost, not yet timed out: the last fix again (place and velocity, ENU).
    Stale { pos_m: Vector3<f64>, vel_m_s: Vector3<f64> },
    /// Lost and timed out: no GPS (fix type 0, no satellites).
    NoGps,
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
    /// SIM_GPS1_ENABLE.
    gps_enabled: bool,
    /// Since when, and where and how fast the vehicle was, when the GPS went away.
    lost: Option<(u64, Vector3<f64>, Vector3<f64>)>,
    /// The position held since the estimate stopped aiding.
    frozen_m: Option<Vector3<f64>>,
    /// "is using GPS" again, for the next update.
    resumed: bool,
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
            gps_enabled: true,
            lost: None,
            frozen_m: None,
            resumed: false,
        }
    }

    /// Switches the GPS receiver on or off at `now_us`; the vehicle is at `pos_m`
    /// moving at `vel_m_s` (ENU).
    pub fn set_gps(&mut self, enabled: bool, now_us: u64, pos_m: Vector3<f64>, vel_m_s: Vector3<f64>) {
        if enabled == self.gps_enabled {
            return;
        }
        self.gps_enabled = enabled;
        if enabled {
            self.lost = None;
            if self.frozen_m.take().is_some() {
                self.resumed = true;
            }
        } else {
            self.lost = Some((now_us, pos_m, vel_m_s));
        }
    }

    /// Whether the GPS receiver is switched off (SIM_GPS1_ENABLE = 0).
    pub fn gps_lost(&self) -> bool {
        !self.gps_enabled
    }

    /// What GPS_RAW_INT reports at `now_us`.
    pub fn gps_report(&self, now_us: u64) -> GpsReport {
        match self.lost {
            _ if !self.fix => GpsReport::NoFix,
            None => GpsReport::Fix,
            Some((since, pos_m, vel_m_s)) if now_us.saturating_sub(since) < GPS_TIMEOUT_US => GpsReport::Stale { pos_m, vel_m_s },
            Some(_) => GpsReport::NoGps,
        }
    }

    /// The position the estimate holds since it stopped aiding (None while it aids).
    pub fn frozen(&self) -> Option<Vector3<f64>> {
        self.frozen_m
    }

    /// The vehicle's local NED frame (its EKF origin is where it booted).
    pub fn frame(&self) -> LocalFrame {
        self.frame
    }

    /// Whether the GPS has a 3D fix now (SYS_STATUS's GPS health).
    pub fn has_fix(&self) -> bool {
        self.fix && self.gps_enabled
    }

    /// Whether the GPS has had its first fix: from then on there is a global position.
    pub fn had_fix(&self) -> bool {
        self.fix
    }

    /// Whether the EKF origin is set (GPS_GLOBAL_ORIGIN, LOCAL_POSITION_NED).
    pub fn origin_set(&self) -> bool {
        self.origin
    }

    /// Whether the position estimate is good enough to arm and for the position modes.
    pub fn position_ok(&self) -> bool {
        self.armable && self.frozen_m.is_none()
    }

    /// Whether the estimate has stopped aiding (GPS lost for too long).
    pub fn stopped_aiding(&self) -> bool {
        self.frozen_m.is_some()
    }

    /// The next simulated time at which the start-up has something to say.
    pub fn next_event_us(&self) -> u64 {
        let aid_loss = self.lost.filter(|_| self.frozen_m.is_none()).map(|(since, ..)| since + POS_AID_LOSS_US);
        let next = [(!self.fix).then_some(self.fix_us), (!self.origin).then_some(self.origin_us), (!self.armable).then_some(self.armable_us), self.repeat_origin_us, aid_loss];
        next.into_iter().flatten().min().unwrap_or(u64::MAX)
    }

    /// The same boot point, starting up on other timings.
    pub fn with_times(&self, times: BootTimes) -> Ekf {
        Ekf { gps_enabled: self.gps_enabled, ..Ekf::new(self.frame.origin_enu, times) }
    }

    /// The start-up's steps due at `now_us` (`armed`: the vehicle's state now; it
    /// stands at `pos_m`).
    pub fn update(&mut self, now_us: u64, armed: bool, pos_m: Vector3<f64>) -> Vec<EkfEvent> {
        let mut events = Vec::new();
        // No receiver, no fix: a boot without GPS waits for it.
        self.fix |= now_us >= self.fix_us && self.gps_enabled;
        if let Some((since, ..)) = self.lost
            && self.fix
            && self.origin
            && self.frozen_m.is_none()
            && now_us.saturating_sub(since) >= POS_AID_LOSS_US
        {
            self.frozen_m = Some(pos_m);
            events.push(EkfEvent::StoppedAiding);
        }
        if std::mem::take(&mut self.resumed) && self.armable {
            events.push(EkfEvent::UsingGps);
        }
        if !self.origin && self.fix && now_us >= self.origin_us {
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
