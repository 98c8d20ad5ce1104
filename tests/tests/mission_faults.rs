//! Faults mid-mission, through the whole stack: `companion demo` with the real SITL
//! injecting a fault (or a companion process killed), two separate companion processes
//! over loopback. For each fault, at two times of the default plan (ride all the way:
//! the UAV takes off at about 1 s, lands on the UGV by 10 s, the UGV drives until about
//! 167 s, then the grip and the turn), the valve is turned whenever an alternative remains;
//! otherwise the mission ends with a clear failure and every vehicle safe. Nothing collides.

use std::path::PathBuf;
use std::process::Command;

use mission_tests::{binary, workspace_root};
use serde_json::Value;

/// How a run must end.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Expect {
    /// The valve is turned, after at least one replan.
    TurnedAfterReplan,
    /// The valve is turned (a short fault may need no replan).
    Turned,
    /// No alternative is left: a clear failure naming why, every vehicle safe.
    CleanFailure,
}

/// The longest agreement of a replan, vehicle seconds (1 s or less at --speedup 10).
const MAX_AGREEMENT_S: f64 = 1.0;

/// Runs the demo with `args` on its own ports and returns the summary.
fn demo(name: &str, args: &[&str], ports: (u16, u16)) -> (Value, PathBuf) {
    let out = std::env::temp_dir().join(format!("mission-fault-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let output = Command::new(binary("companion"))
        .arg("demo")
        .args(args)
        .args(["--speedup", "10", "--timeout", "200"])
        .args(["--base-port", &ports.0.to_string(), "--coord-port", &ports.1.to_string(), "--sitl"])
        .arg(binary("sitl"))
        .arg("--out")
        .arg(&out)
        .output()
        .expect("companion demo runs");
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap_or_else(|e| panic!("{name}: no summary ({e}); demo said:\n{stdout}{}", String::from_utf8_lossy(&output.stderr)));
    let summary: Value = serde_json::from_str(&text).expect("summary.json parses");
    // The demo's exit code is its outcome.
    assert_eq!(output.status.success(), summary["valve_turned"] == true, "{name}: exit {:?} for {summary}", output.status);
    assert!(stdout.contains("FAULT") || args.is_empty(), "{name}: the demo printed no fault:\n{stdout}");
    (summary, out)
}

fn check(name: &str, args: &[&str], ports: (u16, u16), expect: Expect) -> Value {
    let (s, out) = demo(name, args, ports);
    assert_eq!(s["collisions"], 0, "{name}: {s}");
    let sitl: Value = serde_json::from_str(&std::fs::read_to_string(out.join("logs/sitl-summary.json")).expect("the SITL's summary")).expect("parses");
    for (v, state) in sitl["vehicles"].as_object().expect("vehicles") {
        assert_eq!(state["crashed"], false, "{name}: {v} crashed: {sitl}");
    }
    let replans = s["replans"].as_array().expect("replans");
    for r in replans {
        if let Some(t) = r["agreed_after_s"].as_f64() {
            assert!(t <= MAX_AGREEMENT_S, "{name}: a replan took {t} s to agree: {r}");
        }
    }
    match expect {
        Expect::TurnedAfterReplan | Expect::Turned => {
            assert_eq!(s["valve_turned"], true, "{name}: {s}");
            assert_eq!(s["outcome"], "valve turned");
            if expect == Expect::TurnedAfterReplan {
                assert!(replans.iter().any(|r| r["to"].is_object()), "{name}: no agreed replan: {s}");
                // The trajectory plot marks the replan.
                let svg = std::fs::read_to_string(out.join("trajectories.svg")).expect("trajectories.svg");
                assert!(svg.contains("replan 1"), "{name}: trajectories.svg does not mark the replan");
            }
        }
        Expect::CleanFailure => {
            assert_eq!(s["valve_turned"], false, "{name}: {s}");
            let outcome = s["outcome"].as_str().unwrap_or_default();
            assert!(outcome.starts_with("valve not turned: ") && outcome.contains("no alternative"), "{name}: unclear outcome {outcome:?}");
            check_safe(name, &sitl);
        }
    }
    let _ = std::fs::remove_dir_all(&out);
    s
}

/// Every vehicle at the end stands on something or holds still in the air.
fn check_safe(name: &str, sitl: &Value) {
    for (v, state) in sitl["vehicles"].as_object().expect("vehicles") {
        let speed = state["speed_m_s"].as_f64().unwrap_or(f64::NAN);
        assert!(speed < 0.3, "{name}: {v} still moves at {speed} m/s at the end: {state}");
    }
}

#[test]
fn the_ugv_drive_fails_before_the_ride_and_the_uav_flies_alone() {
    let s = check("drive-early", &["--fault", "drive:ugv@5"], (41760, 41600), Expect::TurnedAfterReplan);
    assert_eq!(s["final_alternative"]["reach_valve"], "fly_alone", "{s}");
}

#[test]
fn the_ugv_drive_fails_with_the_uav_on_its_deck_and_the_uav_flies_on_alone() {
    let s = check("drive-late", &["--fault", "drive:ugv@60"], (41860, 41620), Expect::TurnedAfterReplan);
    assert_eq!(s["final_alternative"]["reach_valve"], "fly_alone", "{s}");
}

#[test]
fn the_ugv_drive_fails_on_the_way_to_the_lift_and_the_uav_flies_alone() {
    // Carrying made cheap: the plan is ride and lift; the UAV rides from about 10 s.
    let args = ["--set", "uav.energy_per_m_carrying=20", "--fault", "drive:ugv@20"];
    let s = check("drive-lift", &args, (43260, 41900), Expect::TurnedAfterReplan);
    assert_eq!(s["alternative"]["reach_valve"], "ride_and_lift", "{s}");
    assert_eq!(s["final_alternative"]["reach_valve"], "fly_alone", "{s}");
}

#[test]
fn the_gripper_fails_and_the_mission_ends_clearly() {
    check("grip-early", &["--fault", "grip:uav@0"], (41960, 41640), Expect::CleanFailure);
}

#[test]
fn the_gripper_fails_late_and_the_mission_ends_clearly() {
    check("grip-late", &["--fault", "grip:uav@150"], (42060, 41660), Expect::CleanFailure);
}

#[test]
fn a_battery_draining_faster_makes_the_team_replan() {
    check("battery-early", &["--fault", "battery:uav@2=3"], (42160, 41680), Expect::TurnedAfterReplan);
}

#[test]
fn a_battery_draining_faster_on_the_deck_is_noticed_at_the_next_method() {
    check("battery-late", &["--fault", "battery:ugv@20=3"], (42260, 41700), Expect::TurnedAfterReplan);
}

#[test]
fn the_battery_failsafe_lands_the_uav_and_the_mission_ends_clearly() {
    let args = ["--fault", "battery:uav@3=60", "--param", "uav.BATT_LOW_MAH=4000", "--param", "uav.BATT_FS_LOW_ACT=1"];
    check("battery-failsafe", &args, (42360, 41720), Expect::CleanFailure);
}

#[test]
fn gps_lost_in_flight_lands_the_uav_which_goes_on_when_it_is_back() {
    // Whether a method was under way when the fix went (and so is planned again) depends
    // on the moment; the valve must be turned either way.
    check("gps-early", &["--fault", "gps:uav@3+15"], (42460, 41740), Expect::Turned);
}

#[test]
fn gps_lost_on_the_deck_holds_the_uav_until_it_is_back() {
    check("gps-late", &["--fault", "gps:uav@100+15"], (42560, 41760), Expect::Turned);
}

#[test]
fn the_uav_autopilot_link_drops_on_the_way_to_the_valve_and_the_uav_rejoins() {
    check("link-uav", &["--fault", "link:uav@168+60"], (42660, 41780), Expect::TurnedAfterReplan);
}

#[test]
fn the_ugv_autopilot_link_drops_while_driving_and_the_ugv_rejoins() {
    check("link-ugv", &["--fault", "link:ugv@60+60"], (42760, 41800), Expect::TurnedAfterReplan);
}

#[test]
fn an_obstacle_across_the_ugv_way_out_is_found_and_the_team_replans() {
    // The scenario shipped for this (the same box as below would be, on the west side).
    let scenario = workspace_root().join("world/scenarios/valve_yard_fallen_crate.toml");
    check("obstacle-early", &["--scenario", &scenario.display().to_string()], (42860, 41820), Expect::TurnedAfterReplan);
}

#[test]
fn an_obstacle_across_the_ugv_way_back_is_found_and_the_team_replans() {
    let scenario = scenario_with_hidden_box("east", [16.0, 30.0, 0.0], [27.0, 32.0, 1.5]);
    check("obstacle-late", &["--scenario", &scenario.display().to_string()], (42960, 41840), Expect::TurnedAfterReplan);
}

#[test]
fn the_ugv_companion_killed_with_the_uav_on_its_deck_leaves_the_uav_to_finish_alone() {
    let s = check("kill-ugv", &["--kill-companion", "ugv@60"], (43060, 41860), Expect::TurnedAfterReplan);
    assert_eq!(s["final_alternative"]["reach_valve"], "fly_alone", "{s}");
    assert!(s["companions"]["ugv"].as_str().unwrap_or_default().contains("SIGKILL"), "{s}");
}

#[test]
fn the_uav_companion_killed_leaves_the_ugv_without_a_way_and_it_stops() {
    let (s, out) = demo("kill-uav", &["--kill-companion", "uav@60"], (43160, 41880));
    assert_eq!(s["valve_turned"], false, "{s}");
    assert_eq!(s["collisions"], 0, "{s}");
    let ugv: Value = serde_json::from_str(&std::fs::read_to_string(out.join("ugv.json")).expect("the UGV's report")).expect("parses");
    assert!(ugv["error"].as_str().unwrap_or_default().contains("no alternative"), "{ugv}");
    let _ = std::fs::remove_dir_all(&out);
}

/// The built-in yard with a box the companions do not know about (`hidden = true`),
/// written to a file of its own.
fn scenario_with_hidden_box(name: &str, min: [f64; 3], max: [f64; 3]) -> PathBuf {
    let base = std::fs::read_to_string(workspace_root().join("world/scenarios/valve_yard.toml")).expect("valve_yard.toml");
    let extra = format!(
        "\n[[obstacle]]\nname = \"fallen_crate_{name}\"\nshape = \"box\"\nmin = [{}, {}, {}]\nmax = [{}, {}, {}]\nhidden = true\n",
        min[0], min[1], min[2], max[0], max[1], max[2]
    );
    // Obstacles are a TOML array of tables: the new one goes after the last obstacle.
    let at = base.find("\n[valve]").expect("valve_yard.toml has a [valve]");
    let text = format!("{}{extra}{}", &base[..at], &base[at..]);
    let path = std::env::temp_dir().join(format!("valve_yard_hidden_{name}_{}.toml", std::process::id()));
    std::fs::write(&path, text).expect("write the scenario");
    path
}
