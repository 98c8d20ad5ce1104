//! Generates the coordination MAVLink dialect (mavlink/coordination.xml) with mavlink-bindgen.
//!
//! The dialect includes common.xml. The standard definitions are not kept in this repository:
//! they are taken from the mavlink crate this package depends on (so the generated common
//! messages are exactly the ones `mavlink::dialects::common` has), copied into OUT_DIR next
//! to our XML (bindgen resolves includes relative to the including file), and generated
//! there. The build also checks that none of our message ids is used by any definition
//! shipped with the mavlink crate (all.xml and everything it includes).
//!
//! Where the definitions come from, in order:
//! 1. the `COORDINATION_MAVLINK_DEFINITIONS` environment variable (a message_definitions/v1.0
//!    folder), for unusual setups (vendored sources, offline mirrors);
//! 2. the registry source of the mavlink version recorded in the workspace's Cargo.lock
//!    (under CARGO_HOME, default ~/.cargo);
//! 3. the mavlink package's manifest folder as reported by `cargo metadata --offline`.

use std::collections::{BTreeMap, BTreeSet};
use std::env;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

const DIALECT_XML: &str = "mavlink/coordination.xml";
const DEFINITIONS_ENV: &str = "COORDINATION_MAVLINK_DEFINITIONS";

fn main() -> ExitCode {
    println!("cargo:rerun-if-changed={DIALECT_XML}");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed={DEFINITIONS_ENV}");
    // The generated code has cfg(feature = ...) switches for features this crate lacks.
    println!("cargo::rustc-check-cfg=cfg(feature, values(\"serde\", \"arbitrary\", \"ts-rs\"))");
    match generate() {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: coordination dialect: {message}");
            ExitCode::FAILURE
        }
    }
}

fn generate() -> Result<(), String> {
    let manifest_dir = PathBuf::from(env::var("CARGO_MANIFEST_DIR").map_err(|e| e.to_string())?);
    let out_dir = PathBuf::from(env::var("OUT_DIR").map_err(|e| e.to_string())?);
    let standard_dir = standard_definitions_dir(&manifest_dir)?;

    let staging = out_dir.join("definitions");
    fs::create_dir_all(&staging).map_err(|e| format!("cannot create {}: {e}", staging.display()))?;
    let dialect_src = manifest_dir.join(DIALECT_XML);
    let dialect_text =
        fs::read_to_string(&dialect_src).map_err(|e| format!("cannot read {}: {e}", dialect_src.display()))?;
    copy_include_closure(&dialect_text, &standard_dir, &staging)?;
    let dialect_staged = staging.join("coordination.xml");
    fs::write(&dialect_staged, &dialect_text).map_err(|e| format!("cannot write {}: {e}", dialect_staged.display()))?;

    check_ids_unused(&dialect_text, &standard_dir)?;

    let result = mavlink_bindgen::generate(mavlink_bindgen::XmlDefinitions::Files(vec![dialect_staged]), &out_dir)
        .map_err(|e| format!("mavlink-bindgen failed: {e}"))?;
    if !result.bindings.iter().any(|b| b.module_name == "coordination") {
        return Err("mavlink-bindgen did not produce the coordination module".into());
    }
    // Our own mod.rs instead of bindgen's, which gates the module behind a
    // `dialect-coordination` cargo feature this crate does not need.
    let mod_rs = "#[allow(missing_docs, unexpected_cfgs, unused_imports, unreachable_pub, non_camel_case_types, \
                  non_snake_case, clippy::all, clippy::pedantic)]\npub mod coordination;\n";
    fs::write(&result.mod_rs, mod_rs).map_err(|e| format!("cannot write {}: {e}", result.mod_rs.display()))?;
    Ok(())
}

/// The folder holding common.xml etc. of the mavlink crate we build against.
fn standard_definitions_dir(manifest_dir: &Path) -> Result<PathBuf, String> {
    if let Ok(dir) = env::var(DEFINITIONS_ENV) {
        let dir = PathBuf::from(dir);
        return if dir.join("common.xml").is_file() {
            Ok(dir)
        } else {
            Err(format!("{DEFINITIONS_ENV}={} has no common.xml", dir.display()))
        };
    }
    if let Some(dir) = from_registry(manifest_dir) {
        return Ok(dir);
    }
    let cargo = env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let output = Command::new(&cargo)
        .args(["metadata", "--format-version", "1", "--offline", "--manifest-path"])
        .arg(manifest_dir.join("Cargo.toml"))
        .output()
        .map_err(|e| format!("cannot run `{cargo} metadata` to find the mavlink crate: {e}; set {DEFINITIONS_ENV}"))?;
    if !output.status.success() {
        return Err(format!(
            "`cargo metadata` failed ({}); set {DEFINITIONS_ENV} to the mavlink crate's message_definitions/v1.0: {}",
            output.status,
            String::from_utf8_lossy(&output.stderr)
        ));
    }
    let metadata: serde_json::Value =
        serde_json::from_slice(&output.stdout).map_err(|e| format!("cannot parse `cargo metadata` output: {e}"))?;
    let packages = metadata["packages"].as_array().ok_or("`cargo metadata` output has no packages")?;
    let manifest = packages
        .iter()
        .filter(|p| p["name"] == "mavlink" && p["version"].as_str().is_some_and(|v| v.starts_with("0.21.")))
        .find_map(|p| p["manifest_path"].as_str())
        .ok_or("the mavlink 0.21 package is not among this package's dependencies")?;
    let dir = Path::new(manifest)
        .parent()
        .ok_or("mavlink manifest path has no parent")?
        .join("mavlink/message_definitions/v1.0");
    if dir.join("common.xml").is_file() {
        Ok(dir)
    } else {
        Err(format!(
            "{} has no common.xml (is the mavlink crate's source complete?); set {DEFINITIONS_ENV}",
            dir.display()
        ))
    }
}

/// The definitions folder of the locked mavlink version in the local registry sources.
fn from_registry(manifest_dir: &Path) -> Option<PathBuf> {
    let lock = manifest_dir.ancestors().map(|d| d.join("Cargo.lock")).find(|p| p.is_file())?;
    println!("cargo:rerun-if-changed={}", lock.display());
    let text = fs::read_to_string(&lock).ok()?;
    let version = text.split("[[package]]").find_map(|block| {
        let mut lines = block.lines().map(str::trim);
        let is_mavlink = lines.clone().any(|l| l == "name = \"mavlink\"");
        let version = lines.find_map(|l| l.strip_prefix("version = \"")?.strip_suffix('"'))?;
        (is_mavlink && version.starts_with("0.21.")).then(|| version.to_string())
    })?;
    let cargo_home = env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .or_else(|| env::var_os("HOME").map(|h| PathBuf::from(h).join(".cargo")))?;
    let sources = fs::read_dir(cargo_home.join("registry/src")).ok()?;
    sources
        .flatten()
        .map(|index| index.path().join(format!("mavlink-{version}/mavlink/message_definitions/v1.0")))
        .find(|dir| dir.join("common.xml").is_file())
}

/// `<include>` targets named in a definition file.
fn includes(xml: &str) -> Vec<String> {
    let mut found = Vec::new();
    let mut rest = strip_comments(xml);
    while let Some(start) = rest.find("<include>") {
        let after = &rest[start + "<include>".len()..];
        let Some(end) = after.find("</include>") else { break };
        found.push(after[..end].trim().to_string());
        rest = after[end..].to_string();
    }
    found
}

fn strip_comments(xml: &str) -> String {
    let mut out = String::with_capacity(xml.len());
    let mut rest = xml;
    while let Some(start) = rest.find("<!--") {
        out.push_str(&rest[..start]);
        match rest[start..].find("-->") {
            Some(end) => rest = &rest[start + end + 3..],
            None => return out,
        }
    }
    out.push_str(rest);
    out
}

/// Copies every standard file our XML includes, directly or not, into `staging`.
fn copy_include_closure(dialect: &str, standard_dir: &Path, staging: &Path) -> Result<(), String> {
    let mut pending = includes(dialect);
    let mut done = BTreeSet::new();
    while let Some(name) = pending.pop() {
        if !done.insert(name.clone()) {
            continue;
        }
        let src = standard_dir.join(&name);
        let text = fs::read_to_string(&src).map_err(|e| format!("included {name} not readable at {}: {e}", src.display()))?;
        pending.extend(includes(&text));
        fs::write(staging.join(&name), text).map_err(|e| format!("cannot stage {name}: {e}"))?;
    }
    Ok(())
}

/// Message ids defined by one file (not its includes).
fn message_ids(xml: &str) -> Vec<u32> {
    let text = strip_comments(xml);
    let mut ids = Vec::new();
    let mut rest = text.as_str();
    while let Some(start) = rest.find("<message id=\"") {
        let after = &rest[start + "<message id=\"".len()..];
        let digits: String = after.chars().take_while(char::is_ascii_digit).collect();
        if let Ok(id) = digits.parse() {
            ids.push(id);
        }
        rest = after;
    }
    ids
}

/// Fails if one of our ids appears in any definition file shipped with the mavlink crate.
fn check_ids_unused(dialect: &str, standard_dir: &Path) -> Result<(), String> {
    let ours = message_ids(dialect);
    if ours.is_empty() {
        return Err(format!("{DIALECT_XML} defines no messages"));
    }
    let mut used: BTreeMap<u32, String> = BTreeMap::new();
    let entries = fs::read_dir(standard_dir).map_err(|e| format!("cannot list {}: {e}", standard_dir.display()))?;
    for entry in entries.flatten() {
        let path = entry.path();
        if path.extension().is_none_or(|e| e != "xml") {
            continue;
        }
        let Ok(text) = fs::read_to_string(&path) else { continue };
        let file = path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
        for id in message_ids(&text) {
            used.entry(id).or_insert_with(|| file.clone());
        }
    }
    if !used.contains_key(&0) {
        return Err(format!("no HEARTBEAT found in {}: wrong definitions folder", standard_dir.display()));
    }
    for id in ours {
        if let Some(file) = used.get(&id) {
            return Err(format!("message id {id} of {DIALECT_XML} is already used by {file}"));
        }
    }
    Ok(())
}
