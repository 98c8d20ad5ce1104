//! `companion demo`: the whole mission on this machine. Starts the SITL and one
//! `companion run` per vehicle (separate processes, real MAVLink over loopback
//! UDP), shows their progress, and writes the summary and the plots.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use serde::Serialize;
use world::scenario::Override;
use world::Scenario;

use super::plan::{MissionPlan, describe_alternative};
use super::plots::{self, Mark, Slot};
use super::run::{FaultRecord, MissionReport, ProgressLine, ReplanRecord};

/// What `companion demo` needs.
#[derive(Debug, Clone)]
pub struct DemoConfig {
    pub scenario: Option<PathBuf>,
    pub overrides: Vec<Override>,
    pub out: PathBuf,
    pub speedup: f64,
    /// The SITL's first vehicle port (vehicle i on base + 10 i).
    pub base_port: u16,
    /// The first companion's coordination port (companion i on coord_port + i).
    pub coord_port: u16,
    pub timeout_s: f64,
    /// The `sitl` binary (default: beside this one).
    pub sitl: Option<PathBuf>,
    /// Faults for the SITL to inject (its `--fault` specs).
    pub faults: Vec<String>,
    /// Autopilot parameters the SITL boots with (its `--param NAME=VALUE`).
    pub params: Vec<String>,
    /// Companions to kill (SIGKILL) at a simulated time: (vehicle, seconds since the SITL started).
    pub kills: Vec<(String, f64)>,
    /// The mission every companion runs (native TÆMS, written as `mission.toml`) and its
    /// goal; none: the paper's built-in mission, goal `valve`.
    pub mission: Option<(String, String)>,
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The plan agreed first.
    pub alternative: BTreeMap<String, String>,
    /// The plan carried out at the end (another one after a replan).
    pub final_alternative: BTreeMap<String, String>,
    pub planned_cost: f64,
    /// Each vehicle's planned energy (its own methods in the plan agreed first).
    pub planned_energy: BTreeMap<String, f64>,
    pub measured_energy: BTreeMap<String, f64>,
    pub mission_time_s: f64,
    /// Every valve turned (the paper's one, or each of a fleet's).
    pub valve_turned: bool,
    /// Each valve's angle, whether it was turned and by whom (the SITL's figures).
    pub valves: Vec<ValveOutcome>,
    pub collisions: u64,
    pub planned_duration_s: f64,
    pub wall_time_s: f64,
    pub valve_deg: f64,
    /// "valve turned", or why not.
    pub outcome: String,
    /// Faults injected (by the SITL, or companions killed) and detected (by the companions).
    pub faults: Faults,
    /// Every replan, as each vehicle saw it.
    pub replans: Vec<ReplanRecord>,
    /// How each companion process ended.
    pub companions: BTreeMap<String, String>,
}

/// One valve at the end of a run.
#[derive(Debug, Clone, Default, Serialize, serde::Deserialize, PartialEq)]
pub struct ValveOutcome {
    pub name: String,
    pub angle_deg: f64,
    pub turned: bool,
    pub turned_by: Option<String>,
}

/// The faults of a run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Faults {
    /// What the SITL injected (its summary's `faults`), and companions killed.
    pub injected: Vec<serde_json::Value>,
    /// What the companions detected.
    pub detected: Vec<FaultRecord>,
}

/// Kills the child on drop, so nothing outlives a failed demo.
struct Guard(Option<Child>);

impl Drop for Guard {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Guard {
    /// Asks the process to stop (SIGTERM) and waits up to `within` for it.
    fn terminate(&mut self, within: Duration) {
        let Some(c) = self.0.as_mut() else { return };
        #[cfg(unix)]
        // SAFETY: kill(2) on the pid of a child we still own; no memory is touched.
        unsafe {
            libc::kill(c.id() as libc::pid_t, libc::SIGTERM);
        }
        let until = Instant::now() + within;
        while Instant::now() < until {
            if let Ok(Some(_)) = c.try_wait() {
                self.0 = None;
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

fn sibling_binary(name: &str) -> anyhow::Result<PathBuf> {
    let me = std::env::current_exe().context("finding this program")?;
    let dir = me.parent().context("this program has no folder")?;
    let p = dir.join(name);
    if !p.exists() {
        bail!("{} not found beside {} (build it: cargo build --release -p sitl)", p.display(), me.display());
    }
    Ok(p)
}

fn scenario_args(cfg: &DemoConfig) -> Vec<String> {
    let mut a = Vec::new();
    if let Some(s) = &cfg.scenario {
        a.push("--scenario".into());
        a.push(s.display().to_string());
    }
    for o in &cfg.overrides {
        a.push("--set".into());
        a.push(format!("{}={}", o.key, o.value));
    }
    a
}

/// Runs the demo. `plan` is the in-process plan made beforehand (it validated
/// the inputs and gives the pictures their planned paths).
pub fn run_demo(cfg: &DemoConfig, scenario: &Scenario, plan: &MissionPlan) -> anyhow::Result<Summary> {
    let started = Instant::now();
    std::fs::create_dir_all(&cfg.out).with_context(|| format!("creating {}", cfg.out.display()))?;
    // Everything is written into a staging folder first and moved into place at the end.
    let staging = cfg.out.join(format!(".run-{}", std::process::id()));
    std::fs::create_dir_all(&staging).with_context(|| format!("creating {}", staging.display()))?;
    let sitl_bin = match &cfg.sitl {
        Some(p) => p.clone(),
        None => sibling_binary("sitl")?,
    };
    let me = std::env::current_exe().context("finding this program")?;

    let mut sitl_cmd = Command::new(&sitl_bin);
    sitl_cmd
        .args(scenario_args(cfg))
        .args(["--speedup", &cfg.speedup.to_string(), "--base-port", &cfg.base_port.to_string()])
        .args(cfg.faults.iter().flat_map(|f| ["--fault".to_string(), f.clone()]))
        .args(cfg.params.iter().flat_map(|p| ["--param".to_string(), p.clone()]))
        .arg("--summary")
        .arg(staging.join("sitl-summary.json"))
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(staging.join("sitl.log"))?)
        .stderr(std::fs::File::create(staging.join("sitl.err.log"))?);
    let mut sitl = Guard(Some(sitl_cmd.spawn().with_context(|| format!("starting {}", sitl_bin.display()))?));
    println!("sitl: {} vehicles, speed-up {}x, MAVLink on 127.0.0.1:{}+10*i (UDP and TCP)", scenario.vehicles.len(), cfg.speedup, cfg.base_port);

    // Every companion runs the same mission file: each would otherwise generate its own.
    let mission_file = match &cfg.mission {
        Some((text, goal)) => {
            let path = staging.join("mission.toml");
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
            Some((goal.clone(), path))
        }
        None => None,
    };
    let goal = mission_file.as_ref().map_or("valve", |(g, _)| g.as_str());
    let (tx, rx) = mpsc::channel::<ProgressLine>();
    let mut companions = Vec::new();
    let n = scenario.vehicles.len();
    for (i, v) in scenario.vehicles.iter().enumerate() {
        let coord = cfg.coord_port as usize + i;
        let peers: Vec<String> = (0..n).filter(|j| *j != i).map(|j| format!("127.0.0.1:{}", cfg.coord_port as usize + j)).collect();
        let mut c = Command::new(&me);
        c.arg("run")
            .args(["--vehicle", &v.name])
            .args(scenario_args(cfg))
            .args(["--base-port", &cfg.base_port.to_string()])
            .args(["--coord-bind", &format!("127.0.0.1:{coord}")])
            .arg("--peers")
            .args(&peers)
            .arg("--tlog")
            .arg(staging.join(format!("{}.tlog", v.name)))
            .arg("--report")
            .arg(staging.join(format!("{}.json", v.name)))
            .arg("--progress-json")
            .args(["--mission-timeout", &cfg.timeout_s.to_string()])
            .args(["--status-every", "0"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(staging.join(format!("{}.log", v.name)))?);
        if let Some((_, mission)) = &mission_file {
            c.arg("--mission-file").arg(mission);
        }
        if i == 0 {
            c.args(["--goal", goal]);
        }
        let mut child = c.spawn().with_context(|| format!("starting the companion of {}", v.name))?;
        if let Some(out) = child.stdout.take() {
            let tx = tx.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(out).lines().map_while(Result::ok) {
                    if let Ok(p) = serde_json::from_str::<ProgressLine>(&line) {
                        let _ = tx.send(p);
                    }
                }
            });
        }
        companions.push((v.name.clone(), Guard(Some(child))));
    }
    drop(tx);

    // Progress: the stage and each vehicle's current method, primitive and percent.
    let mut status: BTreeMap<String, String> = BTreeMap::new();
    let mut stage = String::from("Init");
    let deadline = Instant::now() + Duration::from_secs_f64(cfg.timeout_s + 30.0);
    let mut last_print = Instant::now() - Duration::from_secs(1);
    let mut kills = cfg.kills.clone();
    let mut killed: Vec<serde_json::Value> = Vec::new();
    loop {
        // Simulated time since the SITL started, as near as wall time tells.
        let sim_s = started.elapsed().as_secs_f64() * cfg.speedup;
        for (name, at_s) in kills.extract_if(.., |(_, at)| sim_s >= *at) {
            if let Some((_, g)) = companions.iter_mut().find(|(n, _)| *n == name) {
                if let Some(c) = g.0.as_mut() {
                    let _ = c.kill();
                    println!("[{:6.1} s] FAULT {name}'s companion killed (SIGKILL) at about {sim_s:.0} s simulated", started.elapsed().as_secs_f64());
                    killed.push(serde_json::json!({"kind": "companion_killed", "vehicle": name, "start_s": at_s}));
                }
            }
        }
        let all_done = companions.iter_mut().all(|(_, g)| g.0.as_mut().is_none_or(|c| matches!(c.try_wait(), Ok(Some(_)))));
        if all_done {
            break;
        }
        if Instant::now() > deadline {
            bail!("the demo did not finish within {:.0} s (logs in {})", cfg.timeout_s + 30.0, staging.display());
        }
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(p) => {
                let at = started.elapsed().as_secs_f64();
                if let Some(f) = &p.fault {
                    println!("[{at:6.1} s] FAULT {} at {:.1} s: {}", f.vehicle, f.time_s, f.what);
                }
                if let Some(r) = &p.replan {
                    match (&r.to, r.planned_cost_left) {
                        (None, _) => println!("[{at:6.1} s] REPLAN {} epoch {} at {:.1} s: {}; was {}", p.vehicle, r.epoch, r.time_s, r.reason, describe_alternative(&r.from)),
                        (Some(to), left) => println!(
                            "[{at:6.1} s] REPLAN {} epoch {} agreed in {:.2} s: {} -> {}, planned cost left {:.1}",
                            p.vehicle,
                            r.epoch,
                            r.agreed_after_s.unwrap_or(0.0),
                            describe_alternative(&r.from),
                            describe_alternative(to),
                            left.unwrap_or(0.0)
                        ),
                    }
                }
                if let Some(s) = &p.stage {
                    stage = s.clone();
                    status.insert(p.vehicle.clone(), s.clone());
                }
                if let (Some(m), Some(pr)) = (&p.method, &p.primitive) {
                    status.insert(p.vehicle.clone(), format!("{m} [{pr} {:.0}%]", p.percent.unwrap_or(0.0)));
                }
                if last_print.elapsed() > Duration::from_millis(250) {
                    let line: Vec<String> = status.iter().map(|(v, s)| format!("{v}: {s}")).collect();
                    println!("[{:6.1} s] stage {stage:<12} {}", started.elapsed().as_secs_f64(), line.join(" | "));
                    last_print = Instant::now();
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => std::thread::sleep(Duration::from_millis(50)),
        }
    }
    let mut failures = Vec::new();
    let mut exits = BTreeMap::new();
    for (name, g) in &mut companions {
        if let Some(mut c) = g.0.take() {
            let how = match c.wait() {
                Ok(s) if s.success() => "completed".to_string(),
                Ok(s) => format!("exited with {s} (log: logs/{name}.log)"),
                Err(e) => format!("unknown: {e}"),
            };
            exits.insert(name.clone(), how);
        }
    }
    sitl.terminate(Duration::from_secs(5));

    let mut reports: BTreeMap<String, MissionReport> = BTreeMap::new();
    for v in &scenario.vehicles {
        let p = staging.join(format!("{}.json", v.name));
        if let Ok(text) = std::fs::read_to_string(&p) {
            match serde_json::from_str::<MissionReport>(&text) {
                Ok(r) => {
                    reports.insert(v.name.clone(), r);
                }
                Err(e) => failures.push(format!("{}: unreadable report: {e}", p.display())),
            }
        }
    }
    if reports.is_empty() {
        failures.push(format!("no companion wrote a report ({})", exits.iter().map(|(n, e)| format!("{n}: {e}")).collect::<Vec<_>>().join("; ")));
    }
    let sitl_summary: serde_json::Value = std::fs::read_to_string(staging.join("sitl-summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null);
    if !failures.is_empty() {
        bail!("{} (files kept in {})", failures.join("; "), staging.display());
    }

    let mut summary = summarise(scenario, plan, &reports, &sitl_summary, started.elapsed().as_secs_f64());
    summary.faults.injected.extend(killed);
    summary.companions = exits;
    write_outputs(cfg, &staging, scenario, plan, &reports, &summary)?;
    Ok(summary)
}

fn summarise(scenario: &Scenario, plan: &MissionPlan, reports: &BTreeMap<String, MissionReport>, sitl: &serde_json::Value, wall_s: f64) -> Summary {
    let mut measured = BTreeMap::new();
    for v in &scenario.vehicles {
        let from_sitl = sitl["vehicles"][&v.name]["energy"].as_f64();
        let from_report = reports.get(&v.name).and_then(|r| r.measured_energy);
        measured.insert(v.name.clone(), from_sitl.or(from_report).unwrap_or(0.0));
    }
    let (t0, t1) = reports.values().flat_map(|r| r.phases.iter()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.start_s), b.max(p.end_s)));
    let valve_deg = sitl["valve_deg"].as_f64().or_else(|| reports.values().filter_map(|r| r.valve_deg).next()).unwrap_or(0.0);
    let valves: Vec<ValveOutcome> = serde_json::from_value(sitl["valves"].clone()).unwrap_or_default();
    let valve_turned = if valves.is_empty() {
        sitl["valve_turned"].as_bool().unwrap_or(valve_deg >= super::execute::TURN_DEGREES - 1.0)
    } else {
        valves.iter().all(|v| v.turned)
    };
    let errors: Vec<String> = reports.values().filter_map(|r| r.error.as_ref().map(|e| format!("{}: {e}", r.vehicle))).collect();
    let what = if valves.len() > 1 { format!("{} valves", valves.len()) } else { "valve".to_string() };
    let outcome = if valve_turned {
        format!("{what} turned")
    } else {
        let left: Vec<&str> = valves.iter().filter(|v| !v.turned).map(|v| v.name.as_str()).collect();
        let which = if valves.len() > 1 { format!(" ({})", left.join(", ")) } else { String::new() };
        if errors.is_empty() { format!("{what} not turned{which}") } else { format!("{what} not turned{which}: {}", errors.join("; ")) }
    };
    let mut replans: Vec<ReplanRecord> = reports.values().flat_map(|r| r.replans.iter().cloned()).collect();
    replans.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    let final_alternative = replans.iter().rev().find_map(|r| r.to.clone()).unwrap_or_else(|| plan.report.alternative.clone());
    Summary {
        alternative: plan.report.alternative.clone(),
        final_alternative,
        planned_cost: reports.values().map(|r| r.planned_cost).sum::<f64>().max(0.0),
        planned_energy: reports.iter().map(|(v, r)| (v.clone(), r.planned_cost)).collect(),
        measured_energy: measured,
        mission_time_s: if t1 > t0 { t1 - t0 } else { 0.0 },
        valve_turned,
        valves,
        collisions: sitl["collisions"].as_u64().unwrap_or(0),
        planned_duration_s: plan.report.duration,
        wall_time_s: wall_s,
        valve_deg,
        outcome,
        faults: Faults { injected: sitl["faults"].as_array().cloned().unwrap_or_default(), detected: reports.values().flat_map(|r| r.faults.iter().cloned()).collect() },
        replans,
        companions: BTreeMap::new(),
    }
}

fn write_outputs(cfg: &DemoConfig, staging: &Path, scenario: &Scenario, plan: &MissionPlan, reports: &BTreeMap<String, MissionReport>, summary: &Summary) -> anyhow::Result<()> {
    let t0 = reports.values().flat_map(|r| r.phases.iter().map(|p| p.start_s)).fold(f64::INFINITY, f64::min);
    let t0 = if t0.is_finite() { t0 } else { 0.0 };
    let tracks: Vec<plots::Track> = reports
        .values()
        .map(|r| plots::Track { vehicle: r.vehicle.clone(), samples: r.track.samples.iter().filter(|s| s.0 >= t0 - 1.0).map(|s| (s.0 - t0, s.1)).collect() })
        .collect();
    let phases: Vec<plots::Phase> = reports
        .values()
        .flat_map(|r| r.phases.iter())
        .filter(|p| p.label != "stand still")
        .map(|p| plots::Phase { start_s: p.start_s - t0, end_s: p.end_s - t0, ..p.clone() })
        .collect();
    let mut marks: Vec<Mark> = summary.faults.detected.iter().map(|f| Mark { time_s: f.time_s - t0, text: format!("fault {}: {}", f.vehicle, f.what) }).collect();
    let mut epochs = std::collections::BTreeSet::new();
    for r in summary.replans.iter().filter(|r| epochs.insert(r.epoch)) {
        let to = r.to.as_ref().map_or_else(|| "no plan".to_string(), describe_alternative);
        marks.push(Mark { time_s: r.time_s - t0, text: format!("replan {}: {to}", r.epoch) });
    }
    plots::trajectories_svg(&staging.join("trajectories.svg"), &tracks, &phases, &marks)?;
    let planned: Vec<(String, Vec<super::plan::Leg>)> = plan.paths.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    plots::map_svg(&staging.join("map.svg"), scenario, &planned, &tracks)?;
    let replay = super::replay::Replay { scenario, tracks: &tracks, phases: &phases, marks: &marks, planned: &planned, duration_s: Some(summary.mission_time_s) };
    super::replay::write_replay(&staging.join("replay.html"), &replay)?;
    let schedules: BTreeMap<String, Vec<Slot>> = plan
        .report
        .final_
        .iter()
        .map(|(a, es)| (a.clone(), es.iter().map(|e| Slot { label: e.label.clone(), name: e.name.clone(), start: e.start_s, end: e.end_s }).collect()))
        .collect();
    let title = format!("Final schedules: {}", describe_alternative(&plan.report.alternative));
    plots::schedule_svg(&staging.join("schedule.svg"), &title, &schedules)?;
    std::fs::write(staging.join("summary.json"), serde_json::to_string_pretty(summary)?)?;
    let mut files = vec!["summary.json".to_string(), "mission.toml".into(), "trajectories.svg".into(), "map.svg".into(), "schedule.svg".into(), "replay.html".into()];
    for v in &scenario.vehicles {
        files.push(format!("{}.tlog", v.name));
        files.push(format!("{}.json", v.name));
    }
    for f in &files {
        let from = staging.join(f);
        if from.exists() {
            std::fs::rename(&from, cfg.out.join(f)).with_context(|| format!("moving {f} into {}", cfg.out.display()))?;
        }
    }
    let logs = cfg.out.join("logs");
    let _ = std::fs::remove_dir_all(&logs);
    std::fs::rename(staging, &logs).with_context(|| format!("keeping the logs in {}", logs.display()))?;
    Ok(())
}
