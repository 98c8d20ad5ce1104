//! Telemetry: the vehicle's state as the autopilot reports it, in the scenario's ENU.
//!
//! [`Telemetry`] is one snapshot, published on a `watch` channel after every
//! message that changed it; status texts go out on a `broadcast` channel.
//! The autopilot's local NED positions start at its EKF origin; they are placed
//! in the scenario's frame through the vehicle's [`LocalFrame`] (learnt from
//! GPS_GLOBAL_ORIGIN, see `placement.rs`) in exactly two methods here:
//! [`Telemetry::local_ned_to_world`] for what the vehicle reports and
//! [`Telemetry::world_to_local_ned`] for the targets sent to it.

use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavLandedState, MavMessage, MavModeFlag, MavSeverity, MavState, MavSysStatusSensor, MavType,
};
use nalgebra::Vector3;
use world::frame::{self, LocalFrame};

/// Whether the autopilot is talking to us.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LinkState {
    /// No autopilot heartbeat yet.
    #[default]
    Connecting,
    Up,
    /// No heartbeat for longer than the link timeout.
    Lost,
}

/// The autopilot, as found from its heartbeat.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutopilotInfo {
    pub system_id: u8,
    pub component_id: u8,
    pub autopilot: MavAutopilot,
    pub vehicle_type: MavType,
}

/// EXTENDED_SYS_STATE landed state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LandedState {
    #[default]
    Unknown,
    OnGround,
    InAir,
    TakingOff,
    Landing,
}

impl From<MavLandedState> for LandedState {
    fn from(s: MavLandedState) -> Self {
        match s {
            MavLandedState::MAV_LANDED_STATE_ON_GROUND => LandedState::OnGround,
            MavLandedState::MAV_LANDED_STATE_IN_AIR => LandedState::InAir,
            MavLandedState::MAV_LANDED_STATE_TAKEOFF => LandedState::TakingOff,
            MavLandedState::MAV_LANDED_STATE_LANDING => LandedState::Landing,
            _ => LandedState::Unknown,
        }
    }
}

/// Local position and velocity in the scenario's ENU frame, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalPosition {
    pub position_m: Vector3<f64>,
    pub velocity_m_s: Vector3<f64>,
    /// The autopilot's time of this sample.
    pub time_boot_ms: u32,
}

/// LOCAL_POSITION_NED as the autopilot sent it: NED metres from its EKF origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalNed {
    /// North, east, down.
    pub position_m: [f32; 3],
    pub velocity_m_s: [f32; 3],
    pub time_boot_ms: u32,
}

/// Global position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalPosition {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_amsl_m: f64,
    pub relative_alt_m: f64,
    pub time_boot_ms: u32,
}

/// Attitude; yaw in ENU (counter-clockwise from east).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_enu_rad: f64,
    pub time_boot_ms: u32,
}

/// Battery figures.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Battery {
    pub voltage_v: Option<f64>,
    pub remaining_pct: Option<f64>,
    /// BATTERY_STATUS.energy_consumed, hectojoules.
    pub energy_consumed_hj: Option<i32>,
}

/// A STATUSTEXT, reassembled if it came in chunks.
#[derive(Debug, Clone, PartialEq)]
pub struct StatusText {
    pub severity: MavSeverity,
    pub text: String,
}

/// One snapshot of everything the vehicle reported.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Telemetry {
    pub link: LinkState,
    pub autopilot: Option<AutopilotInfo>,
    pub armed: bool,
    pub custom_mode: Option<u32>,
    /// The mode's name from the flight-stack adapter.
    pub mode: Option<&'static str>,
    /// Position and velocity in the scenario's frame; `None` until both a
    /// LOCAL_POSITION_NED and the vehicle's [`LocalFrame`] are known.
    pub local: Option<LocalPosition>,
    /// The newest LOCAL_POSITION_NED, raw (relative to the EKF origin).
    pub local_ned: Option<LocalNed>,
    /// Where the autopilot's local frame stands in the scenario (from GPS_GLOBAL_ORIGIN).
    pub frame: Option<LocalFrame>,
    /// GLOBAL_POSITION_INT; `None` while the autopilot has no fix (lat = lon = 0).
    pub global: Option<GlobalPosition>,
    pub attitude: Option<Attitude>,
    pub landed: LandedState,
    pub battery: Battery,
    /// NAMED_VALUE_FLOAT "energy": scenario energy units drawn so far.
    pub energy: Option<f64>,
    /// NAMED_VALUE_FLOAT "valve_deg": the valve's angle.
    pub valve_deg: Option<f64>,
    /// The newest time_boot_ms from any message: the vehicle's clock.
    pub time_boot_ms: Option<u32>,
    /// Messages from the autopilot so far.
    pub messages: u64,
    /// HEARTBEAT system_status: ArduPilot reports CRITICAL while a failsafe acts.
    pub system_status: Option<MavState>,
    /// SYS_STATUS sensors present, enabled and not healthy (e.g. the motor outputs of a dead drive).
    pub unhealthy: MavSysStatusSensor,
    /// GPS_RAW_INT fix_type (0–1: no fix, 3: 3D).
    pub gps_fix_type: Option<u8>,
}

impl Telemetry {
    /// The position in the scenario's ENU frame; `None` until the EKF origin is known.
    pub fn position_m(&self) -> Option<Vector3<f64>> {
        self.local.map(|l| l.position_m)
    }

    /// A scenario ENU position as a local NED target for this autopilot
    /// (SET_POSITION_TARGET_LOCAL_NED's x, y, z); `None` while its frame is unknown.
    pub fn world_to_local_ned(&self, position_m: Vector3<f64>) -> Option<[f32; 3]> {
        self.frame.map(|f| f.world_to_ned_f32(position_m))
    }

    /// Places the vehicle's local frame in the world and the newest local position with it.
    pub(crate) fn set_frame(&mut self, f: LocalFrame) {
        self.frame = Some(f);
        self.place();
    }

    /// The one conversion of the autopilot's local NED into the scenario's frame:
    /// positions through the [`LocalFrame`], velocities only swap axes.
    fn place(&mut self) {
        self.local = self.local_ned.and_then(|raw| {
            Some(LocalPosition {
                position_m: self.local_ned_to_world(raw.position_m)?,
                velocity_m_s: frame::ned_f32_to_enu(raw.velocity_m_s),
                time_boot_ms: raw.time_boot_ms,
            })
        });
    }

    /// A local NED position of this autopilot in the scenario's ENU frame; `None` while its frame is unknown.
    pub fn local_ned_to_world(&self, ned_m: [f32; 3]) -> Option<Vector3<f64>> {
        self.frame.map(|f| f.ned_f32_to_world(ned_m))
    }
    /// Whether the autopilot says a failsafe acts (system_status CRITICAL or EMERGENCY):
    /// it flies on its own then, and the companion must not command it.
    pub fn in_failsafe(&self) -> bool {
        matches!(self.system_status, Some(MavState::MAV_STATE_CRITICAL | MavState::MAV_STATE_EMERGENCY))
    }

    /// Whether the autopilot reports its motor outputs (a UGV's drive) unhealthy.
    pub fn drive_unhealthy(&self) -> bool {
        self.unhealthy.contains(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
    }

    /// Vehicle time in seconds, if known.
    pub fn vehicle_time_s(&self) -> Option<f64> {
        self.time_boot_ms.map(|t| t as f64 / 1000.0)
    }

    fn saw_time(&mut self, t: u32) {
        // Take the newest; a reboot (time going back a lot) resets it.
        match self.time_boot_ms {
            Some(old) if t < old && old - t < 10_000 => {}
            _ => self.time_boot_ms = Some(t),
        }
    }

    /// Folds one autopilot message in; true if the snapshot changed.
    pub(crate) fn apply(&mut self, msg: &MavMessage, mode_name: impl Fn(u32) -> Option<&'static str>) -> bool {
        self.messages += 1;
        match msg {
            MavMessage::HEARTBEAT(h) => {
                self.armed = h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
                self.custom_mode = Some(h.custom_mode);
                self.mode = mode_name(h.custom_mode);
                self.system_status = Some(h.system_status);
            }
            MavMessage::LOCAL_POSITION_NED(p) => {
                self.saw_time(p.time_boot_ms);
                self.local_ned = Some(LocalNed {
                    position_m: [p.x, p.y, p.z],
                    velocity_m_s: [p.vx, p.vy, p.vz],
                    time_boot_ms: p.time_boot_ms,
                });
                self.place();
            }
            MavMessage::GLOBAL_POSITION_INT(g) => {
                self.saw_time(g.time_boot_ms);
                // ArduPilot streams zeros before its GPS has a fix: that is no position.
                self.global = (g.lat != 0 || g.lon != 0).then(|| GlobalPosition {
                    lat_deg: g.lat as f64 * 1e-7,
                    lon_deg: g.lon as f64 * 1e-7,
                    alt_amsl_m: g.alt as f64 / 1000.0,
                    relative_alt_m: g.relative_alt as f64 / 1000.0,
                    time_boot_ms: g.time_boot_ms,
                });
            }
            MavMessage::ATTITUDE(a) => {
                self.saw_time(a.time_boot_ms);
                self.attitude = Some(Attitude {
                    roll_rad: a.roll as f64,
                    pitch_rad: a.pitch as f64,
                    yaw_enu_rad: frame::ned_yaw_to_enu(a.yaw as f64),
                    time_boot_ms: a.time_boot_ms,
                });
            }
            MavMessage::EXTENDED_SYS_STATE(s) => self.landed = s.landed_state.into(),
            MavMessage::SYS_STATUS(s) => {
                let watched = s.onboard_control_sensors_present & s.onboard_control_sensors_enabled;
                self.unhealthy = watched & !s.onboard_control_sensors_health;
                if s.voltage_battery != u16::MAX {
                    self.battery.voltage_v = Some(s.voltage_battery as f64 / 1000.0);
                }
                if s.battery_remaining >= 0 {
                    self.battery.remaining_pct = Some(s.battery_remaining as f64);
                }
            }
            MavMessage::BATTERY_STATUS(b) => {
                if b.energy_consumed >= 0 {
                    self.battery.energy_consumed_hj = Some(b.energy_consumed);
                }
                if b.battery_remaining >= 0 {
                    self.battery.remaining_pct = Some(b.battery_remaining as f64);
                }
            }
            MavMessage::NAMED_VALUE_FLOAT(n) => {
                self.saw_time(n.time_boot_ms);
                match n.name.to_str().unwrap_or("").trim_end_matches('\0') {
                    "energy" => self.energy = Some(n.value as f64),
                    "valve_deg" => self.valve_deg = Some(n.value as f64),
                    _ => return false,
                }
            }
            MavMessage::SYSTEM_TIME(t) => self.saw_time(t.time_boot_ms),
            MavMessage::GPS_RAW_INT(g) => self.gps_fix_type = Some(g.fix_type as u8),
            _ => return false,
        }
        true
    }
}

/// Reassembles STATUSTEXT chunks (MAVLink 2 `id` / `chunk_seq`).
#[derive(Debug, Default)]
pub(crate) struct StatusTextAssembler {
    partial: Option<(u16, MavSeverity, String)>,
}

impl StatusTextAssembler {
    /// Feeds one STATUSTEXT; returns a whole text when one is complete.
    pub(crate) fn push(&mut self, severity: MavSeverity, raw: &[u8], id: u16) -> Option<StatusText> {
        let end = raw.iter().position(|b| *b == 0).unwrap_or(raw.len());
        let piece = String::from_utf8_lossy(&raw[..end]).into_owned();
        let last_chunk = end < raw.len();
        if id == 0 {
            return Some(StatusText { severity, text: piece });
        }
        let text = match self.partial.take() {
            Some((pid, _, mut acc)) if pid == id => {
                acc.push_str(&piece);
                acc
            }
            _ => piece,
        };
        if last_chunk {
            Some(StatusText { severity, text })
        } else {
            self.partial = Some((id, severity, text));
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega as apm;

    #[test]
    fn local_position_is_placed_in_the_world_once_the_frame_is_known() {
        let mut t = Telemetry::default();
        let msg = MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA {
            time_boot_ms: 1234,
            x: 10.0,
            y: 5.0,
            z: -3.0,
            vx: 1.0,
            vy: 0.0,
            vz: -0.5,
        });
        assert!(t.apply(&msg, |_| None));
        assert_eq!(t.position_m(), None, "no EKF origin yet: no position");
        assert_eq!(t.local_ned.unwrap().position_m, [10.0, 5.0, -3.0]);
        assert_eq!(t.world_to_local_ned(Vector3::zeros()), None);
        t.set_frame(LocalFrame { origin_enu: Vector3::new(3.0, 5.5, 0.0) });
        let l = t.local.unwrap();
        assert_eq!(l.position_m, Vector3::new(8.0, 15.5, 3.0));
        assert_eq!(l.velocity_m_s, Vector3::new(0.0, 1.0, 0.5), "velocities only swap axes");
        assert_eq!(t.world_to_local_ned(Vector3::new(8.0, 15.5, 3.0)), Some([10.0, 5.0, -3.0]));
        assert_eq!(t.time_boot_ms, Some(1234));
    }

    #[test]
    fn a_global_position_of_zeros_is_no_fix() {
        let mut t = Telemetry::default();
        let g = |lat, lon| MavMessage::GLOBAL_POSITION_INT(apm::GLOBAL_POSITION_INT_DATA { lat, lon, alt: 120_000, ..Default::default() });
        t.apply(&g(0, 0), |_| None);
        assert_eq!(t.global, None);
        t.apply(&g(458_005_494, 159_712_386), |_| None);
        assert!((t.global.unwrap().lat_deg - 45.8005494).abs() < 1e-9);
        t.apply(&g(0, 0), |_| None);
        assert_eq!(t.global, None);
    }

    #[test]
    fn named_values_and_heartbeat_fill_their_fields() {
        let mut t = Telemetry::default();
        let nv = |name: &str, value: f32| {
            MavMessage::NAMED_VALUE_FLOAT(apm::NAMED_VALUE_FLOAT_DATA { time_boot_ms: 5, value, name: name.into() })
        };
        t.apply(&nv("valve_deg", 45.0), |_| None);
        t.apply(&nv("energy", 12.5), |_| None);
        assert!(!t.apply(&nv("other", 1.0), |_| None));
        assert_eq!((t.valve_deg, t.energy), (Some(45.0), Some(12.5)));
        let hb = MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            custom_mode: 4,
            base_mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            ..Default::default()
        });
        t.apply(&hb, |n| (n == 4).then_some("GUIDED"));
        assert!(t.armed);
        assert_eq!(t.mode, Some("GUIDED"));
    }

    #[test]
    fn chunked_status_texts_are_joined() {
        let mut a = StatusTextAssembler::default();
        let sev = MavSeverity::MAV_SEVERITY_WARNING;
        let first = [b'a'; 50];
        let mut second = [0u8; 50];
        second[..3].copy_from_slice(b"end");
        assert_eq!(a.push(sev, &first, 7), None);
        let whole = a.push(sev, &second, 7).unwrap();
        assert_eq!(whole.text.len(), 53);
        let mut short = [0u8; 50];
        short[..4].copy_from_slice(b"PreA");
        assert_eq!(a.push(sev, &short, 0).unwrap().text, "PreA");
    }
}
