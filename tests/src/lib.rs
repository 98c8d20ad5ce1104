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

pub mod coordination;
pub mod companion_support;

/// Running the SITL binary and its Python clients.
pub mod sitl;
