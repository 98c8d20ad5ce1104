//! `companion plan` on a fleet: the least-energy plan, its mission tree, and every
//! vehicle's agent agreeing on that tree over an in-memory bus (each with only the
//! costs written in it, as a vehicle that was handed the file would have).

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use serde::Serialize;
use taems::dtc::Criteria;
use taems::gpgp::{Evaluator, FileEvaluator};
use taems::sim::{BusConfig, Report};
use world::{PlanOptions, Scenario};

use super::jobs::{Fleet, Job, WayKind};
use super::search::{self, FleetPlan};
use super::tree;

/// Why a fleet could not be planned.
#[derive(Debug, thiserror::Error)]
pub enum FleetPlanError {
    /// The scenario cannot be planned as a fleet, or no plan turns every valve.
    #[error("{0}")]
    Fleet(#[from] super::FleetError),
    /// The generated mission does not parse (a valve or vehicle name that clashes).
    #[error("{0}")]
    Mission(#[from] taems::format::ParseError),
    #[error("coordination failed: {0}")]
    Coordination(String),
}

/// The default time the search may take before it answers with its best plan so far.
pub const DEFAULT_SEARCH_TIME: Duration = Duration::from_secs(5);

/// Everything `companion plan` prints for a fleet.
#[derive(Debug, Clone, Serialize)]
pub struct FleetReport {
    pub scenario: String,
    /// The plan's total energy and makespan.
    pub energy: f64,
    pub makespan_s: f64,
    /// Whether no plan uses less energy (the search ran to the end).
    pub proven: bool,
    pub explored: usize,
    pub search_s: f64,
    /// Each valve's job, in the plan's order.
    pub valves: Vec<ValveResult>,
    /// Each vehicle's planned energy and jobs.
    pub vehicles: BTreeMap<String, VehicleResult>,
    /// The nearest-UAV baseline, if it can turn every valve.
    pub greedy: Option<Baseline>,
    /// What the agents agreed on the generated tree.
    pub agreed: Report,
    /// The generated mission (native TÆMS).
    #[serde(skip)]
    pub mission: String,
    /// Each vehicle's planned motions, one leg per moving step, in the plan's order (local ENU).
    #[serde(skip)]
    pub paths: BTreeMap<String, Vec<Vec<[f64; 3]>>>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ValveResult {
    pub valve: String,
    /// `alone`, `ride` or `lift`.
    pub way: String,
    pub vehicles: Vec<String>,
    pub energy: f64,
    /// Where a ride meets, or what a lift goes over, in words.
    pub transfer: Option<String>,
    /// When the valve is turned (the plan's timing), seconds.
    pub turned_s: f64,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct VehicleResult {
    pub energy: f64,
    pub jobs: Vec<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Baseline {
    pub energy: f64,
    pub makespan_s: f64,
}

/// A fleet's generated mission and what the search knew of it.
#[derive(Debug, Clone)]
pub struct FleetMission {
    /// The tree in the native TÆMS format.
    pub toml: String,
    pub energy: f64,
    /// Whether the plan behind it is proven least (a search cut short by its time may
    /// find another plan on another machine).
    pub proven: bool,
}

/// The mission of the fleet of `scenario`: its least-energy plan's tree, without the
/// in-process agreement (each companion's agent makes that with the others).
pub fn fleet_mission(scenario: &Scenario, options: &PlanOptions, search_time: Duration) -> Result<FleetMission, FleetPlanError> {
    let fleet = Fleet::new(scenario, options)?;
    let plan = search::solve(&fleet, Instant::now() + search_time)?;
    Ok(FleetMission { toml: tree::mission_toml(&fleet, &plan), energy: plan.energy, proven: plan.proven })
}

/// Plans the fleet of `scenario` and has its agents agree on the generated tree.
pub fn plan_fleet(scenario: &Scenario, criteria: &Criteria, options: &PlanOptions, search_time: Duration) -> Result<FleetReport, FleetPlanError> {
    let started = Instant::now();
    let fleet = Fleet::new(scenario, options)?;
    let plan = search::solve(&fleet, started + search_time)?;
    let search_s = started.elapsed().as_secs_f64();
    let greedy = search::greedy(&fleet).map(|g| Baseline { energy: g.energy, makespan_s: g.makespan_s });
    let mission = tree::mission_toml(&fleet, &plan);
    let tree = taems::format::parse_toml("the generated fleet mission", &mission)?;
    let evaluators: BTreeMap<String, Box<dyn Evaluator>> = tree.agents.iter().map(|a| (a.clone(), Box::new(FileEvaluator) as Box<dyn Evaluator>)).collect();
    let agreed = taems::sim::coordinate(&tree, criteria, evaluators, BusConfig::default()).map_err(|e| FleetPlanError::Coordination(e.to_string()))?;
    let (valves, vehicles) = results(&fleet, &plan);
    let mut paths: BTreeMap<String, Vec<Vec<[f64; 3]>>> = BTreeMap::new();
    for st in plan.jobs.iter().flat_map(|j| j.steps.iter()).filter(|st| st.waypoints.len() >= 2) {
        paths.entry(fleet.vehicle(st.vehicle).name.clone()).or_default().push(st.waypoints.iter().map(|p| [p.x, p.y, p.z]).collect());
    }
    Ok(FleetReport {
        scenario: fleet.scenario.name.clone(),
        energy: plan.energy,
        makespan_s: plan.makespan_s,
        proven: plan.proven,
        explored: plan.explored,
        search_s,
        valves,
        vehicles,
        greedy,
        agreed,
        mission,
        paths,
    })
}

fn results(fleet: &Fleet, plan: &FleetPlan) -> (Vec<ValveResult>, BTreeMap<String, VehicleResult>) {
    let mut vehicles: BTreeMap<String, VehicleResult> =
        fleet.scenario.vehicles.iter().map(|v| (v.name.clone(), VehicleResult::default())).collect();
    let mut valves = Vec::new();
    for (job, at) in plan.jobs.iter().zip(plan.replay(fleet)) {
        let name = fleet.valves()[job.valve].name.clone();
        for st in &job.steps {
            if let Some(r) = vehicles.get_mut(&fleet.vehicle(st.vehicle).name) {
                r.energy += st.energy;
            }
        }
        let involved: Vec<String> = job.way.vehicles().map(|x| fleet.vehicle(x).name.clone()).collect();
        for v in &involved {
            if let Some(r) = vehicles.get_mut(v) {
                r.jobs.push(name.clone());
            }
        }
        valves.push(ValveResult { valve: name, way: job.way.kind.name().into(), vehicles: involved, energy: job.energy, transfer: transfer(job), turned_s: at.done.uav_s });
    }
    (valves, vehicles)
}

fn transfer(job: &Job) -> Option<String> {
    let g = &job.geometry;
    match job.way.kind {
        WayKind::Alone => None,
        WayKind::Ride => {
            let m = g.ugv.start;
            let moved = job.steps.iter().any(|s| s.step == "ride_ugv_drive_to_meeting");
            Some(format!("meets at ({:.1}, {:.1}){}", m.x, m.y, if moved { "" } else { ", where the UGV stands" }))
        }
        WayKind::Lift => g.lift.as_ref().map(|l| {
            format!("over {} from ({:.1}, {:.1}) to ({:.1}, {:.1})", l.obstacle, l.pick_up.x, l.pick_up.y, l.set_down.x, l.set_down.y)
        }),
    }
}

/// The text form.
pub fn to_text(r: &FleetReport) -> String {
    let mut s = String::new();
    let proof = if r.proven { "proven least" } else { "best found in the time allowed" };
    s.push_str(&format!(
        "fleet plan for {}: energy {:.1}, makespan {:.1} s ({proof}; {} partial plans in {:.2} s)\n",
        r.scenario, r.energy, r.makespan_s, r.explored, r.search_s
    ));
    match &r.greedy {
        Some(g) => s.push_str(&format!("greedy baseline (nearest UAV per valve, flying alone): energy {:.1}, makespan {:.1} s\n", g.energy, g.makespan_s)),
        None => s.push_str("greedy baseline (nearest UAV per valve, flying alone): cannot turn every valve\n"),
    }
    for v in &r.valves {
        let how = match v.way.as_str() {
            "alone" => format!("{} flies alone", v.vehicles.join(" + ")),
            "ride" => format!("{} rides", v.vehicles.join(" on ")),
            _ => format!("{} lift", v.vehicles.join(" + ")),
        };
        let transfer = v.transfer.as_ref().map(|t| format!(", {t}")).unwrap_or_default();
        s.push_str(&format!("valve {}: {how}{transfer}; energy {:.1}, turned at {:.1} s\n", v.valve, v.energy, v.turned_s));
    }
    for (name, v) in &r.vehicles {
        let jobs = if v.jobs.is_empty() { "no job".to_string() } else { v.jobs.join(", ") };
        s.push_str(&format!("vehicle {name}: energy {:.1}; {jobs}\n", v.energy));
    }
    let a = &r.agreed;
    s.push_str(&format!("agents agreed: cost {:.1}, duration {:.1} s, quality {:.2}\n", a.cost, a.duration, a.quality));
    for (agent, entries) in &a.final_ {
        let tuples: Vec<String> = entries.iter().map(|e| format!("({}, {:.1}, {:.1})", e.label, e.start_s, e.end_s)).collect();
        s.push_str(&format!("{agent} final: {}\n", tuples.join(", ")));
    }
    s
}
