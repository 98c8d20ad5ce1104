//! Injected faults and the failsafes they set off, through the sans-IO core:
//! parameters in (PARAM_SET, `--param`, the `--fault` schedule), simulated time
//! forward, what a companion would see out. Every loop is bounded by
//! simulated time.

mod harness;

use mavlink::dialects::ardupilotmega::*;
use nalgebra::Vector3;
use sitl::boot::ParamSetting;
use sitl::faults::{FaultRecord, FaultSchedule, FaultSpec};
use sitl::physics::Gripper;
use sitl::SimOptions;
use world::scenario::Override;
use world::Scenario;

use harness::{Harness, UAV, UGV};

const GUIDED_COPTER: f32 = 4.0;
const LAND: u32 = 9;
const RTL: u32 = 6;
const HOLD: u32 = 4;

fn streaming() -> SimOptions {
    SimOptions { copter_stream_hz: 10.0, rover_stream_hz: 10.0, ..SimOptions::default() }
}

fn yard(overrides: &[&str]) -> Scenario {
    let o: Vec<Override> = overrides.iter().map(|s| s.parse().expect("a KEY=VALUE")).collect();
    Scenario::load_or_builtin(None, &o).expect("the overrides fit valve_yard")
}

fn params(h: &mut Harness, settings: &[&str]) {
    let s: Vec<ParamSetting> = settings.iter().map(|s| s.parse().expect("NAME=VALUE")).collect();
    h.sim.apply_params(&s).expect("known parameters");
}

fn sys_status(m: &MavMessage) -> Option<SYS_STATUS_DATA> {
    if let MavMessage::SYS_STATUS(s) = m { Some(s.clone()) } else { None }
}

fn battery(m: &MavMessage) -> Option<BATTERY_STATUS_DATA> {
    if let MavMessage::BATTERY_STATUS(b) = m { Some(b.clone()) } else { None }
}

fn gps_raw(m: &MavMessage) -> Option<GPS_RAW_INT_DATA> {
    if let MavMessage::GPS_RAW_INT(g) = m { Some(g.clone()) } else { None }
}

fn local(m: &MavMessage) -> Option<[f32; 3]> {
    if let MavMessage::LOCAL_POSITION_NED(p) = m { Some([p.x, p.y, p.z]) } else { None }
}

fn heartbeat(m: &MavMessage) -> Option<HEARTBEAT_DATA> {
    if let MavMessage::HEARTBEAT(b) = m { Some(b.clone()) } else { None }
}

fn count(h: &Harness, part: &str) -> usize {
    h.texts.iter().filter(|t| t.contains(part)).count()
}

fn speed(h: &Harness, vehicle: usize) -> f64 {
    h.sim.world.kinematics(vehicle).vel_m_s.norm()
}

/// Runs `s` simulated seconds, a GCS HEARTBEAT to every vehicle every half
/// second (lost while a link is down).
fn run_with_heartbeats(h: &mut Harness, s: f64) {
    for _ in 0..(s * 2.0).round() as usize {
        h.heartbeat(UAV);
        h.heartbeat(UGV);
        h.run_s(0.5);
    }
}

fn record(kind: &str, vehicle: &str, start_s: f64, end_s: Option<f64>, value: Option<f64>) -> FaultRecord {
    FaultRecord { kind: kind.into(), vehicle: vehicle.into(), start_s, end_s, value }
}

/// Records compared to the step (2.5 ms) they fell in.
fn rounded(records: &[FaultRecord]) -> Vec<FaultRecord> {
    let r = |t: f64| (t * 100.0).round() / 100.0;
    records.iter().map(|f| FaultRecord { start_s: r(f.start_s), end_s: f.end_s.map(r), ..f.clone() }).collect()
}

#[test]
fn a_failed_drive_brakes_the_ugv_which_takes_targets_but_moves_only_once_restored() {
    let mut h = Harness::booted(Scenario::builtin(), streaming());
    h.guided_arm(UGV);
    let start = h.pos(UGV);
    h.goto(UGV, start + Vector3::new(6.0, 0.0, 0.0));
    h.run_s(3.0);
    assert!(speed(&h, UGV) > 0.8, "driving");
    let t0 = h.sim.now_us() as f64 * 1e-6;
    h.set_param(UGV, "SIM_ENGINE_FAIL", 1.0);
    h.run_s(1.2);
    assert!(speed(&h, UGV) < 1e-6, "a dead drive stops within a second: {}", speed(&h, UGV));
    let held = h.pos(UGV);
    let from = h.msgs.len();
    let target = start + Vector3::new(0.0, -2.0, 0.0);
    h.goto(UGV, target);
    h.run_s(5.0);
    assert!((h.pos(UGV) - held).norm() < 1e-9, "it cannot move");
    let echoed = h.sent(UGV, from, |m| if let MavMessage::POSITION_TARGET_LOCAL_NED(t) = m { Some([t.x, t.y]) } else { None });
    let want = h.local(UGV).world_to_ned_f32(target);
    assert_eq!(echoed.last(), Some(&[want[0], want[1]]), "the target is taken");
    let motors = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS;
    let s = h.sent(UGV, from, sys_status).pop().expect("SYS_STATUS");
    assert!(s.onboard_control_sensors_present.contains(motors) && s.onboard_control_sensors_enabled.contains(motors));
    assert!(!s.onboard_control_sensors_health.contains(motors), "MOTOR_OUTPUTS unhealthy");
    // Cleared: the drive works again and takes it to the new target.
    h.set_param(UGV, "SIM_ENGINE_FAIL", 0.0);
    let t1 = h.sim.now_us() as f64 * 1e-6;
    let from = h.msgs.len();
    h.run_s(8.0);
    assert!((h.pos(UGV) - target).norm() < 0.1, "at {:?}", h.pos(UGV));
    assert!(h.sent(UGV, from, sys_status).pop().is_some_and(|s| s.onboard_control_sensors_health.contains(motors)));
    let b = h.sent(UGV, from, battery).pop().expect("BATTERY_STATUS");
    let energy = h.sim.world.vehicles[UGV].energy;
    assert!((b.energy_consumed as f64 - energy).abs() <= 1.0, "without a drain, energy_consumed is the energy: {} vs {energy}", b.energy_consumed);
    assert_eq!(rounded(&h.sim.summary().faults), rounded(&[record("drive", "ugv", t0, Some(t1), Some(0.0))]));
}

#[test]
fn a_failed_gripper_does_not_grab_until_it_works_again() {
    let mut h = Harness::new();
    h.set_param(UAV, "DISARM_DELAY", 0.0);
    h.takeoff(2.0);
    h.run_s(5.0);
    let deck = h.pos(UGV) + Vector3::new(0.0, 0.0, 1.5);
    h.goto(UAV, deck);
    h.run_s(8.0);
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]), 0);
    h.run_s(6.0);
    assert!(h.said("Landed on ugv"), "{:?}", h.texts);
    h.set_param(UAV, "SIM_GRIP_FAIL", 1.0);
    let grab = [0.0, 1.0, 0., 0., 0., 0., 0.];
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_DO_GRIPPER, grab), MavResult::MAV_RESULT_FAILED as u8);
    assert!(h.said("Gripper: failed to grab"), "{:?}", h.texts);
    h.run_s(2.0);
    assert_eq!(h.sim.world.vehicles[UAV].gripper, Gripper::Open, "nothing gripped");
    assert!(!h.said("grabbed UGV"));
    h.set_param(UAV, "SIM_GRIP_FAIL", 0.0);
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_DO_GRIPPER, grab), 0);
    h.run_s(1.5);
    assert!(h.said("grabbed UGV"), "{:?}", h.texts);
}

/// A small battery drained three times as fast: the low failsafe (RTL), then the
/// critical one (Land), each once, worded as ArduPilot; BATTERY_STATUS counts
/// the charge down while energy_consumed stays the vehicle's energy.
#[test]
fn a_fast_draining_battery_sets_off_the_low_then_the_critical_failsafe_once_each() {
    let mut h = Harness::booted(yard(&["uav.battery_energy=300"]), streaming());
    params(&mut h, &["uav.BATT_LOW_MAH=3000", "uav.BATT_FS_LOW_ACT=2", "uav.BATT_CRT_MAH=1500", "uav.BATT_FS_CRT_ACT=1"]);
    h.takeoff(3.0);
    h.run_s(6.0);
    assert!(!h.said("Battery"), "takeoff alone leaves enough: {:?}", h.texts);
    let from = h.msgs.len();
    h.set_param(UAV, "SIM_BATT_DRAIN", 3.0);
    let start = h.pos(UAV);
    h.goto(UAV, start + Vector3::new(8.0, 0.0, 0.0));
    let mut modes = Vec::new();
    for _ in 0..200 {
        h.run_s(0.1);
        let m = h.sim.autopilots[UAV].mode;
        if modes.last() != Some(&m) {
            modes.push(m);
        }
    }
    assert!(h.said("Battery 1 is low ") && h.said("Battery 1 is critical "), "{:?}", h.texts);
    assert_eq!((count(&h, "Battery 1 is low"), count(&h, "Battery 1 is critical"), count(&h, "Battery Failsafe")), (1, 1, 2), "{:?}", h.texts);
    assert_eq!(modes, vec![4, RTL, LAND], "GUIDED, then RTL at low, then LAND at critical");
    let b = h.sent(UAV, from, battery);
    assert!(b.windows(2).all(|w| w[1].battery_remaining <= w[0].battery_remaining && w[1].voltages[0] <= w[0].voltages[0]));
    for m in b.iter().filter(|m| (1..100).contains(&m.battery_remaining)) {
        let used = 1.0 - m.battery_remaining as f64 / 100.0;
        assert!((m.current_consumed as f64 - used * 5000.0).abs() <= 26.0, "{} mAh for {used}", m.current_consumed);
    }
    let last = b.last().expect("BATTERY_STATUS");
    assert!(last.current_consumed > 3500 && last.voltages[0] < 11_000, "{last:?}");
    assert_eq!(last.charge_state, MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_CRITICAL);
    let energy = h.sim.world.vehicles[UAV].energy;
    assert!(energy < 300.0, "the battery emptied faster than the energy model: {energy}");
    let given = last.energy_consumed as f64;
    assert!(given > 300.0 && (given / 300.0 * 5000.0 - last.current_consumed as f64).abs() < 20.0, "energy_consumed is what the battery gave: {given}");
    let before = b.first().expect("BATTERY_STATUS").energy_consumed as f64;
    assert!(given - before > 2.5 * (energy - before).max(1.0), "three times the energy model's: {before} -> {given}, energy {energy}");
    let s = h.sent(UAV, from, sys_status).pop().expect("SYS_STATUS");
    assert_eq!(s.battery_remaining, last.battery_remaining);
    assert_eq!(h.sent(UAV, from, heartbeat).pop().map(|hb| hb.system_status), Some(MavState::MAV_STATE_CRITICAL));
}

#[test]
fn a_rover_holds_on_its_low_battery_and_no_action_only_warns() {
    let mut h = Harness::booted(yard(&["ugv.battery_energy=10", "uav.battery_energy=30"]), streaming());
    params(&mut h, &["BATT_LOW_MAH=2500", "ugv.BATT_FS_LOW_ACT=2"]);
    h.guided_arm(UGV);
    h.goto(UGV, h.pos(UGV) + Vector3::new(8.0, 0.0, 0.0));
    h.run_s(12.0);
    assert_eq!(count(&h, "Battery 1 is low"), 1, "{:?}", h.texts);
    assert_eq!(h.sim.autopilots[UGV].mode, HOLD);
    assert!(speed(&h, UGV) < 0.05 && h.pos(UGV).x < 10.0, "held short of the target: {:?}", h.pos(UGV));
    // The UAV's failsafe is the default, none: the text, no mode change.
    h.takeoff(2.0);
    h.run_s(6.0);
    assert!(count(&h, "Battery 1 is low") == 2 && h.said("Battery Failsafe"), "{:?}", h.texts);
    assert_eq!(h.sim.autopilots[UAV].mode, GUIDED_COPTER as u32);
}

/// GPS lost for 10 s: GPS_RAW_INT repeats its fix 4 s, then NO_GPS; the estimate
/// holds until "stopped aiding" (7 s), the EKF failsafe lands 1 s later; the GPS
/// returns, the positions with it, the mode stays LAND.
#[test]
fn a_lost_gps_ends_in_the_ekf_failsafe_and_the_mode_stays_when_it_returns() {
    let mut h = Harness::booted(Scenario::builtin(), streaming());
    h.takeoff(3.0);
    h.run_s(6.0);
    let from = h.msgs.len();
    h.set_param(UAV, "SIM_GPS1_ENABLE", 0.0);
    h.goto(UAV, h.pos(UAV) + Vector3::new(0.0, 3.0, 0.0));
    h.run_s(3.8);
    let gps = h.sent(UAV, from, gps_raw);
    assert!(gps.iter().all(|g| g.fix_type == GpsFixType::GPS_FIX_TYPE_3D_FIX && g.lat == gps[0].lat), "the last fix, repeated");
    let s = h.sent(UAV, from, sys_status).pop().expect("SYS_STATUS");
    assert!(!s.onboard_control_sensors_health.contains(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS));
    let moving = h.sent(UAV, from, local);
    assert!(moving.last().unwrap()[0] - moving[0][0] > 1.0, "the estimate follows the vehicle north: {moving:?}");
    let later = h.msgs.len();
    h.run_s(3.0);
    let g = h.sent(UAV, later + 20, gps_raw).pop().expect("GPS_RAW_INT");
    assert_eq!((g.fix_type, g.satellites_visible), (GpsFixType::GPS_FIX_TYPE_NO_GPS, 0));
    assert!(!h.said("stopped aiding"), "not before 7 s");
    h.run_s(0.5);
    assert!(h.said("EKF3 IMU0 stopped aiding"), "{:?}", h.texts);
    assert!(!h.said("EKF variance") && h.sim.autopilots[UAV].mode == GUIDED_COPTER as u32, "the failsafe waits 1 s");
    let frozen = h.msgs.len();
    h.run_s(1.2);
    assert!(h.said("EKF variance") && h.said("EKF Failsafe: changed to LAND Mode"), "{:?}", h.texts);
    assert_eq!(h.sim.autopilots[UAV].mode, LAND);
    let held = h.sent(UAV, frozen, local);
    assert!(held.iter().all(|p| p[0] == held[0][0] && p[1] == held[0][1]), "the position is held: {held:?}");
    assert_eq!(h.command(UAV, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, GUIDED_COPTER, 0., 0., 0., 0., 0.]), MavResult::MAV_RESULT_FAILED as u8);
    assert!(h.said("Mode change to GUIDED failed: requires position"), "{:?}", h.texts);
    assert_eq!(h.sent(UAV, frozen, heartbeat).pop().map(|hb| hb.system_status), Some(MavState::MAV_STATE_CRITICAL));
    // The GPS returns: positions come back, the failsafe clears after 1 s, LAND stays.
    h.run_s(1.5);
    let using = count(&h, "EKF3 IMU0 is using GPS");
    h.set_param(UAV, "SIM_GPS1_ENABLE", 1.0);
    let back = h.msgs.len();
    h.run_s(1.5);
    assert!(h.said("EKF Failsafe Cleared") && count(&h, "EKF3 IMU0 is using GPS") == using + 1, "{:?}", h.texts);
    let p = h.sent(UAV, back, local).pop().unwrap();
    let truth = h.local(UAV).world_to_ned_f32(h.pos(UAV));
    assert!((p[0] - truth[0]).abs() < 0.05 && (p[1] - truth[1]).abs() < 0.05, "{p:?} vs {truth:?}");
    assert_eq!(h.sent(UAV, back, gps_raw).pop().map(|g| g.fix_type), Some(GpsFixType::GPS_FIX_TYPE_3D_FIX));
    assert_eq!(h.sim.autopilots[UAV].mode, LAND, "the failsafe's mode stays until the GCS changes it");
}

#[test]
fn a_short_gps_loss_is_flown_through_and_a_rover_holds_on_a_long_one() {
    let mut h = Harness::booted(Scenario::builtin(), streaming());
    h.takeoff(3.0);
    h.guided_arm(UGV);
    h.run_s(6.0);
    h.set_param(UAV, "SIM_GPS1_ENABLE", 0.0);
    h.run_s(5.0);
    h.set_param(UAV, "SIM_GPS1_ENABLE", 1.0);
    h.run_s(4.0);
    assert!(!h.said("stopped aiding") && !h.said("EKF variance"), "{:?}", h.texts);
    assert_eq!(h.sim.autopilots[UAV].mode, GUIDED_COPTER as u32);
    h.goto(UGV, h.pos(UGV) + Vector3::new(9.0, 0.0, 0.0));
    h.set_param(UGV, "SIM_GPS1_ENABLE", 0.0);
    h.run_s(8.5);
    assert!(h.said("EKF failsafe"), "{:?}", h.texts);
    assert_eq!(h.sim.autopilots[UGV].mode, HOLD);
    h.run_s(1.5);
    assert!(speed(&h, UGV) < 0.05, "held: {}", speed(&h, UGV));
}

/// The link drops for 8 s: nothing in or out. The rover's velocity target lapses
/// after GUID_TIMEOUT; with FS_GCS_ENABLE the GCS failsafe holds it (Rover) or
/// returns it (Copter).
#[test]
fn a_dropped_link_lets_targets_lapse_and_sets_off_the_gcs_failsafe_when_enabled() {
    let mut h = Harness::booted(Scenario::builtin(), streaming());
    params(&mut h, &["FS_GCS_ENABLE=1"]);
    h.takeoff(3.0);
    h.guided_arm(UGV);
    run_with_heartbeats(&mut h, 6.0);
    h.target(UGV, 3527, Vector3::zeros(), Vector3::new(0.5, 0.0, 0.0));
    run_with_heartbeats(&mut h, 1.0);
    assert!(speed(&h, UGV) > 0.4);
    let t0 = h.sim.now_us() as f64 * 1e-6;
    h.set_param(UGV, "SIM_LINK_DROP", 8.0);
    h.set_param(UAV, "SIM_LINK_DROP", 8.0);
    assert!(!h.sim.link_up(UGV) && !h.sim.link_up(UAV));
    let from = (h.msgs.len(), h.texts.len());
    assert_eq!(h.try_command(UGV, MavCmd::MAV_CMD_REQUEST_MESSAGE, [1.0, 0., 0., 0., 0., 0., 0.]), None, "no answer");
    run_with_heartbeats(&mut h, 7.0);
    assert_eq!(h.msgs.len(), from.0, "nothing came out");
    assert!(speed(&h, UGV) < 0.05, "the velocity target lapsed");
    assert_eq!(h.sim.autopilots[UGV].mode, HOLD, "Rover: FS_GCS_TIMEOUT + FS_TIMEOUT, then FS_ACTION Hold");
    assert_eq!(h.sim.autopilots[UAV].mode, RTL, "Copter: FS_GCS_ENABLE 1, RTL");
    run_with_heartbeats(&mut h, 1.0);
    assert!(h.sim.link_up(UGV) && h.sim.link_up(UAV));
    run_with_heartbeats(&mut h, 1.0);
    assert!(count(&h, "GCS Failsafe Cleared") == 2, "{:?}", h.texts_from(from.1));
    assert_eq!(h.sim.autopilots[UGV].mode, HOLD, "the failsafe's mode stays");
    assert_eq!(h.sim.autopilots[UGV].params().value("SIM_LINK_DROP"), Some(0.0), "back to 0 when the link is back");
    let links: Vec<_> = rounded(&h.sim.summary().faults).into_iter().filter(|f| f.kind == "link").collect();
    let end = ((t0 + 8.0) * 100.0).round() / 100.0;
    assert_eq!(links.iter().map(|f| (f.vehicle.as_str(), f.end_s, f.value)).collect::<Vec<_>>(), vec![("ugv", Some(end), Some(8.0)), ("uav", Some(end), Some(8.0))]);
}

#[test]
fn a_fault_schedule_applies_in_simulated_time_and_is_summarised() {
    let mut h = Harness::booted(Scenario::builtin(), streaming());
    let specs: Vec<FaultSpec> = ["grip:uav@3", "gps:uav@4+2", "drive:ugv@5+1=0.25", "battery:ugv@2=2", "link:ugv@6+1.5"].iter().map(|s| s.parse().unwrap()).collect();
    h.sim.set_faults(FaultSchedule::new(&specs, &h.sim.world.scenario).unwrap());
    h.run_s(4.5);
    assert!(h.sim.autopilots[UAV].fault_active(sitl::faults::FaultKind::Grip));
    assert_eq!(h.sim.autopilots[UAV].params().value("SIM_GPS1_ENABLE"), Some(0.0));
    h.run_s(5.0);
    let faults = rounded(&h.sim.summary().faults);
    assert_eq!(
        faults,
        vec![
            record("battery", "ugv", 2.0, None, Some(2.0)),
            record("grip", "uav", 3.0, None, None),
            record("gps", "uav", 4.0, Some(6.0), None),
            record("drive", "ugv", 5.0, Some(6.0), Some(0.25)),
            record("link", "ugv", 6.0, Some(7.5), Some(1.5)),
        ]
    );
    let json = serde_json::to_value(h.sim.summary()).unwrap();
    assert_eq!(json["faults"][1]["end_s"], serde_json::Value::Null);
    assert_eq!(json["faults"][0]["kind"], "battery");
}

#[test]
fn unknown_params_and_faults_for_the_wrong_vehicle_are_refused() {
    let mut h = Harness::new();
    for (bad, says) in [("NO_SUCH=1", "no vehicle has"), ("ugv.SIM_GRIP_FAIL=1", "`ugv` has"), ("boat.X=1", "no vehicle `boat`")] {
        let e = h.sim.apply_params(&[bad.parse().unwrap()]).unwrap_err().to_string();
        assert!(e.starts_with(&format!("--param {bad}:")) && e.contains(says), "{e}");
    }
    params(&mut h, &["SIM_GRIP_FAIL=1"]);
    assert!(h.sim.autopilots[UAV].fault_active(sitl::faults::FaultKind::Grip), "applied where it exists");
    let e = FaultSchedule::new(&["grip:ugv@1".parse().unwrap()], &h.sim.world.scenario).unwrap_err().to_string();
    assert!(e.contains("a grip fault is for a multicopter"), "{e}");
}

/// The companions' maps leave a hidden obstacle out; the SITL's world has it.
#[test]
fn a_hidden_obstacle_is_still_there_to_crash_into() {
    let scenario = yard(&["obstacle.crates_a.hidden=true"]);
    assert!(scenario.known_map().obstacles.iter().all(|o| o.name != "crates_a"));
    let mut h = Harness::booted(scenario, SimOptions::default());
    h.takeoff(2.0);
    h.run_s(4.0);
    h.goto(UAV, Vector3::new(7.0, 10.0, 2.0));
    h.run_s(15.0);
    assert!(h.said("Crash: hit crates_a"), "{:?}", h.texts);
}
