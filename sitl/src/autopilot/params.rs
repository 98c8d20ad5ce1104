//! The parameter table: ArduPilot names, values persisted for the run, and
//! the few the emulator acts on cached as [`Tuning`].

use mavlink::dialects::ardupilotmega::MavParamType;
use world::{Vehicle, VehicleKind};

#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub name: &'static str,
    pub value: f32,
    pub kind: MavParamType,
}

/// The values the emulator reads on every step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tuning {
    /// Seconds landed before an armed copter disarms itself; 0 = never.
    pub disarm_delay_s: f64,
    /// Seconds a velocity setpoint holds before the vehicle stops.
    pub guided_timeout_s: f64,
    pub speed_m_s: f64,
    pub climb_m_s: f64,
    pub descent_m_s: f64,
    pub land_speed_m_s: f64,
    /// RTL altitude above home.
    pub rtl_alt_m: f64,
    /// Whether pre-arm checks run (ARMING_CHECK != 0).
    pub arming_checks: bool,
    pub gripper_enabled: bool,
}

/// The failsafe and fault-injection parameters, read on every step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultParams {
    pub batt_capacity_mah: f64,
    pub batt_low_volt: f64,
    pub batt_crt_volt: f64,
    pub batt_low_mah: f64,
    pub batt_crt_mah: f64,
    pub batt_low_timer_s: f64,
    pub batt_fs_low_act: i32,
    pub batt_fs_crt_act: i32,
    pub fs_ekf_action: i32,
    pub fs_ekf_thresh: f64,
    pub fs_gcs_enable: i32,
    pub fs_gcs_timeout_s: f64,
    pub gcs_sysid: u8,
    pub fs_options: u32,
    /// Rover: FS_ACTION and FS_TIMEOUT (the GCS failsafe's action and its delay).
    pub fs_action: i32,
    pub fs_timeout_s: f64,
    pub gps_enabled: bool,
    pub batt_drain: f64,
    pub grip_fail: bool,
    /// The drive's output scale: SIM_ENGINE_MUL when SIM_ENGINE_FAIL has bit 0 (the drive), else 1.
    pub drive_scale: f64,
}

#[derive(Debug, Clone)]
pub struct ParamTable {
    params: Vec<Param>,
}

use MavParamType::{MAV_PARAM_TYPE_INT8 as I8, MAV_PARAM_TYPE_INT16 as I16, MAV_PARAM_TYPE_INT32 as I32, MAV_PARAM_TYPE_REAL32 as F32};

impl ParamTable {
    /// ArduPilot-named parameters for one vehicle; speeds from the scenario.
    pub fn for_vehicle(spec: &Vehicle, sysid: u8) -> ParamTable {
        let speed_cm_s = (spec.max_speed_m_s * 100.0) as f32;
        let mut p = vec![
            ("MAV_SYSID", sysid as f32, I16),
            ("SYSID_THISMAV", sysid as f32, I16),
            ("MAV_GCS_SYSID", 255.0, I16),
            ("ARMING_CHECK", 1.0, I32),
            ("BATT_CAPACITY", 5000.0, I32),
            ("BATT_MONITOR", 4.0, I8),
            ("FS_GCS_ENABLE", 0.0, I8),
            ("FS_GCS_TIMEOUT", 5.0, F32),
            ("FS_EKF_ACTION", 1.0, I8),
            ("FS_EKF_THRESH", 0.8, F32),
            ("BATT_LOW_VOLT", if spec.kind == VehicleKind::Multicopter { 10.5 } else { 0.0 }, F32),
            ("BATT_CRT_VOLT", 0.0, F32),
            ("BATT_LOW_MAH", 0.0, F32),
            ("BATT_CRT_MAH", 0.0, F32),
            ("BATT_LOW_TIMER", 10.0, I8),
            ("BATT_FS_LOW_ACT", 0.0, I8),
            ("BATT_FS_CRT_ACT", 0.0, I8),
            ("GUID_TIMEOUT", 3.0, F32),
            ("SR0_RAW_SENS", 0.0, I16),
            ("SR0_EXT_STAT", 0.0, I16),
            ("SR0_RC_CHAN", 0.0, I16),
            ("SR0_POSITION", 0.0, I16),
            ("SR0_EXTRA1", 0.0, I16),
            ("SR0_EXTRA2", 0.0, I16),
            ("SR0_EXTRA3", 0.0, I16),
            ("SIM_SPEEDUP", 1.0, F32),
            ("SIM_GPS1_ENABLE", 1.0, I8),
            // Ours (ArduPilot's SITL has no such parameters): see sitl/README.md.
            ("SIM_BATT_DRAIN", 1.0, F32),
            ("SIM_LINK_DROP", 0.0, F32),
        ];
        match spec.kind {
            VehicleKind::Multicopter => p.extend([
                ("FRAME_CLASS", 1.0, I8),
                ("FRAME_TYPE", 1.0, I8),
                ("DISARM_DELAY", 10.0, I8),
                ("GRIP_ENABLE", 1.0, I8),
                ("GRIP_TYPE", 1.0, I8),
                ("WPNAV_SPEED", speed_cm_s, F32),
                ("WPNAV_SPEED_UP", 150.0, F32),
                ("WPNAV_SPEED_DN", 100.0, F32),
                ("WPNAV_ACCEL", (spec.max_accel_m_s2 * 100.0) as f32, F32),
                ("LAND_SPEED", 50.0, I16),
                ("RTL_ALT", 500.0, I32),
                ("ANGLE_MAX", 3000.0, I16),
                ("FS_THR_ENABLE", 0.0, I8),
                ("FS_OPTIONS", 16.0, I32),
                ("SIM_GRIP_FAIL", 0.0, I8),
            ]),
            VehicleKind::Ugv => p.extend([
                ("FRAME_CLASS", 1.0, I8),
                ("FRAME_TYPE", 4.0, I8),
                ("CRUISE_SPEED", spec.max_speed_m_s as f32, F32),
                ("WP_RADIUS", 0.2, F32),
                ("ATC_ACCEL_MAX", spec.max_accel_m_s2 as f32, F32),
                ("FS_ACTION", 2.0, I8),
                ("FS_TIMEOUT", 1.5, F32),
                ("FS_OPTIONS", 0.0, I32),
                ("SIM_ENGINE_MUL", 0.0, F32),
                ("SIM_ENGINE_FAIL", 0.0, I32),
            ]),
        }
        ParamTable { params: p.into_iter().map(|(name, value, kind)| Param { name, value, kind }).collect() }
    }

    pub fn len(&self) -> usize {
        self.params.len()
    }

    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    pub fn get(&self, index: usize) -> Option<&Param> {
        self.params.get(index)
    }

    /// Index and parameter by name.
    pub fn find(&self, name: &str) -> Option<(usize, &Param)> {
        self.params.iter().enumerate().find(|(_, p)| p.name == name)
    }

    pub fn value(&self, name: &str) -> Option<f32> {
        self.find(name).map(|(_, p)| p.value)
    }

    /// Sets a known parameter (integers rounded, "C cast" encoding); returns
    /// its index, or `None` for an unknown name or a non-finite value.
    pub fn set(&mut self, name: &str, value: f32) -> Option<usize> {
        if !value.is_finite() {
            return None;
        }
        let (i, _) = self.find(name)?;
        let p = &mut self.params[i];
        p.value = if p.kind == F32 { value } else { value.round() };
        Some(i)
    }

    pub fn fault_params(&self) -> FaultParams {
        let v = |n: &str, d: f32| self.value(n).unwrap_or(d) as f64;
        let i = |n: &str, d: f32| v(n, d) as i32;
        let engine_fail = i("SIM_ENGINE_FAIL", 0.0);
        FaultParams {
            batt_capacity_mah: v("BATT_CAPACITY", 5000.0).max(1.0),
            batt_low_volt: v("BATT_LOW_VOLT", 0.0),
            batt_crt_volt: v("BATT_CRT_VOLT", 0.0),
            batt_low_mah: v("BATT_LOW_MAH", 0.0),
            batt_crt_mah: v("BATT_CRT_MAH", 0.0),
            batt_low_timer_s: v("BATT_LOW_TIMER", 10.0),
            batt_fs_low_act: i("BATT_FS_LOW_ACT", 0.0),
            batt_fs_crt_act: i("BATT_FS_CRT_ACT", 0.0),
            fs_ekf_action: i("FS_EKF_ACTION", 1.0),
            fs_ekf_thresh: v("FS_EKF_THRESH", 0.8),
            fs_gcs_enable: i("FS_GCS_ENABLE", 0.0),
            fs_gcs_timeout_s: v("FS_GCS_TIMEOUT", 5.0).max(0.0),
            gcs_sysid: v("MAV_GCS_SYSID", 255.0).clamp(0.0, 255.0) as u8,
            fs_options: v("FS_OPTIONS", 0.0).max(0.0) as u32,
            fs_action: i("FS_ACTION", 2.0),
            fs_timeout_s: v("FS_TIMEOUT", 1.5).max(0.0),
            gps_enabled: v("SIM_GPS1_ENABLE", 1.0) != 0.0,
            batt_drain: v("SIM_BATT_DRAIN", 1.0).max(0.0),
            grip_fail: v("SIM_GRIP_FAIL", 0.0) != 0.0,
            drive_scale: if engine_fail & 1 != 0 { v("SIM_ENGINE_MUL", 0.0).clamp(0.0, 1.0) } else { 1.0 },
        }
    }

    pub fn tuning(&self, kind: VehicleKind) -> Tuning {
        let v = |n: &str, d: f32| self.value(n).unwrap_or(d) as f64;
        match kind {
            VehicleKind::Multicopter => Tuning {
                disarm_delay_s: v("DISARM_DELAY", 10.0).max(0.0),
                guided_timeout_s: v("GUID_TIMEOUT", 3.0).max(0.1),
                speed_m_s: (v("WPNAV_SPEED", 500.0) / 100.0).max(0.1),
                climb_m_s: (v("WPNAV_SPEED_UP", 150.0) / 100.0).max(0.1),
                descent_m_s: (v("WPNAV_SPEED_DN", 100.0) / 100.0).max(0.1),
                land_speed_m_s: (v("LAND_SPEED", 50.0) / 100.0).max(0.1),
                rtl_alt_m: (v("RTL_ALT", 500.0) / 100.0).max(1.0),
                arming_checks: v("ARMING_CHECK", 1.0) != 0.0,
                gripper_enabled: v("GRIP_ENABLE", 1.0) != 0.0,
            },
            VehicleKind::Ugv => Tuning {
                disarm_delay_s: 0.0,
                guided_timeout_s: v("GUID_TIMEOUT", 3.0).max(0.1),
                speed_m_s: v("CRUISE_SPEED", 1.0).max(0.05),
                climb_m_s: 0.0,
                descent_m_s: 0.0,
                land_speed_m_s: 0.0,
                rtl_alt_m: 0.0,
                arming_checks: v("ARMING_CHECK", 1.0) != 0.0,
                gripper_enabled: false,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use world::Scenario;

    #[test]
    fn set_persists_rounds_integers_and_refuses_unknown_names() {
        let s = Scenario::builtin();
        let mut t = ParamTable::for_vehicle(&s.vehicles[0], 1);
        let i = t.set("DISARM_DELAY", 0.4).unwrap();
        assert_eq!(t.get(i).unwrap().value, 0.0);
        assert_eq!(t.tuning(VehicleKind::Multicopter).disarm_delay_s, 0.0);
        assert_eq!(t.set("NO_SUCH_PARAM", 1.0), None);
        assert_eq!(t.set("WPNAV_SPEED", f32::NAN), None);
        assert_eq!(t.value("WPNAV_SPEED"), Some(200.0));
        assert!(t.find("GRIP_ENABLE").is_some());
        assert!(ParamTable::for_vehicle(&s.vehicles[1], 2).find("GRIP_ENABLE").is_none());
    }
}
