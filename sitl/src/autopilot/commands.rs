//! COMMAND_LONG / COMMAND_INT: every one is answered with a COMMAND_ACK
//! addressed to the requester, with ArduPilot's results.
//!
//! Extension for the mission (documented in the binary's help):
//! MAV_CMD_USER_1 (31010) turns the gripped valve: param1 = degrees
//! (positive = left), param2 = duration in seconds (0 = the scenario's).

use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::*;

use super::guided::GuidedTarget;
use super::machine::Autopilot;
use super::transmit::Destination;
use super::{modes, streams, telemetry};
use crate::physics::{GripTarget, World};
use crate::serve::PeerId;
use world::VehicleKind;

/// param2 values that force arming / disarming (ArduPilot's magic numbers).
const FORCE_MAGIC: [f64; 2] = [21196.0, 2989.0];

// Old tools still send the superseded commands and frames: keep answering them.
#[allow(deprecated)]
impl Autopilot {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn handle_command(
        &mut self,
        now_us: u64,
        from: PeerId,
        header: &MavHeader,
        command: MavCmd,
        p: [f64; 7],
        frame: Option<MavFrame>,
        world: &mut World,
    ) {
        let result = self.command_result(now_us, from, command, p, frame, world);
        self.send(
            Destination::Peer(from),
            MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                command,
                result,
                progress: 0,
                result_param2: 0,
                target_system: header.system_id as u8,
                target_component: header.component_id,
            }),
        );
        // Messages a command asked for follow its ACK.
        if result == MavResult::MAV_RESULT_ACCEPTED {
            let requested = match command {
                MavCmd::MAV_CMD_REQUEST_MESSAGE => Some(p[0] as u32),
                MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => Some(streams::id::AUTOPILOT_VERSION),
                MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => {
                    let id = p[0] as u32;
                    let interval_us = if id == streams::id::HEARTBEAT { 1_000_000 } else { self.streams.interval_us(id) };
                    self.send(
                        Destination::Peer(from),
                        MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA { interval_us: interval_us.clamp(-1, i32::MAX as i64) as i32, message_id: id as u16 }),
                    );
                    None
                }
                _ => None,
            };
            if let Some(id) = requested {
                if let Some(m) = self.build(id, now_us, world) {
                    self.send(Destination::Peer(from), m);
                }
            }
        }
    }

    fn refuse(&mut self, result: MavResult, why: &str) -> MavResult {
        self.say(MavSeverity::MAV_SEVERITY_WARNING, why);
        result
    }

    pub(super) fn command_result(&mut self, now_us: u64, _from: PeerId, command: MavCmd, p: [f64; 7], frame: Option<MavFrame>, world: &mut World) -> MavResult {
        use MavResult::*;
        let copter = self.kind == VehicleKind::Multicopter;
        match command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                let force = FORCE_MAGIC.contains(&p[1]);
                let outcome = if p[0] == 1.0 {
                    self.arm(force, now_us)
                } else if p[0] == 0.0 {
                    self.disarm(force)
                } else {
                    return MAV_RESULT_DENIED;
                };
                match outcome {
                    Ok(()) => MAV_RESULT_ACCEPTED,
                    Err(why) => self.refuse(MAV_RESULT_FAILED, &why),
                }
            }
            MavCmd::MAV_CMD_DO_SET_MODE => match self.set_mode(p[1] as u32) {
                Ok(()) => MAV_RESULT_ACCEPTED,
                Err(why) => self.refuse(MAV_RESULT_FAILED, &why),
            },
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                if !copter {
                    return MAV_RESULT_UNSUPPORTED;
                }
                // COMMAND_INT takeoffs must say their altitude is above home.
                if let Some(f) = frame {
                    if !matches!(f, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) {
                        return MAV_RESULT_DENIED;
                    }
                }
                self.takeoff(p[6], world)
            }
            MavCmd::MAV_CMD_NAV_LAND | MavCmd::MAV_CMD_NAV_VTOL_LAND if copter => self.mode_result(modes::copter::LAND),
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => {
                self.mode_result(if copter { modes::copter::RTL } else { modes::rover::RTL })
            }
            MavCmd::MAV_CMD_NAV_LOITER_UNLIM => {
                self.mode_result(if copter { modes::copter::LOITER } else { modes::rover::LOITER })
            }
            MavCmd::MAV_CMD_DO_GRIPPER if copter => self.gripper(p[1], world),
            MavCmd::MAV_CMD_USER_1 if copter => match world.turn_valve(self.index, p[0], p[1]) {
                Ok(k) => {
                    let which = self.valve_suffix(k);
                    self.say(MavSeverity::MAV_SEVERITY_INFO, &format!("Valve: turning by {:.0} deg{which}", p[0]));
                    MAV_RESULT_ACCEPTED
                }
                Err(e) => self.refuse(MAV_RESULT_FAILED, &e.to_string()),
            },
            MavCmd::MAV_CMD_DO_CHANGE_SPEED => {
                let speed = p[1];
                if !(speed > 0.0 && speed.is_finite()) {
                    return MAV_RESULT_DENIED;
                }
                let (name, value) = if copter { ("WPNAV_SPEED", speed * 100.0) } else { ("CRUISE_SPEED", speed) };
                self.params.set(name, value as f32);
                self.tuning = self.params.tuning(self.kind);
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_DO_SET_HOME => {
                if p[0] == 1.0 {
                    self.home_m = self.kin.pos_m;
                } else {
                    let g = world::frame::Geodetic { lat_deg: p[4], lon_deg: p[5], alt_m: p[6] };
                    if !(g.lat_deg.is_finite() && g.lon_deg.is_finite() && g.alt_m.is_finite()) {
                        return MAV_RESULT_DENIED;
                    }
                    let g = if frame.is_some() { world::frame::Geodetic { lat_deg: p[4] * 1e-7, lon_deg: p[5] * 1e-7, alt_m: p[6] } } else { g };
                    self.home_m = world.scenario.origin.geodetic_to_enu(g);
                }
                let hp = telemetry::home_position(world, &self.local_frame(), self.home_m, now_us);
                self.send(Destination::All, hp);
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let id = p[0] as u32;
                if !streams::Streams::is_streamable(id) {
                    return MAV_RESULT_UNSUPPORTED;
                }
                match p[1] {
                    x if x < 0.0 => self.streams.stop(id),
                    x if x == 0.0 => self.streams.set_interval_us(id, streams::default_interval_us(id) as u64, now_us),
                    x if x.is_finite() => self.streams.set_interval_us(id, x as u64, now_us),
                    _ => return MAV_RESULT_DENIED,
                }
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => MAV_RESULT_ACCEPTED,
            MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                let id = p[0] as u32;
                if streams::is_requestable(id) {
                    MAV_RESULT_ACCEPTED
                } else {
                    MAV_RESULT_UNSUPPORTED
                }
            }
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => MAV_RESULT_ACCEPTED,
            MavCmd::MAV_CMD_DO_REPOSITION => self.reposition(p, frame, world),
            MavCmd::MAV_CMD_CONDITION_YAW if copter => self.condition_yaw(now_us, p),
            MavCmd::MAV_CMD_MISSION_START => self.mission_start(p[0]),
            MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT => {
                if p[0] >= 0.0 && self.jump_to(p[0] as u16) { MAV_RESULT_ACCEPTED } else { MAV_RESULT_DENIED }
            }
            _ => MAV_RESULT_UNSUPPORTED,
        }
    }

    fn mode_result(&mut self, mode: u32) -> MavResult {
        match self.set_mode(mode) {
            Ok(()) => MavResult::MAV_RESULT_ACCEPTED,
            Err(why) => self.refuse(MavResult::MAV_RESULT_FAILED, &why),
        }
    }

    /// NAV_TAKEOFF: only armed, landed, in GUIDED; `alt_m` above home.
    fn takeoff(&mut self, alt_m: f64, world: &World) -> MavResult {
        use MavResult::*;
        if !self.armed {
            return self.refuse(MAV_RESULT_FAILED, "Takeoff: motors not armed");
        }
        if self.mode != modes::copter::GUIDED {
            return self.refuse(MAV_RESULT_FAILED, "Takeoff: mode does not support takeoff");
        }
        if !self.landed() {
            return self.refuse(MAV_RESULT_FAILED, "Takeoff: already flying");
        }
        if world.vehicles[self.index].gripper.busy() {
            return self.refuse(MAV_RESULT_TEMPORARILY_REJECTED, "Takeoff: gripper busy");
        }
        if !(alt_m.is_finite() && alt_m > 0.0) {
            return MAV_RESULT_DENIED;
        }
        let z = self.home_m.z + alt_m;
        if z <= self.kin.pos_m.z + 0.1 {
            return self.refuse(MAV_RESULT_FAILED, "Takeoff: altitude below the vehicle");
        }
        self.start_takeoff(z);
        MAV_RESULT_ACCEPTED
    }

    /// Climbs from where the copter stands to `z` (GUIDED's take-off and AUTO's).
    pub(super) fn start_takeoff(&mut self, z: f64) {
        self.hold_m = self.kin.pos_m;
        self.takeoff_z_m = Some(z);
        self.guided = GuidedTarget::Position { pos_m: nalgebra::Vector3::new(self.hold_m.x, self.hold_m.y, z), yaw_rad: None };
        self.landed_since_us = None;
        self.landed_state = MavLandedState::MAV_LANDED_STATE_TAKEOFF;
    }

    /// DO_REPOSITION: fly (drive) to x/y (degE7 in COMMAND_INT, degrees in COMMAND_LONG,
    /// 0, 0 = here) at z (by the frame; COMMAND_LONG's is above home; 0 = the current
    /// altitude). In GUIDED, or from any mode with param2 bit 0 (CHANGE_MODE) set.
    fn reposition(&mut self, p: [f64; 7], frame: Option<MavFrame>, world: &World) -> MavResult {
        use MavResult::*;
        let (frame, lat_e7, lon_e7) = match frame {
            Some(f) => (f, p[4], p[5]),
            None => (MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT, p[4] * 1e7, p[5] * 1e7),
        };
        let Some(target) = self.global_target(frame, lat_e7, lon_e7, p[6], world) else { return MAV_RESULT_DENIED };
        let guided = modes::guided(self.kind);
        if self.mode != guided {
            if p[1] as u32 & 1 == 0 {
                return MAV_RESULT_DENIED;
            }
            if let Err(why) = self.set_mode(guided) {
                return self.refuse(MAV_RESULT_FAILED, &why);
            }
        }
        self.guided = GuidedTarget::Position { pos_m: target, yaw_rad: None };
        MAV_RESULT_ACCEPTED
    }

    /// DO_GRIPPER: param2 1 = grab (perch on the deck / grip the valve), 0 = release.
    fn gripper(&mut self, action: f64, world: &mut World) -> MavResult {
        use MavResult::*;
        if !self.tuning.gripper_enabled {
            return self.refuse(MAV_RESULT_FAILED, "Gripper: not enabled (GRIP_ENABLE=0)");
        }
        if action == 1.0 {
            // SIM_GRIP_FAIL: the gripper does not close.
            if self.fault_params.grip_fail {
                return self.refuse(MAV_RESULT_FAILED, "Gripper: failed to grab");
            }
            match world.grab(self.index) {
                Ok(GripTarget::Ugv(u)) => {
                    let name = world.vehicles[u].spec.name.clone();
                    self.say(MavSeverity::MAV_SEVERITY_INFO, &format!("Gripper: grabbing {name}"));
                    MAV_RESULT_ACCEPTED
                }
                Ok(GripTarget::Valve(k)) => {
                    let what = self.valve_label(k);
                    self.say(MavSeverity::MAV_SEVERITY_INFO, &format!("Gripper: grabbing {what}"));
                    MAV_RESULT_ACCEPTED
                }
                Err(e) => self.refuse(MAV_RESULT_FAILED, &e.to_string()),
            }
        } else if action == 0.0 {
            match world.release(self.index) {
                Ok(_) => MAV_RESULT_ACCEPTED,
                Err(e) => self.refuse(MAV_RESULT_FAILED, &e.to_string()),
            }
        } else {
            MAV_RESULT_DENIED
        }
    }
}
