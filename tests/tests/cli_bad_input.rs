//! Bad input to every subcommand of `companion` and to `sitl`: one clear line on
//! stderr, exit code 2, nothing on stdout, and nothing half-written in the
//! demo's output folder.

use std::path::{Path, PathBuf};
use std::process::Command;

use mission_tests::{binary, workspace_root};

fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cli-bad-input-{test}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A scenario file whose TOML breaks on line 3.
fn bad_toml(dir: &Path) -> PathBuf {
    let p = dir.join("bad.toml");
    std::fs::write(&p, "name = \"broken\"\n\n[bounds\nmin = [0, 0, 0]\n").unwrap();
    p
}

/// The reference yard with the valve's corner walled in, floor to sky.
fn caged_valve(dir: &Path) -> PathBuf {
    let yard = std::fs::read_to_string(mission_tests::workspace_root().join("world/scenarios/valve_yard.toml")).unwrap();
    let cage = r#"
[[obstacle]]
name = "cage_west"
shape = "box"
min = [25.6, 0.5, 0.0]
max = [25.8, 5.5, 10.0]

[[obstacle]]
name = "cage_south"
shape = "box"
min = [25.6, 0.3, 0.0]
max = [30.0, 0.5, 10.0]

[[obstacle]]
name = "cage_north"
shape = "box"
min = [25.6, 5.5, 0.0]
max = [30.0, 5.7, 10.0]
"#;
    let p = dir.join("caged.toml");
    std::fs::write(&p, format!("{yard}{cage}")).unwrap();
    p
}

/// Runs `bin args` and checks the bad-input contract; returns the error line.
fn refuses(bin: &str, args: &[&str], mentions: &str) -> String {
    let out = Command::new(binary(bin)).args(args).env_remove("RUST_LOG").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).trim().to_string();
    let what = format!("{bin} {}", args.join(" "));
    assert_eq!(out.status.code(), Some(2), "{what}: exit {:?}, stderr {stderr}", out.status.code());
    assert!(out.stdout.is_empty(), "{what}: printed {}", String::from_utf8_lossy(&out.stdout));
    assert_eq!(stderr.lines().count(), 1, "{what}: not one line:\n{stderr}");
    assert!(stderr.starts_with("error: ") || stderr.starts_with("sitl: "), "{what}: {stderr}");
    assert!(stderr.contains(mentions), "{what}: {stderr:?} does not mention {mentions:?}");
    stderr
}

#[test]
fn every_subcommand_refuses_a_missing_file_bad_toml_and_an_unknown_key_in_one_line() {
    let dir = scratch("files");
    let bad = bad_toml(&dir);
    let bad = bad.to_str().unwrap();
    let missing = dir.join("no-such.toml");
    let missing = missing.to_str().unwrap();
    let out_dir = dir.join("demo-out");
    let out = out_dir.to_str().unwrap();
    let run_like: [(&str, &[&str]); 6] = [
        ("plan", &[]),
        ("path", &["--vehicle", "uav"]),
        ("demo", &["--out", out]),
        ("run", &["--vehicle", "uav", "--connect-timeout", "1"]),
        ("fly", &["--vehicle", "uav", "--to", "3,5,2"]),
        ("plan", &["--format", "json"]),
    ];
    for (sub, extra) in run_like {
        let with = |more: &[&str]| -> Vec<String> { std::iter::once(sub).chain(extra.iter().copied()).chain(more.iter().copied()).map(String::from).collect() };
        let args = with(&["--scenario", missing]);
        refuses("companion", &args.iter().map(String::as_str).collect::<Vec<_>>(), "no-such.toml");
        let args = with(&["--scenario", bad]);
        // The file, line and column of the break.
        refuses("companion", &args.iter().map(String::as_str).collect::<Vec<_>>(), "bad.toml:3:");
        let args = with(&["--set", "uav.wingspan=3"]);
        refuses("companion", &args.iter().map(String::as_str).collect::<Vec<_>>(), "wingspan");
    }
    refuses("companion", &["schedule", missing], "no-such.toml");
    refuses("companion", &["schedule", bad], "bad.toml:3:");
    refuses("companion", &["run", "--vehicle", "nobody"], "nobody");
    // A goal the mission does not have: the paper's is `valve`, a fleet's `valves`.
    let fleet_yard = workspace_root().join("world/scenarios/fleet_yard.toml");
    let fleet_yard = fleet_yard.to_str().unwrap();
    refuses("companion", &["run", "--vehicle", "uav1", "--scenario", fleet_yard, "--goal", "valve"], "`valves`");
    refuses("companion", &["run", "--vehicle", "uav", "--goal", "valves"], "`valve`");
    refuses("sitl", &["--scenario", missing], "no-such.toml");
    refuses("sitl", &["--scenario", bad], "bad.toml:3:");
    refuses("sitl", &["--set", "ugv.wingspan=3"], "wingspan");
    assert!(!out_dir.exists(), "the demo wrote into its output folder on bad input");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_unreachable_valve_is_refused_with_each_methods_reason_and_nothing_written() {
    let dir = scratch("caged");
    let caged = caged_valve(&dir);
    let caged = caged.to_str().unwrap();
    let line = refuses("companion", &["plan", "--scenario", caged], "the valve cannot be reached");
    assert!(line.contains("uav_fly_to_valve:") && line.contains("cage_west"), "{line}");
    let out_dir = dir.join("demo-out");
    refuses("companion", &["demo", "--scenario", caged, "--out", out_dir.to_str().unwrap()], "the valve cannot be reached");
    assert!(!out_dir.exists(), "the demo wrote into its output folder");
    let _ = std::fs::remove_dir_all(&dir);
}
