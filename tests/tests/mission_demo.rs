//! The whole stack, for each of the paper's three outcomes: `companion demo`
//! starts the real SITL and one `companion run` per vehicle (separate processes,
//! MAVLink over loopback UDP); they coordinate and carry out the plan. Checked
//! from the files the demo writes, against `companion plan` for the same inputs.

use std::path::Path;
use std::process::Command;

use mission_tests::{assert_same_schedule, binary, python, workspace_root};
use nalgebra::Vector3;
use world::{RobotKind, Scenario, World};

/// How far the measured energy may stray from the planned cost: the flights
/// cut corners and wobble a little (about 2% in the three plans at `--speedup 10`).
const ENERGY_TOLERANCE: f64 = 0.07;

/// Runs the demo with `sets` on its own ports and checks what it wrote, the
/// trajectory plot naming `phases` (comma-separated).
fn demo_chooses_and_carries_out(sets: &[&str], expected: &str, phases: &str, base_port: u16, coord_port: u16) {
    let out = std::env::temp_dir().join(format!("mission-demo-{expected}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let set_args: Vec<&str> = sets.iter().flat_map(|s| ["--set", s]).collect();

    let plan = Command::new(binary("companion")).arg("plan").args(&set_args).args(["--format", "json"]).output().unwrap();
    assert!(plan.status.success(), "{}", String::from_utf8_lossy(&plan.stderr));
    let plan: serde_json::Value = serde_json::from_slice(&plan.stdout).unwrap();
    assert_eq!(plan["alternative"]["reach_valve"], expected, "companion plan chose otherwise");

    let status = Command::new(binary("companion"))
        .arg("demo")
        .args(&set_args)
        .args(["--speedup", "10", "--timeout", "150"])
        .args(["--base-port", &base_port.to_string(), "--coord-port", &coord_port.to_string(), "--sitl"])
        .arg(binary("sitl"))
        .arg("--out")
        .arg(&out)
        .status()
        .expect("companion demo runs");
    assert!(status.success(), "demo failed; its files are in {}", out.display());
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["alternative"], plan["alternative"], "the demo's agents agreed on another plan: {summary}");
    assert_eq!(summary["valve_turned"], true, "{summary}");
    assert_eq!(summary["collisions"], 0, "{summary}");
    let planned = summary["planned_cost"].as_f64().unwrap();
    let measured: f64 = summary["measured_energy"].as_object().unwrap().values().map(|v| v.as_f64().unwrap()).sum();
    assert!((measured - planned).abs() <= ENERGY_TOLERANCE * planned, "planned {planned}, measured {measured}");
    assert!(summary["mission_time_s"].as_f64().unwrap() > 0.0);
    for vehicle in ["uav", "ugv"] {
        let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join(format!("{vehicle}.json"))).unwrap()).unwrap();
        assert_same_schedule(&report, &plan["final"][vehicle]);
    }
    check_flown_clearance(&out);
    check_svgs(&out, phases);
    for tlog in ["uav.tlog", "ugv.tlog"] {
        assert!(out.join(tlog).metadata().unwrap().len() > 1000, "{tlog} is (nearly) empty");
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// How close the flown bodies may come to an obstacle: the paths are planned
/// 0.2 m clearer than the bodies, and the path follower may use some of that
/// (about 0.25 m is kept; a follower cutting bends by 10 cm kept 0.09 m).
const FLOWN_CLEARANCE_M: f64 = 0.15;

/// Every sample of both flown tracks keeps its body [`FLOWN_CLEARANCE_M`]
/// from every obstacle, by the planners' collision model: the UAV alone or
/// with the UGV hanging below, the UGV alone or with the UAV on its deck.
fn check_flown_clearance(out: &Path) {
    let scenario = Scenario::builtin();
    let world = World::new(&scenario);
    let (uav_radius, deck_m) = (scenario.vehicles[0].radius, scenario.vehicles[1].deck_height_m);
    let track = |vehicle: &str| -> Vec<(f64, Vector3<f64>)> {
        let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join(format!("{vehicle}.json"))).unwrap()).unwrap();
        let samples = report["track"]["samples"].as_array().expect("a flown track").iter();
        samples.map(|s| (s[0].as_f64().unwrap(), Vector3::from_iterator((0..3).map(|i| s[1][i].as_f64().unwrap())))).collect()
    };
    let (uav, ugv) = (track("uav"), track("ugv"));
    assert!(uav.len() > 50 && ugv.len() > 50, "tracks of {} and {} samples", uav.len(), ugv.len());
    let nearest = |of: &[(f64, Vector3<f64>)], t: f64| of.iter().min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs())).map(|s| s.1);
    let check = |kind: RobotKind, p: Vector3<f64>, t: f64| {
        let (d, name) = world.clearance(world.robot(kind).unwrap(), p).unwrap();
        assert!(d >= FLOWN_CLEARANCE_M, "at {t} s the {} at {p:?} came {d:.3} m from {name}", kind.name());
    };
    for &(t, p) in &uav {
        let carrying = nearest(&ugv, t).is_some_and(|u| u.z > 0.05);
        // The reported position is the point the UAV stands on, one radius below its centre.
        check(if carrying { RobotKind::UavCarryingUgv } else { RobotKind::Uav }, p + Vector3::new(0.0, 0.0, uav_radius), t);
    }
    for &(t, p) in ugv.iter().filter(|(_, p)| p.z <= 0.05) {
        let ridden = nearest(&uav, t).is_some_and(|u| (u.xy() - p.xy()).norm() < 0.3 && (u.z - deck_m).abs() < 0.1);
        check(if ridden { RobotKind::UgvWithRider } else { RobotKind::Ugv }, p, t);
    }
}

/// Each plot parses as SVG (lxml) and carries the labels a reader looks for.
fn check_svgs(out: &Path, phases: &str) {
    let checked = Command::new(python())
        .arg(workspace_root().join("tests/python/svg_check.py"))
        .arg(out.join("trajectories.svg"))
        .arg(format!("uav,ugv,{phases}"))
        .arg(out.join("map.svg"))
        .arg("pipeline,valve,uav planned,uav flown")
        .arg(out.join("schedule.svg"))
        .arg("uav,ugv,Grip valve")
        .output()
        .unwrap();
    assert!(checked.status.success(), "{}{}", String::from_utf8_lossy(&checked.stdout), String::from_utf8_lossy(&checked.stderr));
}

#[test]
fn ride_all_the_way_with_the_reference_energies() {
    demo_chooses_and_carries_out(&[], "ride_all_the_way", "take-off,land on UGV,drive,grip,turn", 31760, 31600);
}

#[test]
fn ride_and_lift_when_carrying_is_cheap() {
    demo_chooses_and_carries_out(&["uav.energy_per_m_carrying=20"], "ride_and_lift", "take-off,land on UGV,drive,lift,grip,turn", 31860, 31620);
}

#[test]
fn fly_alone_when_flying_is_cheap() {
    demo_chooses_and_carries_out(&["uav.energy_per_m=1"], "fly_alone", "fly to valve,grip,turn", 31960, 31640);
}
