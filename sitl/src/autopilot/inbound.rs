//! Handling of every message a client may send: commands, mode changes,
//! setpoints, streams, parameters, missions, FTP and TIMESYNC.

use mavlink::dialects::ardupilotmega::*;
use mavlink::{MavHeader, Message};

use super::guided::{self, GuidedTarget, Setpoint};
use super::machine::Autopilot;
use super::transmit::{Destination, Outgoing, Transmit};
use super::{modes, streams, telemetry};
use crate::physics::World;
use crate::serve::{Inbound, PeerId};

/// MAVFTP opcodes and the error we answer with.
const FTP_NAK: u8 = 129;
const FTP_ERR_FILE_NOT_FOUND: u8 = 10;
/// MAV_RESULT numbers for hand-built acks.
const RESULT_ACCEPTED: u8 = 0;
const RESULT_UNSUPPORTED: u8 = 3;
const RESULT_FAILED: u8 = 4;

// REQUEST_DATA_STREAM and MISSION_REQUEST are deprecated, but GCS tools still send them.
#[allow(deprecated)]
impl Autopilot {
    /// Whether a message addressed to (`system`, `component`) is for us.
    /// As ArduPilot routes: a message for our system and a component nobody has
    /// been heard from (so it cannot be forwarded) is handled here too.
    fn addressed_to_us(&self, system: Option<u8>, component: Option<u8>) -> bool {
        let sys_ok = system.is_none_or(|s| s == 0 || s == self.sysid);
        let comp_ok = component.is_none_or(|c| c == 0 || c == 1 || !self.heard.contains(&(self.sysid, c)));
        sys_ok && comp_ok
    }

    /// One decoded frame from peer `from`.
    pub fn handle_inbound(&mut self, now_us: u64, from: PeerId, inbound: Inbound, world: &mut World) {
        let (Inbound::UnknownCommand { header, .. } | Inbound::Message { header, .. }) = &inbound;
        self.heard.insert((header.system_id as u8, header.component_id));
        if let Inbound::Message { msg: MavMessage::HEARTBEAT(_), .. } = &inbound {
            self.heard_heartbeat(header.system_id as u8, now_us);
        }
        match inbound {
            Inbound::UnknownCommand { header, command, target_system, target_component } => {
                if self.addressed_to_us(Some(target_system), Some(target_component)) {
                    self.raw_ack(from, command, RESULT_UNSUPPORTED, &header);
                }
            }
            Inbound::Message { header, msg, .. } => {
                if self.addressed_to_us(msg.target_system_id(), msg.target_component_id()) {
                    self.handle_message(now_us, from, header, msg, world);
                }
            }
        }
    }

    fn raw_ack(&mut self, from: PeerId, command: u16, result: u8, header: &MavHeader) {
        self.out.push_back(Transmit {
            to: Destination::Peer(from),
            payload: Outgoing::UnknownCommandAck {
                command,
                result,
                target_system: header.system_id as u8,
                target_component: header.component_id,
            },
        });
    }

    fn handle_message(&mut self, now_us: u64, from: PeerId, header: MavHeader, msg: MavMessage, world: &mut World) {
        let reply = Destination::Peer(from);
        match msg {
            MavMessage::COMMAND_LONG(c) => {
                let params = [c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7].map(f64::from);
                self.handle_command(now_us, from, &header, c.command, params, None, world);
            }
            MavMessage::COMMAND_INT(c) => {
                let params = [c.param1 as f64, c.param2 as f64, c.param3 as f64, c.param4 as f64, c.x as f64, c.y as f64, c.z as f64];
                self.handle_command(now_us, from, &header, c.command, params, Some(c.frame), world);
            }
            MavMessage::SET_MODE(m) => {
                // ArduPilot acks SET_MODE with the message id in the command field.
                let result = match self.set_mode(m.custom_mode) {
                    Ok(()) => RESULT_ACCEPTED,
                    Err(why) => {
                        self.say(MavSeverity::MAV_SEVERITY_WARNING, &why);
                        RESULT_FAILED
                    }
                };
                self.raw_ack(from, 11, result, &header);
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) => {
                let sp = Setpoint {
                    frame: s.coordinate_frame as u8,
                    type_mask: s.type_mask.bits(),
                    pos: [s.x as f64, s.y as f64, s.z as f64],
                    vel_ned_m_s: [s.vx as f64, s.vy as f64, s.vz as f64],
                    yaw_ned_rad: s.yaw as f64,
                    yaw_rate_ned_rad_s: s.yaw_rate as f64,
                };
                self.handle_setpoint(now_us, &sp, world);
            }
            MavMessage::SET_POSITION_TARGET_GLOBAL_INT(s) => {
                let sp = Setpoint {
                    frame: s.coordinate_frame as u8,
                    type_mask: s.type_mask.bits(),
                    pos: [s.lat_int as f64, s.lon_int as f64, s.alt as f64],
                    vel_ned_m_s: [s.vx as f64, s.vy as f64, s.vz as f64],
                    yaw_ned_rad: s.yaw as f64,
                    yaw_rate_ned_rad_s: s.yaw_rate as f64,
                };
                self.handle_setpoint(now_us, &sp, world);
            }
            MavMessage::REQUEST_DATA_STREAM(r) => {
                let stream_id = r.req_stream_id as u8;
                let hz = if r.start_stop == 0 { 0.0 } else { r.req_message_rate as f64 };
                self.set_group_rate(stream_id, hz, now_us);
            }
            MavMessage::PARAM_REQUEST_LIST(_) => {
                for i in 0..self.params.len() {
                    self.send_param(reply, i);
                }
            }
            MavMessage::PARAM_REQUEST_READ(r) => {
                let index = if r.param_index >= 0 {
                    Some(r.param_index as usize).filter(|&i| i < self.params.len())
                } else {
                    r.param_id.to_str().ok().and_then(|n| self.params.find(n)).map(|(i, _)| i)
                };
                if let Some(i) = index {
                    self.send_param(reply, i);
                }
            }
            MavMessage::PARAM_SET(p) => {
                let Ok(name) = p.param_id.to_str() else { return };
                let name = name.to_string();
                if let Some(i) = self.params.set(&name, p.param_value) {
                    self.param_changed(&name, now_us);
                    self.send_param(Destination::All, i);
                } else if let Some((i, _)) = self.params.find(&name) {
                    // A refused value: echo the unchanged one.
                    self.send_param(Destination::All, i);
                }
            }
            m @ (MavMessage::MISSION_COUNT(_)
            | MavMessage::MISSION_ITEM(_)
            | MavMessage::MISSION_ITEM_INT(_)
            | MavMessage::MISSION_REQUEST_LIST(_)
            | MavMessage::MISSION_REQUEST(_)
            | MavMessage::MISSION_REQUEST_INT(_)
            | MavMessage::MISSION_CLEAR_ALL(_)
            | MavMessage::MISSION_SET_CURRENT(_)
            | MavMessage::MISSION_ACK(_)) => self.handle_mission_message(now_us, from, &header, m, world),
            MavMessage::FILE_TRANSFER_PROTOCOL(f) => {
                let mut payload = [0u8; 251];
                let seq = u16::from_le_bytes([f.payload[0], f.payload[1]]).wrapping_add(1);
                payload[0..2].copy_from_slice(&seq.to_le_bytes());
                payload[2] = f.payload[2];
                payload[3] = FTP_NAK;
                payload[4] = 1;
                payload[5] = f.payload[3];
                payload[12] = FTP_ERR_FILE_NOT_FOUND;
                self.send(
                    reply,
                    MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
                        target_network: 0,
                        target_system: header.system_id as u8,
                        target_component: header.component_id,
                        payload,
                    }),
                );
            }
            MavMessage::TIMESYNC(t) if t.tc1 == 0 => {
                self.send(
                    reply,
                    MavMessage::TIMESYNC(TIMESYNC_DATA {
                        tc1: (now_us as i64).saturating_mul(1000),
                        ts1: t.ts1,
                        target_system: header.system_id as u8,
                        target_component: header.component_id,
                    }),
                );
            }
            MavMessage::AUTOPILOT_VERSION_REQUEST(_) => {
                self.send(reply, telemetry::autopilot_version(self.sysid));
            }
            _ => {}
        }
    }

    fn handle_setpoint(&mut self, now_us: u64, sp: &Setpoint, world: &World) {
        if self.mode != modes::guided(self.kind) || self.crashed {
            return;
        }
        let r = self.guided_reference(world);
        self.guided = match guided::interpret(self.kind, sp, &r, now_us) {
            Ok(t) => t,
            // ArduPilot stops on a setpoint it cannot follow, without a message.
            Err(_) => GuidedTarget::Hold { pos_m: self.kin.pos_m, yaw_rad: None },
        };
    }

    fn send_param(&mut self, to: Destination, index: usize) {
        let count = self.params.len() as u16;
        let Some(p) = self.params.get(index) else { return };
        let msg = MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: p.value,
            param_count: count,
            param_index: index as u16,
            param_id: p.name.into(),
            param_type: p.kind,
        });
        self.send(to, msg);
    }

    /// Sets a parameter as PARAM_SET would (the `--param` options and the fault
    /// schedule use it), with its side effects; false for an unknown name or a
    /// non-finite value.
    pub fn set_param(&mut self, name: &str, value: f32, now_us: u64) -> bool {
        if self.params.set(name, value).is_none() {
            return false;
        }
        self.param_changed(name, now_us);
        true
    }

    /// Applies a parameter's side effects after a PARAM_SET.
    fn param_changed(&mut self, name: &str, now_us: u64) {
        self.tuning = self.params.tuning(self.kind);
        self.fault_param_changed(name, now_us);
        for g in [1u8, 2, 3, 6, 10, 11, 12] {
            if streams::group_param(g) == Some(name) {
                let hz = self.params.value(name).unwrap_or(0.0) as f64;
                self.apply_group_rate(g, hz, now_us);
            }
        }
    }

    /// REQUEST_DATA_STREAM: a group's rate, mirrored into its SR0_ parameter.
    pub(super) fn set_group_rate(&mut self, stream_id: u8, hz: f64, now_us: u64) {
        if stream_id == 0 {
            for g in [1u8, 2, 3, 6, 10, 11, 12] {
                self.set_group_rate(g, hz, now_us);
            }
            return;
        }
        self.apply_group_rate(stream_id, hz, now_us);
        if let Some(name) = streams::group_param(stream_id) {
            self.params.set(name, hz as f32);
        }
    }

    fn apply_group_rate(&mut self, stream_id: u8, hz: f64, now_us: u64) {
        for &m in streams::group(stream_id) {
            self.streams.set_rate_hz(m, hz, now_us);
        }
    }
}
