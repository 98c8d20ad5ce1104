//! The state of one vehicle's failsafes (battery, GCS, EKF) and injected
//! faults: plain data, advanced by `failsafe.rs`.

use std::collections::VecDeque;

use super::battery::Battery;
use super::params::FaultParams;
use crate::faults::{FaultEvent, FaultKind};

/// The EKF check runs at 10 Hz and needs 10 bad checks in a row (1 s), as
/// ArduPilot's ekf_check; as many good ones clear it.
pub const EKF_CHECK_US: u64 = 100_000;
pub const EKF_CHECK_ITERATIONS: u8 = 10;
/// "EKF variance" is said at most this often.
pub const EKF_WARN_US: u64 = 30_000_000;

#[derive(Debug, Clone)]
pub struct FailsafeState {
    pub battery: Battery,
    /// The action the battery failsafe took last (BATT_FS_*_ACT), if any.
    pub battery_action: Option<i32>,
    /// When a HEARTBEAT from MAV_GCS_SYSID last came in (None: never).
    pub gcs_seen_us: Option<u64>,
    /// Copter: failsafe.gcs. Rover: the GCS condition is on (failsafe.bits).
    pub gcs: bool,
    /// Rover: since when the condition has been on, and whether its action was taken.
    pub gcs_since_us: u64,
    pub gcs_triggered: bool,
    pub ekf_fail_count: u8,
    pub ekf_bad_variance: bool,
    pub ekf_failsafe: bool,
    /// Copter: the EKF failsafe changed the mode (AP_Notify's failsafe_ekf).
    pub ekf_acted: bool,
    pub ekf_next_check_us: u64,
    pub ekf_last_warn_us: Option<u64>,
    /// The link is down until then (u64::MAX: until SIM_LINK_DROP is cleared).
    pub link_down_until_us: Option<u64>,
    /// The seconds asked for by SIM_LINK_DROP (the fault's value).
    pub link_drop_s: Option<f64>,
    /// Each fault kind on now, with its value.
    active: Vec<(FaultKind, Option<f64>)>,
    pub events: VecDeque<FaultEvent>,
}

impl FailsafeState {
    pub fn new(battery_energy: f64) -> FailsafeState {
        FailsafeState {
            battery: Battery::new(battery_energy),
            battery_action: None,
            gcs_seen_us: None,
            gcs: false,
            gcs_since_us: 0,
            gcs_triggered: false,
            ekf_fail_count: 0,
            ekf_bad_variance: false,
            ekf_failsafe: false,
            ekf_acted: false,
            ekf_next_check_us: 0,
            ekf_last_warn_us: None,
            link_down_until_us: None,
            link_drop_s: None,
            active: Vec::new(),
            events: VecDeque::new(),
        }
    }

    /// The faults the parameters and the link state make active now.
    fn faults_now(&self, p: &FaultParams) -> Vec<(FaultKind, Option<f64>)> {
        let mut on = Vec::new();
        if p.drive_scale < 1.0 {
            on.push((FaultKind::Drive, Some(p.drive_scale)));
        }
        if p.grip_fail {
            on.push((FaultKind::Grip, None));
        }
        if p.batt_drain != 1.0 {
            on.push((FaultKind::Battery, Some(p.batt_drain)));
        }
        if !p.gps_enabled {
            on.push((FaultKind::Gps, None));
        }
        if self.link_down_until_us.is_some() {
            on.push((FaultKind::Link, self.link_drop_s));
        }
        on
    }

    /// Notes the faults that started or ended (or changed value) at `now_us`.
    pub fn refresh(&mut self, p: &FaultParams, now_us: u64) {
        let now = self.faults_now(p);
        for (kind, value) in &self.active {
            if !now.iter().any(|(k, v)| k == kind && v == value) {
                self.events.push_back(FaultEvent { kind: *kind, started: false, at_us: now_us, value: *value });
            }
        }
        for (kind, value) in &now {
            if !self.active.iter().any(|(k, v)| k == kind && v == value) {
                self.events.push_back(FaultEvent { kind: *kind, started: true, at_us: now_us, value: *value });
            }
        }
        self.active = now;
    }

    pub fn is_active(&self, kind: FaultKind) -> bool {
        self.active.iter().any(|(k, _)| *k == kind)
    }
}
