//! Helpers for the end-to-end tests: where the built binaries and the Python venv are.

use std::path::PathBuf;

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ sits in the workspace").to_path_buf()
}

/// A binary of the workspace, built by the test command before the tests run
/// (`cargo build --workspace --bins` in the same profile).
pub fn binary(name: &str) -> PathBuf {
    // The test executable lives in target/<profile>/deps; the binaries in target/<profile>.
    let exe = std::env::current_exe().expect("the test knows its own path");
    let profile_dir = exe.parent().and_then(|d| d.parent()).expect("target/<profile>/deps/<test>");
    let path = profile_dir.join(name);
    assert!(path.exists(), "{} is missing: build the binaries first (scripts/test does)", path.display());
    path
}

/// The venv's Python, with pymavlink and MAVProxy (made by scripts/test).
pub fn python() -> PathBuf {
    let p = workspace_root().join(".venv/bin/python");
    assert!(p.exists(), "{} is missing: scripts/test creates the venv", p.display());
    p
}

/// Asserts that the final schedule in a vehicle's mission report (`companion run
/// --report`) is the one `companion plan` computed (`planned`, its `final[vehicle]`):
/// the same methods in the same order, at the same times up to what the vehicle's
/// real state changes (its estimates come from where it actually stands).
pub fn assert_same_schedule(report: &serde_json::Value, planned: &serde_json::Value) {
    let vehicle = &report["vehicle"];
    let (got, want) = (report["final"].as_array().expect("report has a final schedule"), planned.as_array().expect("plan has one"));
    let labels = |v: &[serde_json::Value]| v.iter().map(|e| e["label"].as_str().unwrap_or_default().to_owned()).collect::<Vec<_>>();
    assert_eq!(labels(got), labels(want), "{vehicle}: final schedule differs from companion plan's");
    for (g, w) in got.iter().zip(want) {
        for key in ["start", "end"] {
            let (a, b) = (g[key].as_f64().unwrap_or(f64::NAN), w[key].as_f64().unwrap_or(f64::NAN));
            assert!((a - b).abs() <= 0.5 + 0.02 * b, "{vehicle}: {} {key} at {a:.2} s, companion plan says {b:.2} s", g["label"]);
        }
    }
}

/// Headless Chromium for the demo's pages.
pub mod browser;
pub mod coordination;
/// Coordination among many agents: fleet trees, a lossy UDP mesh, MAVProxy routers.
pub mod fleet;
pub mod companion_support;

/// Running the SITL binary and its Python clients.
pub mod sitl;
