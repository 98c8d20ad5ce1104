//! The workspace's house rules, checked on its sources: imports go one way (no
//! circle among the modules of any crate, by `scripts/module-graph`) and no
//! source file under a crate's `src/` is longer than 800 lines.

use std::path::{Path, PathBuf};
use std::process::Command;

use mission_tests::{python, workspace_root};

const CRATES: [&str; 5] = ["taems", "world", "sitl", "companion", "tests"];
const MAX_LINES: usize = 800;

#[test]
fn no_module_imports_another_that_imports_it_back() {
    let root = workspace_root();
    let out = Command::new(python())
        .arg(root.join("scripts/module-graph"))
        .args(CRATES.map(|c| format!("{c}/src")))
        .current_dir(&root)
        .output()
        .expect("python runs scripts/module-graph");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "module circles:\n{text}{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(text.lines().filter(|l| l.ends_with(", 0 circles")).count(), CRATES.len(), "{text}");
}

#[test]
fn no_source_file_is_over_800_lines() {
    let mut long = Vec::new();
    for c in CRATES {
        for file in rust_files(&workspace_root().join(c).join("src")) {
            let lines = std::fs::read_to_string(&file).expect("readable source").lines().count();
            if lines > MAX_LINES {
                long.push(format!("{} has {lines} lines", file.display()));
            }
        }
    }
    assert!(long.is_empty(), "over {MAX_LINES} lines: {long:?}");
}

fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for entry in std::fs::read_dir(&d).expect("readable folder").map_while(Result::ok) {
            let p = entry.path();
            if p.is_dir() {
                todo.push(p);
            } else if p.extension().is_some_and(|e| e == "rs") {
                out.push(p);
            }
        }
    }
    out
}
