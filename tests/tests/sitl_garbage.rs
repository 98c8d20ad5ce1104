//! Garbage in: random bytes, truncated frames, bad CRCs, frames for other
//! systems, and a flood of 10,000 messages per second. The SITL stays up,
//! keeps its rates, and obeys none of it.

// GCS-style requests (REQUEST_DATA_STREAM, REQUEST_AUTOPILOT_CAPABILITIES) are
// deprecated but what tools still send, so the tests send them too.
#![allow(deprecated)]

use std::io::Write;
use std::net::{TcpStream, UdpSocket};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::*;
use mavlink::{MAVLinkV2MessageRaw, MavHeader, MavlinkReader};
use mission_tests::sitl::Sitl;

fn frame(sys: u32, comp: u8, seq: u8, msg: &MavMessage) -> Vec<u8> {
    let mut raw = MAVLinkV2MessageRaw::new();
    raw.serialize_message(MavHeader { system_id: sys, component_id: comp, sequence: seq }, msg);
    raw.raw_bytes().to_vec()
}

fn gcs_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn arm(target: u8) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: 1.0,
        param2: 21196.0,
        command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        target_system: target,
        target_component: 1,
        ..Default::default()
    })
}

/// Deterministic noise (xorshift), so a failure can be replayed.
struct Noise(u64);
impl Noise {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
}

/// Everything our client received in a window: (ATTITUDE time_boot_ms list, heartbeats, armed seen, acks).
#[derive(Default)]
struct Seen {
    attitude_ms: Vec<u32>,
    heartbeats: usize,
    armed: bool,
    acks: Vec<(MavCmd, MavResult)>,
}

/// Reads what has arrived, for at most a few milliseconds: the SITL streams
/// faster than a blocking read would ever time out, and the caller has a flood to send.
fn drain(sock: &UdpSocket, seen: &mut Seen) {
    let mut buf = [0u8; 65536];
    let until = Instant::now() + Duration::from_millis(5);
    while Instant::now() < until {
        let Ok(n) = sock.recv(&mut buf) else { break };
        let mut reader = MavlinkReader::new(&buf[..n]);
        while let Ok((h, msg)) = reader.read_any_message::<MavMessage>() {
            if h.system_id != 1 {
                continue;
            }
            match msg {
                MavMessage::ATTITUDE(a) => seen.attitude_ms.push(a.time_boot_ms),
                MavMessage::HEARTBEAT(hb) => {
                    seen.heartbeats += 1;
                    seen.armed |= hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
                }
                MavMessage::COMMAND_ACK(a) => seen.acks.push((a.command, a.result)),
                _ => {}
            }
        }
    }
}

#[test]
fn sitl_survives_garbage_and_floods_and_keeps_its_rates() {
    let speedup = 10.0;
    let mut sitl = Sitl::start(17000, speedup, &[]);
    let port = sitl.port(0);
    let target = format!("127.0.0.1:{port}");
    let client = UdpSocket::bind("127.0.0.1:0").unwrap();
    client.set_read_timeout(Some(Duration::from_millis(2))).unwrap();
    client.connect(&target).unwrap();
    client.send(&frame(255, 190, 0, &gcs_heartbeat())).unwrap();
    let streams = MavMessage::REQUEST_DATA_STREAM(REQUEST_DATA_STREAM_DATA {
        req_message_rate: 10,
        target_system: 1,
        target_component: 1,
        req_stream_id: MavDataStream::MAV_DATA_STREAM_EXTRA1,
        start_stop: 1,
    });
    client.send(&frame(255, 190, 1, &streams)).unwrap();

    // Baseline: ATTITUDE at 10 Hz of simulated time.
    let mut seen = Seen::default();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(1) {
        drain(&client, &mut seen);
    }
    assert!(seen.attitude_ms.len() > 50, "baseline stream: {} ATTITUDE", seen.attitude_ms.len());

    let attacker = UdpSocket::bind("127.0.0.1:0").unwrap();
    attacker.connect(&target).unwrap();
    let mut noise = Noise(0x9E37_79B9_7F4A_7C15);
    // Random bytes, truncated frames, bad CRCs, frames for other systems.
    let good = frame(77, 1, 0, &arm(1));
    for i in 0..2000 {
        let n = 1 + (noise.next() % 600) as usize;
        let _ = attacker.send(&noise.bytes(n));
        let _ = attacker.send(&good[..(i % good.len())]);
        let mut bad = good.clone();
        let last = bad.len() - 1;
        bad[last] ^= 0x5A;
        let _ = attacker.send(&bad);
        let _ = attacker.send(&frame(77, 1, i as u8, &arm(99)));
        let mut v1 = Vec::new();
        mavlink::write_v1_msg(&mut v1, MavHeader { system_id: 78, component_id: 1, sequence: 0 }, &arm(42)).unwrap();
        let _ = attacker.send(&v1);
    }
    let mut tcp = TcpStream::connect(&target).unwrap();
    for _ in 0..200 {
        let _ = tcp.write_all(&noise.bytes(512));
    }
    drop(tcp);

    // The flood: 10,000 messages per second for 3 s, while the client keeps listening.
    let mut seen = Seen::default();
    client.send(&frame(255, 190, 2, &gcs_heartbeat())).unwrap();
    let flood_start = Instant::now();
    let mut sent = 0u64;
    let hb = frame(33, 1, 0, &gcs_heartbeat());
    let other = frame(33, 1, 0, &arm(200));
    while flood_start.elapsed() < Duration::from_secs(3) {
        let due = (flood_start.elapsed().as_secs_f64() * 10_000.0) as u64;
        while sent < due {
            let _ = attacker.send(if sent % 2 == 0 { &hb } else { &other });
            sent += 1;
        }
        drain(&client, &mut seen);
        if flood_start.elapsed().as_millis() % 1000 < 30 {
            let _ = client.send(&frame(255, 190, 3, &gcs_heartbeat()));
        }
    }
    let wall = flood_start.elapsed().as_secs_f64();
    drain(&client, &mut seen);
    assert!(sent >= 25_000, "flood rate: {sent} in {wall:.1} s");
    assert!(sitl.alive(), "sitl died under the flood");
    let span_ms = seen.attitude_ms.last().unwrap_or(&0) - seen.attitude_ms.first().unwrap_or(&0);
    let expected_sim_ms = wall * speedup * 1000.0;
    assert!(span_ms as f64 > 0.7 * expected_sim_ms, "simulation fell behind: {span_ms} ms simulated in {wall:.1} s wall");
    let rate_hz = seen.attitude_ms.len() as f64 / (span_ms as f64 / 1000.0);
    assert!((8.0..=12.0).contains(&rate_hz), "ATTITUDE at {rate_hz:.1} Hz under the flood (asked for 10)");
    assert!(seen.heartbeats >= 15, "heartbeats under the flood: {}", seen.heartbeats);
    assert!(!seen.armed, "a frame for another system (or a garbled one) armed the vehicle");

    // Still answering, still itself.
    let mut seen = Seen::default();
    let unknown = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        command: MavCmd::MAV_CMD_DO_DIGICAM_CONTROL,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    client.send(&frame(255, 190, 4, &unknown)).unwrap();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(3) && seen.acks.is_empty() {
        drain(&client, &mut seen);
    }
    assert_eq!(seen.acks, vec![(MavCmd::MAV_CMD_DO_DIGICAM_CONTROL, MavResult::MAV_RESULT_UNSUPPORTED)]);
    let status = sitl.terminate(Duration::from_secs(10)).expect("exits on SIGTERM");
    assert!(status.success());
}
