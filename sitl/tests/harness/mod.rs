//! The sans-IO test harness shared by the flow tests: a [`Simulation`] driven
//! by hand, everything it sends kept, a link fault honoured as the serving
//! layer honours it (nothing in or out while the vehicle's link is down).

#![allow(dead_code)]

use mavlink::MavHeader;
use mavlink::MavlinkVersion;
use mavlink::dialects::ardupilotmega::*;
use nalgebra::Vector3;
use sitl::autopilot::{Outgoing, PeerId};
use sitl::serve::Inbound;
use sitl::{SimOptions, Simulation};
use world::frame::{self, LocalFrame};
use world::Scenario;

pub const UAV: usize = 0;
pub const UGV: usize = 1;
pub const GCS: PeerId = PeerId(1);

pub struct Harness {
    pub sim: Simulation,
    pub texts: Vec<String>,
    pub acks: Vec<(usize, u16, u8)>,
    pub named: Vec<(usize, String, f32)>,
    /// Every message sent, with its vehicle, in order.
    pub msgs: Vec<(usize, MavMessage)>,
}

impl Harness {
    /// valve_yard, booted: every vehicle has its fix, origin and estimate.
    pub fn new() -> Harness {
        Harness::booted(Scenario::builtin(), SimOptions::default())
    }

    /// `scenario` on `options`, booted (at most 60 simulated seconds).
    pub fn booted(scenario: Scenario, options: SimOptions) -> Harness {
        let mut h = Harness::booting(scenario, options);
        for _ in 0..600 {
            if h.sim.autopilots.iter().all(|a| a.ekf().position_ok()) {
                break;
            }
            h.run_s(0.1);
        }
        assert!(h.sim.autopilots.iter().all(|a| a.ekf().position_ok()), "booted within 60 s");
        h
    }

    /// Just switched on: no GPS fix yet.
    pub fn booting(scenario: Scenario, options: SimOptions) -> Harness {
        Harness { sim: Simulation::new(scenario, options), texts: vec![], acks: vec![], named: vec![], msgs: vec![] }
    }

    pub fn send(&mut self, vehicle: usize, msg: MavMessage) {
        let header = MavHeader { system_id: 255, component_id: 190, sequence: 0 };
        if self.sim.link_up(vehicle) {
            self.sim.handle_inbound(vehicle, GCS, Inbound::Message { header, msg, version: MavlinkVersion::V2 });
        }
        self.drain();
    }

    pub fn drain(&mut self) {
        while let Some((v, t)) = self.sim.poll_transmit() {
            if !self.sim.link_up(v) {
                continue;
            }
            if let Outgoing::Message(m) = &t.payload {
                self.msgs.push((v, m.clone()));
            }
            match t.payload {
                Outgoing::Message(MavMessage::STATUSTEXT(s)) => self.texts.push(s.text.to_str().unwrap_or("").to_string()),
                Outgoing::Message(MavMessage::COMMAND_ACK(a)) => self.acks.push((v, a.command as u16, a.result as u8)),
                Outgoing::Message(MavMessage::NAMED_VALUE_FLOAT(n)) => {
                    self.named.push((v, n.name.to_str().unwrap_or("").to_string(), n.value))
                }
                Outgoing::UnknownCommandAck { command, result, .. } => self.acks.push((v, command, result)),
                _ => {}
            }
        }
    }

    pub fn command(&mut self, vehicle: usize, command: MavCmd, p: [f32; 7]) -> u8 {
        self.try_command(vehicle, command, p).unwrap_or_else(|| panic!("no ack for {command:?}"))
    }

    /// A command that may go unanswered (a dropped link): its result, if any.
    pub fn try_command(&mut self, vehicle: usize, command: MavCmd, p: [f32; 7]) -> Option<u8> {
        self.acks.clear();
        self.send(
            vehicle,
            MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                param1: p[0],
                param2: p[1],
                param3: p[2],
                param4: p[3],
                param5: p[4],
                param6: p[5],
                param7: p[6],
                command,
                target_system: vehicle as u8 + 1,
                target_component: 1,
                confirmation: 0,
            }),
        );
        self.acks.iter().find(|a| a.1 == command as u16).map(|a| a.2)
    }

    /// A GCS HEARTBEAT (system 255) to `vehicle`.
    pub fn heartbeat(&mut self, vehicle: usize) {
        self.send(
            vehicle,
            MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: MavType::MAV_TYPE_GCS,
                autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: MavModeFlag::empty(),
                system_status: MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            }),
        );
    }

    /// The texts said from `from` on (an index into `texts`).
    pub fn texts_from(&self, from: usize) -> &[String] {
        &self.texts[from..]
    }

    pub fn run_s(&mut self, s: f64) {
        let until = self.sim.now_us() + (s * 1e6) as u64;
        while self.sim.now_us() < until {
            self.sim.step();
            self.drain();
        }
    }

    pub fn pos(&self, vehicle: usize) -> Vector3<f64> {
        self.sim.world.kinematics(vehicle).pos_m
    }

    pub fn guided_arm(&mut self, vehicle: usize) {
        let guided = if vehicle == UAV { 4.0 } else { 15.0 };
        assert_eq!(self.command(vehicle, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, guided, 0., 0., 0., 0., 0.]), 0);
        assert_eq!(self.command(vehicle, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0., 0., 0., 0., 0., 0.]), 0);
    }

    pub fn takeoff(&mut self, alt: f32) {
        self.guided_arm(UAV);
        assert_eq!(self.command(UAV, MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., alt]), 0);
    }

    /// A GUIDED position target in local ENU, sent as LOCAL_NED.
    pub fn goto(&mut self, vehicle: usize, enu: Vector3<f64>) {
        self.target(vehicle, 3576, enu, Vector3::zeros());
    }

    /// The vehicle's local NED frame.
    pub fn local(&self, vehicle: usize) -> LocalFrame {
        self.sim.autopilots[vehicle].local_frame()
    }

    /// A GUIDED target of `type_mask` with a position and a velocity in the scenario's ENU,
    /// sent as LOCAL_NED in the vehicle's frame.
    pub fn target(&mut self, vehicle: usize, type_mask: u16, pos_enu: Vector3<f64>, vel_enu: Vector3<f64>) {
        let ned = self.local(vehicle).world_to_ned_f32(pos_enu);
        self.target_ned(vehicle, type_mask, ned, frame::enu_to_ned_f32(vel_enu));
    }

    /// A GUIDED target as the wire carries it: LOCAL_NED, position and velocity NED.
    pub fn target_ned(&mut self, vehicle: usize, type_mask: u16, [x, y, z]: [f32; 3], [vx, vy, vz]: [f32; 3]) {
        self.send(
            vehicle,
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
                x,
                y,
                z,
                vx,
                vy,
                vz,
                type_mask: PositionTargetTypemask::from_bits_truncate(type_mask),
                target_system: vehicle as u8 + 1,
                target_component: 1,
                coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
                ..Default::default()
            }),
        );
    }

    pub fn set_param(&mut self, vehicle: usize, name: &str, value: f32) {
        self.send(
            vehicle,
            MavMessage::PARAM_SET(PARAM_SET_DATA {
                param_value: value,
                target_system: vehicle as u8 + 1,
                target_component: 1,
                param_id: name.into(),
                param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
            }),
        );
    }

    pub fn said(&self, part: &str) -> bool {
        self.texts.iter().any(|t| t.contains(part))
    }

    pub fn landed_state(&self, vehicle: usize) -> MavLandedState {
        self.sim.autopilots[vehicle].landed_state
    }

    /// The messages `vehicle` sent from `from` on (an index into `msgs`) that `pick` maps.
    pub fn sent<T>(&self, vehicle: usize, from: usize, pick: impl Fn(&MavMessage) -> Option<T>) -> Vec<T> {
        self.msgs[from..].iter().filter(|(v, _)| *v == vehicle).filter_map(|(_, m)| pick(m)).collect()
    }

    /// MAV_CMD_REQUEST_MESSAGE: the ack's result and what followed it.
    pub fn request(&mut self, vehicle: usize, id: u32) -> (u8, Vec<MavMessage>) {
        let from = self.msgs.len();
        let result = self.command(vehicle, MavCmd::MAV_CMD_REQUEST_MESSAGE, [id as f32, 0., 0., 0., 0., 0., 0.]);
        let after: Vec<MavMessage> = self.sent(vehicle, from, |m| Some(m.clone()));
        let ack = after.iter().position(|m| matches!(m, MavMessage::COMMAND_ACK(_))).expect("an ack");
        (result, after[ack + 1..].to_vec())
    }
}
