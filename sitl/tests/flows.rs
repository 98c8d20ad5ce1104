//! Whole-mission flows through the sans-IO core: messages in, simulated time
//! forward, telemetry and acks out. No sockets, no sleeping. Positions are in
//! the scenario's ENU; what goes on the wire in local NED is converted
//! through the vehicle's own local frame (NED from where it booted).

use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::*;
use nalgebra::Vector3;
use sitl::boot::apply_boot_offsets;
use sitl::serve::Inbound;
use sitl::{BootTimes, SimOptions, Simulation};
use world::frame::{Geodetic, LocalFrame};
use world::Scenario;

mod harness;

use harness::{Harness, GCS, UAV, UGV};

fn origin_of(m: &MavMessage) -> Option<GPS_GLOBAL_ORIGIN_DATA> {
    if let MavMessage::GPS_GLOBAL_ORIGIN(o) = m { Some(o.clone()) } else { None }
}

fn home_of(m: &MavMessage) -> Option<HOME_POSITION_DATA> {
    if let MavMessage::HOME_POSITION(p) = m { Some(p.clone()) } else { None }
}

fn local_of(m: &MavMessage) -> Option<[f32; 3]> {
    if let MavMessage::LOCAL_POSITION_NED(p) = m { Some([p.x, p.y, p.z]) } else { None }
}

fn global_of(m: &MavMessage) -> Option<GLOBAL_POSITION_INT_DATA> {
    if let MavMessage::GLOBAL_POSITION_INT(g) = m { Some(g.clone()) } else { None }
}

/// degE7 and mm → the scenario's ENU.
fn place(world: &Simulation, lat: i32, lon: i32, alt_mm: i32) -> Vector3<f64> {
    let g = Geodetic { lat_deg: lat as f64 * 1e-7, lon_deg: lon as f64 * 1e-7, alt_m: alt_mm as f64 * 1e-3 };
    world.world.scenario.origin.geodetic_to_enu(g)
}

fn norm3(v: [f32; 3]) -> f64 {
    Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64).norm()
}

const ARM: [f32; 7] = [1.0, 0., 0., 0., 0., 0., 0.];

/// The frames of a real ArduPilot: a UAV booted 20 m east of its scenario start has
/// its EKF origin there, says so with GPS_GLOBAL_ORIGIN and HOME_POSITION, reports
/// local (0, 0, 0) there and takes local targets in that frame; before its fix it has
/// no position and cannot arm.
#[test]
fn a_vehicle_booted_with_an_offset_has_its_own_local_frame_after_its_fix() {
    let mut scenario = Scenario::builtin();
    apply_boot_offsets(&mut scenario, &["uav=20,0".parse().unwrap()]).unwrap();
    let boot = Vector3::new(23.0, 5.5, 0.0);
    let mut h = Harness::booting(scenario, SimOptions { copter_stream_hz: 10.0, ..SimOptions::default() });
    // Before the fix (1 s): lat = lon = 0, no local position, no origin, no arming.
    h.run_s(0.5);
    assert!((h.pos(UAV) - boot).norm() < 1e-6, "it stands where it boots: {:?}", h.pos(UAV));
    let globals = h.sent(UAV, 0, global_of);
    assert!(!globals.is_empty() && globals.iter().all(|g| g.lat == 0 && g.lon == 0 && g.alt == 0), "{globals:?}");
    assert!(h.sent(UAV, 0, local_of).is_empty(), "no LOCAL_POSITION_NED before the fix");
    assert!(h.sent(UAV, 0, origin_of).is_empty());
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM), 4);
    assert!(h.said("Arm: Need Position Estimate"), "{:?}", h.texts);
    let (result, after) = h.request(UAV, 49);
    assert_eq!(result, 0);
    assert!(after.iter().all(|m| origin_of(m).is_none()), "no origin to send yet");
    // The fix: the origin is the boot point, and so is home; local (0, 0, 0) there.
    let fixed = h.msgs.len();
    h.run_s(1.0);
    assert!(h.said("EKF3 IMU0 origin set"), "{:?}", h.texts);
    let origins = h.sent(UAV, fixed, origin_of);
    assert_eq!(origins.len(), 1, "{origins:?}");
    let o = &origins[0];
    let origin = place(&h.sim, o.latitude, o.longitude, o.altitude);
    assert!((origin - boot).norm() < 0.05, "GPS_GLOBAL_ORIGIN at {origin:?}");
    let f = LocalFrame::from_geodetic(&h.sim.world.scenario.origin, Geodetic { lat_deg: o.latitude as f64 * 1e-7, lon_deg: o.longitude as f64 * 1e-7, alt_m: o.altitude as f64 * 1e-3 });
    let home = h.sent(UAV, fixed, home_of);
    let home = home.first().expect("HOME_POSITION with the origin");
    assert!((place(&h.sim, home.latitude, home.longitude, home.altitude) - boot).norm() < 0.05);
    assert!(norm3([home.x, home.y, home.z]) < 0.05, "home is local (0, 0, 0): {home:?}");
    let locals = h.sent(UAV, fixed, local_of);
    assert!(!locals.is_empty() && locals.iter().all(|&l| norm3(l) < 0.05), "local (0, 0, 0) at boot: {locals:?}");
    let g = h.sent(UAV, fixed, global_of).pop().unwrap();
    assert!((place(&h.sim, g.lat, g.lon, g.alt) - boot).norm() < 0.05, "the true place: {g:?}");
    // Asked for: ACCEPTED, then the message; home likewise. Then once more by itself.
    let (result, after) = h.request(UAV, 49);
    assert_eq!(result, 0);
    assert_eq!(after.first().and_then(origin_of).map(|r| (r.latitude, r.longitude, r.altitude)), Some((o.latitude, o.longitude, o.altitude)));
    let (result, after) = h.request(UAV, 242);
    assert!(result == 0 && after.first().and_then(home_of).is_some(), "{after:?}");
    let later = h.msgs.len();
    h.run_s(3.0);
    assert_eq!(h.sent(UAV, later, origin_of).len(), 1, "GPS_GLOBAL_ORIGIN a second time");
    // Local targets are in the same frame: NED (2, 0, -3) is 2 m north of the boot point, 3 m up.
    h.takeoff(3.0);
    h.run_s(6.0);
    h.target_ned(UAV, 3576, [2.0, 0.0, -3.0], [0.0; 3]);
    h.run_s(8.0);
    let want = boot + Vector3::new(0.0, 2.0, 3.0);
    assert!((h.pos(UAV) - want).norm() < 0.3, "at {:?}, want {want:?}", h.pos(UAV));
    assert!((f.ned_f32_to_world(h.sent(UAV, 0, local_of).pop().unwrap()) - want).norm() < 0.3);
    let echoed = h.sent(UAV, 0, |m| if let MavMessage::POSITION_TARGET_LOCAL_NED(t) = m { Some([t.x, t.y, t.z]) } else { None });
    assert_eq!(echoed.last(), Some(&[2.0, 0.0, -3.0]));
    // The other vehicle keeps its own frame: the UGV reports (0, 0, 0) where it stands.
    assert!((h.local(UGV).origin_enu - Vector3::new(3.0, 3.0, 0.0)).norm() < 1e-9);
    assert_eq!(h.sim.summary().vehicles["uav"].position.map(|c| (c * 10.0).round() / 10.0), [23.0, 7.5, 3.0], "the summary is in scenario ENU");
}

/// --ardupilot-boot-times: a fix at 10 s, the origin at 20 s, arming at 40 s.
#[test]
fn ardupilot_boot_times_set_the_origin_at_twenty_seconds_and_allow_arming_at_forty() {
    let options = SimOptions { copter_stream_hz: 2.0, boot: BootTimes::ardupilot(), ..SimOptions::default() };
    let mut h = Harness::booting(Scenario::builtin(), options);
    h.run_s(15.0);
    let g = h.sent(UAV, 0, global_of).pop().unwrap();
    assert!(g.lat != 0 && g.lon != 0, "a fix by 15 s: {g:?}");
    assert!(h.sent(UAV, 0, local_of).is_empty() && h.sent(UAV, 0, origin_of).is_empty());
    h.run_s(10.0);
    assert_eq!(h.sent(UAV, 0, origin_of).len(), 1, "the origin at 20 s");
    assert!(!h.sent(UAV, 0, local_of).is_empty());
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM), 4, "not yet at 25 s");
    h.run_s(16.0);
    assert!(h.said("EKF3 IMU0 is using GPS"));
    assert_eq!(h.sent(UAV, 0, origin_of).len(), 2, "once more when it can arm");
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM), 0, "armable at 41 s");
}

#[test]
fn takeoff_to_five_metres_holds_within_thirty_centimetres() {
    let mut h = Harness::new();
    let start = h.pos(UAV);
    h.takeoff(5.0);
    h.run_s(10.0);
    let mut worst: f64 = 0.0;
    for _ in 0..100 {
        h.run_s(0.1);
        worst = worst.max((h.pos(UAV) - (start + Vector3::new(0.0, 0.0, 5.0))).norm());
    }
    assert!(worst < 0.3, "drifted {worst} m from the takeoff point");
    assert_eq!(h.landed_state(UAV), MavLandedState::MAV_LANDED_STATE_IN_AIR);
}

#[test]
fn takeoff_is_refused_unless_armed_in_guided() {
    let mut h = Harness::new();
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., 5.0]), 4);
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0., 0., 0., 0., 0., 0.]), 0);
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., 5.0]), 4, "STABILIZE has no takeoff");
    assert!(h.said("Takeoff"));
    assert_eq!(h.command(UGV, MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., 5.0]), 3, "a rover has no takeoff");
}

#[test]
fn position_target_reached_then_land_and_auto_disarm() {
    let mut h = Harness::new();
    h.takeoff(3.0);
    h.run_s(6.0);
    let target = Vector3::new(6.0, 3.0, 3.0);
    h.goto(UAV, target);
    h.run_s(12.0);
    assert!((h.pos(UAV) - target).norm() < 0.3, "at {:?}", h.pos(UAV));
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]), 0);
    h.run_s(9.0);
    assert_eq!(h.landed_state(UAV), MavLandedState::MAV_LANDED_STATE_ON_GROUND);
    assert!(h.sim.autopilots[UAV].armed, "still inside DISARM_DELAY");
    h.run_s(11.0);
    assert!(!h.sim.autopilots[UAV].armed, "disarmed itself after landing");
    assert!(h.said("Disarming"));
}

#[test]
fn velocity_setpoint_times_out_after_three_seconds() {
    let mut h = Harness::new();
    h.takeoff(3.0);
    h.run_s(6.0);
    h.target(UAV, 3527, Vector3::zeros(), Vector3::new(0.0, 1.0, 0.0));
    h.run_s(2.5);
    assert!(h.sim.world.kinematics(UAV).vel_m_s.y > 0.7, "flying north");
    h.run_s(4.0);
    assert!(h.sim.world.kinematics(UAV).vel_m_s.norm() < 0.2, "stopped after the timeout");
}

#[test]
fn a_position_with_a_velocity_is_tracked_at_that_velocity_and_the_feed_forward_lapses() {
    let mut h = Harness::new();
    h.takeoff(3.0);
    h.run_s(6.0);
    let start = h.pos(UAV);
    // A point moving north at 1.8 m/s from the vehicle's place, sent at 10 Hz.
    let vel = Vector3::new(0.0, 1.8, 0.0);
    let mut point = start;
    for _ in 0..80 {
        point += vel * 0.1;
        h.target(UAV, 3520, point, vel);
        h.run_s(0.1);
    }
    // A position target alone lags a moving point by speed / P (1.8 m here).
    let v = h.sim.world.kinematics(UAV).vel_m_s;
    assert!((v - vel).norm() < 0.15, "moves with the point: {v:?}");
    assert!((h.pos(UAV) - point).norm() < 0.3, "keeps up with it: {:?} vs {point:?}", h.pos(UAV));
    // No new target: after GUID_TIMEOUT the vehicle holds the last point instead of flying on.
    let last = Vector3::new(start.x, h.pos(UAV).y + 1.0, start.z);
    h.target(UAV, 3520, last, vel);
    h.run_s(10.0);
    assert!((h.pos(UAV) - last).norm() < 0.3, "held {last:?}, at {:?}", h.pos(UAV));
    assert!(h.sim.world.kinematics(UAV).vel_m_s.norm() < 0.2);
}

#[test]
fn ugv_strafes_sideways_to_a_point_keeping_its_heading() {
    let mut h = Harness::new();
    h.guided_arm(UGV);
    let start = h.pos(UGV);
    let target = start + Vector3::new(0.0, -2.5, 0.0);
    h.goto(UGV, target);
    h.run_s(8.0);
    assert!((h.pos(UGV) - target).norm() < 0.1, "at {:?}", h.pos(UGV));
    assert!(h.sim.world.kinematics(UGV).yaw_rad.abs() < 1e-6);
}

#[test]
fn unknown_and_rover_commands_are_answered() {
    let mut h = Harness::new();
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_DO_DIGICAM_CONTROL, [0.0; 7]), 3);
    h.acks.clear();
    h.sim.handle_inbound(
        UAV,
        GCS,
        Inbound::UnknownCommand { header: MavHeader { system_id: 255, component_id: 190, sequence: 0 }, command: 54321, target_system: 1, target_component: 1 },
    );
    h.drain();
    assert_eq!(h.acks, vec![(UAV, 54321, 3)]);
}

#[test]
fn flying_into_a_wall_crashes_and_says_so() {
    let mut h = Harness::new();
    h.takeoff(2.0);
    h.run_s(4.0);
    // crates_a spans x 6..8, y 8..12, z 0..3: fly straight through it.
    h.goto(UAV, Vector3::new(7.0, 10.0, 2.0));
    h.run_s(15.0);
    assert!(h.said("Crash: hit crates_a"), "{:?}", h.texts);
    assert!(!h.sim.autopilots[UAV].armed);
    assert_eq!(h.sim.summary().collisions, 1);
    assert!(h.sim.summary().vehicles["uav"].crashed);
}

/// The whole coupling chain: land on the UGV, ride, perch, lift over the
/// pipeline, set down, release, then grip and turn the valve.
#[test]
fn ride_perch_lift_release_and_turn_the_valve() {
    let mut h = Harness::new();
    h.set_param(UAV, "DISARM_DELAY", 0.0);
    h.guided_arm(UGV);
    h.takeoff(2.0);
    h.run_s(5.0);
    // Over the deck, then land on it.
    let deck = h.pos(UGV) + Vector3::new(0.0, 0.0, 1.5);
    h.goto(UAV, deck);
    h.run_s(8.0);
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]), 0);
    h.run_s(6.0);
    assert_eq!(h.landed_state(UAV), MavLandedState::MAV_LANDED_STATE_ON_GROUND);
    assert!(h.said("Landed on ugv"), "{:?}", h.texts);
    assert!((h.pos(UAV).z - 0.35).abs() < 0.01);
    // Ride: the UGV drives towards the pipeline, the UAV comes along.
    let energy_before = h.sim.world.vehicles[UAV].energy;
    h.goto(UGV, Vector3::new(13.5, 3.0, 0.0));
    h.run_s(16.0);
    assert!((h.pos(UGV) - Vector3::new(13.5, 3.0, 0.0)).norm() < 0.1, "ugv at {:?}", h.pos(UGV));
    assert!((h.pos(UAV).xy() - h.pos(UGV).xy()).norm() < 0.45, "uav rode along: {:?}", h.pos(UAV));
    assert!(h.sim.world.vehicles[UAV].energy - energy_before < 1e-6, "riding costs the UAV nothing");
    assert!(h.sim.autopilots[UAV].armed, "DISARM_DELAY 0: no auto-disarm on the deck");
    // Perch and lift over the pipeline.
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_DO_GRIPPER, [0.0, 1.0, 0., 0., 0., 0., 0.]), 0);
    h.run_s(1.5);
    assert!(h.said("grabbed UGV"), "{:?}", h.texts);
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0., 0., 0., 0., 0.]), 0);
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., 2.5]), 0);
    h.run_s(8.0);
    assert!(h.pos(UGV).z > 1.5, "the UGV hangs below: {:?}", h.pos(UGV));
    let carried_energy = h.sim.world.vehicles[UAV].energy;
    h.goto(UAV, Vector3::new(17.0, 3.0, 2.85));
    h.run_s(12.0);
    let uav = h.pos(UAV);
    assert!(uav.x > 16.5, "across the pipeline: {uav:?}");
    let flown = h.sim.world.vehicles[UAV].energy - carried_energy;
    assert!(flown > 100.0 * 3.0, "carrying costs E'_UAV per metre: {flown}");
    // Release in the air is refused.
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_DO_GRIPPER, [0.0, 0.0, 0., 0., 0., 0., 0.]), 4);
    assert!(h.said("set the UGV down before release"), "{:?}", h.texts);
    // Set down until the wheels touch, then release.
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]), 0);
    h.run_s(8.0);
    assert!(h.pos(UGV).z.abs() < 1e-6, "ugv on the ground: {:?}", h.pos(UGV));
    assert_eq!(h.landed_state(UAV), MavLandedState::MAV_LANDED_STATE_ON_GROUND);
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_DO_GRIPPER, [0.0, 0.0, 0., 0., 0., 0., 0.]), 0);
    h.run_s(1.5);
    assert!(h.said("released UGV"));
    assert_eq!(h.sim.world.vehicles[UGV].carried_by, None);
    // Fly to the valve's grip point, grip, turn.
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0., 0., 0., 0., 0.]), 0);
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., 1.5]), 0);
    h.run_s(5.0);
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_USER_1, [90.0, 2.0, 0., 0., 0., 0., 0.]), 4, "not gripped yet");
    // The grip point is where the UAV's centre goes: its position is one radius lower.
    let grip = h.sim.world.scenario.valve().grip_point - Vector3::z() * h.sim.world.vehicles[UAV].spec.radius;
    h.goto(UAV, grip);
    h.run_s(10.0);
    assert!((h.pos(UAV) - grip).norm() < 0.3, "at the grip point: {:?}", h.pos(UAV));
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_DO_GRIPPER, [0.0, 1.0, 0., 0., 0., 0., 0.]), 0);
    h.run_s(10.5);
    assert!(h.said("grabbed valve"), "{:?}", h.texts);
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_USER_1, [90.0, 0.0, 0., 0., 0., 0., 0.]), 0);
    h.run_s(16.0);
    assert!(h.said("Valve turned to 90 deg"), "{:?}", h.texts);
    let last_valve = h.named.iter().rev().find(|n| n.1 == "valve_deg").unwrap();
    assert_eq!(last_valve.2, 90.0);
    let s = h.sim.summary();
    assert!(s.valve_turned && s.valve_deg == 90.0 && s.collisions == 0, "{:?}", h.texts);
    let e = s.vehicles["uav"].energy;
    let last_energy = h.named.iter().rev().find(|n| n.0 == UAV && n.1 == "energy").unwrap().2 as f64;
    assert!((last_energy - e).abs() < 60.0, "streamed {last_energy} vs {e}");
}

#[test]
fn same_seed_same_run() {
    let run = || {
        let mut h = Harness::new();
        h.takeoff(4.0);
        h.run_s(3.0);
        h.goto(UAV, Vector3::new(4.0, 6.0, 3.0));
        h.run_s(3.0);
        h.sim.summary()
    };
    assert_eq!(run(), run());
}
