//! A small benchmark, run as a test so it stays built: frames decoded and routed
//! per second on one core, and the latency from a telemetry frame arriving over
//! loopback UDP to the setpoint it causes leaving. Figures go to stderr; the
//! assertions are loose bounds so a loaded machine does not fail them.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use companion::link::{FrameDecoder, HubBuilder, LinkAddress, RawFrame, Router, Target};
use companion::vehicle::{CoreConfig, LinkState, Vehicle};
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega as apm;
use nalgebra::Vector3;
use tokio::net::UdpSocket;

fn autopilot_heartbeat() -> apm::MavMessage {
    apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        custom_mode: 4,
        mavtype: apm::MavType::MAV_TYPE_QUADROTOR,
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
        system_status: apm::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn local_position(i: u32) -> apm::MavMessage {
    apm::MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA {
        time_boot_ms: i,
        x: i as f32 * 0.001,
        y: 1.0,
        z: -2.0,
        vx: 0.0,
        vy: 0.0,
        vz: 0.0,
    })
}

#[test]
fn frames_decoded_and_routed_per_second_on_one_core() {
    let header = MavHeader { system_id: 1, component_id: 1, sequence: 0 };
    let mut stream = Vec::new();
    let n = 100_000;
    for i in 0..n {
        let msg = match i % 4 {
            0 => local_position(i),
            1 => apm::MavMessage::ATTITUDE(apm::ATTITUDE_DATA { time_boot_ms: i, ..Default::default() }),
            2 => autopilot_heartbeat(),
            _ => apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA { target_system: 255, target_component: 190, ..Default::default() }),
        };
        stream.extend_from_slice(RawFrame::encode_v2(header, &msg).bytes());
    }
    let mut router = Router::new();
    router.learn(1, 255, 190);
    let links = [0, 1, 2];
    let started = Instant::now();
    let mut decoder = FrameDecoder::new();
    let mut routed = 0usize;
    let mut frames = 0usize;
    for chunk in stream.chunks(4096) {
        decoder.push(chunk);
        while let Some(frame) = decoder.next_frame::<apm::MavMessage>() {
            let msg: apm::MavMessage = frame.decode().expect("valid");
            routed += router.destinations(Some(0), Target::of(&msg), &links).len();
            frames += 1;
        }
    }
    let secs = started.elapsed().as_secs_f64();
    let rate = frames as f64 / secs;
    eprintln!("decode+route: {frames} frames in {secs:.3} s = {rate:.0} frames/s on one core ({routed} forwards)");
    assert_eq!(frames, n as usize);
    assert!(rate > 50_000.0, "decode+route is far too slow: {rate:.0} frames/s");
}

#[tokio::test(flavor = "current_thread")]
async fn telemetry_in_to_setpoint_out_latency_on_loopback() {
    let port = 17_311;
    let mut hub = HubBuilder::new();
    let link = hub.link(LinkAddress::UdpIn { host: "127.0.0.1".into(), port });
    let hub = hub.start::<apm::MavMessage>().unwrap();
    let vehicle = Vehicle::spawn(&hub, link, CoreConfig { system_id: Some(1), ..CoreConfig::default() });
    let ap = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    ap.connect(("127.0.0.1", port)).await.unwrap();
    let header = MavHeader { system_id: 1, component_id: 1, sequence: 0 };
    let send = |m: apm::MavMessage| {
        let bytes = RawFrame::encode_v2(header, &m).bytes().to_vec();
        let ap = &ap;
        async move { ap.send(&bytes).await.unwrap() }
    };
    send(autopilot_heartbeat()).await;
    vehicle.wait_for("link", Duration::from_secs(5), |t| t.link == LinkState::Up).await.unwrap();
    // The EKF origin at the scenario's origin: local positions are scenario positions.
    let o = world::frame::GeoOrigin::default();
    let origin = apm::GPS_GLOBAL_ORIGIN_DATA {
        latitude: (o.lat_deg * 1e7).round() as i32,
        longitude: (o.lon_deg * 1e7).round() as i32,
        altitude: (o.alt_m * 1000.0).round() as i32,
        time_usec: 0,
    };
    send(apm::MavMessage::GPS_GLOBAL_ORIGIN(origin)).await;
    vehicle.wait_for("the EKF origin", Duration::from_secs(5), |t| t.frame.is_some()).await.unwrap();
    // The "mission": on every new position, aim one metre above it.
    let v = vehicle.clone();
    let follower = tokio::spawn(async move {
        let mut tel = v.telemetry();
        while tel.changed().await.is_ok() {
            let p = tel.borrow_and_update().position_m();
            if let Some(p) = p {
                let _ = v.setpoints().position(p + Vector3::new(0.0, 0.0, 1.0)).await;
            }
        }
    });
    let samples = 2000u32;
    let mut sent_at: HashMap<u32, Instant> = HashMap::new();
    let mut latencies = Vec::new();
    let mut buf = vec![0u8; 2048];
    let mut decoder = FrameDecoder::new();
    let deadline = Instant::now() + Duration::from_secs(60);
    for i in 1..=samples {
        if i % 100 == 0 {
            send(autopilot_heartbeat()).await;
        }
        sent_at.insert(i, Instant::now());
        send(local_position(i)).await;
        // Wait for the setpoint that answers sample i (resends of older ones are skipped).
        let answered = loop {
            if Instant::now() > deadline {
                panic!("no setpoint for sample {i}");
            }
            let Ok(Ok(n)) = tokio::time::timeout(Duration::from_millis(200), ap.recv(&mut buf)).await else { break false };
            decoder.push(&buf[..n]);
            let mut hit = false;
            while let Some(f) = decoder.next_frame::<apm::MavMessage>() {
                if let Ok(apm::MavMessage::SET_POSITION_TARGET_LOCAL_NED(s)) = f.decode::<apm::MavMessage>() {
                    let k = (s.x / 0.001).round() as u32;
                    if k == i {
                        latencies.push(sent_at[&i].elapsed());
                        hit = true;
                    }
                }
            }
            decoder.discard_pending();
            if hit {
                break true;
            }
        };
        assert!(answered, "sample {i} got no setpoint");
    }
    follower.abort();
    latencies.sort();
    let pct = |q: f64| latencies[((latencies.len() as f64 * q) as usize).min(latencies.len() - 1)];
    let (p50, p99, max) = (pct(0.5), pct(0.99), *latencies.last().unwrap());
    eprintln!("telemetry-in -> setpoint-out over loopback UDP: {} samples, p50 {:?}, p99 {:?}, max {:?}", latencies.len(), p50, p99, max);
    assert_eq!(latencies.len(), samples as usize);
    assert!(p99 < Duration::from_millis(20), "p99 {p99:?}");
}
