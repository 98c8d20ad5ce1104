//! A fleet end to end: `companion demo` on the shipped fleet yard (2 UAVs, 2 UGVs,
//! 3 valves) starts the real SITL and four `companion run` processes, each with
//! its own agent on the generated mission; they coordinate over loopback UDP and
//! carry out the plan. Checked from the files the demo writes, against `companion
//! plan` for the same scenario; and again with a UGV failing mid-mission.

use std::path::Path;
use std::process::Command;

use companion::mission::replay::colour_of;
use mission_tests::browser::{assert_no_errors, dump_dom, tag, temp_dir};
use mission_tests::{assert_same_schedule, binary, python, workspace_root};
use nalgebra::Vector3;
use world::{RobotKind, Scenario, VehicleKind, World};

/// As the paper's mission test (`mission_demo.rs`): how far the measured energy may
/// stray from the planned.
const ENERGY_TOLERANCE: f64 = 0.07;
/// How close a flown body may come to an obstacle (as `mission_demo.rs`).
const FLOWN_CLEARANCE_M: f64 = 0.15;

type FlownTrack = Vec<(f64, Vector3<f64>)>;

fn scenario_path() -> std::path::PathBuf {
    workspace_root().join("world/scenarios/fleet_yard.toml")
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

/// Each vehicle's flown track (vehicle time, the point it stands on), from its report.
fn tracks(out: &Path, scenario: &Scenario) -> Vec<FlownTrack> {
    let track = |vehicle: &str| -> FlownTrack {
        let report = read_json(&out.join(format!("{vehicle}.json")));
        let samples = report["track"]["samples"].as_array().expect("a flown track").iter();
        samples.map(|s| (s[0].as_f64().unwrap(), Vector3::from_iterator((0..3).map(|i| s[1][i].as_f64().unwrap())))).collect()
    };
    scenario.vehicles.iter().map(|v| track(&v.name)).collect()
}

/// Where a track was at vehicle time `t` (its nearest sample).
fn at(track: &[(f64, Vector3<f64>)], t: f64) -> Option<Vector3<f64>> {
    track.iter().min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs())).map(|s| s.1)
}

/// No body comes near an obstacle, and no two vehicles touch except a UAV standing on a
/// UGV's deck (a ride) or one carrying a UGV below it (a lift): the vehicles' paths are
/// planned among the obstacles only, so this is the plan's own doing.
fn check_bodies(scenario: &Scenario, tracks: &[FlownTrack]) {
    let world = World::new(scenario);
    let check = |kind: RobotKind, p: Vector3<f64>, t: f64, who: &str| {
        let (d, name) = world.clearance(world.robot(kind).unwrap(), p).unwrap();
        assert!(d >= FLOWN_CLEARANCE_M, "at {t} s {who} ({}) at {p:?} came {d:.3} m from {name}", kind.name());
    };
    let v = &scenario.vehicles;
    for (i, track) in tracks.iter().enumerate() {
        assert!(track.len() > 50, "{}'s track has {} samples", v[i].name, track.len());
        for &(t, p) in track {
            let others: Vec<(usize, Vector3<f64>)> = (0..v.len()).filter(|&j| j != i).filter_map(|j| at(&tracks[j], t).map(|q| (j, q))).collect();
            match v[i].kind {
                VehicleKind::Multicopter => {
                    let carrying = others.iter().any(|&(j, q)| v[j].kind == VehicleKind::Ugv && q.z > 0.05 && (q.xy() - p.xy()).norm() < 1.0);
                    // The reported position is the point the UAV stands on, one radius below its centre.
                    check(if carrying { RobotKind::UavCarryingUgv } else { RobotKind::Uav }, p + Vector3::z() * v[i].radius, t, &v[i].name);
                    for &(j, q) in &others {
                        let apart = (q.xy() - p.xy()).norm() - v[i].radius - v[j].radius;
                        let touches = match v[j].kind {
                            VehicleKind::Multicopter => ((q - p).norm() < v[i].radius + v[j].radius) && j > i,
                            // Beside a UGV and lower than its deck: in its body.
                            VehicleKind::Ugv => apart < 0.0 && p.z < q.z + v[j].deck_height_m - 0.05,
                        };
                        assert!(!touches, "at {t} s {} at {p:?} touched {} at {q:?}", v[i].name, v[j].name);
                    }
                }
                VehicleKind::Ugv => {
                    if p.z > 0.05 {
                        continue; // carried
                    }
                    let ridden = others.iter().any(|&(j, q)| v[j].kind == VehicleKind::Multicopter && (q.xy() - p.xy()).norm() < 0.3 && (q.z - v[i].deck_height_m).abs() < 0.1);
                    check(if ridden { RobotKind::UgvWithRider } else { RobotKind::Ugv }, p, t, &v[i].name);
                    for &(j, q) in others.iter().filter(|(j, _)| *j > i && v[*j].kind == VehicleKind::Ugv) {
                        assert!((q.xy() - p.xy()).norm() >= v[i].radius + v[j].radius, "at {t} s {} at {p:?} touched {} at {q:?}", v[i].name, v[j].name);
                    }
                }
            }
        }
    }
}

/// Runs `companion demo` on the fleet yard with `extra` arguments on its own ports; fails
/// unless it succeeds (every valve turned, no collision). Returns its folder and what it printed.
fn run_demo(name: &str, extra: &[&str], base_port: u16, coord_port: u16) -> (std::path::PathBuf, String) {
    let out = temp_dir(&format!("fleet-demo-{name}"));
    let demo = Command::new(binary("companion"))
        .arg("demo")
        .arg("--scenario")
        .arg(scenario_path())
        .args(["--speedup", "10", "--timeout", "240", "--base-port", &base_port.to_string(), "--coord-port", &coord_port.to_string(), "--sitl"])
        .arg(binary("sitl"))
        .arg("--out")
        .arg(&out)
        .args(extra)
        .output()
        .expect("companion demo runs");
    let printed = String::from_utf8_lossy(&demo.stdout).to_string();
    assert!(demo.status.success(), "demo failed ({}); its files are in {}:\n{printed}\n{}", demo.status, out.display(), String::from_utf8_lossy(&demo.stderr));
    (out, printed)
}

#[test]
fn two_pairs_turn_three_valves_through_separate_companions() {
    let scenario = Scenario::load(&scenario_path()).unwrap();
    let plan = Command::new(binary("companion")).arg("plan").arg("--scenario").arg(scenario_path()).args(["--format", "json"]).output().unwrap();
    assert!(plan.status.success(), "{}", String::from_utf8_lossy(&plan.stderr));
    let plan: serde_json::Value = serde_json::from_slice(&plan.stdout).unwrap();
    assert_eq!(plan["proven"], true, "{plan}");

    let (out, printed) = run_demo("plan", &[], 32760, 32600);
    // Each vehicle's progress was shown as it went.
    for v in &scenario.vehicles {
        assert!(printed.contains(&format!("{}: ", v.name)), "no progress for {}:\n{printed}", v.name);
    }

    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["alternative"], plan["agreed"]["alternative"], "the companions agreed on another plan than companion plan: {summary}");
    assert_eq!(summary["valve_turned"], true, "{summary}");
    assert_eq!(summary["collisions"], 0, "{summary}");
    let valves = summary["valves"].as_array().expect("per-valve results");
    assert_eq!(valves.len(), 3, "{summary}");
    for v in valves {
        let planned = plan["valves"].as_array().unwrap().iter().find(|p| p["valve"] == v["name"]).expect("a planned valve");
        assert_eq!(v["turned"], true, "{v}");
        assert_eq!(v["angle_deg"], 90.0, "{v}");
        // Turned by the UAV the plan gave it to.
        assert_eq!(v["turned_by"], planned["vehicles"][0], "{v} / {planned}");
    }
    // Every vehicle has a job in this yard, and each one's energy is reported.
    let (planned, measured) = (summary["planned_energy"].as_object().unwrap(), summary["measured_energy"].as_object().unwrap());
    for v in &scenario.vehicles {
        assert!(planned[&v.name].as_f64().unwrap() > 5.0 && measured[&v.name].as_f64().unwrap() > 5.0, "{}: {summary}", v.name);
        let from_plan = plan["vehicles"][&v.name]["energy"].as_f64().unwrap();
        assert!((planned[&v.name].as_f64().unwrap() - from_plan).abs() < 1e-6, "{}'s planned energy differs from companion plan's", v.name);
    }
    let planned_total = summary["planned_cost"].as_f64().unwrap();
    let measured_total: f64 = measured.values().map(|e| e.as_f64().unwrap()).sum();
    assert!((planned_total - plan["energy"].as_f64().unwrap()).abs() < 1e-6, "{summary}");
    assert!((measured_total - planned_total).abs() <= ENERGY_TOLERANCE * planned_total, "planned {planned_total}, measured {measured_total}");
    for v in &scenario.vehicles {
        assert_same_schedule(&read_json(&out.join(format!("{}.json", v.name))), &plan["agreed"]["final"][&v.name]);
        assert!(out.join(format!("{}.tlog", v.name)).metadata().unwrap().len() > 1000, "{}.tlog is (nearly) empty", v.name);
    }
    // The generated mission every companion ran is kept, and reads back.
    let mission = std::fs::read_to_string(out.join("mission.toml")).unwrap();
    taems::format::parse_toml("mission.toml", &mission).unwrap();

    check_bodies(&scenario, &tracks(&out, &scenario));
    check_pictures(&out, &scenario);
    let _ = std::fs::remove_dir_all(&out);
}

/// The plots name every vehicle (one colour each, in a legend) and every valve, and the
/// replay page runs in Chromium with a marker and a legend entry for each vehicle.
fn check_pictures(out: &Path, scenario: &Scenario) {
    let names: Vec<&str> = scenario.vehicles.iter().map(|v| v.name.as_str()).collect();
    let flown: Vec<String> = names.iter().map(|n| format!("{n} flown")).collect();
    let checked = Command::new(python())
        .arg(workspace_root().join("tests/python/svg_check.py"))
        .arg(out.join("trajectories.svg"))
        .arg(format!("{},grip,turn,drive", names.join(",")))
        .arg(out.join("map.svg"))
        .arg(format!("pipeline,east,field,near,{}", flown.join(",")))
        .arg(out.join("schedule.svg"))
        .arg(names.join(","))
        .output()
        .unwrap();
    assert!(checked.status.success(), "{}{}", String::from_utf8_lossy(&checked.stdout), String::from_utf8_lossy(&checked.stderr));
    let dom = dump_dom(&out.join("replay.html"), "#t=60", out);
    assert_no_errors(&dom);
    // One marker, trail and legend entry per vehicle, each in its own colour.
    assert_eq!(dom.matches("class=\"marker\"").count(), names.len(), "markers");
    for (i, n) in names.iter().enumerate() {
        assert!(tag(&dom, &format!("marker-{n}")).is_some() && tag(&dom, &format!("trail-{n}")).is_some(), "no marker or trail for {n}");
        let entry = &dom[dom.find(&format!("id=\"legend-{n}\"")).unwrap_or_else(|| panic!("no legend entry for {n}"))..];
        let entry = &entry[..entry.find("</li>").unwrap_or(entry.len())];
        assert!(entry.contains(&format!("background:{}", colour_of(i))), "legend colour of {n}: {entry}");
    }
    let colours: std::collections::BTreeSet<String> = (0..names.len()).map(colour_of).collect();
    assert_eq!(colours.len(), names.len(), "two vehicles drawn alike");
}

/// ugv2's drive fails at 80 s, while it carries uav2 round the pipeline to `east`: the
/// four companions replan from where they stand, and uav1 and ugv1, free since `near`,
/// take `east`. Every valve is still turned, and nothing collides.
#[test]
fn a_ugv_failing_mid_mission_leaves_its_valve_to_the_other_pair() {
    let scenario = Scenario::load(&scenario_path()).unwrap();
    let (out, printed) = run_demo("fault", &["--fault", "drive:ugv2@80"], 32860, 32620);
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["alternative"]["east"], "east/ride-uav2-ugv2", "the first plan: {summary}");
    assert_eq!(summary["valve_turned"], true, "{summary}");
    assert_eq!(summary["collisions"], 0, "{summary}");
    let detected = summary["faults"]["detected"].as_array().unwrap();
    assert!(detected.iter().any(|f| f["vehicle"] == "ugv2" && f["fault"]["kind"] == "drive_failed"), "{summary}");
    assert!(!summary["replans"].as_array().unwrap().is_empty(), "{summary}");
    // East went to another UGV; the others kept their ways.
    let east = summary["final_alternative"]["east"].as_str().unwrap();
    assert!(!east.contains("ugv2"), "after the fault east still needs ugv2: {east}");
    assert_eq!(summary["final_alternative"]["near"], summary["alternative"]["near"]);
    assert_eq!(summary["final_alternative"]["field"], summary["alternative"]["field"]);
    for v in summary["valves"].as_array().unwrap() {
        assert_eq!(v["turned"], true, "{v}");
    }
    assert!(printed.contains("REPLAN"), "{printed}");
    check_bodies(&scenario, &tracks(&out, &scenario));
    let _ = std::fs::remove_dir_all(&out);
}
