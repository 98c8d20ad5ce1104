//! The [`Autopilot`] state machine of one vehicle: its state, the flight
//! logic of the modes (takeoff, landing, RTL, GUIDED targets and their
//! timeout), the demand it sets on the physics, and the heartbeat, named
//! values and streams it schedules. Commands and inbound messages are handled
//! in the sibling modules `commands` and `inbound`.

use std::collections::VecDeque;

use mavlink::dialects::ardupilotmega::{MavLandedState, MavMessage, MavSeverity};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use world::{Vehicle, VehicleKind};

use super::auto_state::AutoState;
use super::ekf::Ekf;
use super::fault_state::FailsafeState;
use super::guided::GuidedTarget;
use super::mission::Missions;
use super::modes::{self, Behaviour};
use super::params::{FaultParams, ParamTable, Tuning};
use super::streams::{self, Streams};
use super::telemetry::{self, VehicleStatus};
use super::transmit::{Destination, Outgoing, Transmit};
use crate::physics::{Demand, GripTarget, Kinematics, Motion, PhysicsEvent, World, YawDemand};
use crate::serve::PeerId;

/// RTL's legs (copter).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Rtl {
    Climb { z_m: f64 },
    Return { z_m: f64 },
    Land,
}

/// Seconds after touchdown before "landed" counts (debounces deck bumps).
const HEARTBEAT_US: u64 = 1_000_000;
const NAMED_VALUE_US: u64 = 500_000;
/// Valve angle changes of at least this are reported at once.
const VALVE_REPORT_STEP_DEG: f64 = 1.0;
const VALVE_REPORT_MIN_US: u64 = 100_000;
/// Reaching within this of the takeoff altitude ends the takeoff.
const TAKEOFF_DONE_M: f64 = 0.15;

#[derive(Debug, Clone)]
pub struct Autopilot {
    pub index: usize,
    pub sysid: u8,
    pub kind: VehicleKind,
    pub name: String,
    pub mode: u32,
    pub armed: bool,
    pub crashed: bool,
    pub landed_state: MavLandedState,
    pub home_m: Vector3<f64>,
    pub(super) params: ParamTable,
    pub(super) tuning: Tuning,
    /// The failsafe and fault parameters (cached like `tuning`) and their state.
    pub(super) fault_params: FaultParams,
    pub(super) failsafes: FailsafeState,
    pub(super) streams: Streams,
    pub(super) guided: GuidedTarget,
    pub(super) hold_m: Vector3<f64>,
    land_xy_m: (f64, f64),
    pub(super) takeoff_z_m: Option<f64>,
    pub(super) rtl: Option<Rtl>,
    pub(super) landed_since_us: Option<u64>,
    pub(super) kin: Kinematics,
    gripper_code: f32,
    pub(super) energy: f64,
    pub(super) rng: ChaCha8Rng,
    /// GPS fix, EKF origin (the local frame's zero, where it booted), estimate.
    pub(super) ekf: Ekf,
    next_heartbeat_us: u64,
    next_named_us: u64,
    last_valve_deg: f64,
    last_valve_report_us: u64,
    /// The scenario's valve names, for the texts (a single valve goes unnamed).
    valve_names: Vec<String>,
    due: Vec<u32>,
    /// The stored mission and its transfers; AUTO's progress through it.
    pub(super) missions: Missions,
    pub(super) auto: AutoState,
    /// (system, component) of every sender seen: a message for one of them is not ours.
    pub(super) heard: std::collections::BTreeSet<(u8, u8)>,
    pub(super) out: VecDeque<Transmit>,
}

impl Autopilot {
    /// The autopilot of vehicle `index` (system id index + 1), streaming
    /// every telemetry message at `default_stream_hz` from boot (0 = only
    /// HEARTBEAT until asked, as ArduPilot Copter).
    pub fn new(index: usize, spec: &Vehicle, seed: u64, default_stream_hz: f64, world: &World) -> Autopilot {
        let sysid = (index + 1).min(255) as u8;
        let params = ParamTable::for_vehicle(spec, sysid);
        let tuning = params.tuning(spec.kind);
        let fault_params = params.fault_params();
        let kin = world.kinematics(index);
        let mut ap = Autopilot {
            index,
            sysid,
            kind: spec.kind,
            name: spec.name.clone(),
            mode: modes::boot_mode(spec.kind),
            armed: false,
            crashed: false,
            landed_state: MavLandedState::MAV_LANDED_STATE_ON_GROUND,
            home_m: spec.start,
            params,
            tuning,
            fault_params,
            failsafes: FailsafeState::new(spec.battery_energy),
            streams: Streams::with_rate(default_stream_hz),
            guided: GuidedTarget::Hold { pos_m: spec.start, yaw_rad: None },
            hold_m: spec.start,
            land_xy_m: (spec.start.x, spec.start.y),
            takeoff_z_m: None,
            rtl: None,
            landed_since_us: None,
            kin,
            gripper_code: 0.0,
            energy: 0.0,
            rng: ChaCha8Rng::seed_from_u64(seed ^ (index as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)),
            ekf: Ekf::new(spec.start, crate::boot::BootTimes::default()),
            next_heartbeat_us: 0,
            next_named_us: 0,
            last_valve_deg: 0.0,
            last_valve_report_us: 0,
            valve_names: world.scenario.valves.iter().map(|v| v.name.clone()).collect(),
            due: Vec::new(),
            missions: Missions::default(),
            auto: AutoState::default(),
            heard: Default::default(),
            out: VecDeque::new(),
        };
        if default_stream_hz > 0.0 {
            ap.mirror_stream_params(default_stream_hz);
        }
        ap
    }

    /// The next message to send, if any.
    pub fn poll_transmit(&mut self) -> Option<Transmit> {
        self.out.pop_front()
    }

    /// The earliest simulated time at which [`Autopilot::tick`] has output to make.
    pub fn poll_timeout(&self) -> u64 {
        let s = self.streams.next_due_us().unwrap_or(u64::MAX);
        s.min(self.next_heartbeat_us).min(self.next_named_us).min(self.ekf.next_event_us()).min(self.missions.next_due_us().unwrap_or(u64::MAX))
    }

    pub fn params(&self) -> &ParamTable {
        &self.params
    }

    /// Whether the copter is resting (ground or deck) and not taking off.
    pub fn landed(&self) -> bool {
        self.landed_state == MavLandedState::MAV_LANDED_STATE_ON_GROUND
    }

    pub(super) fn send(&mut self, to: Destination, msg: MavMessage) {
        self.out.push_back(Transmit { to, payload: Outgoing::Message(msg) });
    }

    /// STATUSTEXT to everyone (what MAVProxy prints as "AP: ...").
    pub fn say(&mut self, severity: MavSeverity, text: &str) {
        tracing::info!(vehicle = %self.name, "{text}");
        self.send(Destination::All, telemetry::statustext(severity, text));
    }

    /// A new client: greet it as ArduPilot does, so tools show the firmware.
    pub fn handle_new_peer(&mut self, peer: PeerId) {
        let banner = match self.kind {
            VehicleKind::Multicopter => "ArduCopter V4.6.0 (rust sitl)",
            VehicleKind::Ugv => "ArduRover V4.6.0 (rust sitl)",
        };
        self.send(Destination::Peer(peer), telemetry::statustext(MavSeverity::MAV_SEVERITY_INFO, banner));
        let name = format!("Vehicle: {}", self.name);
        self.send(Destination::Peer(peer), telemetry::statustext(MavSeverity::MAV_SEVERITY_INFO, &name));
    }

    /// What HEARTBEAT, SYS_STATUS and EXTENDED_SYS_STATE report.
    fn status(&self) -> VehicleStatus {
        VehicleStatus {
            kind: self.kind,
            mode: self.mode,
            armed: self.armed,
            crashed: self.crashed,
            landed_state: self.landed_state,
            prearm_ok: self.prearm_failure().is_none(),
            gps_fix: self.ekf.has_fix(),
            failsafe: self.failsafe_on(),
            motors_ok: self.fault_params.drive_scale >= 1.0 || self.kind != VehicleKind::Ugv,
            battery: self.battery_report(),
        }
    }

    /// Why arming would be refused now (None = the pre-arm checks pass).
    pub fn prearm_failure(&self) -> Option<&'static str> {
        if self.crashed {
            return Some("PreArm: Vehicle crashed");
        }
        if self.ekf.gps_lost() && self.ekf.had_fix() {
            return Some("PreArm: GPS 1: Bad fix");
        }
        if !self.ekf.position_ok() {
            return Some("Arm: Need Position Estimate");
        }
        None
    }

    /// A physics event that concerns this vehicle.
    pub fn handle_event(&mut self, event: &PhysicsEvent) {
        use MavSeverity::*;
        match event {
            PhysicsEvent::Crashed { obstacle, .. } => {
                self.crashed = true;
                self.armed = false;
                self.takeoff_z_m = None;
                self.say(MAV_SEVERITY_CRITICAL, &format!("Crash: hit {obstacle}"));
            }
            PhysicsEvent::Gripped { target, .. } => {
                let text = match target {
                    GripTarget::Ugv(_) => "Gripper: grabbed UGV (perched)".to_string(),
                    GripTarget::Valve(k) => format!("Gripper: grabbed {}", self.valve_label(*k)),
                };
                self.say(MAV_SEVERITY_INFO, &text);
            }
            PhysicsEvent::Released { target, .. } => {
                let what = self.target_label(*target);
                self.say(MAV_SEVERITY_INFO, &format!("Gripper: released {what}"));
            }
            PhysicsEvent::GripLost { target, .. } => {
                let what = self.target_label(*target);
                self.say(MAV_SEVERITY_WARNING, &format!("Gripper: lost the {what}"));
            }
            PhysicsEvent::ValveTurned { valve, angle_deg, .. } => {
                let which = self.valve_suffix(*valve);
                self.say(MAV_SEVERITY_INFO, &format!("Valve turned to {angle_deg:.0} deg{which}"));
            }
        }
    }

    /// Advances the autopilot to `now_us`: landed state, auto-disarm, the
    /// velocity timeout, the demand for the physics, and the streams.
    pub fn tick(&mut self, now_us: u64, world: &mut World) {
        self.kin = world.kinematics(self.index);
        let v = &world.vehicles[self.index];
        self.energy = v.energy;
        self.gripper_code = v.gripper.code();
        if self.kind == VehicleKind::Multicopter {
            self.update_landed(now_us, world);
        }
        // A carried UGV forgets its target: once set down it holds where it stands
        // instead of driving back towards a point it was lifted away from.
        if v.carried_by.is_some() {
            self.guided = GuidedTarget::Hold { pos_m: self.kin.pos_m, yaw_rad: None };
        }
        let timed_out = |set_us: u64| now_us.saturating_sub(set_us) as f64 > self.tuning.guided_timeout_s * 1e6;
        match self.guided {
            GuidedTarget::Velocity { set_us, .. } if timed_out(set_us) => self.guided = GuidedTarget::Hold { pos_m: self.kin.pos_m, yaw_rad: None },
            GuidedTarget::Track { pos_m, yaw_rad, set_us, .. } if timed_out(set_us) => self.guided = GuidedTarget::Position { pos_m, yaw_rad },
            _ => {}
        }
        self.auto_tick(now_us, world);
        let demand = self.demand();
        world.set_demand(self.index, demand);
        self.update_ekf(now_us, world);
        self.failsafe_tick(now_us, world);
        self.emit_due(now_us, world);
    }

    fn update_landed(&mut self, now_us: u64, world: &World) {
        let contact = self.kin.in_contact;
        let was_landed = self.landed();
        if let Some(z) = self.takeoff_z_m {
            if !contact && self.kin.pos_m.z >= z - TAKEOFF_DONE_M {
                self.takeoff_z_m = None;
            }
        }
        let descending = matches!(modes::behaviour(self.kind, self.mode), Some(Behaviour::Land))
            || matches!(self.rtl, Some(Rtl::Land)) && self.mode == modes::copter::RTL;
        self.landed_state = if self.takeoff_z_m.is_some() {
            MavLandedState::MAV_LANDED_STATE_TAKEOFF
        } else if contact && (!self.armed || was_landed || self.kin.vel_m_s.z.abs() < 1.0) {
            MavLandedState::MAV_LANDED_STATE_ON_GROUND
        } else if descending {
            MavLandedState::MAV_LANDED_STATE_LANDING
        } else {
            MavLandedState::MAV_LANDED_STATE_IN_AIR
        };
        let landed = self.landed();
        if landed && !was_landed {
            self.landed_since_us = Some(now_us);
            self.guided = GuidedTarget::Hold { pos_m: self.kin.pos_m, yaw_rad: None };
            self.rtl = None;
            let text = match world.vehicles[self.index].on_deck {
                Some(d) => format!("Landed on {}", world.vehicles[d.ugv].spec.name),
                None => "Landed".to_string(),
            };
            if self.armed {
                self.say(MavSeverity::MAV_SEVERITY_INFO, &text);
            }
        } else if !landed {
            self.landed_since_us = None;
        }
        if self.armed && landed && self.tuning.disarm_delay_s > 0.0 {
            let since = *self.landed_since_us.get_or_insert(now_us);
            if now_us.saturating_sub(since) as f64 >= self.tuning.disarm_delay_s * 1e6 {
                self.armed = false;
                self.say(MavSeverity::MAV_SEVERITY_INFO, "Disarming motors: landed");
            }
        }
    }

    fn limits(&self, motion: Motion) -> Demand {
        let t = &self.tuning;
        Demand { motion, speed_limit_m_s: t.speed_m_s, climb_limit_m_s: t.climb_m_s, descent_limit_m_s: t.descent_m_s }
    }

    fn guided_motion(&self) -> Motion {
        let yaw_of = |a: Option<f64>| a.map_or(YawDemand::Hold, YawDemand::Angle);
        match self.guided {
            GuidedTarget::Hold { pos_m, yaw_rad } | GuidedTarget::Position { pos_m, yaw_rad } => {
                Motion::Position { pos_m, yaw: yaw_of(yaw_rad) }
            }
            GuidedTarget::Track { pos_m, vel_m_s, yaw_rad, .. } => Motion::Track { pos_m, vel_m_s, yaw: yaw_of(yaw_rad) },
            GuidedTarget::Velocity { vel_m_s, yaw_rad, yaw_rate_rad_s, .. } => {
                let yaw = match (yaw_rad, yaw_rate_rad_s) {
                    (Some(a), _) => YawDemand::Angle(a),
                    (None, Some(r)) => YawDemand::Rate(r),
                    (None, None) => YawDemand::Hold,
                };
                Motion::Velocity { vel_m_s, yaw }
            }
        }
    }

    fn demand(&mut self) -> Demand {
        if !self.armed || self.crashed {
            return Demand::idle();
        }
        let behaviour = modes::behaviour(self.kind, self.mode).unwrap_or(Behaviour::Hold);
        let hold = Motion::Position { pos_m: self.hold_m, yaw: YawDemand::Hold };
        match self.kind {
            VehicleKind::Multicopter => {
                if let Some(z) = self.takeoff_z_m {
                    let p = Vector3::new(self.hold_m.x, self.hold_m.y, z);
                    return self.limits(Motion::Position { pos_m: p, yaw: YawDemand::Hold });
                }
                if self.landed() {
                    return Demand::idle();
                }
                let motion = match behaviour {
                    Behaviour::Guided => self.guided_motion(),
                    Behaviour::Hold | Behaviour::Stop => hold,
                    Behaviour::Land => self.descend(self.land_xy_m),
                    Behaviour::ReturnHome => self.rtl_motion(),
                    Behaviour::Auto => self.auto_motion(),
                };
                self.limits(motion)
            }
            VehicleKind::Ugv => {
                let motion = match behaviour {
                    Behaviour::Guided => self.guided_motion(),
                    Behaviour::Hold => hold,
                    Behaviour::ReturnHome => Motion::Position { pos_m: self.home_m, yaw: YawDemand::Hold },
                    Behaviour::Stop | Behaviour::Land => Motion::Idle,
                    Behaviour::Auto => self.auto_motion(),
                };
                self.limits(motion)
            }
        }
    }

    pub(super) fn descend(&self, (x_m, y_m): (f64, f64)) -> Motion {
        // ArduPilot descends at WPNAV_SPEED_DN above 10 m, then LAND_SPEED.
        let height = self.kin.pos_m.z - self.home_m.z;
        let speed_m_s = if height > 10.0 { self.tuning.descent_m_s } else { self.tuning.land_speed_m_s };
        Motion::Descend { x_m, y_m, speed_m_s }
    }

    pub(super) fn rtl_motion(&mut self) -> Motion {
        let p = self.kin.pos_m;
        let to_home = Vector3::new(self.home_m.x - p.x, self.home_m.y - p.y, 0.0).norm();
        let rtl = self.rtl.get_or_insert(Rtl::Climb { z_m: (self.home_m.z + self.tuning.rtl_alt_m).max(p.z) });
        match *rtl {
            Rtl::Climb { z_m } => {
                if p.z >= z_m - 0.3 || to_home < 1.0 {
                    *rtl = Rtl::Return { z_m };
                }
                Motion::Position { pos_m: Vector3::new(self.hold_m.x, self.hold_m.y, z_m), yaw: YawDemand::Hold }
            }
            Rtl::Return { z_m } => {
                if to_home < 0.3 && self.kin.vel_m_s.norm() < 0.3 {
                    *rtl = Rtl::Land;
                }
                Motion::Position { pos_m: Vector3::new(self.home_m.x, self.home_m.y, z_m), yaw: YawDemand::Hold }
            }
            Rtl::Land => self.descend((self.home_m.x, self.home_m.y)),
        }
    }

    /// Enters `mode`; `Err` with ArduPilot's wording if it is not offered.
    pub fn set_mode(&mut self, mode: u32) -> Result<(), String> {
        if modes::behaviour(self.kind, mode).is_none() {
            return Err(format!("Mode change to {mode} failed: not supported"));
        }
        if mode == self.mode {
            return Ok(());
        }
        // As ArduPilot: armed, a position mode needs a position estimate.
        if self.armed && self.ekf.stopped_aiding() && modes::requires_position(self.kind, mode) {
            return Err(format!("Mode change to {} failed: requires position", modes::name(self.kind, mode)));
        }
        self.auto_on_mode_change(mode)?;
        let p = self.kin.pos_m;
        self.mode = mode;
        self.hold_m = p;
        self.land_xy_m = (p.x, p.y);
        self.guided = GuidedTarget::Hold { pos_m: p, yaw_rad: None };
        self.takeoff_z_m = None;
        self.rtl = None;
        Ok(())
    }

    /// Arms (pre-arm checks unless forced or ARMING_CHECK = 0).
    pub fn arm(&mut self, force: bool, now_us: u64) -> Result<(), String> {
        if self.armed {
            return Ok(());
        }
        if !force && self.tuning.arming_checks {
            if let Some(why) = self.prearm_failure() {
                return Err(why.to_string());
            }
        }
        if !modes::armable(self.kind, self.mode) {
            return Err("Arm: Mode not armable".into());
        }
        self.armed = true;
        // ArduPilot sets home where it arms.
        self.home_m = self.kin.pos_m;
        self.hold_m = self.kin.pos_m;
        self.guided = GuidedTarget::Hold { pos_m: self.kin.pos_m, yaw_rad: None };
        self.landed_since_us = Some(now_us);
        Ok(())
    }

    pub fn disarm(&mut self, force: bool) -> Result<(), String> {
        if self.kind == VehicleKind::Multicopter && self.armed && !self.landed() && !force {
            return Err("Disarm: vehicle is flying (use force)".into());
        }
        self.armed = false;
        self.takeoff_z_m = None;
        Ok(())
    }

    /// Streams, heartbeat and named values due at `now_us`.
    fn emit_due(&mut self, now_us: u64, world: &World) {
        if now_us >= self.next_heartbeat_us {
            self.next_heartbeat_us = now_us + HEARTBEAT_US;
            let hb = telemetry::heartbeat(&self.status());
            self.send(Destination::All, hb);
        }
        // The valve this copter grips or last gripped (the first one before that).
        let (valve_deg, valve_turning) = world.valve_of(self.index).map_or((0.0, false), |(_, v)| (v.angle_deg, v.turn.is_some()));
        let valve_changed = (valve_deg - self.last_valve_deg).abs() >= VALVE_REPORT_STEP_DEG
            && now_us.saturating_sub(self.last_valve_report_us) >= VALVE_REPORT_MIN_US;
        let is_copter = self.kind == VehicleKind::Multicopter;
        if now_us >= self.next_named_us {
            self.next_named_us = now_us + NAMED_VALUE_US;
            self.send(Destination::All, telemetry::named_value("energy", self.energy, now_us));
            if is_copter {
                self.send(Destination::All, telemetry::named_value("grip", self.gripper_code as f64, now_us));
                self.report_valve(valve_deg, now_us);
            }
        } else if is_copter && (valve_changed || (valve_deg != self.last_valve_deg && !valve_turning)) {
            self.report_valve(valve_deg, now_us);
        }
        let mut due = std::mem::take(&mut self.due);
        due.clear();
        self.streams.due(now_us, &mut due);
        for &msg in &due {
            if let Some(m) = self.build(msg, now_us, world) {
                self.send(Destination::All, m);
            }
            // MISSION_CURRENT is in SYS_STATUS's group (EXTENDED_STATUS), as in ArduPilot.
            if msg == streams::id::SYS_STATUS {
                let m = self.mission_current_message();
                self.send(Destination::All, m);
            }
        }
        self.due = due;
    }

    /// "valve", or "valve NAME" when the scenario has several.
    pub(super) fn valve_label(&self, k: usize) -> String {
        match self.valve_names.get(k) {
            Some(name) if self.valve_names.len() > 1 => format!("valve {name}"),
            _ => "valve".to_string(),
        }
    }

    /// "", or " (NAME)" when the scenario has several valves.
    pub(super) fn valve_suffix(&self, k: usize) -> String {
        match self.valve_names.get(k) {
            Some(name) if self.valve_names.len() > 1 => format!(" ({name})"),
            _ => String::new(),
        }
    }

    fn target_label(&self, target: GripTarget) -> String {
        match target {
            GripTarget::Valve(k) => self.valve_label(k),
            other => other.to_string(),
        }
    }

    fn report_valve(&mut self, valve_deg: f64, now_us: u64) {
        self.last_valve_deg = valve_deg;
        self.last_valve_report_us = now_us;
        self.send(Destination::All, telemetry::named_value("valve_deg", valve_deg, now_us));
    }

    /// One telemetry message by id (streams and REQUEST_MESSAGE).
    pub(super) fn build(&mut self, msg: u32, now_us: u64, world: &World) -> Option<MavMessage> {
        use streams::id;
        let k = &self.kin;
        Some(match msg {
            id::HEARTBEAT => telemetry::heartbeat(&self.status()),
            id::SYS_STATUS => telemetry::sys_status(&self.status()),
            id::SYSTEM_TIME => telemetry::system_time(now_us),
            id::ATTITUDE => telemetry::attitude(k, now_us),
            id::VFR_HUD => telemetry::vfr_hud(k, world),
            id::BATTERY_STATUS => telemetry::battery(&self.battery_report()),
            id::EXTENDED_SYS_STATE => telemetry::extended_sys_state(&self.status()),
            id::AUTOPILOT_VERSION => telemetry::autopilot_version(self.sysid),
            _ => return self.navigation_message(msg, now_us, world),
        })
    }

    /// Keeps the SR0_ parameters in line with a stream rate set from boot.
    fn mirror_stream_params(&mut self, hz: f64) {
        for g in [1u8, 2, 3, 6, 10, 11, 12] {
            if let Some(name) = streams::group_param(g) {
                self.params.set(name, hz as f32);
            }
        }
    }
}

