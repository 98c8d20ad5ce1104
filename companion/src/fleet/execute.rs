//! A fleet's mission on one vehicle (`companion run`). Each method of the fleet's
//! tree is a step of a job: its label (`VALVE/WAY/STEP`) names the valve, the way
//! and its vehicles, and the tree's place resources (`VEHICLE@start`,
//! `VEHICLE@VALVE`) say where the way's vehicles leave from. The job is costed again
//! from those (the same search, so every companion finds the same points), and the
//! method runs on that job's points: the meeting point of a ride, the transfer of a
//! lift, the valve's grip point. The agents coordinate on the tree's own figures.

use std::collections::HashMap;
use std::sync::Arc;

use anyhow::Context;
use taems::dtc::Criteria;
use taems::gpgp::{Evaluator, FileEvaluator};
use taems::model::{Endpoint, NleKind};
use taems::Tree;
use tokio::sync::watch;
use world::cost::MotionMode;
use world::{PlanOptions, World};

use super::jobs::{Fleet, Job, Place};
use super::tree::way_label;
use crate::coordination::{CoordinationLink, PeerStates};
use crate::mission::behaviour::{Behaviour, Costing, Motion};
use crate::mission::execute::MethodRunner;
use crate::mission::geometry::{MissionGeometry, default_plan_options};
use crate::mission::methods::Methods;
use crate::mission::run::{MissionParts, MissionReport, MissionRunOptions, run_with, wait_position};
use crate::mission::situation::{PlanningContext, Situation};
use crate::mission::team_state;
use crate::primitives::Executor;
use crate::runtime::Companion;

/// The fleet tree's methods of one vehicle, each run on its job's points.
pub struct FleetMethods {
    /// This vehicle's name.
    vehicle: String,
    fleet: Fleet,
    tree: Tree,
    /// The map the runners plan on (the known map, and what was sensed since).
    world: Arc<World>,
    options: PlanOptions,
    executor: Executor,
    /// The other companions' published states: a UAV follows its job's UGV's deck by them.
    peers: watch::Receiver<PeerStates>,
    /// Runners by way (`VALVE/WAY`), so a way's deck source is made once.
    runners: HashMap<String, Arc<MethodRunner>>,
}

impl FleetMethods {
    pub fn new(vehicle: &str, fleet: Fleet, tree: Tree, world: Arc<World>, executor: Executor, peers: watch::Receiver<PeerStates>) -> FleetMethods {
        let options = fleet.options.clone();
        FleetMethods { vehicle: vehicle.to_string(), fleet, tree, world, options, executor, peers, runners: HashMap::new() }
    }

    /// The job of method `label` and the index of its step.
    pub fn step_of(&self, label: &str) -> Result<(Arc<Job>, usize), String> {
        step_of(&self.fleet, &self.tree, label)
    }
}

/// The job of method `label` of a fleet tree on `fleet`, and the index of its step.
pub fn step_of(fleet: &Fleet, tree: &Tree, label: &str) -> Result<(Arc<Job>, usize), String> {
    let bad = || format!("`{label}` is not a fleet method label (VALVE/WAY/STEP)");
    let (way_path, step) = label.rsplit_once('/').ok_or_else(bad)?;
    let (valve_name, way_name) = way_path.rsplit_once('/').ok_or_else(bad)?;
    let valve = fleet.valves().iter().position(|v| v.name == valve_name).ok_or_else(|| format!("`{label}`: the scenario has no valve `{valve_name}`"))?;
    let way = fleet.ways().into_iter().find(|w| way_label(fleet, *w) == way_name).ok_or_else(|| format!("`{label}`: `{way_name}` is no way of this scenario's vehicles"))?;
    let place = |vehicle: usize| leaves_from(fleet, tree, way_path, vehicle);
    let job = fleet
        .cheapest(valve, way, place(way.uav), way.ugv.map(place))
        .ok_or_else(|| format!("`{way_path}` cannot be done from where its vehicles are"))?;
    let i = job.steps.iter().position(|s| s.step == step).ok_or_else(|| format!("`{label}`: the way has no step `{step}`"))?;
    Ok((job, i))
}

/// Where the tree has `vehicle` leave from for the way `way_path`: the place resource its
/// first method there consumes (`VEHICLE@start` or `VEHICLE@VALVE`); its start if none.
fn leaves_from(fleet: &Fleet, tree: &Tree, way_path: &str, vehicle: usize) -> Place {
    let prefix = format!("{}@", fleet.vehicle(vehicle).name);
    let under_way = |n: taems::NodeId| tree.label(n).strip_prefix(way_path).is_some_and(|rest| rest.starts_with('/'));
    tree.nles
        .iter()
        .filter(|nle| matches!(nle.kind, NleKind::Consumes(_)))
        .filter_map(|nle| match (nle.from, nle.to) {
            (Endpoint::Node(m), Endpoint::Resource(r)) if under_way(m) => tree.resources.get(r)?.label.strip_prefix(&prefix),
            _ => None,
        })
        .find_map(|at| match at {
            "start" => Some(Place::Start),
            name => fleet.valves().iter().position(|v| v.name == name).map(Place::Valve),
        })
        .unwrap_or(Place::Start)
}

impl Methods for FleetMethods {
    fn costing(&mut self, label: &str) -> Option<Costing> {
        let (job, i) = self.step_of(label).ok()?;
        // The tree's figures are what the agents agreed on.
        let estimate = FileEvaluator.evaluate(&self.tree, self.tree.find(label)?)?;
        let step = &job.steps[i];
        let motion = (step.waypoints.len() >= 2).then(|| {
            let length_m = step.waypoints.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            let mode = if matches!(step.behaviour, Behaviour::Carry | Behaviour::SetDown) { MotionMode::Carrying } else { MotionMode::Alone };
            Motion { waypoints: step.waypoints.clone(), mode, length_m, duration_s: step.duration_s }
        });
        Some(Costing { motion, energy: estimate.cost, duration_s: estimate.duration_s })
    }

    fn runner(&mut self, label: &str) -> Result<Arc<MethodRunner>, String> {
        let (job, _) = self.step_of(label)?;
        let way = label.rsplit_once('/').map_or(label, |(w, _)| w).to_string();
        if let Some(r) = self.runners.get(&way) {
            return Ok(r.clone());
        }
        // The UAV of a ride or lift lands on its own job's UGV.
        let deck = match job.way.ugv {
            Some(g) if self.fleet.vehicle(job.way.uav).name == self.vehicle => {
                let ugv = self.fleet.vehicle(g);
                Some(team_state::deck_source(self.peers.clone(), &ugv.name, ugv.deck_height_m))
            }
            _ => None,
        };
        let runner = Arc::new(MethodRunner { world: self.world.clone(), geometry: job.geometry.clone(), options: self.options.clone(), executor: self.executor.clone(), deck });
        self.runners.insert(way, runner.clone());
        Ok(runner)
    }

    fn plan_adopted(&mut self, ctx: &PlanningContext) {
        self.map_changed(ctx);
    }

    fn map_changed(&mut self, ctx: &PlanningContext) {
        self.world = ctx.world.clone();
        self.runners.clear();
    }
}

/// Takes part in the fleet mission `tree` until every agent is done (or it fails).
pub async fn run_fleet_mission(companion: &Companion, link: CoordinationLink, tree: Tree, criteria: Criteria, options: MissionRunOptions) -> anyhow::Result<MissionReport> {
    let name = companion.vehicle_name.clone();
    let full = companion.scenario.clone();
    let fleet = Fleet::new(&full, &default_plan_options())?;
    // Every label must name a job of this scenario: a tree for another yard fails here, not mid-mission.
    let own: Vec<String> = tree.methods_in_order().into_iter().filter(|&m| tree.agents_of(m).contains(&name)).map(|m| tree.label(m).to_string()).collect();
    for label in &own {
        if let Err(why) = step_of(&fleet, &tree, label) {
            tracing::warn!("{why}: that method cannot be done");
        }
    }
    let position = wait_position(companion).await?;
    // The situation's points only stand in (each method brings its job's); a fleet
    // without a UGV has the UAV stand in for it.
    let stand_in = MissionGeometry::without_lift(&full).unwrap_or_else(|_| {
        let uav = fleet.vehicle(fleet.uavs[0]).clone();
        fleet.geometry(uav.clone(), uav, &fleet.valves()[0], None)
    });
    let first = PlanningContext::on_geometry(full.known_map(), &name, position, 1.0, stand_in);
    let world = first.world.clone();
    let situation = Arc::new(Situation::new(&name, full.clone(), first, companion.vehicle.telemetry(), Some(link.peer_states())));
    let methods = FleetMethods::new(&name, fleet, tree.clone(), world, companion.executor.clone(), link.peer_states());
    let parts = MissionParts { situation, evaluator: Box::new(FileEvaluator), methods: Box::new(methods) };
    run_with(companion, link, tree, criteria, parts, options).await.context("the fleet mission")
}
