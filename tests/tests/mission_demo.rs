//! The whole stack: `companion demo` starts the real SITL and one `companion run`
//! per vehicle (separate processes, MAVLink over loopback UDP); they coordinate
//! and fly the plan. Checked from the files the demo writes.

use std::process::Command;

use mission_tests::binary;

#[test]
fn fly_alone_is_chosen_flown_and_turns_the_valve_when_flying_is_cheap() {
    let out = std::env::temp_dir().join(format!("mission-demo-fly-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let status = Command::new(binary("companion"))
        .args(["demo", "--set", "uav.energy_per_m=1", "--speedup", "10", "--timeout", "120"])
        .args(["--base-port", "31760", "--coord-port", "31600", "--sitl"])
        .arg(binary("sitl"))
        .arg("--out")
        .arg(&out)
        .status()
        .expect("companion demo runs");
    let logs = out.join("logs");
    assert!(status.success(), "demo failed; logs in {}", logs.display());
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["alternative"]["reach_valve"], "fly_alone", "{summary}");
    assert_eq!(summary["valve_turned"], true, "{summary}");
    assert_eq!(summary["collisions"], 0, "{summary}");
    let planned = summary["planned_cost"].as_f64().unwrap();
    let measured: f64 = summary["measured_energy"].as_object().unwrap().values().map(|v| v.as_f64().unwrap()).sum();
    assert!((measured - planned).abs() <= 0.15 * planned, "planned {planned}, measured {measured}");
    for svg in ["trajectories.svg", "map.svg", "schedule.svg"] {
        let text = std::fs::read_to_string(out.join(svg)).unwrap();
        assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"), "{svg} is not a whole SVG");
    }
    assert!(out.join("uav.tlog").metadata().unwrap().len() > 1000);
    let _ = std::fs::remove_dir_all(&out);
}
