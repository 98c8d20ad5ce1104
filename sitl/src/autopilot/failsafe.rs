//! Failsafes and injected faults, as ArduPilot Copter and Rover act on them:
//! the battery (BATT_LOW_* / BATT_CRT_* → BATT_FS_*_ACT), the GCS heartbeat
//! (FS_GCS_ENABLE after FS_GCS_TIMEOUT), the EKF (FS_EKF_ACTION once the
//! estimate has stopped aiding for 1 s), and the faults the SIM_ parameters
//! inject (drive, gripper, drain, GPS, link). Each failsafe acts once per
//! occurrence; none changes the mode back when it clears (the GCS does).

use mavlink::dialects::ardupilotmega::{MavLandedState, MavSeverity};
use world::VehicleKind;

use super::battery::{BatteryReport, Level, Thresholds};
use super::fault_state::{EKF_CHECK_ITERATIONS, EKF_CHECK_US, EKF_WARN_US};
use super::machine::Autopilot;
use super::modes::{self, copter, rover};
use crate::faults::{FaultEvent, FaultKind};
use crate::physics::World;

/// ArduPilot's FailsafeAction numbers, as BATT_FS_*_ACT takes them.
mod act {
    pub const NONE: i32 = 0;
    /// Copter Land; Rover RTL.
    pub const ONE: i32 = 1;
    /// Copter RTL; Rover Hold.
    pub const TWO: i32 = 2;
    pub const SMART_RTL: i32 = 3;
    pub const SMART_RTL_OR: i32 = 4;
    pub const TERMINATE: i32 = 5;
    /// Copter: Auto DO_LAND_START or RTL; Rover (FS_ACTION): Loiter or Hold.
    pub const SIX: i32 = 6;
    /// Copter: Brake or Land.
    pub const BRAKE_LAND: i32 = 7;
}

/// The order in which battery actions override each other (first = strongest),
/// ArduPilot's failsafe priorities.
const COPTER_PRIORITY: [i32; 8] = [act::TERMINATE, act::ONE, act::BRAKE_LAND, act::TWO, act::SMART_RTL_OR, act::SMART_RTL, act::SIX, act::NONE];
const ROVER_PRIORITY: [i32; 6] = [act::TERMINATE, act::TWO, act::ONE, act::SMART_RTL_OR, act::SMART_RTL, act::NONE];

/// FS_OPTIONS bits (Copter).
const CONTINUE_AUTO_ON_GCS: u32 = 1 << 1;
const CONTINUE_IF_LANDING: u32 = 1 << 3;
const CONTINUE_PILOT_ON_GCS: u32 = 1 << 4;
/// FS_OPTIONS bit 0 (Rover): failsafes also act in Hold.
const ROVER_ACTIVE_IN_HOLD: u32 = 1;

impl Autopilot {
    /// Once per step, after the EKF: the faults' effects and the failsafe checks.
    pub(super) fn failsafe_tick(&mut self, now_us: u64, world: &mut World) {
        if self.kind == VehicleKind::Ugv {
            world.set_drive_scale(self.index, self.fault_params.drive_scale);
        }
        if self.failsafes.link_down_until_us.is_some_and(|t| now_us >= t) {
            self.set_link_drop(0.0, now_us);
            self.params.set("SIM_LINK_DROP", 0.0);
        }
        let p = self.fault_params;
        self.failsafes.battery.update(now_us, self.energy, p.batt_drain, p.batt_capacity_mah);
        if self.armed {
            let t = Thresholds {
                capacity_mah: p.batt_capacity_mah,
                low_volt: p.batt_low_volt,
                crt_volt: p.batt_crt_volt,
                low_mah: p.batt_low_mah,
                crt_mah: p.batt_crt_mah,
                low_timer_s: p.batt_low_timer_s,
            };
            if let Some(level) = self.failsafes.battery.check(now_us, &t) {
                self.battery_failsafe(level);
            }
        }
        match self.kind {
            VehicleKind::Multicopter => self.copter_gcs_check(now_us),
            VehicleKind::Ugv => self.rover_gcs_check(now_us),
        }
        self.ekf_check(now_us);
    }

    /// Side effects of a fault or failsafe parameter set at `now_us`.
    pub(super) fn fault_param_changed(&mut self, name: &str, now_us: u64) {
        self.fault_params = self.params.fault_params();
        match name {
            "SIM_LINK_DROP" => self.set_link_drop(self.params.value(name).unwrap_or(0.0) as f64, now_us),
            "SIM_GPS1_ENABLE" => self.ekf.set_gps(self.fault_params.gps_enabled, now_us, self.kin.pos_m, self.kin.vel_m_s),
            _ => {}
        }
        self.failsafes.refresh(&self.fault_params, now_us);
    }

    /// SIM_LINK_DROP: down for `seconds` from `now_us` (negative: until cleared), 0 = up.
    fn set_link_drop(&mut self, seconds: f64, now_us: u64) {
        let fs = &mut self.failsafes;
        (fs.link_down_until_us, fs.link_drop_s) = if seconds > 0.0 {
            (Some(now_us.saturating_add(crate::physics::secs_to_us(seconds))), Some(seconds))
        } else if seconds < 0.0 {
            (Some(u64::MAX), None)
        } else {
            (None, None)
        };
        self.failsafes.refresh(&self.fault_params, now_us);
    }

    /// Whether the link to this vehicle carries anything at `now_us` (SIM_LINK_DROP).
    pub fn link_up(&self, now_us: u64) -> bool {
        self.failsafes.link_down_until_us.is_none_or(|t| now_us >= t)
    }

    /// The next fault that started or ended on this vehicle.
    pub fn poll_fault_event(&mut self) -> Option<FaultEvent> {
        self.failsafes.events.pop_front()
    }

    /// What the battery monitor reports now.
    pub fn battery_report(&self) -> BatteryReport {
        self.failsafes.battery.report(self.fault_params.batt_capacity_mah)
    }

    /// Whether an injected fault of `kind` is on.
    pub fn fault_active(&self, kind: FaultKind) -> bool {
        self.failsafes.is_active(kind)
    }

    /// A failsafe is on: HEARTBEAT's system_status is then CRITICAL, as ArduPilot
    /// (Copter: a battery failsafe ever, the GCS or EKF failsafe now; Rover: a
    /// triggered GCS failsafe or the EKF failsafe).
    pub(super) fn failsafe_on(&self) -> bool {
        let fs = &self.failsafes;
        match self.kind {
            VehicleKind::Multicopter => fs.battery.level != Level::None || fs.gcs || fs.ekf_failsafe,
            VehicleKind::Ugv => fs.gcs_triggered || fs.ekf_failsafe,
        }
    }

    /// A HEARTBEAT from system `sysid` came in at `now_us`.
    pub(super) fn heard_heartbeat(&mut self, sysid: u8, now_us: u64) {
        if sysid == self.fault_params.gcs_sysid {
            self.failsafes.gcs_seen_us = Some(now_us);
        }
    }

    fn warn(&mut self, text: &str) {
        self.say(MavSeverity::MAV_SEVERITY_WARNING, text);
    }

    fn landing(&self) -> bool {
        self.landed_state == MavLandedState::MAV_LANDED_STATE_LANDING
    }

    /// A failsafe's mode change; false if the mode refused (it says why).
    fn failsafe_mode(&mut self, mode: u32) -> bool {
        match self.set_mode(mode) {
            Ok(()) => true,
            Err(why) => {
                self.warn(&why);
                false
            }
        }
    }

    /// Terminate: motors off (the copter falls), as ArduPilot without AFS.
    fn terminate(&mut self) {
        self.armed = false;
        self.takeoff_z_m = None;
        self.say(MavSeverity::MAV_SEVERITY_CRITICAL, "Failsafe: terminating (disarmed)");
    }

    /// Copter's do_failsafe_action. There is no SmartRTL, Brake or DO_LAND_START
    /// here: their fallbacks (RTL, Land) stand in for them.
    fn copter_action(&mut self, action: i32) {
        match action {
            act::ONE | act::SMART_RTL_OR | act::BRAKE_LAND => {
                self.failsafe_mode(copter::LAND);
            }
            // RTL, or Land if RTL refuses (the guard tries RTL).
            act::TWO | act::SMART_RTL | act::SIX if !self.failsafe_mode(copter::RTL) => {
                self.failsafe_mode(copter::LAND);
            }
            act::TERMINATE => self.terminate(),
            _ => {}
        }
    }

    /// Rover's failsafe actions, each falling back to Hold.
    fn rover_action(&mut self, action: i32) {
        let ok = match action {
            act::NONE => return,
            act::ONE => self.failsafe_mode(rover::RTL),
            act::SMART_RTL => self.failsafe_mode(rover::SMART_RTL) || self.failsafe_mode(rover::RTL),
            act::SMART_RTL_OR => self.failsafe_mode(rover::SMART_RTL),
            act::SIX => self.failsafe_mode(rover::LOITER),
            act::TERMINATE => {
                self.terminate();
                return;
            }
            _ => false,
        };
        if !ok {
            self.failsafe_mode(rover::HOLD);
        }
    }

    fn battery_failsafe(&mut self, level: Level) {
        let p = self.fault_params;
        let b = &self.failsafes.battery;
        let text = format!("Battery 1 is {} {:.2}V used {:.0} mAh", level.word(), b.voltage_v(), b.consumed_mah(p.batt_capacity_mah));
        self.warn(&text);
        let action = if level == Level::Critical { p.batt_fs_crt_act } else { p.batt_fs_low_act };
        // An action acts only if it is at least as strong as the last one taken.
        let order: &[i32] = if self.kind == VehicleKind::Multicopter { &COPTER_PRIORITY } else { &ROVER_PRIORITY };
        let rank = |a: i32| order.iter().position(|x| *x == a).unwrap_or(order.len());
        if self.failsafes.battery_action.is_some_and(|last| rank(action) > rank(last)) {
            return;
        }
        self.failsafes.battery_action = Some(action);
        match self.kind {
            VehicleKind::Multicopter => {
                if self.landed() {
                    self.armed = false;
                    self.warn("Battery Failsafe - Disarming");
                } else if self.landing() && p.fs_options & CONTINUE_IF_LANDING != 0 && action != act::NONE {
                    self.warn("Battery Failsafe - Continuing Landing");
                    self.copter_action(act::ONE);
                } else {
                    self.warn("Battery Failsafe");
                    self.copter_action(action);
                }
            }
            VehicleKind::Ugv => self.rover_action(action),
        }
    }

    /// Copter's GCS failsafe: no HEARTBEAT from MAV_GCS_SYSID for FS_GCS_TIMEOUT.
    fn copter_gcs_check(&mut self, now_us: u64) {
        let p = self.fault_params;
        let Some(seen) = self.failsafes.gcs_seen_us.filter(|_| p.fs_gcs_enable != 0) else { return };
        let late = now_us.saturating_sub(seen) as f64 * 1e-6 > p.fs_gcs_timeout_s;
        if !late && self.failsafes.gcs {
            self.failsafes.gcs = false;
            self.warn("GCS Failsafe Cleared");
        } else if late && !self.failsafes.gcs {
            self.failsafes.gcs = true;
            self.copter_gcs_event();
        }
    }

    fn copter_gcs_event(&mut self) {
        let p = self.fault_params;
        let desired = match p.fs_gcs_enable {
            5 => act::ONE,
            3 => act::SMART_RTL,
            4 => act::SMART_RTL_OR,
            6 => act::SIX,
            7 => act::BRAKE_LAND,
            _ => act::TWO,
        };
        let battery_lands = self.failsafes.battery_action.is_some_and(|a| a == act::ONE || a == act::TERMINATE);
        let autopilot_mode = matches!(self.mode, copter::AUTO | copter::GUIDED | copter::RTL | copter::LAND);
        let action = if !self.armed {
            self.warn("GCS Failsafe");
            act::NONE
        } else if self.landed() {
            self.armed = false;
            self.warn("GCS Failsafe - Disarming");
            act::NONE
        } else if self.landing() && battery_lands {
            self.warn("GCS + Battery Failsafe - Continuing Landing");
            act::ONE
        } else if self.landing() && p.fs_options & CONTINUE_IF_LANDING != 0 {
            self.warn("GCS Failsafe - Continuing Landing");
            act::ONE
        } else if self.mode == copter::AUTO && p.fs_options & CONTINUE_AUTO_ON_GCS != 0 {
            self.warn("GCS Failsafe - Continuing Auto Mode");
            act::NONE
        } else if p.fs_options & CONTINUE_PILOT_ON_GCS != 0 && !autopilot_mode {
            self.warn("GCS Failsafe - Continuing Pilot Control");
            act::NONE
        } else {
            self.warn("GCS Failsafe");
            desired
        };
        self.copter_action(action);
    }

    /// Rover's GCS failsafe: the condition after FS_GCS_TIMEOUT, the action
    /// FS_TIMEOUT later (not in RTL, nor in Hold unless FS_OPTIONS bit 0).
    fn rover_gcs_check(&mut self, now_us: u64) {
        let p = self.fault_params;
        let Some(seen) = self.failsafes.gcs_seen_us.filter(|_| p.fs_gcs_enable != 0) else { return };
        let on = now_us.saturating_sub(seen) as f64 * 1e-6 >= p.fs_gcs_timeout_s;
        let fs = &mut self.failsafes;
        if on && !fs.gcs {
            fs.gcs_since_us = now_us;
        }
        fs.gcs = on;
        if !on {
            if std::mem::take(&mut fs.gcs_triggered) {
                self.say(MavSeverity::MAV_SEVERITY_INFO, "GCS Failsafe Cleared");
            }
            return;
        }
        let waited = now_us.saturating_sub(fs.gcs_since_us) as f64 * 1e-6 > p.fs_timeout_s;
        let exempt = self.mode == rover::RTL || (self.mode == rover::HOLD && p.fs_options & ROVER_ACTIVE_IN_HOLD == 0);
        if fs.gcs_triggered || !waited || exempt {
            return;
        }
        fs.gcs_triggered = true;
        self.warn("GCS Failsafe");
        if self.mode == rover::AUTO && p.fs_gcs_enable == 2 {
            self.warn("Failsafe - Continuing Auto Mode");
        } else {
            self.rover_action(p.fs_action);
        }
    }

    /// ArduPilot's ekf_check at 10 Hz: 1 s of a bad estimate (here: stopped
    /// aiding) triggers the EKF failsafe, 1 s of a good one clears it.
    fn ekf_check(&mut self, now_us: u64) {
        if now_us < self.failsafes.ekf_next_check_us {
            return;
        }
        self.failsafes.ekf_next_check_us = now_us + EKF_CHECK_US;
        if !self.ekf.origin_set() {
            return;
        }
        if !self.armed || self.fault_params.fs_ekf_thresh <= 0.0 {
            self.failsafes.ekf_fail_count = 0;
            self.failsafes.ekf_bad_variance = false;
            self.ekf_failsafe_off();
            return;
        }
        let fs = &mut self.failsafes;
        if self.ekf.stopped_aiding() {
            if !fs.ekf_bad_variance {
                fs.ekf_fail_count += 1;
                if fs.ekf_fail_count >= EKF_CHECK_ITERATIONS {
                    fs.ekf_fail_count = EKF_CHECK_ITERATIONS;
                    fs.ekf_bad_variance = true;
                    if fs.ekf_last_warn_us.is_none_or(|t| now_us.saturating_sub(t) > EKF_WARN_US) {
                        fs.ekf_last_warn_us = Some(now_us);
                        self.say(MavSeverity::MAV_SEVERITY_CRITICAL, "EKF variance");
                    }
                    self.ekf_failsafe_on();
                }
            }
        } else if fs.ekf_fail_count > 0 {
            fs.ekf_fail_count -= 1;
            if fs.ekf_bad_variance && fs.ekf_fail_count == 0 {
                fs.ekf_bad_variance = false;
                self.ekf_failsafe_off();
            }
        }
    }

    fn ekf_failsafe_on(&mut self) {
        if std::mem::replace(&mut self.failsafes.ekf_failsafe, true) {
            return;
        }
        let action = self.fault_params.fs_ekf_action;
        let critical = MavSeverity::MAV_SEVERITY_CRITICAL;
        match self.kind {
            VehicleKind::Multicopter => {
                // LAND goes on without GPS; other modes that need no position (FS_EKF_ACTION 3: any) too.
                if self.mode == copter::LAND || (!modes::requires_position(self.kind, self.mode) && action != 3) {
                    return;
                }
                let landed_in = if action == 2 && self.failsafe_mode(copter::ALT_HOLD) {
                    copter::ALT_HOLD
                } else {
                    self.failsafe_mode(copter::LAND);
                    copter::LAND
                };
                self.failsafes.ekf_acted = true;
                self.say(critical, &format!("EKF Failsafe: changed to {} Mode", modes::name(self.kind, landed_in)));
            }
            VehicleKind::Ugv => {
                if !modes::requires_position(self.kind, self.mode) || action == 0 {
                    return;
                }
                if action != 2 {
                    self.failsafe_mode(rover::HOLD);
                }
                self.say(critical, "EKF failsafe");
            }
        }
    }

    fn ekf_failsafe_off(&mut self) {
        if !std::mem::replace(&mut self.failsafes.ekf_failsafe, false) {
            return;
        }
        let critical = MavSeverity::MAV_SEVERITY_CRITICAL;
        match self.kind {
            VehicleKind::Multicopter => {
                if std::mem::take(&mut self.failsafes.ekf_acted) {
                    self.say(critical, "EKF Failsafe Cleared");
                }
            }
            VehicleKind::Ugv => self.say(critical, "EKF failsafe cleared"),
        }
    }
}
