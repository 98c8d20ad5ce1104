//! One vehicle's part of the valve mission, inside `companion run`: its agent
//! coordinates with the others over the coordination link, then runs the
//! methods the agent starts, reporting progress, until every agent is done.
//! Meanwhile it publishes its vehicle's state on the link, the UAV follows the
//! UGV's deck by the state the UGV's companion publishes (see [`super::team_state`]),
//! and the [`Monitor`] watches the vehicle: a fault becomes a failed method, an excluded
//! vehicle or a changed cost in the agent, and the team replans from where it stands
//! (see [`super::situation`]).

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context, bail};
use nalgebra::Vector3;
use taems::dtc::Criteria;
use taems::gpgp::{Agent, AgentConfig, Evaluator, Event};
use taems::Tree;
use tokio::sync::watch;
use world::collision::RobotKind;
use world::VehicleKind;

use super::behaviour::Behaviour;
use super::evaluate::VehicleEvaluator;
use super::execute::{ExecuteError, MethodRunner};
use super::methods::{Methods, PlannedMethods};
use super::geometry::{EXECUTION_CLEARANCE_M, default_plan_options};
use super::monitor::{DRAIN_TOLERANCE, Fault, Monitor, drain_factor, gps_ok};
use super::plots::{Phase, Track};
use super::situation::{PlanningContext, Situation};
use super::team_state::{self, Carriage};
use crate::coordination::{AgentSession, CoordinationLink};
use crate::primitives::{DeckSource, PrimitiveError};
use crate::runtime::Companion;
use crate::vehicle::{LinkState, VehicleError};

pub use super::report::{FaultRecord, MissionReport, ProgressLine, ReplanRecord, emit};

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

/// A vehicle that cannot be commanded (link down, failsafe) this long is out of the mission.
const RECOVERY_WALL: Duration = Duration::from_secs(30);
/// How often (vehicle seconds) the battery's drain is compared with the plan's figures.
const BATTERY_EVERY_S: f64 = 1.0;
/// How often (vehicle seconds) the obstacle sensor looks.
const SENSE_EVERY_S: f64 = 0.2;

/// The method running now.
struct Running {
    label: String,
    behaviour: Behaviour,
    started_s: f64,
    stop: watch::Sender<bool>,
}

/// The state of one vehicle's run besides its agent.
struct MissionRun<'a> {
    companion: &'a Companion,
    name: String,
    kind: VehicleKind,
    sensing_range_m: f64,
    battery_energy: f64,
    json: bool,
    situation: Arc<Situation>,
    /// The current plan's methods: their costs (for the report and the battery check) and runners.
    methods: Box<dyn Methods>,
    carriage: watch::Sender<Carriage>,
    done_tx: tokio::sync::mpsc::Sender<(String, Result<(), Fault>, bool)>,
    running: Option<Running>,
    monitor: Monitor,
    /// Since when the vehicle cannot be commanded, why, and whether a method was stopped for it.
    unavailable: Option<(tokio::time::Instant, String, bool)>,
    /// The battery's energy drawn at the start (BATTERY_STATUS.energy_consumed) and the
    /// nominal (cost factor 1) planned energy of what is done.
    drawn_at_start: Option<f64>,
    /// The energy model's reading at the start (the SITL's NAMED_VALUE_FLOAT "energy"):
    /// what the plan's figures say the vehicle has spent.
    model_at_start: Option<f64>,
    last_battery_check_s: f64,
    nominal_done: f64,
    /// A method the agent started while the vehicle could not be commanded: it starts
    /// when the vehicle is back.
    deferred: Option<(String, String)>,
    /// This vehicle's methods finished so far (every epoch).
    finished: std::collections::BTreeSet<String>,
    last_sensed_s: f64,
    report: MissionReport,
}

impl MissionRun<'_> {
    fn vehicle_time(&self) -> f64 {
        self.companion.vehicle.snapshot().vehicle_time_s().unwrap_or(0.0)
    }

    fn own_labels(&self, session: &AgentSession, pick: impl Fn(Behaviour) -> bool) -> Vec<String> {
        let tree = session.agent().tree();
        tree.methods_in_order()
            .into_iter()
            .filter(|&m| tree.agents_of(m).iter().any(|a| *a == self.name))
            .map(|m| tree.label(m).to_string())
            .filter(|l| Behaviour::of_label(l).is_some_and(&pick))
            .collect()
    }

    /// This vehicle's unfinished methods that only the chosen alternative has (under the
    /// children chosen at the tree's OR tasks), not those every alternative shares.
    fn plan_specific_methods(&self, session: &AgentSession) -> Vec<String> {
        let tree = session.agent().tree();
        let own: std::collections::BTreeSet<String> = self.own_labels(session, |_| true).into_iter().collect();
        self.report
            .alternative
            .values()
            .filter_map(|child| tree.find(child))
            .flat_map(|child| tree.methods_under(child))
            .map(|m| tree.label(m).to_string())
            .filter(|l| own.contains(l) && !self.finished.contains(l))
            .collect()
    }

    /// Stops the running method (its result comes back and is ignored).
    fn stop_running(&mut self) {
        if let Some(r) = &self.running {
            let _ = r.stop.send(true);
        }
        self.monitor.method_ended();
    }

    /// The planned energy of these methods in the current plan.
    fn planned_energy<'l>(&mut self, labels: impl Iterator<Item = &'l str>) -> f64 {
        // (+ 0.0: an empty sum of f64 is -0.0.)
        labels.filter_map(|l| self.methods.costing(l).map(|c| c.energy)).sum::<f64>() + 0.0
    }

    /// The planned energy of what is left of `entries` (methods not finished yet).
    fn energy_left(&mut self, entries: &[taems::gpgp::ScheduleEntry]) -> f64 {
        let left: Vec<String> = entries.iter().map(|e| e.label.clone()).filter(|l| !self.finished.contains(l)).collect();
        self.planned_energy(left.iter().map(String::as_str))
    }

    fn start_method(&mut self, session: &mut AgentSession, label: String, method_name: String) -> anyhow::Result<()> {
        let Some(behaviour) = Behaviour::of_label(&label) else {
            bail!("method `{label}` names no behaviour");
        };
        let runner = match self.methods.runner(&label) {
            Ok(r) => r,
            Err(why) => {
                self.on_fault(session, Fault::MethodFailed { method: label, why });
                return Ok(());
            }
        };
        let now = session.now_s();
        session.agent_mut().method_started(now, &label);
        let (stop, stop_rx) = watch::channel(false);
        self.running = Some(Running { label: label.clone(), behaviour, started_s: self.vehicle_time(), stop });
        self.monitor.method_started(matches!(behaviour, Behaviour::Drive(_)));
        self.carriage.send_replace(Carriage { carrying: matches!(behaviour, Behaviour::Carry | Behaviour::SetDown), carried: label.ends_with("_carried") });
        emit(self.json, &ProgressLine::method(&self.name, &method_name, behaviour.phase_name(), 0.0));
        let (tx, vehicle, json) = (self.done_tx.clone(), self.name.clone(), self.json);
        tokio::spawn(async move {
            let mut last = -10.0;
            let mut report_progress = |primitive: &'static str, p: &crate::primitives::Progress| {
                if p.percent - last >= 10.0 || p.percent >= 100.0 {
                    last = p.percent;
                    emit(json, &ProgressLine::method(&vehicle, &method_name, primitive, p.percent));
                }
            };
            let r = runner.run(behaviour, &mut report_progress, stop_rx).await;
            let cancelled = matches!(r, Err(ExecuteError::Primitive { source: PrimitiveError::Cancelled, .. }));
            let r = r.map_err(|e| classify(&label, behaviour, &e));
            let _ = tx.send((label, r, cancelled)).await;
        });
        Ok(())
    }

    /// The running method ended: a success goes to the agent, a failure becomes a fault.
    fn method_done(&mut self, session: &mut AgentSession, label: String, result: Result<(), Fault>, cancelled: bool) {
        let Some(running) = self.running.take_if(|r| r.label == label) else { return };
        self.monitor.method_ended();
        let end = self.vehicle_time();
        self.report.phases.push(Phase { vehicle: self.name.clone(), label: running.behaviour.phase_name().into(), start_s: running.started_s, end_s: end });
        self.carriage.send_replace(Carriage::default());
        if cancelled {
            return;
        }
        match result {
            Ok(()) => {
                let now = session.now_s();
                session.agent_mut().method_finished(now, &label);
                self.finished.insert(label.clone());
                let factor = self.situation.current().cost_factor.max(1e-9);
                self.nominal_done += self.methods.costing(&label).map_or(0.0, |c| c.energy / factor);
                self.check_battery(session);
            }
            Err(fault) => {
                let waits = matches!(fault, Fault::VehicleUnavailable { .. } | Fault::Failsafe { .. });
                self.on_fault(session, fault);
                // The method was stopped by it: it is planned again when the vehicle is back.
                if let (true, Some(u)) = (waits, self.unavailable.as_mut()) {
                    u.2 = true;
                }
            }
        }
    }

    /// Records `fault`, tells the team what it means and keeps the vehicle safe.
    fn on_fault(&mut self, session: &mut AgentSession, fault: Fault) {
        // A vehicle already waited for fails its method too: that is the same fault.
        if self.unavailable.is_some() && matches!(fault, Fault::VehicleUnavailable { .. } | Fault::Failsafe { .. } | Fault::MethodFailed { .. }) {
            return;
        }
        let record = FaultRecord { vehicle: self.name.clone(), time_s: self.vehicle_time(), what: fault.describe(), fault: fault.clone() };
        tracing::warn!(vehicle = %self.name, "fault: {}", record.what);
        emit(self.json, &ProgressLine { vehicle: self.name.clone(), fault: Some(record.clone()), ..ProgressLine::default() });
        self.report.faults.push(record);
        let now = session.now_s();
        // The agent names this vehicle to its peers itself.
        let reason = fault.describe();
        match fault {
            Fault::DriveFailed { .. } => {
                self.stop_running();
                let drives = self.own_labels(session, |b| matches!(b, Behaviour::Drive(_)));
                session.agent_mut().exclude(now, &drives, &reason);
            }
            // The agent says which method failed itself.
            Fault::MethodFailed { method, why } => session.agent_mut().method_failed(now, &method, &why),
            Fault::Failsafe { .. } | Fault::VehicleUnavailable { .. } => {
                let interrupted = self.running.is_some();
                self.stop_running();
                let low = self.companion.vehicle.snapshot().battery.remaining_pct.is_some_and(|p| p <= 20.0);
                if low {
                    return self.on_fault(session, Fault::VehicleOut { why: "the battery is low".into() });
                }
                self.unavailable.get_or_insert((tokio::time::Instant::now(), reason, interrupted));
            }
            Fault::PlanOutOfReach { methods, .. } => {
                self.stop_running();
                session.agent_mut().exclude(now, &methods, &reason);
            }
            Fault::VehicleOut { .. } => {
                self.stop_running();
                self.unavailable = None;
                let all = self.own_labels(session, |_| true);
                session.agent_mut().exclude(now, &all, &reason);
            }
            Fault::BatteryDrain { factor, .. } => {
                self.situation.set_cost_factor(factor);
                session.agent_mut().replan(now, &reason);
            }
            Fault::Obstacle { blocks_path, .. } => {
                if blocks_path {
                    // Stop before the replan: planning around it takes a moment.
                    self.stop_running();
                    session.agent_mut().replan(now, &reason);
                }
            }
            Fault::PeerLost { peer } => session.agent_mut().peer_lost(now, &peer, &reason),
        }
    }

    /// New telemetry: faults, a vehicle that is back, obstacles in sensing range.
    fn on_telemetry(&mut self, session: &mut AgentSession) {
        let t = self.companion.vehicle.snapshot();
        if let Some(fault) = self.monitor.observe(&t) {
            return self.on_fault(session, fault);
        }
        if let Some((since, why, interrupted)) = &self.unavailable {
            let back = t.link == LinkState::Up && t.position_m().is_some() && !t.in_failsafe() && gps_ok(&t);
            if back {
                let reason = format!("{}: the vehicle is back after {:.1} s ({why})", self.name, since.elapsed().as_secs_f64());
                tracing::info!("{reason}");
                // A stopped method is planned again from where the vehicle now is.
                let interrupted = *interrupted;
                self.unavailable = None;
                if interrupted {
                    self.deferred = None;
                    let now = session.now_s();
                    session.agent_mut().replan(now, &reason);
                } else if let Some((label, name)) = self.deferred.take() {
                    if let Err(e) = self.start_method(session, label, name) {
                        tracing::error!("{e:#}");
                    }
                }
            } else if since.elapsed() > RECOVERY_WALL {
                let why = format!("it could not be commanded for {} s ({why})", RECOVERY_WALL.as_secs());
                return self.on_fault(session, Fault::VehicleOut { why });
            }
            return;
        }
        let (Some(time), Some(here)) = (t.vehicle_time_s(), t.position_m()) else { return };
        if time - self.last_battery_check_s >= BATTERY_EVERY_S {
            self.last_battery_check_s = time;
            self.check_battery(session);
        }
        if time - self.last_sensed_s < SENSE_EVERY_S {
            return;
        }
        self.last_sensed_s = time;
        let names = self.situation.sense(here, self.sensing_range_m);
        if names.is_empty() {
            return;
        }
        // The map with every obstacle sensed so far: the runner plans its legs on it.
        let Ok(ctx) = self.situation.now() else { return };
        self.methods.map_changed(&ctx);
        let blocks_path = self.blocks_remaining_path(session, &ctx);
        self.on_fault(session, Fault::Obstacle { names, blocks_path });
    }

    /// Whether a motion this vehicle still has to make crosses an obstacle sensed so far.
    fn blocks_remaining_path(&mut self, session: &AgentSession, ctx: &PlanningContext) -> bool {
        let robot = match self.kind {
            VehicleKind::Multicopter => RobotKind::Uav,
            VehicleKind::Ugv => RobotKind::UgvWithRider,
        };
        let Ok(robot) = ctx.world.robot(robot) else { return false };
        let left: Vec<String> = session.agent().schedule().into_iter().map(|e| e.label).filter(|l| !self.finished.contains(l)).collect();
        let here = self.companion.vehicle.snapshot().position_m();
        left.iter().filter_map(|l| self.methods.costing(l).and_then(|c| c.motion)).any(|m| {
            // Only what is ahead: a drive's path from the point nearest to the vehicle on.
            let from = here.map_or(0, |h| nearest(&m.waypoints, h));
            !ctx.world.path_valid(robot, &m.waypoints[from..], EXECUTION_CLEARANCE_M * 0.5)
        })
    }

    /// A battery draining faster than planned makes every motion of this vehicle dearer, and
    /// the team replans on that; one that will not last what is left takes the vehicle out.
    fn check_battery(&mut self, session: &mut AgentSession) {
        let t = self.companion.vehicle.snapshot();
        let (Some(start), Some(now)) = (self.drawn_at_start, battery_drawn(&t)) else { return };
        // What the energy figures say it should have drawn: the energy model's reading where
        // the autopilot gives one, else the planned energy of the methods done.
        let expected = match (self.model_at_start, t.energy) {
            (Some(a), Some(b)) => b - a,
            _ => self.nominal_done,
        };
        let Some(factor) = drain_factor(now - start, expected) else { return };
        if factor > self.situation.cost_factor() * DRAIN_TOLERANCE {
            let remaining_pct = t.battery.remaining_pct;
            // The next look measures from here, on the new rate alone.
            self.drawn_at_start = Some(now);
            self.model_at_start = t.energy;
            self.nominal_done = 0.0;
            self.on_fault(session, Fault::BatteryDrain { factor, remaining_pct });
        } else if let (None, Some(pct)) = (&self.running, t.battery.remaining_pct) {
            // Between methods only: a running method's cost is partly spent already.
            let left = self.energy_left(&session.agent().schedule());
            if pct / 100.0 * self.battery_energy < left {
                let why = format!("the battery ({pct:.0}% of {:.0}) will not last the {left:.0} the plan still needs", self.battery_energy);
                // This plan is out of reach; another alternative may not be.
                let own = self.plan_specific_methods(session);
                if own.is_empty() {
                    self.on_fault(session, Fault::VehicleOut { why });
                } else {
                    self.on_fault(session, Fault::PlanOutOfReach { methods: own, why });
                }
            }
        }
    }

    fn on_event(&mut self, session: &mut AgentSession, event: Event) -> Option<anyhow::Result<()>> {
        match event {
            Event::StageEntered(stage) => emit(self.json, &ProgressLine::stage(&self.name, format!("{stage:?}"))),
            Event::InitialSchedule(entries) => {
                if self.report.initial.is_empty() {
                    self.report.initial = entries;
                }
            }
            Event::FinalSchedule { entries, alternative, epoch } => {
                let ctx = self.situation.current();
                self.methods.plan_adopted(&ctx);
                let alternative: std::collections::BTreeMap<String, String> = alternative.into_iter().collect();
                let cost_left = self.energy_left(&entries);
                if epoch == 0 {
                    self.report.planned_cost = self.planned_energy(entries.iter().map(|e| e.label.as_str()));
                    self.report.planned_path = entries.iter().filter_map(|e| self.methods.costing(&e.label).and_then(|c| c.motion)).flat_map(|m| m.waypoints).map(|p| [p.x, p.y, p.z]).collect();
                    tracing::info!(alternative = ?alternative, planned_cost = self.report.planned_cost, "final schedule agreed");
                } else if let Some(r) = self.report.replans.iter_mut().rev().find(|r| r.epoch == epoch) {
                    r.to = Some(alternative.clone());
                    r.planned_cost_left = Some(cost_left);
                    r.agreed_after_s = Some((self.companion.vehicle.snapshot().vehicle_time_s().unwrap_or(r.time_s) - r.time_s).max(0.0));
                    let line = ProgressLine { vehicle: self.name.clone(), replan: Some(r.clone()), ..ProgressLine::default() };
                    emit(self.json, &line);
                }
                self.report.final_ = entries;
                self.report.alternative = alternative;
            }
            Event::Replanning { epoch, reason, excluded } => {
                self.stop_running();
                self.deferred = None;
                let record = ReplanRecord { epoch, time_s: self.vehicle_time(), reason, excluded, from: self.report.alternative.clone(), ..ReplanRecord::default() };
                emit(self.json, &ProgressLine { vehicle: self.name.clone(), replan: Some(record.clone()), ..ProgressLine::default() });
                self.report.replans.push(record);
            }
            Event::Rescheduled(entries) => tracing::debug!(?entries, "rescheduled"),
            Event::StartMethod { label, name, .. } if self.unavailable.is_some() => {
                tracing::warn!(method = %label, "the vehicle cannot be commanded now: the method starts when it is back");
                self.deferred = Some((label, name));
            }
            Event::StartMethod { label, name, .. } => {
                if let Err(e) = self.start_method(session, label, name) {
                    return Some(Err(e));
                }
            }
            Event::CommitmentMissed { from, to, promised_s } => tracing::warn!(%from, %to, promised_s, "a commitment was missed; schedules adjusted"),
            Event::PeerProgress { agent, label, finished, .. } => tracing::debug!(%agent, %label, finished, "peer progress"),
            Event::OwnPartDone => emit(self.json, &ProgressLine::stage(&self.name, "OwnPartDone")),
            Event::Completed => return Some(Ok(())),
            Event::Failed(f) => return Some(Err(anyhow::anyhow!("coordination failed: {f}"))),
        }
        None
    }
}

/// What the error of method `label` means for the mission.
fn classify(label: &str, behaviour: Behaviour, e: &ExecuteError) -> Fault {
    let why = e.to_string();
    match e {
        ExecuteError::NoPosition => Fault::VehicleUnavailable { why },
        ExecuteError::Primitive { source, .. } => match source {
            PrimitiveError::Vehicle(VehicleError::LinkLost | VehicleError::Closed) => Fault::VehicleUnavailable { why },
            PrimitiveError::Stalled { .. } if matches!(behaviour, Behaviour::Drive(_)) => Fault::DriveFailed { why },
            PrimitiveError::Crashed(_) => Fault::VehicleOut { why },
            _ => Fault::MethodFailed { method: label.to_string(), why },
        },
        _ => Fault::MethodFailed { method: label.to_string(), why },
    }
}

/// The energy the battery has given so far (BATTERY_STATUS.energy_consumed; the scenario's
/// energy units are hectojoules on our SITL).
fn battery_drawn(t: &crate::vehicle::Telemetry) -> Option<f64> {
    t.battery.energy_consumed_hj.map(f64::from)
}

/// The index of the waypoint of `path` nearest to `p`.
fn nearest(path: &[Vector3<f64>], p: Vector3<f64>) -> usize {
    let d = |i: &usize| (path[*i] - p).norm();
    (0..path.len()).min_by(|a, b| d(a).total_cmp(&d(b))).unwrap_or(0).min(path.len().saturating_sub(2))
}

/// What a vehicle's part of a mission runs on, besides its companion and the link.
pub struct MissionParts {
    /// Where the team stands: the map, the vehicles, how dear this vehicle's motions are.
    pub situation: Arc<Situation>,
    /// The agent's evaluator of this vehicle's methods.
    pub evaluator: Box<dyn Evaluator>,
    pub methods: Box<dyn Methods>,
}

/// Takes part in the paper's mission until every agent is done (or it fails). `deck` (e.g.
/// from the UGV's autopilot) overrides the UAV's deck source, which is otherwise the state
/// the UGV's companion publishes.
pub async fn run_mission(
    companion: &Companion,
    link: CoordinationLink,
    tree: Tree,
    criteria: Criteria,
    deck: Option<DeckSource>,
    options: MissionRunOptions,
) -> anyhow::Result<MissionReport> {
    let name = companion.vehicle_name.clone();
    let full = companion.scenario.clone();
    let spec = full.vehicle(&name).context("the vehicle is not in the scenario")?.clone();
    let position = wait_position(companion).await?;
    let plan_options = default_plan_options();
    // The map the companion starts from leaves out what its sensor has not seen yet.
    let first = PlanningContext::new(full.known_map(), &name, position, 1.0)?;
    let situation = Arc::new(Situation::new(&name, full.clone(), first, companion.vehicle.telemetry(), Some(link.peer_states())));
    let evaluator = VehicleEvaluator::live(&name, plan_options.clone(), situation.clone());
    let costs = VehicleEvaluator::live(&name, plan_options.clone(), situation.clone());
    let deck = match (deck, spec.kind, full.first_of_kind(VehicleKind::Ugv)) {
        (Some(d), _, _) => Some(d),
        (None, VehicleKind::Multicopter, Some(ugv)) => {
            tracing::info!(ugv = %ugv.name, "following the UGV's deck by the state its companion publishes");
            Some(team_state::deck_source(link.peer_states(), &ugv.name, ugv.deck_height_m))
        }
        (None, _, _) => None,
    };
    // The runner shares the evaluators' geometry: the carried hop it flies is the
    // one they priced, and it is not planned again while the vehicles wait.
    let ctx = situation.current();
    let runner = Arc::new(MethodRunner::on(&ctx, plan_options, companion.executor.clone(), deck));
    let parts = MissionParts { situation, evaluator: Box::new(evaluator), methods: Box::new(PlannedMethods { costs, runner }) };
    run_with(companion, link, tree, criteria, parts, options).await
}

/// Takes part in a mission on `parts` until every agent is done (or it fails).
pub async fn run_with(companion: &Companion, link: CoordinationLink, tree: Tree, criteria: Criteria, parts: MissionParts, options: MissionRunOptions) -> anyhow::Result<MissionReport> {
    let name = companion.vehicle_name.clone();
    let spec = companion.scenario.vehicle(&name).context("the vehicle is not in the scenario")?.clone();
    // The coordination link retransmits itself; the agent only backs it up.
    let agent_config = AgentConfig { retransmit_s: 1.0, ..AgentConfig::default() };
    let agent = Agent::new(&name, tree, criteria, parts.evaluator, agent_config).map_err(|e| anyhow::anyhow!("agent {name}: {e}"))?;
    let (carriage_tx, carriage_rx) = watch::channel(Carriage::default());
    let publisher = team_state::spawn_publisher(companion.vehicle.telemetry(), carriage_rx, link.state_publisher());
    let mut session = AgentSession::new(agent, link);
    if options.initiator {
        session.start();
    }

    let track = Arc::new(Mutex::new(Track { vehicle: name.clone(), samples: Vec::new() }));
    let sampler = tokio::spawn(sample_track(companion.vehicle.clone(), track.clone()));
    let (done_tx, mut done_rx) = tokio::sync::mpsc::channel(4);
    let mut run = MissionRun {
        companion,
        name: name.clone(),
        kind: spec.kind,
        sensing_range_m: spec.sensing_range_m,
        battery_energy: spec.battery_energy,
        json: options.progress_json,
        situation: parts.situation,
        methods: parts.methods,
        carriage: carriage_tx,
        done_tx,
        running: None,
        monitor: Monitor::default(),
        unavailable: None,
        drawn_at_start: battery_drawn(&companion.vehicle.snapshot()),
        model_at_start: companion.vehicle.snapshot().energy,
        last_battery_check_s: f64::NEG_INFINITY,
        nominal_done: 0.0,
        deferred: None,
        finished: Default::default(),
        last_sensed_s: f64::NEG_INFINITY,
        report: MissionReport { vehicle: name.clone(), ..MissionReport::default() },
    };
    let mut telemetry = companion.vehicle.telemetry();
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(options.timeout_s.max(1.0));
    let outcome: anyhow::Result<()> = loop {
        tokio::select! {
            _ = tokio::time::sleep_until(deadline) => break Err(anyhow::anyhow!("the mission did not finish within {:.0} s", options.timeout_s)),
            finished = done_rx.recv() => {
                let Some((label, result, cancelled)) = finished else { break Err(anyhow::anyhow!("method runner stopped")) };
                run.method_done(&mut session, label, result, cancelled);
            }
            changed = telemetry.changed() => {
                if changed.is_err() {
                    break Err(anyhow::anyhow!("the vehicle driver stopped"));
                }
                telemetry.borrow_and_update();
                run.on_telemetry(&mut session);
            }
            event = session.next_event() => {
                let event = match event { Ok(e) => e, Err(e) => break Err(e.into()) };
                if let Some(end) = run.on_event(&mut session, event) {
                    break end;
                }
            }
        }
    };
    // Let the last acknowledgements and progress messages go out.
    let _ = session.link().flush(Duration::from_secs(2)).await;
    sampler.abort();
    publisher.abort();
    let mut report = std::mem::take(&mut run.report);
    let t = companion.vehicle.snapshot();
    report.track = track.lock().map(|t| t.clone()).unwrap_or_default();
    report.measured_energy = t.energy;
    report.valve_deg = t.valve_deg;
    report.completed = outcome.is_ok();
    if let Err(e) = &outcome {
        report.error = Some(format!("{e:#}"));
        run.stop_running();
        crate::primitives::make_safe(&companion.vehicle, false).await;
    }
    emit(options.progress_json, &ProgressLine::stage(&name, if report.completed { "Done" } else { "Failed" }));
    if let Some(path) = &options.report {
        let json = serde_json::to_string_pretty(&report)?;
        let tmp = path.with_extension("json.part");
        std::fs::write(&tmp, json).and_then(|_| std::fs::rename(&tmp, path)).with_context(|| format!("writing {}", path.display()))?;
    }
    outcome.map(|_| report)
}

/// The vehicle's position, once telemetry has it.
pub async fn wait_position(companion: &Companion) -> anyhow::Result<Vector3<f64>> {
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
