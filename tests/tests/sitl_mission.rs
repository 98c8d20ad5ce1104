//! The mission's couplings and crashes (into a wall, between vehicles), over the wire, and the run summary.

use std::time::Duration;

use mission_tests::sitl::{Sitl, run_python, scratch_dir};

/// Runs `tests/python/<name>.py` against a fresh SITL on `port` and returns how the SITL
/// exited and the run summary it wrote.
fn run_with_summary(name: &str, port: u16, speedup: f64, timeout: Duration) -> (std::process::ExitStatus, serde_json::Value) {
    let summary = scratch_dir(name).join("summary.json");
    let mut sitl = Sitl::start(port, speedup, &["--summary", summary.to_str().unwrap()]);
    run_python(&format!("{name}.py"), &sitl, &[], timeout);
    let status = sitl.terminate(Duration::from_secs(10)).expect("sitl exits on SIGTERM");
    let s = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    (status, s)
}

#[test]
fn sitl_land_ride_perch_lift_release_grip_turn() {
    let (status, s) = run_with_summary("sitl_couplings", 16880, 5.0, Duration::from_secs(180));
    assert!(status.success(), "{status:?}");
    assert_eq!(s["valve_turned"], true);
    assert_eq!(s["valve_deg"], 90.0);
    assert_eq!(s["collisions"], 0);
    assert!(s["vehicles"]["uav"]["energy"].as_f64().unwrap() > 0.0);
    assert!(s["vehicles"]["ugv"]["distance_m"].as_f64().unwrap() > 10.0);
    assert_eq!(s["vehicles"]["uav"]["crashed"], false);
    assert!(s["sim_time_s"].as_f64().unwrap() > 30.0);
}

#[test]
fn sitl_flying_into_a_wall_crashes() {
    let (_, s) = run_with_summary("sitl_crash", 16920, 10.0, Duration::from_secs(90));
    assert_eq!(s["collisions"], 1);
    assert_eq!(s["vehicles"]["uav"]["crashed"], true);
}

#[test]
fn sitl_driving_into_the_parked_uav_crashes_both() {
    let (_, s) = run_with_summary("sitl_bump", 16940, 10.0, Duration::from_secs(90));
    assert_eq!(s["collisions"], 2, "{s}");
    assert_eq!(s["vehicles"]["uav"]["crashed"], true);
    assert_eq!(s["vehicles"]["ugv"]["crashed"], true);
    // The UGV stopped where it touched: its body's edge at the UAV's (3, 5.5), less than 0.9 m away.
    let y = s["vehicles"]["ugv"]["position"][1].as_f64().unwrap();
    assert!(y > 4.0 && y < 4.7, "the UGV stopped at y = {y}: {s}");
}

#[test]
fn sitl_mavproxy_console_takeoff_and_tlog() {
    let dir = scratch_dir("sitl_mavproxy");
    let sitl = Sitl::start(16960, 2.0, &[]);
    run_python("sitl_mavproxy.py", &sitl, &[dir.to_str().unwrap()], Duration::from_secs(180));
}
