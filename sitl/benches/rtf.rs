//! Real-time factor: simulated seconds per wall second in lockstep, on one
//! core, for valve_yard's two vehicles and for 1, 8 and 32 vehicles side by
//! side. Each vehicle is flown (or driven) back and forth in GUIDED with
//! every stream at 10 Hz, and every output frame is encoded as the server
//! would, so the figure includes the autopilot and serving work.
//!
//! Run: `cargo bench -p sitl --bench rtf` (add `-- SIM_SECONDS` to change the length).

// GCS-style stream requests (REQUEST_DATA_STREAM) are deprecated but what tools send.
#![allow(deprecated)]

use std::time::Instant;

use mavlink::MavHeader;
use mavlink::MavlinkVersion;
use mavlink::dialects::ardupilotmega::*;
use nalgebra::Vector3;
use sitl::autopilot::{Outgoing, PeerId};
use sitl::serve::{Inbound, encode, encode_unknown_command_ack};
use sitl::{SimOptions, Simulation};
use world::{Scenario, VehicleKind};

/// valve_yard with `n` vehicles: its UAV and UGV repeated along the yard.
fn scenario(n: usize) -> Scenario {
    let mut s = Scenario::builtin();
    if n == 2 {
        return s;
    }
    let (uav, ugv) = (s.vehicles[0].clone(), s.vehicles[1].clone());
    s.vehicles = (0..n)
        .map(|i| {
            let mut v = if i % 2 == 0 { uav.clone() } else { ugv.clone() };
            v.name = format!("{}{i}", v.name);
            // Pairs side by side along the free strip at x = 3 (y 1.5 .. 79).
            v.start = Vector3::new(if i % 2 == 0 { 2.0 } else { 4.0 }, 1.5 + 2.3 * (i / 2) as f64, 0.0);
            v
        })
        .collect();
    s
}

fn send(sim: &mut Simulation, v: usize, msg: MavMessage) {
    let header = MavHeader { system_id: 255, component_id: 190, sequence: 0 };
    sim.handle_inbound(v, PeerId(1), Inbound::Message { header, msg, version: MavlinkVersion::V2 });
}

fn cmd(sim: &mut Simulation, v: usize, command: MavCmd, p1: f32, p2: f32, p7: f32) {
    let m = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p1,
        param2: p2,
        param7: p7,
        command,
        target_system: v as u8 + 1,
        target_component: 1,
        ..Default::default()
    });
    send(sim, v, m);
}

/// A position target in the scenario's ENU, sent in the vehicle's local NED frame.
fn goto(sim: &mut Simulation, v: usize, enu: Vector3<f64>) {
    let [x, y, z] = sim.autopilots[v].local_frame().world_to_ned_f32(enu);
    let m = MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        x,
        y,
        z,
        type_mask: PositionTargetTypemask::from_bits_truncate(3576),
        target_system: v as u8 + 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    });
    send(sim, v, m);
}

/// Runs `sim_s` simulated seconds; returns (real-time factor, frames encoded).
fn run(n: usize, sim_s: f64) -> (f64, u64) {
    let mut sim = Simulation::new(scenario(n), SimOptions::default());
    let kinds: Vec<VehicleKind> = sim.world.scenario.vehicles.iter().map(|v| v.kind).collect();
    let starts: Vec<Vector3<f64>> = sim.world.scenario.vehicles.iter().map(|v| v.start).collect();
    // Wait for the GPS fix and EKF origin: arming is refused before.
    while !sim.autopilots.iter().all(|a| a.ekf().position_ok()) {
        sim.step();
        while sim.poll_transmit().is_some() {}
    }
    for v in 0..n {
        let guided = if kinds[v] == VehicleKind::Multicopter { 4.0 } else { 15.0 };
        send(&mut sim, v, MavMessage::REQUEST_DATA_STREAM(REQUEST_DATA_STREAM_DATA {
            req_message_rate: 10,
            target_system: v as u8 + 1,
            target_component: 1,
            req_stream_id: MavDataStream::MAV_DATA_STREAM_ALL,
            start_stop: 1,
        }));
        cmd(&mut sim, v, MavCmd::MAV_CMD_DO_SET_MODE, 1.0, guided, 0.0);
        cmd(&mut sim, v, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0);
        if kinds[v] == VehicleKind::Multicopter {
            cmd(&mut sim, v, MavCmd::MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 3.0);
        }
    }
    let mut frames = 0u64;
    let mut leg = 0u64;
    let started = Instant::now();
    let booted_us = sim.now_us();
    let until_us = booted_us + (sim_s * 1e6) as u64;
    while sim.now_us() < until_us {
        // Every 10 simulated seconds, the next leg: 2 m out along x and back.
        let l = sim.now_us() / 10_000_000;
        if l != leg || sim.now_us() == booted_us {
            leg = l;
            for v in 0..n {
                let dx = if l % 2 == 1 { 0.0 } else { -1.0 };
                let z = if kinds[v] == VehicleKind::Multicopter { 3.0 } else { 0.0 };
                goto(&mut sim, v, starts[v] + Vector3::new(dx, 0.0, z));
            }
        }
        sim.step();
        while let Some((v, t)) = sim.poll_transmit() {
            let header = MavHeader { system_id: v as u32 + 1, component_id: 1, sequence: frames as u8 };
            let bytes = match t.payload {
                Outgoing::Message(m) => encode(header, &m),
                Outgoing::UnknownCommandAck { command, result, target_system, target_component } => {
                    encode_unknown_command_ack(header, command, result, target_system, target_component)
                }
            };
            std::hint::black_box(bytes);
            frames += 1;
        }
    }
    let wall = started.elapsed().as_secs_f64();
    assert_eq!(sim.summary().collisions, 0, "the benchmark flights must be clean");
    (sim_s / wall, frames)
}

fn main() {
    let sim_s: f64 = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(120.0);
    println!("real-time factor, lockstep, one core, {sim_s} simulated s per case, streams at 10 Hz");
    for n in [2usize, 1, 8, 32] {
        let len = if n >= 32 { sim_s / 4.0 } else { sim_s };
        let (rtf, frames) = run(n, len);
        let label = if n == 2 { "valve_yard (uav + ugv)".to_string() } else { format!("{n} vehicles") };
        println!("{label:>24}: {rtf:>9.0}x  ({frames} frames encoded in {len} s simulated)");
    }
}
