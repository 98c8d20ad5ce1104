//! One vehicle's part of the valve mission, inside `companion run`: its agent
//! coordinates with the others over the coordination link, then runs the
//! methods the agent starts, reporting progress, until every agent is done.
//! Meanwhile it publishes its vehicle's state on the link, and the UAV follows the
//! UGV's deck by the state the UGV's companion publishes (see [`super::team_state`]).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context, bail};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use taems::dtc::Criteria;
use taems::gpgp::{Agent, AgentConfig, Event, ScheduleEntry};
use taems::Tree;
use world::{VehicleKind, World};

use super::behaviour::Behaviour;
use super::execute::MethodRunner;
use super::geometry::default_plan_options;
use super::plan::evaluator_on;
use super::plots::{Phase, Track};
use super::team_state::{self, Carriage};
use crate::runtime::Companion;
use crate::coordination::{AgentSession, CoordinationLink};
use crate::primitives::DeckSource;

/// How this vehicle takes part.
#[derive(Debug, Clone, Default)]
pub struct MissionRunOptions {
    /// Broadcast the goal (one agent starts the mission; any may).
    pub initiator: bool,
    /// Write the run's report (schedules, track, phases, energy) here as JSON.
    pub report: Option<PathBuf>,
    /// Print progress as JSON lines on stdout (for `companion demo`).
    pub progress_json: bool,
    /// Give up when the mission has not finished after this many wall seconds.
    pub timeout_s: f64,
}

/// What one vehicle's run produced (the demo joins them).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct MissionReport {
    pub vehicle: String,
    pub alternative: BTreeMap<String, String>,
    pub initial: Vec<ScheduleEntry>,
    #[serde(rename = "final")]
    pub final_: Vec<ScheduleEntry>,
    /// Sum of this vehicle's planned method costs.
    pub planned_cost: f64,
    /// This vehicle's planned path (reference points, ENU).
    pub planned_path: Vec<[f64; 3]>,
    pub track: Track,
    pub phases: Vec<Phase>,
    /// Energy the vehicle reported at the end.
    pub measured_energy: Option<f64>,
    pub valve_deg: Option<f64>,
    pub completed: bool,
    pub error: Option<String>,
}

/// One progress line.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ProgressLine {
    pub vehicle: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub primitive: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub percent: Option<f64>,
}

fn emit(json: bool, line: &ProgressLine) {
    if json {
        if let Ok(s) = serde_json::to_string(line) {
            println!("{s}");
        }
    } else {
        tracing::info!(stage = ?line.stage, method = ?line.method, primitive = ?line.primitive, percent = ?line.percent, "mission progress");
    }
}

/// Takes part in the mission until every agent is done (or it fails). `deck` (e.g. from
/// the UGV's autopilot) overrides the UAV's deck source, which is otherwise the state the
/// UGV's companion publishes.
pub async fn run_mission(
    companion: &Companion,
    link: CoordinationLink,
    tree: Tree,
    criteria: Criteria,
    deck: Option<DeckSource>,
    options: MissionRunOptions,
) -> anyhow::Result<MissionReport> {
    let name = companion.vehicle_name.clone();
    let scenario = companion.scenario.clone();
    let spec = scenario.vehicle(&name).context("the vehicle is not in the scenario")?.clone();
    let position = wait_position(companion).await?;
    // The planners' reference point: the UAV's centre, the UGV's floor point.
    let reference = match spec.kind {
        VehicleKind::Multicopter => position + Vector3::new(0.0, 0.0, spec.radius),
        VehicleKind::Ugv => Vector3::new(position.x, position.y, 0.0),
    };
    let plan_options = default_plan_options();
    let geometry = super::plan::mission_geometry(&scenario)?;
    let evaluator = evaluator_on(&scenario, &name, reference, &plan_options, &geometry);
    let mut costs = evaluator_on(&scenario, &name, reference, &plan_options, &geometry);
    // The coordination link retransmits itself; the agent only backs it up.
    let agent_config = AgentConfig { retransmit_s: 1.0, ..AgentConfig::default() };
    let agent = Agent::new(&name, tree, criteria, Box::new(evaluator), agent_config).map_err(|e| anyhow::anyhow!("agent {name}: {e}"))?;
    let (carriage_tx, carriage_rx) = tokio::sync::watch::channel(Carriage::default());
    let publisher = team_state::spawn_publisher(companion.vehicle.telemetry(), carriage_rx, link.state_publisher());
    let deck = match (deck, spec.kind, scenario.first_of_kind(VehicleKind::Ugv)) {
        (Some(d), _, _) => Some(d),
        (None, VehicleKind::Multicopter, Some(ugv)) => {
            tracing::info!(ugv = %ugv.name, "following the UGV's deck by the state its companion publishes");
            Some(team_state::deck_source(link.peer_states(), &ugv.name, ugv.deck_height_m))
        }
        (None, _, _) => None,
    };
    let mut session = AgentSession::new(agent, link);
    if options.initiator {
        session.start();
    }

    // The runner shares the evaluators' geometry: the carried hop it flies is the
    // one they priced, and it is not planned again while the vehicles wait.
    let world = World::new(&scenario);
    let runner = Arc::new(MethodRunner { world, geometry, options: plan_options, executor: companion.executor.clone(), deck });
    let mut report = MissionReport { vehicle: name.clone(), ..MissionReport::default() };
    let track = Arc::new(Mutex::new(Track { vehicle: name.clone(), samples: Vec::new() }));
    let sampler = tokio::spawn(sample_track(companion.vehicle.clone(), track.clone()));

    let (done_tx, mut done_rx) = tokio::sync::mpsc::channel::<(String, Result<(), String>)>(4);
    let mut running: Option<(String, Behaviour, f64)> = None;
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(options.timeout_s.max(1.0));
    let vehicle_time = |c: &Companion| c.vehicle.snapshot().vehicle_time_s().unwrap_or(0.0);
    let outcome: anyhow::Result<()> = loop {
        tokio::select! {
            _ = tokio::time::sleep_until(deadline) => break Err(anyhow::anyhow!("the mission did not finish within {:.0} s", options.timeout_s)),
            finished = done_rx.recv() => {
                let Some((label, result)) = finished else { break Err(anyhow::anyhow!("method runner stopped")) };
                let (_, behaviour, started) = running.take().unwrap_or((label.clone(), Behaviour::StandStill, vehicle_time(companion)));
                report.phases.push(Phase { vehicle: name.clone(), label: behaviour.phase_name().into(), start_s: started, end_s: vehicle_time(companion) });
                if let Err(e) = result {
                    let now = session.now_s();
                    session.agent_mut().abort(now, &format!("{name}: {label} failed: {e}"));
                    break Err(anyhow::anyhow!("{label} failed: {e}"));
                }
                carriage_tx.send_replace(Carriage::default());
                let now = session.now_s();
                session.agent_mut().method_finished(now, &label);
            }
            event = session.next_event() => {
                let event = match event { Ok(e) => e, Err(e) => break Err(e.into()) };
                match event {
                    Event::StageEntered(stage) => emit(options.progress_json, &ProgressLine { vehicle: name.clone(), stage: Some(format!("{stage:?}")), method: None, primitive: None, percent: None }),
                    Event::InitialSchedule(entries) => report.initial = entries,
                    Event::FinalSchedule { entries, alternative } => {
                        report.planned_cost = entries.iter().filter_map(|e| costs.costing(&e.label).map(|c| c.energy)).sum();
                        report.planned_path = entries.iter().filter_map(|e| costs.costing(&e.label).and_then(|c| c.motion.clone())).flat_map(|m| m.waypoints).map(|p| [p.x, p.y, p.z]).collect();
                        report.final_ = entries;
                        report.alternative = alternative.into_iter().collect();
                        tracing::info!(alternative = ?report.alternative, planned_cost = report.planned_cost, "final schedule agreed");
                    }
                    Event::Rescheduled(entries) => tracing::debug!(?entries, "rescheduled"),
                    Event::StartMethod { label, name: method_name, .. } => {
                        let Some(behaviour) = Behaviour::of_label(&label) else {
                            break Err(anyhow::anyhow!("method `{label}` names no behaviour"));
                        };
                        let now = session.now_s();
                        session.agent_mut().method_started(now, &label);
                        running = Some((label.clone(), behaviour, vehicle_time(companion)));
                        carriage_tx.send_replace(Carriage { carrying: matches!(behaviour, Behaviour::Carry | Behaviour::SetDown), carried: label.ends_with("_carried") });
                        emit(options.progress_json, &ProgressLine { vehicle: name.clone(), stage: None, method: Some(method_name.clone()), primitive: Some(behaviour.phase_name().into()), percent: Some(0.0) });
                        let (runner, tx, vehicle, json) = (runner.clone(), done_tx.clone(), name.clone(), options.progress_json);
                        tokio::spawn(async move {
                            let mut last = -10.0;
                            let mut report_progress = |primitive: &'static str, p: &crate::primitives::Progress| {
                                if p.percent - last >= 10.0 || p.percent >= 100.0 {
                                    last = p.percent;
                                    emit(json, &ProgressLine { vehicle: vehicle.clone(), stage: None, method: Some(method_name.clone()), primitive: Some(primitive.into()), percent: Some(p.percent) });
                                }
                            };
                            let r = runner.run(behaviour, &mut report_progress).await.map_err(|e| e.to_string());
                            let _ = tx.send((label, r)).await;
                        });
                    }
                    Event::CommitmentMissed { from, to, promised_s } => tracing::warn!(%from, %to, promised_s, "a commitment was missed; schedules adjusted"),
                    Event::PeerProgress { agent, label, finished, .. } => tracing::debug!(%agent, %label, finished, "peer progress"),
                    Event::OwnPartDone => emit(options.progress_json, &ProgressLine { vehicle: name.clone(), stage: Some("OwnPartDone".into()), method: None, primitive: None, percent: None }),
                    Event::Completed => break Ok(()),
                    Event::Failed(f) => break Err(anyhow::anyhow!("coordination failed: {f}")),
                }
            }
        }
    };
    // Let the last acknowledgements and progress messages go out.
    let _ = session.link().flush(Duration::from_secs(2)).await;
    sampler.abort();
    publisher.abort();
    let t = companion.vehicle.snapshot();
    report.track = track.lock().map(|t| t.clone()).unwrap_or_default();
    report.measured_energy = t.energy;
    report.valve_deg = t.valve_deg;
    report.completed = outcome.is_ok();
    if let Err(e) = &outcome {
        report.error = Some(format!("{e:#}"));
        if let Err(e) = companion.vehicle.action().hold().await {
            tracing::error!("could not hold the vehicle: {e}");
        }
    }
    emit(options.progress_json, &ProgressLine { vehicle: name.clone(), stage: Some(if report.completed { "Done".into() } else { "Failed".into() }), method: None, primitive: None, percent: None });
    if let Some(path) = &options.report {
        let json = serde_json::to_string_pretty(&report)?;
        let tmp = path.with_extension("json.part");
        std::fs::write(&tmp, json).and_then(|_| std::fs::rename(&tmp, path)).with_context(|| format!("writing {}", path.display()))?;
    }
    outcome.map(|_| report)
}

/// The vehicle's position, once telemetry has it.
async fn wait_position(companion: &Companion) -> anyhow::Result<Vector3<f64>> {
    let mut rx = companion.vehicle.telemetry();
    let wait = async {
        loop {
            if let Some(p) = rx.borrow_and_update().position_m() {
                return Ok(p);
            }
            if rx.changed().await.is_err() {
                bail!("the vehicle driver stopped");
            }
        }
    };
    tokio::time::timeout(Duration::from_secs(30), wait).await.context("no position from the vehicle within 30 s")?
}

/// Samples the vehicle's position (vehicle time) five times a second of vehicle time.
async fn sample_track(vehicle: crate::vehicle::Vehicle, track: Arc<Mutex<Track>>) {
    let mut rx = vehicle.telemetry();
    let mut last_t = f64::NEG_INFINITY;
    while rx.changed().await.is_ok() {
        let t = rx.borrow_and_update().clone();
        let (Some(time), Some(p)) = (t.vehicle_time_s(), t.position_m()) else { continue };
        if time - last_t >= 0.2 {
            last_t = time;
            if let Ok(mut track) = track.lock() {
                track.samples.push((time, [p.x, p.y, p.z]));
            }
        }
    }
}
