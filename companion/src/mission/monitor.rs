//! Execution monitoring: what has gone wrong with this vehicle while the mission runs,
//! from its telemetry, sooner than the running primitive would notice (a primitive gives
//! up only after 30 s without progress). A plain state machine: telemetry in, faults out.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::vehicle::{LinkState, Telemetry};

/// A UGV told to drive that has not moved this far...
const DRIVE_STALL_M: f64 = 0.3;
/// ...within this many seconds of vehicle time has a dead drive.
const DRIVE_STALL_S: f64 = 3.0;
/// Telemetry silent this long (vehicle time) says nothing about a stall.
const TELEMETRY_GAP_S: f64 = 1.0;
/// A battery drains "faster than planned" beyond this factor of the planned energy.
pub const DRAIN_TOLERANCE: f64 = 1.3;
/// Planned energy of the finished methods before the drain rate is trusted.
const DRAIN_MIN_PLANNED: f64 = 5.0;

/// What went wrong, and what it means for the plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Fault {
    /// The UGV cannot drive: every drive method is out.
    DriveFailed { why: String },
    /// A method cannot be done (an autopilot refusal, a stalled primitive).
    MethodFailed { method: String, why: String },
    /// The autopilot's own failsafe took the vehicle (battery, EKF/GPS, GCS loss): it is
    /// left to it until the failsafe clears.
    Failsafe { mode: Option<String> },
    /// The link to the autopilot is down, or its position is unknown: nothing can be
    /// commanded until it is back.
    VehicleUnavailable { why: String },
    /// The vehicle cannot go on at all (a crash, a failsafe that does not clear, a battery
    /// too low to go on).
    VehicleOut { why: String },
    /// This vehicle cannot do its part of the chosen alternative (its battery will not last
    /// it): those methods are out, another alternative may still do.
    PlanOutOfReach { methods: Vec<String>, why: String },
    /// The battery drains faster than planned: every motion of this vehicle costs `factor`
    /// times its plan.
    BatteryDrain { factor: f64, remaining_pct: Option<f64> },
    /// An obstacle the map did not have, seen by this vehicle's sensor.
    Obstacle { names: Vec<String>, blocks_path: bool },
    /// A peer companion went silent.
    PeerLost { peer: String },
}

impl Fault {
    /// One line for logs and progress.
    pub fn describe(&self) -> String {
        match self {
            Fault::DriveFailed { why } => format!("drive failed: {why}"),
            Fault::MethodFailed { method, why } => format!("{method} failed: {why}"),
            Fault::Failsafe { mode } => format!("autopilot failsafe ({})", mode.as_deref().unwrap_or("mode unknown")),
            Fault::VehicleUnavailable { why } => format!("vehicle unavailable: {why}"),
            Fault::VehicleOut { why } => format!("vehicle out of the mission: {why}"),
            Fault::PlanOutOfReach { why, .. } => format!("this plan is out of reach: {why}"),
            Fault::BatteryDrain { factor, remaining_pct } => match remaining_pct {
                Some(p) => format!("battery drains {factor:.1}x faster than planned ({p:.0}% left)"),
                None => format!("battery drains {factor:.1}x faster than planned"),
            },
            Fault::Obstacle { names, blocks_path } => {
                format!("obstacle {} seen{}", names.join(", "), if *blocks_path { " on the planned path" } else { "" })
            }
            Fault::PeerLost { peer } => format!("peer {peer} lost"),
        }
    }
}

/// Watches one vehicle's telemetry.
#[derive(Debug, Default)]
pub struct Monitor {
    /// While a drive method runs: where and when the vehicle last moved.
    drive_anchor: Option<(f64, Vector3<f64>)>,
    driving: bool,
    drive_unhealthy: bool,
    failsafe: bool,
    link_down: bool,
    gps_lost: bool,
    /// Vehicle time of the last telemetry seen.
    last_seen_s: Option<f64>,
}

impl Monitor {
    /// A method began; `drives` says whether it drives the UGV.
    pub fn method_started(&mut self, drives: bool) {
        self.driving = drives;
        self.drive_anchor = None;
    }

    /// The running method ended (or was stopped).
    pub fn method_ended(&mut self) {
        self.driving = false;
        self.drive_anchor = None;
    }

    /// Looks at the newest telemetry; a fault the first time it shows.
    pub fn observe(&mut self, t: &Telemetry) -> Option<Fault> {
        if onset(&mut self.link_down, t.link == LinkState::Lost) {
            return Some(Fault::VehicleUnavailable { why: "no messages from the autopilot".into() });
        }
        if self.link_down {
            return None;
        }
        // Without a fix the position stops being true: nothing can be flown on it.
        if onset(&mut self.gps_lost, !gps_ok(t)) {
            return Some(Fault::VehicleUnavailable { why: "GPS lost".into() });
        }
        if onset(&mut self.failsafe, t.in_failsafe()) {
            return Some(Fault::Failsafe { mode: t.mode.map(str::to_string) });
        }
        if onset(&mut self.drive_unhealthy, t.drive_unhealthy()) {
            return Some(Fault::DriveFailed { why: "the autopilot reports its motor outputs unhealthy".into() });
        }
        let now = t.vehicle_time_s();
        // After a gap in the telemetry (a link that dropped for a moment) nothing is known
        // about what the drive did meanwhile: it may simply not have been told to move.
        let gap = matches!((self.last_seen_s, now), (Some(a), Some(b)) if b - a > TELEMETRY_GAP_S);
        self.last_seen_s = now.or(self.last_seen_s);
        if gap {
            self.drive_anchor = None;
        }
        if self.driving {
            let (Some(now), Some(p)) = (now, t.position_m()) else { return None };
            match self.drive_anchor {
                Some((_, at)) if (p - at).xy().norm() > DRIVE_STALL_M => self.drive_anchor = Some((now, p)),
                Some((since, _)) if now - since > DRIVE_STALL_S => {
                    self.driving = false;
                    return Some(Fault::DriveFailed { why: format!("it has not moved {DRIVE_STALL_M} m in {DRIVE_STALL_S} s while driving") });
                }
                Some(_) => {}
                None => self.drive_anchor = Some((now, p)),
            }
        }
        None
    }
}

/// Records the condition's new value `now`; true when it has just become true.
fn onset(was: &mut bool, now: bool) -> bool {
    let began = now && !*was;
    *was = now;
    began
}

/// Whether the GPS has a 3D fix, or says nothing about it (a vehicle without GPS_RAW_INT).
pub fn gps_ok(t: &Telemetry) -> bool {
    t.gps_fix_type.is_none_or(|f| f >= 3)
}

/// How many times the planned energy the vehicle has used: `measured` against the
/// planned cost of what it has done; `None` while too little was done to tell.
pub fn drain_factor(measured: f64, planned_done: f64) -> Option<f64> {
    (planned_done >= DRAIN_MIN_PLANNED && measured.is_finite()).then(|| measured / planned_done)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::LocalPosition;
    use mavlink::dialects::ardupilotmega::{MavState, MavSysStatusSensor};

    fn at(t_s: f64, x: f64) -> Telemetry {
        let local = LocalPosition { position_m: Vector3::new(x, 0.0, 0.0), velocity_m_s: Vector3::zeros(), time_boot_ms: (t_s * 1000.0) as u32 };
        let mut frame_known = Telemetry { link: LinkState::Up, time_boot_ms: Some((t_s * 1000.0) as u32), ..Telemetry::default() };
        frame_known.local = Some(local);
        frame_known
    }

    #[test]
    fn a_drive_that_does_not_move_is_a_failed_drive_once() {
        let mut m = Monitor::default();
        m.method_started(true);
        for i in 0..20 {
            assert_eq!(m.observe(&at(i as f64 * 0.2, i as f64 * 0.1)), None, "moving at 0.5 m/s");
        }
        let mut faults = Vec::new();
        for i in 0..40 {
            faults.extend(m.observe(&at(4.0 + i as f64 * 0.2, 2.0)));
        }
        assert!(matches!(&faults[..], [Fault::DriveFailed { .. }]), "{faults:?}");
    }

    #[test]
    fn a_drive_that_stopped_while_the_link_was_down_has_not_failed() {
        let mut m = Monitor::default();
        m.method_started(true);
        assert_eq!(m.observe(&at(10.0, 0.0)), None);
        // 8 s without telemetry, then the vehicle is where it stopped.
        for i in 0..10 {
            assert_eq!(m.observe(&at(18.0 + i as f64 * 0.2, 0.0)), None, "sample {i}");
        }
    }

    #[test]
    fn standing_still_is_no_fault_when_not_driving() {
        let mut m = Monitor::default();
        for i in 0..100 {
            assert_eq!(m.observe(&at(i as f64 * 0.2, 0.0)), None);
        }
    }

    #[test]
    fn failsafe_health_and_link_show_once_each() {
        let mut m = Monitor::default();
        let mut t = at(1.0, 0.0);
        t.system_status = Some(MavState::MAV_STATE_CRITICAL);
        assert!(matches!(m.observe(&t), Some(Fault::Failsafe { .. })));
        assert_eq!(m.observe(&t), None);
        t.unhealthy = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS;
        assert!(matches!(m.observe(&t), Some(Fault::DriveFailed { .. })));
        assert_eq!(m.observe(&t), None);
        t.gps_fix_type = Some(3);
        assert_eq!(m.observe(&t), None);
        t.gps_fix_type = Some(1);
        assert!(matches!(m.observe(&t), Some(Fault::VehicleUnavailable { .. })), "GPS lost");
        t.link = LinkState::Lost;
        assert!(matches!(m.observe(&t), Some(Fault::VehicleUnavailable { .. })));
        assert_eq!(m.observe(&t), None);
    }

    #[test]
    fn the_drain_factor_waits_for_enough_work() {
        assert_eq!(drain_factor(3.0, 1.0), None);
        assert_eq!(drain_factor(30.0, 10.0), Some(3.0));
    }
}
