//! AUTO mode (Copter 3, Rover 10): the stored mission flown item by item as ArduPilot
//! flies it: NAV_TAKEOFF, NAV_WAYPOINT (param1 = hold seconds), NAV_LAND,
//! NAV_RETURN_TO_LAUNCH, NAV_LOITER_UNLIM / _TIME, and the DO_ / CONDITION_ items this
//! emulator knows as commands, run on the way. Each reached navigation item is told with
//! MISSION_ITEM_REACHED; MISSION_CURRENT follows every change (and rides along with the
//! SYS_STATUS stream, in ArduPilot's EXTENDED_STATUS group). Also MAV_CMD_CONDITION_YAW
//! (GUIDED and AUTO), MISSION_START, the current item, and the glue between the mission
//! protocol engine (`mission`) and the autopilot.

use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::*;
use nalgebra::Vector3;
use world::VehicleKind;
use world::frame::{self, Geodetic};

use super::auto_state::{Leg, YawTurn};
use super::guided::{self, GuidedTarget, Setpoint};
use super::machine::Autopilot;
use super::mission::{self, Client, Out};
use super::modes;
use super::transmit::Destination;
use crate::physics::{Motion, World, YawDemand};
use crate::serve::PeerId;

/// CONDITION_YAW's turn rate when param2 is 0, deg/s.
const DEFAULT_YAW_RATE_DEG_S: f64 = 60.0;
/// Copter waypoint radius when WPNAV_RADIUS is not set, metres.
const COPTER_WP_RADIUS_M: f64 = 0.5;
/// A take-off item is done this close below its altitude.
const TAKEOFF_REACHED_M: f64 = 0.3;
/// Items started in one tick at most (DO_ items run back to back).
const ITEMS_PER_TICK: usize = 16;
/// MAV_CMD numbers below this are navigation commands (MAV_CMD_NAV_LAST).
const NAV_LAST: u32 = 95;

/// How an item starts.
enum Start {
    Fly(Leg),
    /// A navigation item with nothing to do here (a rover's take-off): reached at once.
    Reached,
    /// A DO_ / CONDITION_ item, run (or skipped): go on without MISSION_ITEM_REACHED.
    Next,
}

fn is_nav(command: MavCmd) -> bool {
    (command as u32) < NAV_LAST
}

impl Autopilot {
    fn is_auto(&self) -> bool {
        self.mode == modes::auto(self.kind)
    }

    /// Once per step, before the demand: CONDITION_YAW turns, mission retries, AUTO.
    pub(super) fn auto_tick(&mut self, now_us: u64, world: &mut World) {
        self.step_turn(now_us);
        let outs = self.missions.poll(now_us);
        self.mission_out(outs);
        if self.is_auto() && self.armed && !self.crashed {
            self.step_auto(now_us, world);
        }
    }

    /// A mode change: leaving AUTO keeps the current item (AUTO resumes there); entering
    /// it restarts a completed mission. A landed, armed copter needs a take-off first.
    pub(super) fn auto_on_mode_change(&mut self, mode: u32) -> Result<(), String> {
        if mode == modes::auto(self.kind) {
            self.start_auto(self.auto.complete)?;
        }
        self.auto.leg = None;
        self.auto.turn = None;
        self.auto.yaw_rad = None;
        Ok(())
    }

    fn start_auto(&mut self, restart: bool) -> Result<(), String> {
        let first = if restart || self.missions.current() == 0 { 1 } else { self.missions.current() };
        if self.kind == VehicleKind::Multicopter && self.armed && self.landed() {
            let next_nav = (first..self.missions.count()).filter_map(|s| self.missions.item(s)).find(|i| is_nav(i.command));
            if !next_nav.is_some_and(|i| i.command == MavCmd::MAV_CMD_NAV_TAKEOFF) {
                return Err("Auto: Missing Takeoff Cmd".into());
            }
        }
        self.missions.set_current(first);
        self.auto.complete = self.missions.count() <= 1;
        self.auto.leg = None;
        Ok(())
    }

    /// MAV_CMD_MISSION_START: AUTO from item `first` (0 = resume, or restart if done).
    pub(super) fn mission_start(&mut self, first: f64) -> MavResult {
        if first >= 1.0 {
            if !self.missions.set_current(first as u16) {
                return MavResult::MAV_RESULT_DENIED;
            }
            self.auto.complete = false;
        }
        let started = if self.is_auto() { self.start_auto(self.auto.complete) } else { self.set_mode(modes::auto(self.kind)) };
        match started {
            Ok(()) => {
                self.broadcast_mission_current();
                MavResult::MAV_RESULT_ACCEPTED
            }
            Err(why) => {
                self.say(MavSeverity::MAV_SEVERITY_CRITICAL, &why);
                MavResult::MAV_RESULT_FAILED
            }
        }
    }

    /// MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT: AUTO goes on from `seq`.
    pub(super) fn jump_to(&mut self, seq: u16) -> bool {
        let ok = self.missions.set_current(seq);
        if ok {
            self.auto.leg = None;
            self.auto.complete = false;
        }
        self.broadcast_mission_current();
        ok
    }

    pub(super) fn mission_current_message(&self) -> MavMessage {
        let state = if self.auto.complete {
            MissionState::MISSION_STATE_COMPLETE
        } else if self.is_auto() {
            MissionState::MISSION_STATE_ACTIVE
        } else {
            MissionState::MISSION_STATE_NOT_STARTED
        };
        self.missions.mission_current(state, self.is_auto())
    }

    fn broadcast_mission_current(&mut self) {
        let m = self.mission_current_message();
        self.send(Destination::All, m);
    }

    /// Any MISSION_* message from a client.
    pub(super) fn handle_mission_message(&mut self, now_us: u64, from: PeerId, header: &MavHeader, msg: MavMessage, world: &World) {
        let client = Client { peer: from, system: header.system_id as u8, component: header.component_id };
        let home = world.scenario.origin.enu_to_geodetic(self.home_m);
        let m = &mut self.missions;
        #[allow(deprecated)]
        let outs = match msg {
            MavMessage::MISSION_COUNT(c) => m.handle_count(now_us, client, c.count, c.mission_type),
            MavMessage::MISSION_ITEM_INT(i) => m.handle_item(now_us, client, i),
            MavMessage::MISSION_ITEM(i) => m.handle_item(now_us, client, mission::item_from_float(&i)),
            MavMessage::MISSION_REQUEST_LIST(r) => m.handle_request_list(client, r.mission_type),
            MavMessage::MISSION_REQUEST_INT(r) => m.handle_request(client, r.seq, r.mission_type, true, home),
            MavMessage::MISSION_REQUEST(r) => m.handle_request(client, r.seq, r.mission_type, false, home),
            MavMessage::MISSION_CLEAR_ALL(c) => m.handle_clear_all(client, c.mission_type),
            MavMessage::MISSION_ACK(a) => m.handle_ack(now_us, client, a.mavtype),
            MavMessage::MISSION_SET_CURRENT(s) => {
                self.jump_to(s.seq);
                Vec::new()
            }
            _ => Vec::new(),
        };
        self.mission_out(outs);
    }

    fn mission_out(&mut self, outs: Vec<Out>) {
        for o in outs {
            match o {
                Out::Send(peer, msg) => self.send(Destination::Peer(peer), msg),
                Out::Received | Out::Cleared => {
                    if o == Out::Received {
                        self.say(MavSeverity::MAV_SEVERITY_INFO, "Flight plan received");
                    }
                    self.auto.leg = None;
                    self.auto.complete = self.missions.count() <= 1;
                    self.broadcast_mission_current();
                }
            }
        }
    }

    /// A position in a global frame (lat/lon degE7; 0, 0 = here; altitude by the frame,
    /// 0 = the current one) in the scenario's ENU; `None` for other frames.
    pub(super) fn global_target(&self, frame: MavFrame, lat_e7: f64, lon_e7: f64, alt_m: f64, world: &World) -> Option<Vector3<f64>> {
        if !(mission::is_global_frame(frame) && lat_e7.is_finite() && lon_e7.is_finite() && alt_m.is_finite()) {
            return None;
        }
        let (lat_e7, lon_e7) = if lat_e7 == 0.0 && lon_e7 == 0.0 {
            let Geodetic { lat_deg, lon_deg, .. } = world.scenario.origin.enu_to_geodetic(self.kin.pos_m);
            (lat_deg * 1e7, lon_deg * 1e7)
        } else {
            (lat_e7, lon_e7)
        };
        let position_only = guided::mask::VEL | guided::mask::ACC | guided::mask::YAW | guided::mask::YAW_RATE;
        let sp = Setpoint { frame: frame as u8, type_mask: position_only, pos: [lat_e7, lon_e7, alt_m], vel_ned_m_s: [0.0; 3], yaw_ned_rad: 0.0, yaw_rate_ned_rad_s: 0.0 };
        match guided::interpret(self.kind, &sp, &self.guided_reference(world), 0) {
            Ok(GuidedTarget::Position { mut pos_m, .. }) => {
                if alt_m == 0.0 {
                    pos_m.z = self.kin.pos_m.z;
                }
                Some(pos_m)
            }
            _ => None,
        }
    }

    fn step_auto(&mut self, now_us: u64, world: &mut World) {
        for _ in 0..ITEMS_PER_TICK {
            if self.auto.complete {
                return;
            }
            if self.auto.leg.is_none() {
                match self.start_item(now_us, world) {
                    Start::Fly(leg) => self.auto.leg = Some(leg),
                    Start::Reached => {
                        self.advance(true);
                        continue;
                    }
                    Start::Next => {
                        self.advance(false);
                        continue;
                    }
                }
            }
            if !self.leg_done(now_us) {
                return;
            }
            self.advance(true);
        }
    }

    fn start_item(&mut self, now_us: u64, world: &mut World) -> Start {
        use MavCmd::*;
        let seq = self.missions.current().max(1);
        self.missions.set_current(seq);
        let Some(item) = self.missions.item(seq).cloned() else { return Start::Next };
        let copter = self.kind == VehicleKind::Multicopter;
        let here = self.kin.pos_m;
        let name = match item.command {
            MAV_CMD_NAV_TAKEOFF => "Takeoff",
            MAV_CMD_NAV_WAYPOINT => "WP",
            MAV_CMD_NAV_LAND => "Land",
            MAV_CMD_NAV_RETURN_TO_LAUNCH => "RTL",
            MAV_CMD_NAV_LOITER_UNLIM | MAV_CMD_NAV_LOITER_TIME => "Loiter",
            _ => "Command",
        };
        self.say(MavSeverity::MAV_SEVERITY_INFO, &format!("Mission: {seq} {name}"));
        let target = self.global_target(item.frame, item.x as f64, item.y as f64, item.z as f64, world);
        let start = match item.command {
            MAV_CMD_NAV_TAKEOFF if copter => {
                let z_m = self.home_m.z + (item.z as f64).max(1.0);
                if self.landed() {
                    self.start_takeoff(z_m);
                }
                Start::Fly(Leg::Takeoff { z_m: z_m.max(here.z) })
            }
            MAV_CMD_NAV_WAYPOINT => match target {
                Some(pos_m) => Start::Fly(Leg::Waypoint { pos_m, hold_s: (item.param1 as f64).max(0.0), arrived_us: None }),
                None => self.skip_item(seq, "no position"),
            },
            MAV_CMD_NAV_LAND if copter => {
                let p = target.unwrap_or(here);
                Start::Fly(Leg::Land { x_m: p.x, y_m: p.y })
            }
            MAV_CMD_NAV_RETURN_TO_LAUNCH => {
                self.rtl = None;
                Start::Fly(Leg::ReturnHome)
            }
            MAV_CMD_NAV_LOITER_UNLIM | MAV_CMD_NAV_LOITER_TIME => {
                let until_us = (item.command == MAV_CMD_NAV_LOITER_TIME).then(|| now_us + (item.param1.max(0.0) as f64 * 1e6) as u64);
                Start::Fly(Leg::Loiter { pos_m: target.unwrap_or(here), until_us })
            }
            c if is_nav(c) => Start::Reached,
            _ => {
                let p = [item.param1, item.param2, item.param3, item.param4].map(f64::from);
                let p = [p[0], p[1], p[2], p[3], item.x as f64, item.y as f64, item.z as f64];
                let result = self.command_result(now_us, PeerId(0), item.command, p, Some(item.frame), world);
                if result != MavResult::MAV_RESULT_ACCEPTED {
                    self.skip_item(seq, &format!("{result:?}"));
                }
                Start::Next
            }
        };
        // A copter turns to face the waypoint it flies to (WP_YAW_BEHAVIOR 2).
        if let (true, Start::Fly(Leg::Waypoint { pos_m, .. })) = (copter, &start) {
            let d = pos_m - here;
            self.auto.yaw_rad = (d.xy().norm() > 2.0).then(|| d.y.atan2(d.x)).or(self.auto.yaw_rad);
        }
        start
    }

    fn skip_item(&mut self, seq: u16, why: &str) -> Start {
        self.say(MavSeverity::MAV_SEVERITY_WARNING, &format!("Mission: item {seq} skipped ({why})"));
        Start::Next
    }

    fn leg_done(&mut self, now_us: u64) -> bool {
        let p = self.kin.pos_m;
        let copter = self.kind == VehicleKind::Multicopter;
        let radius = if copter {
            self.params.value("WPNAV_RADIUS").map_or(COPTER_WP_RADIUS_M, |cm| cm as f64 / 100.0)
        } else {
            self.params.value("WP_RADIUS").map_or(0.5, f64::from)
        }
        .max(0.1);
        let near = |t: Vector3<f64>| if copter { (t - p).norm() } else { (t - p).xy().norm() } <= radius;
        let landed = self.landed();
        let home = self.home_m;
        match self.auto.leg.as_mut() {
            None => true,
            Some(Leg::Takeoff { z_m }) => self.takeoff_z_m.is_none() && !landed && p.z >= *z_m - TAKEOFF_REACHED_M,
            Some(Leg::Waypoint { pos_m, hold_s, arrived_us }) => {
                if arrived_us.is_none() && near(*pos_m) {
                    *arrived_us = Some(now_us);
                }
                arrived_us.is_some_and(|t| now_us.saturating_sub(t) as f64 >= *hold_s * 1e6)
            }
            Some(Leg::Land { .. }) => landed,
            Some(Leg::ReturnHome) => if copter { landed } else { near(home) },
            Some(Leg::Loiter { until_us, .. }) => until_us.is_some_and(|t| now_us >= t),
        }
    }

    /// The current item is done: tell it (navigation items) and go to the next.
    fn advance(&mut self, reached: bool) {
        let seq = self.missions.current();
        if reached {
            self.send(Destination::All, MavMessage::MISSION_ITEM_REACHED(MISSION_ITEM_REACHED_DATA { seq }));
            self.say(MavSeverity::MAV_SEVERITY_INFO, &format!("Reached command #{seq}"));
        }
        self.auto.leg = None;
        self.hold_m = self.kin.pos_m;
        if !self.missions.set_current(seq + 1) {
            self.auto.complete = true;
            self.say(MavSeverity::MAV_SEVERITY_INFO, "Mission complete");
        }
        self.broadcast_mission_current();
    }

    /// Where AUTO flies now (the take-off climb itself is the machine's).
    pub(super) fn auto_motion(&mut self) -> Motion {
        let yaw = self.auto.yaw_rad.map_or(YawDemand::Hold, YawDemand::Angle);
        let at = |mut pos_m: Vector3<f64>, z_m: Option<f64>| {
            if let Some(z) = z_m {
                pos_m.z = z;
            }
            Motion::Position { pos_m, yaw }
        };
        let keep_z = (self.kind == VehicleKind::Ugv).then_some(self.kin.pos_m.z);
        match self.auto.leg {
            Some(Leg::Takeoff { z_m }) => at(self.hold_m, Some(z_m)),
            Some(Leg::Waypoint { pos_m, .. }) | Some(Leg::Loiter { pos_m, .. }) => at(pos_m, keep_z),
            Some(Leg::Land { x_m, y_m }) => self.descend((x_m, y_m)),
            Some(Leg::ReturnHome) if self.kind == VehicleKind::Multicopter => self.rtl_motion(),
            Some(Leg::ReturnHome) => at(self.home_m, keep_z),
            None => at(self.hold_m, keep_z),
        }
    }

    /// MAV_CMD_CONDITION_YAW: param1 angle (deg), param2 rate (deg/s, 0 = default),
    /// param3 direction (-1 counter-clockwise, 1 clockwise, 0 shortest), param4 1 =
    /// relative to the heading. Turns in GUIDED and AUTO; accepted and ignored elsewhere.
    pub(super) fn condition_yaw(&mut self, now_us: u64, p: [f64; 7]) -> MavResult {
        let (angle_deg, rate_deg_s, direction, relative) = (p[0], p[1], p[2], p[3]);
        if !(0.0..=360.0).contains(&angle_deg) || !(relative == 0.0 || relative == 1.0) || !rate_deg_s.is_finite() {
            return MavResult::MAV_RESULT_FAILED;
        }
        if !(self.is_auto() || self.mode == modes::guided(self.kind)) {
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        // NED headings (clockwise positive), as the command speaks.
        let heading_deg = frame::enu_yaw_to_ned(self.kin.yaw_rad).to_degrees();
        let turn_deg = if relative == 1.0 {
            if direction < 0.0 { -angle_deg } else { angle_deg }
        } else {
            let d = frame::wrap_pi((angle_deg - heading_deg).to_radians()).to_degrees();
            match direction {
                x if x < 0.0 && d > 0.0 => d - 360.0,
                x if x > 0.0 && d < 0.0 => d + 360.0,
                _ => d,
            }
        };
        let rate = if rate_deg_s > 0.0 { rate_deg_s } else { DEFAULT_YAW_RATE_DEG_S };
        self.auto.turn = Some(YawTurn { from_rad: self.kin.yaw_rad, delta_rad: -turn_deg.to_radians(), rate_rad_s: rate.to_radians(), start_us: now_us });
        self.step_turn(now_us);
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// Moves a CONDITION_YAW turn on and puts its yaw into the target that flies.
    fn step_turn(&mut self, now_us: u64) {
        let Some(t) = self.auto.turn else { return };
        let done_rad = now_us.saturating_sub(t.start_us) as f64 * 1e-6 * t.rate_rad_s;
        let finished = done_rad >= t.delta_rad.abs();
        let yaw = frame::wrap_pi(t.from_rad + t.delta_rad.signum() * done_rad.min(t.delta_rad.abs()));
        if finished {
            self.auto.turn = None;
        }
        if self.is_auto() {
            self.auto.yaw_rad = Some(yaw);
            return;
        }
        match &mut self.guided {
            GuidedTarget::Hold { yaw_rad, .. } | GuidedTarget::Position { yaw_rad, .. } | GuidedTarget::Track { yaw_rad, .. } => *yaw_rad = Some(yaw),
            GuidedTarget::Velocity { yaw_rad, yaw_rate_rad_s, .. } => {
                *yaw_rad = Some(yaw);
                *yaw_rate_rad_s = None;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use mavlink::MavlinkVersion;
    use world::Scenario;

    use super::*;
    use crate::boot::BootTimes;
    use crate::physics::{PhysicsOptions, STEP_US};
    use crate::serve::Inbound;

    const UAV: usize = 0;
    const UGV: usize = 1;

    /// valve_yard with its estimates good at once, and everything the vehicles said.
    struct Yard {
        world: World,
        aps: Vec<Autopilot>,
        said: Vec<(usize, MavMessage)>,
    }

    impl Yard {
        fn new() -> Yard {
            let world = World::new(Scenario::builtin(), PhysicsOptions::default());
            let aps = (0..world.scenario.vehicles.len())
                .map(|i| {
                    let mut ap = Autopilot::new(i, &world.scenario.vehicles[i], 0, 0.0, &world);
                    ap.set_boot_times(BootTimes::after(0.0));
                    ap
                })
                .collect();
            let mut y = Yard { world, aps, said: Vec::new() };
            y.run_s(0.1);
            y
        }

        fn inbound(&mut self, vehicle: usize, peer: PeerId, header: MavHeader, msg: MavMessage) {
            let now = self.world.now_us;
            self.aps[vehicle].handle_inbound(now, peer, Inbound::Message { header, msg, version: MavlinkVersion::V2 }, &mut self.world);
        }

        fn from(&mut self, vehicle: usize, component: u8, msg: MavMessage) {
            let header = MavHeader { system_id: 255, component_id: component, sequence: 0 };
            self.inbound(vehicle, PeerId(1), header, msg);
            self.drain();
        }

        fn drain(&mut self) {
            for (v, ap) in self.aps.iter_mut().enumerate() {
                while let Some(t) = ap.poll_transmit() {
                    if let crate::autopilot::Outgoing::Message(m) = t.payload {
                        self.said.push((v, m));
                    }
                }
            }
        }

        /// COMMAND_INT (frame given) or COMMAND_LONG; the ACK's result.
        fn command(&mut self, vehicle: usize, command: MavCmd, p: [f32; 4], xyz: (i32, i32, f32), frame: Option<MavFrame>) -> MavResult {
            let (target_system, target_component) = (vehicle as u8 + 1, 1);
            let msg = match frame {
                Some(frame) => MavMessage::COMMAND_INT(COMMAND_INT_DATA {
                    param1: p[0], param2: p[1], param3: p[2], param4: p[3], x: xyz.0, y: xyz.1, z: xyz.2,
                    command, target_system, target_component, frame, current: 0, autocontinue: 0,
                }),
                None => MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                    param1: p[0], param2: p[1], param3: p[2], param4: p[3], param5: xyz.0 as f32, param6: xyz.1 as f32, param7: xyz.2,
                    command, target_system, target_component, confirmation: 0,
                }),
            };
            self.said.clear();
            self.from(vehicle, 190, msg);
            self.said.iter().find_map(|(_, m)| match m {
                MavMessage::COMMAND_ACK(a) if a.command == command => Some(a.result),
                _ => None,
            }).unwrap_or_else(|| panic!("no ack for {command:?}"))
        }

        fn long(&mut self, vehicle: usize, command: MavCmd, p: [f32; 7]) -> MavResult {
            self.command(vehicle, command, [p[0], p[1], p[2], p[3]], (p[4] as i32, p[5] as i32, p[6]), None)
        }

        fn run_s(&mut self, s: f64) {
            let until = self.world.now_us + (s * 1e6) as u64;
            while self.world.now_us + STEP_US <= until {
                let now = self.world.now_us;
                for ap in &mut self.aps {
                    ap.tick(now, &mut self.world);
                }
                self.world.step();
                while self.world.poll_event().is_some() {}
            }
            self.drain();
        }

        /// Runs until `done` holds (checked every 0.1 s) or `max_s` pass; whether it held.
        fn run_until(&mut self, max_s: f64, done: impl Fn(&Yard) -> bool) -> bool {
            for _ in 0..(max_s * 10.0) as usize {
                self.run_s(0.1);
                if done(self) {
                    return true;
                }
            }
            false
        }

        fn pos(&self, vehicle: usize) -> Vector3<f64> {
            self.world.kinematics(vehicle).pos_m
        }

        /// lat, lon (degE7) of a point `north`, `east` metres from where `vehicle` stands.
        fn geo(&self, vehicle: usize, east: f64, north: f64) -> (i32, i32) {
            let g = self.world.scenario.origin.enu_to_geodetic(self.pos(vehicle) + Vector3::new(east, north, 0.0));
            ((g.lat_deg * 1e7).round() as i32, (g.lon_deg * 1e7).round() as i32)
        }

        fn upload(&mut self, vehicle: usize, items: &[(MavCmd, (i32, i32), f32)]) {
            let sys = vehicle as u8 + 1;
            let count = items.len() as u16 + 1;
            self.from(vehicle, 190, MavMessage::MISSION_COUNT(MISSION_COUNT_DATA { count, target_system: sys, target_component: 1, ..Default::default() }));
            let home = MISSION_ITEM_INT_DATA { command: MavCmd::MAV_CMD_NAV_WAYPOINT, target_system: sys, target_component: 1, ..Default::default() };
            for (seq, (command, (x, y), z)) in std::iter::once((MavCmd::MAV_CMD_NAV_WAYPOINT, (0, 0), 0.0)).chain(items.iter().copied()).enumerate() {
                let frame = MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT;
                self.from(vehicle, 190, MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA { seq: seq as u16, command, x, y, z, frame, autocontinue: 1, ..home.clone() }));
            }
            assert!(self.said.iter().any(|(_, m)| matches!(m, MavMessage::MISSION_ACK(a) if a.mavtype == MavMissionResult::MAV_MISSION_ACCEPTED)));
        }

        fn reached(&self) -> Vec<u16> {
            self.said.iter().filter_map(|(_, m)| if let MavMessage::MISSION_ITEM_REACHED(r) = m { Some(r.seq) } else { None }).collect()
        }

        fn airborne_guided(&mut self, alt: f32) {
            assert_eq!(self.long(UAV, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0]), MavResult::MAV_RESULT_ACCEPTED);
            assert_eq!(self.long(UAV, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), MavResult::MAV_RESULT_ACCEPTED);
            assert_eq!(self.long(UAV, MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, alt]), MavResult::MAV_RESULT_ACCEPTED);
            let z = self.pos(UAV).z + alt as f64 - 0.2;
            assert!(self.run_until(30.0, |y| y.pos(UAV).z > z), "take-off");
        }
    }

    #[test]
    fn auto_flies_takeoff_waypoints_and_land_reporting_each_item() {
        let mut y = Yard::new();
        let start = y.pos(UAV);
        let (north, east) = (y.geo(UAV, 0.0, 8.0), y.geo(UAV, 6.0, 8.0));
        use MavCmd::*;
        y.upload(UAV, &[(MAV_CMD_NAV_TAKEOFF, (0, 0), 4.0), (MAV_CMD_NAV_WAYPOINT, north, 4.0), (MAV_CMD_NAV_WAYPOINT, east, 3.0), (MAV_CMD_NAV_LAND, (0, 0), 0.0)]);
        // Landed and armed in GUIDED, AUTO starts with the take-off item.
        y.long(UAV, MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        y.long(UAV, MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(y.long(UAV, MAV_CMD_MISSION_START, [0.0; 7]), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(y.aps[UAV].mode, modes::copter::AUTO);
        let mut at = Vec::new();
        for seq in 1..=4u16 {
            assert!(y.run_until(60.0, |y| y.reached().contains(&seq)), "item {seq} never reached; reached {:?}", y.reached());
            at.push(y.pos(UAV) - start);
        }
        assert_eq!(y.reached(), vec![1, 2, 3, 4]);
        assert!((at[0].z - 4.0).abs() < 0.35, "take-off at {:?}", at[0]);
        assert!((at[1] - Vector3::new(0.0, 8.0, 4.0)).norm() < 1.0, "wp 2 at {:?}", at[1]);
        assert!((at[2] - Vector3::new(6.0, 8.0, 3.0)).norm() < 1.0, "wp 3 at {:?}", at[2]);
        assert!(y.aps[UAV].landed() && (at[3].xy() - Vector3::new(6.0, 8.0, 0.0).xy()).norm() < 1.0, "landed at {:?}", at[3]);
        let current = y.said.iter().rev().find_map(|(_, m)| if let MavMessage::MISSION_CURRENT(c) = m { Some(c.clone()) } else { None }).unwrap();
        assert_eq!((current.seq, current.total, current.mission_state), (4, 4, MissionState::MISSION_STATE_COMPLETE));
    }

    #[test]
    fn auto_needs_a_takeoff_item_on_the_ground_and_rtl_item_comes_home() {
        let mut y = Yard::new();
        let start = y.pos(UAV);
        let wp = y.geo(UAV, 5.0, 0.0);
        use MavCmd::*;
        y.upload(UAV, &[(MAV_CMD_NAV_WAYPOINT, wp, 5.0), (MAV_CMD_NAV_RETURN_TO_LAUNCH, (0, 0), 0.0)]);
        y.long(UAV, MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        y.long(UAV, MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(y.long(UAV, MAV_CMD_DO_SET_MODE, [1.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0]), MavResult::MAV_RESULT_FAILED);
        y.long(UAV, MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 3.0]);
        assert!(y.run_until(20.0, |y| y.pos(UAV).z > start.z + 2.8));
        assert_eq!(y.long(UAV, MAV_CMD_DO_SET_MODE, [1.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0]), MavResult::MAV_RESULT_ACCEPTED);
        assert!(y.run_until(120.0, |y| y.reached().contains(&2)), "reached {:?}", y.reached());
        assert!((y.pos(UAV) - start).xy().norm() < 0.5 && y.aps[UAV].landed(), "RTL ended at {:?}", y.pos(UAV) - start);
    }

    #[test]
    fn reposition_in_flight_and_from_another_mode_only_with_the_change_mode_flag() {
        let mut y = Yard::new();
        y.airborne_guided(5.0);
        let start = y.pos(UAV);
        let (lat, lon) = y.geo(UAV, 0.0, 10.0);
        let relative = Some(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT);
        assert_eq!(y.command(UAV, MavCmd::MAV_CMD_DO_REPOSITION, [-1.0, 1.0, 0.0, 0.0], (lat, lon, 7.0), relative), MavResult::MAV_RESULT_ACCEPTED);
        let target = start + Vector3::new(0.0, 10.0, 2.0);
        assert!(y.run_until(30.0, |y| (y.pos(UAV) - target).norm() < 0.3), "at {:?}", y.pos(UAV) - start);
        y.long(UAV, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let back = y.geo(UAV, 0.0, -10.0);
        assert_eq!(y.command(UAV, MavCmd::MAV_CMD_DO_REPOSITION, [-1.0, 0.0, 0.0, 0.0], (back.0, back.1, 0.0), relative), MavResult::MAV_RESULT_DENIED);
        // AMSL altitude in GLOBAL_INT, as MAVSDK's goto_location sends it.
        let amsl = y.world.scenario.origin.alt_m as f32 + start.z as f32 + 3.0;
        let global = Some(MavFrame::MAV_FRAME_GLOBAL);
        assert_eq!(y.command(UAV, MavCmd::MAV_CMD_DO_REPOSITION, [-1.0, 1.0, 0.0, 0.0], (back.0, back.1, amsl), global), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(y.aps[UAV].mode, modes::copter::GUIDED);
        let target = start + Vector3::new(0.0, 0.0, 3.0);
        assert!(y.run_until(30.0, |y| (y.pos(UAV) - target).norm() < 0.3), "at {:?}", y.pos(UAV) - start);
    }

    #[test]
    fn condition_yaw_turns_relative_and_absolute_in_the_given_direction() {
        let mut y = Yard::new();
        y.airborne_guided(3.0);
        let heading = |y: &Yard| frame::enu_yaw_to_ned(y.world.kinematics(UAV).yaw_rad).to_degrees().rem_euclid(360.0);
        let h0 = heading(&y);
        assert_eq!(y.long(UAV, MavCmd::MAV_CMD_CONDITION_YAW, [90.0, 45.0, 1.0, 1.0, 0.0, 0.0, 0.0]), MavResult::MAV_RESULT_ACCEPTED);
        y.run_s(1.0);
        let mid = (heading(&y) - h0).rem_euclid(360.0);
        assert!((20.0..70.0).contains(&mid), "after 1 s at 45 deg/s: {mid:.1}");
        let want = (h0 + 90.0).rem_euclid(360.0);
        assert!(y.run_until(10.0, |y| (heading(y) - want + 540.0).rem_euclid(360.0) - 180.0 < 2.0 && (want - heading(y) + 540.0).rem_euclid(360.0) - 180.0 < 2.0), "heading {:.1}, want {want:.1}", heading(&y));
        // Absolute 0 deg counter-clockwise from 90 deg right of the start: the long way is not taken.
        assert_eq!(y.long(UAV, MavCmd::MAV_CMD_CONDITION_YAW, [400.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), MavResult::MAV_RESULT_FAILED);
        assert_eq!(y.long(UAV, MavCmd::MAV_CMD_CONDITION_YAW, [h0 as f32, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0]), MavResult::MAV_RESULT_ACCEPTED);
        assert!(y.run_until(10.0, |y| ((heading(y) - h0 + 540.0).rem_euclid(360.0) - 180.0).abs() < 2.0), "heading {:.1}", heading(&y));
    }

    #[test]
    fn rover_drives_a_mission_and_a_reposition() {
        let mut y = Yard::new();
        let start = y.pos(UGV);
        let (a, b) = (y.geo(UGV, 4.0, 0.0), y.geo(UGV, 4.0, 3.0));
        y.upload(UGV, &[(MavCmd::MAV_CMD_NAV_WAYPOINT, a, 0.0), (MavCmd::MAV_CMD_NAV_WAYPOINT, b, 0.0)]);
        y.long(UGV, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(y.long(UGV, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.0]), MavResult::MAV_RESULT_ACCEPTED);
        assert!(y.run_until(60.0, |y| y.reached().contains(&2)), "reached {:?}", y.reached());
        assert!((y.pos(UGV) - start - Vector3::new(4.0, 3.0, 0.0)).xy().norm() < 0.6, "at {:?}", y.pos(UGV) - start);
        let home = y.geo(UGV, -4.0, -3.0);
        let int = Some(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT);
        assert_eq!(y.command(UGV, MavCmd::MAV_CMD_DO_REPOSITION, [-1.0, 1.0, 0.0, 0.0], (home.0, home.1, 0.0), int), MavResult::MAV_RESULT_ACCEPTED);
        assert!(y.run_until(30.0, |y| (y.pos(UGV) - start).xy().norm() < 0.3), "at {:?}", y.pos(UGV) - start);
    }

    #[test]
    fn a_command_to_a_component_never_heard_of_is_answered_and_one_heard_of_is_not() {
        let mut y = Yard::new();
        let ask = |target_component| MavMessage::COMMAND_LONG(COMMAND_LONG_DATA { command: MavCmd::MAV_CMD_REQUEST_MESSAGE, param1: 148.0, target_system: 1, target_component, ..Default::default() });
        let acks = |y: &Yard| y.said.iter().filter(|(_, m)| matches!(m, MavMessage::COMMAND_ACK(_))).count();
        y.from(UAV, 42, ask(191));
        assert_eq!(acks(&y), 1, "nobody is 191 yet: the autopilot answers");
        // Now component 191 speaks (a companion computer): messages for it are its own.
        let header = MavHeader { system_id: 1, component_id: 191, sequence: 0 };
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        y.inbound(UAV, PeerId(2), header, hb);
        y.said.clear();
        y.from(UAV, 42, ask(191));
        assert_eq!(acks(&y), 0);
    }
}
