//! Building the telemetry messages from the world, in MAVLink's frames and
//! units (NED, degE7, mm, cm/s, cdeg). Every ENU→NED step goes through
//! `world::frame`: local positions through the vehicle's [`LocalFrame`] (NED
//! from its EKF origin, where it booted), geodetic ones from the scenario's
//! origin (the true place).

use mavlink::dialects::ardupilotmega::*;
use nalgebra::Vector3;
use world::frame::{self, LocalFrame};
use world::VehicleKind;

use super::battery::BatteryReport;
use super::guided::GuidedTarget;
use super::modes;
use crate::physics::{Kinematics, World};

/// Simulated wall clock: SYSTEM_TIME reports this epoch plus simulated time,
/// so runs are reproducible (2026-01-01T00:00:00Z).
pub const SIM_EPOCH_UNIX_US: u64 = 1_767_225_600_000_000;

pub fn time_boot_ms(now_us: u64) -> u32 {
    (now_us / 1000) as u32
}

/// What HEARTBEAT, SYS_STATUS and EXTENDED_SYS_STATE report of an autopilot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleStatus {
    pub kind: VehicleKind,
    pub mode: u32,
    pub armed: bool,
    pub crashed: bool,
    pub landed_state: MavLandedState,
    /// Whether the pre-arm checks pass.
    pub prearm_ok: bool,
    /// Whether the GPS has a fix (SYS_STATUS's GPS health bit).
    pub gps_fix: bool,
    /// A failsafe is on (ArduPilot then reports MAV_STATE_CRITICAL).
    pub failsafe: bool,
    /// Whether the motors (the drive) work: SYS_STATUS's MOTOR_OUTPUTS health bit.
    pub motors_ok: bool,
    pub battery: BatteryReport,
}

/// What the GPS receiver has, for GPS_RAW_INT.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GpsFix {
    /// Searching: NO_FIX, no position.
    NoFix,
    Fix3d,
    /// No receiver (lost): fix type 0, no satellites.
    NoGps,
}

impl VehicleStatus {
    /// Resting (ground or deck) and not taking off.
    fn landed(&self) -> bool {
        self.landed_state == MavLandedState::MAV_LANDED_STATE_ON_GROUND
    }
}

fn heading_cdeg(yaw_enu_rad: f64) -> u16 {
    let deg = frame::enu_yaw_to_ned(yaw_enu_rad).to_degrees().rem_euclid(360.0);
    ((deg * 100.0).round() as u16) % 36000
}

pub fn heartbeat(status: &VehicleStatus) -> MavMessage {
    let kind = status.kind;
    let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    match kind {
        VehicleKind::Multicopter => {
            base |= MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED | MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED;
        }
        VehicleKind::Ugv => {
            if matches!(status.mode, modes::rover::MANUAL | modes::rover::ACRO) {
                base |= MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED;
            }
        }
    }
    if modes::uses_position_control(kind, status.mode) {
        base |= MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
    }
    if status.armed {
        base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    let system_status = if status.crashed || status.failsafe {
        MavState::MAV_STATE_CRITICAL
    } else if status.armed && (kind == VehicleKind::Ugv || !status.landed()) {
        MavState::MAV_STATE_ACTIVE
    } else {
        MavState::MAV_STATE_STANDBY
    };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: status.mode,
        mavtype: match kind {
            VehicleKind::Multicopter => MavType::MAV_TYPE_QUADROTOR,
            VehicleKind::Ugv => MavType::MAV_TYPE_GROUND_ROVER,
        },
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: base,
        system_status,
        mavlink_version: 3,
    })
}

pub fn sys_status(status: &VehicleStatus) -> MavMessage {
    use MavSysStatusSensor as S;
    let present = S::MAV_SYS_STATUS_SENSOR_3D_GYRO
        | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | S::MAV_SYS_STATUS_SENSOR_3D_MAG
        | S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        | S::MAV_SYS_STATUS_SENSOR_GPS
        | S::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
        | S::MAV_SYS_STATUS_SENSOR_YAW_POSITION
        | S::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        | S::MAV_SYS_STATUS_AHRS
        | S::MAV_SYS_STATUS_SENSOR_BATTERY;
    let mut health = present;
    if !status.gps_fix {
        health.remove(S::MAV_SYS_STATUS_SENSOR_GPS);
    }
    if !status.motors_ok {
        health.remove(S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS);
    }
    if status.battery.charge_state != MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK {
        health.remove(S::MAV_SYS_STATUS_SENSOR_BATTERY);
    }
    if status.prearm_ok {
        health |= S::MAV_SYS_STATUS_PREARM_CHECK;
    }
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: present | S::MAV_SYS_STATUS_PREARM_CHECK,
        onboard_control_sensors_enabled: present | S::MAV_SYS_STATUS_PREARM_CHECK,
        onboard_control_sensors_health: health,
        load: 100,
        voltage_battery: status.battery.voltage_mv,
        current_battery: status.battery.current_ca,
        battery_remaining: status.battery.remaining_pct,
        ..Default::default()
    })
}

pub fn attitude(k: &Kinematics, now_us: u64) -> MavMessage {
    let (roll, pitch, yaw) = frame::flu_enu_to_frd_ned_euler(k.roll_rad, k.pitch_rad, k.yaw_rad);
    let rates = frame::flu_to_frd(k.body_rate_rad_s);
    MavMessage::ATTITUDE(ATTITUDE_DATA {
        time_boot_ms: time_boot_ms(now_us),
        roll: roll as f32,
        pitch: pitch as f32,
        yaw: yaw as f32,
        rollspeed: rates.x as f32,
        pitchspeed: rates.y as f32,
        yawspeed: rates.z as f32,
    })
}

/// LOCAL_POSITION_NED: NED from the vehicle's EKF origin.
pub fn local_position(k: &Kinematics, local: &LocalFrame, now_us: u64) -> MavMessage {
    let [x, y, z] = local.world_to_ned_f32(k.pos_m);
    let [vx, vy, vz] = frame::enu_to_ned_f32(k.vel_m_s);
    MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA { time_boot_ms: time_boot_ms(now_us), x, y, z, vx, vy, vz })
}

/// POSITION_TARGET_LOCAL_NED: the active GUIDED target, with the type_mask of
/// what it sets (position 3576, position and velocity 3520, velocity 3527),
/// positions in the vehicle's local frame.
pub fn position_target(target: &GuidedTarget, local: &LocalFrame, now_us: u64) -> MavMessage {
    let (pos, vel, mask) = match *target {
        GuidedTarget::Hold { pos_m, .. } | GuidedTarget::Position { pos_m, .. } => (Some(pos_m), Vector3::zeros(), 3576u16),
        GuidedTarget::Track { pos_m, vel_m_s, .. } => (Some(pos_m), vel_m_s, 3520u16),
        GuidedTarget::Velocity { vel_m_s, .. } => (None, vel_m_s, 3527u16),
    };
    let [x, y, z] = pos.map_or([0.0; 3], |p| local.world_to_ned_f32(p));
    let [vx, vy, vz] = frame::enu_to_ned_f32(vel);
    MavMessage::POSITION_TARGET_LOCAL_NED(POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: time_boot_ms(now_us),
        x,
        y,
        z,
        vx,
        vy,
        vz,
        type_mask: PositionTargetTypemask::from_bits_truncate(mask),
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

/// Degrees → MAVLink's degE7.
fn deg_e7(deg: f64) -> i32 {
    (deg * 1e7).round() as i32
}

/// Metres → millimetres.
fn mm(m: f64) -> i32 {
    (m * 1000.0).round() as i32
}

/// GLOBAL_POSITION_INT: where the vehicle truly is (from the scenario's
/// origin). Without a GPS fix ArduPilot sends it all zeros but the heading.
pub fn global_position(k: &Kinematics, world: &World, home_m: Vector3<f64>, fix: bool, now_us: u64) -> MavMessage {
    if !fix {
        return MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: time_boot_ms(now_us),
            hdg: heading_cdeg(k.yaw_rad),
            ..Default::default()
        });
    }
    let g = world.scenario.origin.enu_to_geodetic(k.pos_m);
    let v = frame::enu_to_ned(k.vel_m_s);
    MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
        time_boot_ms: time_boot_ms(now_us),
        lat: deg_e7(g.lat_deg),
        lon: deg_e7(g.lon_deg),
        alt: mm(g.alt_m),
        relative_alt: mm(k.pos_m.z - home_m.z),
        vx: (v.x * 100.0).round() as i16,
        vy: (v.y * 100.0).round() as i16,
        vz: (v.z * 100.0).round() as i16,
        hdg: heading_cdeg(k.yaw_rad),
    })
}

/// GPS_RAW_INT with a little seeded receiver noise on the position; before
/// the fix NO_FIX with no position, without a receiver NO_GPS.
pub fn gps_raw(k: &Kinematics, world: &World, noise_m: Vector3<f64>, fix: GpsFix, now_us: u64) -> MavMessage {
    if fix != GpsFix::Fix3d {
        return MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
            time_usec: now_us,
            eph: u16::MAX,
            epv: u16::MAX,
            fix_type: if fix == GpsFix::NoGps { GpsFixType::GPS_FIX_TYPE_NO_GPS } else { GpsFixType::GPS_FIX_TYPE_NO_FIX },
            ..Default::default()
        });
    }
    let g = world.scenario.origin.enu_to_geodetic(k.pos_m + noise_m);
    let ground_speed = k.vel_m_s.xy().norm();
    let cog = if ground_speed > 0.2 { heading_cdeg(k.vel_m_s.y.atan2(k.vel_m_s.x)) } else { 0 };
    MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
        time_usec: now_us,
        lat: deg_e7(g.lat_deg),
        lon: deg_e7(g.lon_deg),
        alt: mm(g.alt_m),
        eph: 70,
        epv: 110,
        vel: (ground_speed * 100.0).round() as u16,
        cog,
        fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
        satellites_visible: 14,
        alt_ellipsoid: mm(g.alt_m),
        h_acc: 300,
        v_acc: 500,
        vel_acc: 100,
        hdg_acc: 0,
        yaw: 0,
    })
}

pub fn vfr_hud(k: &Kinematics, world: &World) -> MavMessage {
    let g = world.scenario.origin.enu_to_geodetic(k.pos_m);
    let speed = k.vel_m_s.xy().norm() as f32;
    MavMessage::VFR_HUD(VFR_HUD_DATA {
        airspeed: speed,
        groundspeed: speed,
        alt: g.alt_m as f32,
        climb: k.vel_m_s.z as f32,
        heading: (heading_cdeg(k.yaw_rad) / 100) as i16,
        throttle: k.throttle_pct.round() as u16,
    })
}

pub fn extended_sys_state(status: &VehicleStatus) -> MavMessage {
    MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
        vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
        landed_state: status.landed_state,
    })
}

/// BATTERY_STATUS: the monitor's figures; `energy_consumed` is the energy the
/// battery has given, as a power monitor measures it (the energy model's energy,
/// times SIM_BATT_DRAIN while that is set).
pub fn battery(b: &BatteryReport) -> MavMessage {
    let mut voltages = [u16::MAX; 10];
    voltages[0] = b.voltage_mv;
    MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
        current_consumed: b.consumed_mah,
        // hJ, the contract: the scenario's energy units, rounded.
        energy_consumed: b.drawn.round().clamp(i32::MIN as f64, i32::MAX as f64) as i32,
        temperature: i16::MAX,
        voltages,
        current_battery: b.current_ca,
        id: 0,
        battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
        mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
        battery_remaining: b.remaining_pct,
        charge_state: b.charge_state,
        ..Default::default()
    })
}

/// HOME_POSITION: home's place (from the scenario's origin) and its local NED
/// position in the vehicle's frame.
pub fn home_position(world: &World, local: &LocalFrame, home_m: Vector3<f64>, now_us: u64) -> MavMessage {
    let g = world.scenario.origin.enu_to_geodetic(home_m);
    let [x, y, z] = local.world_to_ned_f32(home_m);
    MavMessage::HOME_POSITION(HOME_POSITION_DATA {
        latitude: deg_e7(g.lat_deg),
        longitude: deg_e7(g.lon_deg),
        altitude: mm(g.alt_m),
        x,
        y,
        z,
        q: [1.0, 0.0, 0.0, 0.0],
        approach_x: 0.0,
        approach_y: 0.0,
        approach_z: 0.0,
        time_usec: now_us,
    })
}

/// GPS_GLOBAL_ORIGIN: where the vehicle's local frame has its zero.
pub fn gps_global_origin(world: &World, local: &LocalFrame, now_us: u64) -> MavMessage {
    let g = world.scenario.origin.enu_to_geodetic(local.origin_enu);
    MavMessage::GPS_GLOBAL_ORIGIN(GPS_GLOBAL_ORIGIN_DATA { latitude: deg_e7(g.lat_deg), longitude: deg_e7(g.lon_deg), altitude: mm(g.alt_m), time_usec: now_us })
}

pub fn system_time(now_us: u64) -> MavMessage {
    MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA { time_unix_usec: SIM_EPOCH_UNIX_US + now_us, time_boot_ms: time_boot_ms(now_us) })
}

pub fn named_value(name: &str, value: f64, now_us: u64) -> MavMessage {
    MavMessage::NAMED_VALUE_FLOAT(NAMED_VALUE_FLOAT_DATA { time_boot_ms: time_boot_ms(now_us), value: value as f32, name: name.into() })
}

pub fn statustext(severity: MavSeverity, text: &str) -> MavMessage {
    // 50 characters fit one message; longer texts are cut at a character boundary.
    let mut end = text.len().min(50);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    MavMessage::STATUSTEXT(STATUSTEXT_DATA { severity, text: text[..end].into(), id: 0, chunk_seq: 0 })
}

pub fn autopilot_version(sysid: u8) -> MavMessage {
    use MavProtocolCapability as C;
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: C::MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
            | C::MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | C::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | C::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | C::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
            | C::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | C::MAV_PROTOCOL_CAPABILITY_FTP
            | C::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
            | C::MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
            | C::MAV_PROTOCOL_CAPABILITY_MISSION_RALLY,
        uid: 0x5349_544c_0000_0000 | sysid as u64,
        // 4.6.0, official release type.
        flight_sw_version: (4 << 24) | (6 << 16) | 255,
        middleware_sw_version: 0,
        os_sw_version: 0,
        board_version: 0,
        vendor_id: 0x1209,
        product_id: 0x5741,
        flight_custom_version: *b"sitlrust",
        middleware_custom_version: [0; 8],
        os_custom_version: [0; 8],
        uid2: [0; 18],
    })
}
