//! The mission's couplings and crashes (into a wall, between vehicles), over the wire, and the run summary.

use std::time::Duration;

use mission_tests::sitl::{Sitl, run_python, scratch_dir};

#[test]
fn sitl_land_ride_perch_lift_release_grip_turn() {
    let dir = scratch_dir("sitl_couplings");
    let summary = dir.join("summary.json");
    let mut sitl = Sitl::start(16880, 5.0, &["--summary", summary.to_str().unwrap()]);
    run_python("sitl_couplings.py", &sitl, &[], Duration::from_secs(180));
    let status = sitl.terminate(Duration::from_secs(10)).expect("sitl exits on SIGTERM");
    assert!(status.success(), "{status:?}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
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
    let dir = scratch_dir("sitl_crash");
    let summary = dir.join("summary.json");
    let mut sitl = Sitl::start(16920, 10.0, &["--summary", summary.to_str().unwrap()]);
    run_python("sitl_crash.py", &sitl, &[], Duration::from_secs(90));
    sitl.terminate(Duration::from_secs(10)).expect("sitl exits on SIGTERM");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(s["collisions"], 1);
    assert_eq!(s["vehicles"]["uav"]["crashed"], true);
}

#[test]
fn sitl_driving_into_the_parked_uav_crashes_both() {
    let dir = scratch_dir("sitl_bump");
    let summary = dir.join("summary.json");
    let mut sitl = Sitl::start(16940, 10.0, &["--summary", summary.to_str().unwrap()]);
    run_python("sitl_bump.py", &sitl, &[], Duration::from_secs(90));
    sitl.terminate(Duration::from_secs(10)).expect("sitl exits on SIGTERM");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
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
