//! A real ArduPilot Copter's session replayed through the vehicle core, as the
//! driver feeds it: the copter booted at the valve yard's UAV start (3, 5.5, 0),
//! so its LOCAL_POSITION_NED starts at (0, 0, 0) and only its EKF origin
//! (GPS_GLOBAL_ORIGIN) places it in the scenario. The log
//! (`tests/data/copter_gcs_session.tlog`) was recorded from ArduPilot 4.7.0-dev SITL.

use std::time::{Duration, Instant};

use companion::link::read_tlog;
use companion::vehicle::{CoreConfig, VehicleCore};
use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage};
use nalgebra::Vector3;
use world::Scenario;

const LOG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/copter_gcs_session.tlog");

/// The UAV's start in the valve yard.
const UAV_START: Vector3<f64> = Vector3::new(3.0, 5.5, 0.0);

/// What one replay saw.
#[derive(Default)]
struct Replay {
    /// The position right after the first LOCAL_POSITION_NED that could be placed.
    first_position: Option<Vector3<f64>>,
    /// Whether a position was reported before GPS_GLOBAL_ORIGIN arrived.
    position_before_origin: bool,
    origins: usize,
    local_positions: usize,
    /// Our MAV_CMD_REQUEST_MESSAGE(49) requests.
    origin_requests: usize,
    max_height_m: f64,
    replayed_s: f64,
}

/// Feeds every frame of the log into a core for the built-in scenario, with
/// the log's own timing; `drop_origin` leaves out every GPS_GLOBAL_ORIGIN.
fn replay(drop_origin: bool) -> (VehicleCore, Replay) {
    let bytes = std::fs::read(LOG).expect("the copter's tlog is in tests/data");
    let records = read_tlog::<MavMessage>(&bytes);
    assert!(records.len() > 1000, "{} records", records.len());
    let scenario = Scenario::builtin();
    let t0 = Instant::now();
    let first_us = records[0].time_us;
    let mut core = VehicleCore::new(CoreConfig { world_origin: scenario.origin, ..CoreConfig::default() }, t0);
    let mut seen = Replay::default();
    for r in &records {
        let now = t0 + Duration::from_micros(r.time_us - first_us);
        if core.poll_timeout() <= now {
            core.handle_timeout(now);
        }
        let Ok(msg) = r.frame.decode::<MavMessage>() else { continue };
        let is_origin = matches!(msg, MavMessage::GPS_GLOBAL_ORIGIN(_));
        if is_origin && drop_origin {
            continue;
        }
        seen.origins += is_origin as usize;
        core.handle_message(now, r.frame.header(), &msg);
        while let Some((_, out)) = core.poll_transmit() {
            if matches!(&out, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_REQUEST_MESSAGE && c.param1 == 49.0) {
                seen.origin_requests += 1;
            }
        }
        while core.poll_event().is_some() {}
        let t = core.telemetry();
        if seen.origins == 0 && t.position_m().is_some() {
            seen.position_before_origin = true;
        }
        if let MavMessage::LOCAL_POSITION_NED(_) = msg {
            seen.local_positions += 1;
            if let Some(p) = t.position_m() {
                seen.first_position.get_or_insert(p);
                seen.max_height_m = seen.max_height_m.max(p.z);
            }
        }
        seen.replayed_s = now.duration_since(t0).as_secs_f64();
    }
    eprintln!(
        "replayed {:.0} s: {} origins, {} local positions, {} origin requests, first position {:?}, top {:.2} m",
        seen.replayed_s, seen.origins, seen.local_positions, seen.origin_requests, seen.first_position, seen.max_height_m
    );
    (core, seen)
}

#[test]
fn the_real_copter_stands_at_its_scenario_start_once_its_ekf_origin_is_known() {
    let (core, seen) = replay(false);
    assert!(seen.origins >= 2, "the log has GPS_GLOBAL_ORIGIN twice");
    assert!(!seen.position_before_origin, "no position before GPS_GLOBAL_ORIGIN");
    let frame = core.telemetry().frame.expect("the frame is known");
    assert!((frame.origin_enu - UAV_START).norm() < 0.1, "EKF origin at {:?}", frame.origin_enu);
    let p = seen.first_position.expect("a position once the origin is known");
    assert!((p - UAV_START).norm() < 0.1, "at boot the copter stands at {p:?}, not {UAV_START:?}");
    assert!((4.5..5.5).contains(&seen.max_height_m), "took off to 5 m: {:.2}", seen.max_height_m);
    assert_eq!(core.frame_warnings(), 0, "HOME_POSITION and GLOBAL_POSITION_INT agree with the frame");
    assert!(seen.origin_requests >= 1, "the origin was asked for until it came");
}

#[test]
fn without_gps_global_origin_the_copter_has_no_position_and_is_asked_for_it_every_second() {
    let (core, seen) = replay(true);
    assert!(seen.local_positions > 100, "LOCAL_POSITION_NED kept coming ({})", seen.local_positions);
    assert!(core.telemetry().local_ned.is_some(), "the raw local position is kept");
    assert_eq!(seen.first_position, None, "local positions without an origin are no place");
    assert_eq!(core.telemetry().position_m(), None);
    // About once a second after the autopilot's heartbeat appears (a retry may add some).
    let expected = seen.replayed_s - 5.0;
    assert!(seen.origin_requests as f64 >= expected * 0.8, "{} requests in {:.0} s", seen.origin_requests, seen.replayed_s);
}
