//! `companion plan`: the whole coordination among every vehicle's agent, in one
//! process over an in-memory bus. Each agent has its own evaluator (its own
//! world and planner), exactly as on the vehicles; nothing is shared but messages.

use std::collections::BTreeMap;

use nalgebra::Vector3;
use serde::Serialize;
use taems::dtc::Criteria;
use taems::gpgp::Evaluator;
use taems::sim::{BusConfig, RatedAlternative, Report};
use taems::qaf::Qaf;
use taems::Tree;
use world::{PlanOptions, Scenario, World};

use super::behaviour::{Behaviour, Coster};
use super::evaluate::VehicleEvaluator;
use super::geometry::MissionGeometry;
use super::MissionError;

/// Everything `companion plan` prints and `companion demo` draws.
#[derive(Debug, Clone, Serialize)]
pub struct MissionPlan {
    #[serde(flatten)]
    pub report: Report,
    /// Each vehicle's planned motions for the chosen plan, one leg each, in schedule order (local ENU).
    #[serde(skip)]
    pub paths: BTreeMap<String, Vec<Leg>>,
    /// The alternatives that cannot be done, each with the reason.
    pub impossible: Vec<Impossible>,
}

/// An alternative (a child of a task that chooses among its children) that
/// cannot be done, and why: its first method that cannot, with the planner's
/// or the geometry's reason.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Impossible {
    /// The chosen child's label, e.g. `ride_and_lift`.
    pub alternative: String,
    /// The task that chooses it, e.g. `reach_valve`.
    pub task: String,
    /// The method that cannot be done.
    pub method: String,
    pub why: String,
}

/// Every alternative of `tree` some method of which its agent cannot do, with
/// the reason (each agent's evaluator, from its vehicle's start, asked in turn).
pub fn impossible_alternatives(scenario: &Scenario, tree: &Tree, options: &PlanOptions, geometry: &MissionGeometry) -> Result<Vec<Impossible>, MissionError> {
    let mut evaluators: BTreeMap<String, VehicleEvaluator> = BTreeMap::new();
    for agent in &tree.agents {
        let v = scenario.vehicle(agent).ok_or_else(|| no_vehicle(scenario, tree, agent))?;
        evaluators.insert(agent.clone(), evaluator_on(scenario, agent, v.start, options, geometry));
    }
    let mut out = Vec::new();
    let choosing = (0..tree.nodes.len()).map(taems::NodeId).filter(|&id| matches!(tree.qaf(id), Some(Qaf::Max | Qaf::ExactlyOne | Qaf::Last)));
    for task in choosing {
        for &child in tree.children(task) {
            let why = tree.methods_under(child).into_iter().find_map(|m| {
                let label = tree.label(m);
                let agent = tree.method(m)?.agents.iter().find(|a| evaluators.contains_key(*a))?;
                let why = evaluators.get_mut(agent)?.why_not(label)?;
                Some((label.to_string(), why))
            });
            if let Some((method, why)) = why {
                out.push(Impossible { alternative: tree.label(child).to_string(), task: tree.label(task).to_string(), method, why });
            }
        }
    }
    Ok(out)
}

/// One evaluator per agent of `tree`, each from its vehicle of `scenario`, at its start.
pub fn evaluators(scenario: &Scenario, tree: &Tree, options: &PlanOptions) -> Result<BTreeMap<String, Box<dyn Evaluator>>, MissionError> {
    evaluators_on(scenario, tree, options, &mission_geometry(scenario)?)
}

/// As [`evaluators`], on a geometry made beforehand (its clones share what they plan).
fn evaluators_on(scenario: &Scenario, tree: &Tree, options: &PlanOptions, geometry: &MissionGeometry) -> Result<BTreeMap<String, Box<dyn Evaluator>>, MissionError> {
    let mut out: BTreeMap<String, Box<dyn Evaluator>> = BTreeMap::new();
    for agent in &tree.agents {
        let v = scenario.vehicle(agent).ok_or_else(|| no_vehicle(scenario, tree, agent))?;
        out.insert(agent.clone(), Box::new(evaluator_on(scenario, agent, v.start, options, geometry)));
    }
    Ok(out)
}

/// The mission's points on `scenario`.
pub fn mission_geometry(scenario: &Scenario) -> Result<MissionGeometry, MissionError> {
    Ok(MissionGeometry::new(scenario, &World::new(scenario))?)
}

/// The evaluator of one vehicle's agent, with the vehicle at `position`.
pub fn evaluator_for(scenario: &Scenario, agent: &str, position: Vector3<f64>, options: &PlanOptions) -> Result<VehicleEvaluator, MissionError> {
    Ok(evaluator_on(scenario, agent, position, options, &mission_geometry(scenario)?))
}

/// As [`evaluator_for`], on a geometry made beforehand.
pub fn evaluator_on(scenario: &Scenario, agent: &str, position: Vector3<f64>, options: &PlanOptions, geometry: &MissionGeometry) -> VehicleEvaluator {
    VehicleEvaluator::new(agent, World::new(scenario), geometry.clone(), options.clone(), position)
}

fn no_vehicle(scenario: &Scenario, tree: &Tree, agent: &str) -> MissionError {
    MissionError::NoVehicle {
        mission: tree.mission.clone(),
        agent: agent.to_string(),
        vehicles: scenario.vehicles.iter().map(|v| v.name.as_str()).collect::<Vec<_>>().join(", "),
    }
}

/// Why no alternative works: each impossible method with its reason, on one line.
fn why_unreachable(scenario: &Scenario, tree: &Tree, options: &PlanOptions) -> Result<String, MissionError> {
    let mut reasons = Vec::new();
    for agent in &tree.agents {
        let v = scenario.vehicle(agent).ok_or_else(|| no_vehicle(scenario, tree, agent))?;
        let mut ev = evaluator_for(scenario, agent, v.start, options)?;
        let own = tree.methods_in_order().into_iter().filter(|&id| tree.method(id).is_some_and(|m| m.agents.iter().any(|a| a == agent)));
        for id in own {
            let label = &tree.node(id).label;
            if let Some(why) = ev.why_not(label) {
                reasons.push(format!("{label}: {why}"));
            }
        }
    }
    Ok(if reasons.is_empty() { "no alternative gives the mission quality".into() } else { reasons.join("; ") })
}

/// Coordinates the agents of `tree` in-process and rates every alternative.
pub fn plan(scenario: &Scenario, tree: &Tree, criteria: &Criteria, options: &PlanOptions) -> Result<MissionPlan, MissionError> {
    // The plan is made on the map the vehicles start with: hidden obstacles are found on the way.
    let scenario = &scenario.known_map();
    // One geometry for every stage, so the carried hop is planned once.
    let geometry = mission_geometry(scenario)?;
    let mut report = match taems::sim::coordinate(tree, criteria, evaluators_on(scenario, tree, options, &geometry)?, BusConfig::default()) {
        Ok(r) => r,
        Err(taems::sim::SimError::Failed { failure: taems::gpgp::Failure::NoAlternative(_), .. }) => {
            return Err(MissionError::Unreachable(why_unreachable(scenario, tree, options)?));
        }
        Err(e) => return Err(MissionError::Coordination(e.to_string())),
    };
    let mut evs = evaluators_on(scenario, tree, options, &geometry)?;
    let stats = taems::sim::estimated_stats(tree, &mut evs);
    let rated: Vec<RatedAlternative> =
        taems::sim::rate_alternatives(tree, &stats, criteria, 256).map_err(|e| MissionError::Coordination(e.to_string()))?;
    report.alternatives = Some(rated);
    let paths = planned_paths(scenario, &report, options, &geometry)?;
    let impossible = impossible_alternatives(scenario, tree, options, &geometry)?;
    Ok(MissionPlan { report, paths, impossible })
}

/// One planned motion's waypoints (local ENU).
pub type Leg = Vec<[f64; 3]>;

/// The motions of each vehicle's final schedule, one leg per motion (a UAV that
/// rides between two of its legs does not fly the gap).
pub fn planned_paths(scenario: &Scenario, report: &Report, options: &PlanOptions, geometry: &MissionGeometry) -> Result<BTreeMap<String, Vec<Leg>>, MissionError> {
    let world = World::new(scenario);
    let coster = Coster { world: &world, geometry, options: options.clone() };
    let mut out = BTreeMap::new();
    for (agent, entries) in &report.final_ {
        let Some(v) = scenario.vehicle(agent) else { continue };
        let mut legs: Vec<Leg> = Vec::new();
        let mut at = v.start;
        for e in entries {
            let Some(b) = Behaviour::of_label(&e.label) else { continue };
            if let Ok(c) = coster.cost(b, at) {
                if let Some(m) = c.motion {
                    legs.push(m.waypoints.iter().map(|p| [p.x, p.y, p.z]).collect());
                    if let Some(last) = m.waypoints.last() {
                        at = *last;
                    }
                }
            }
        }
        out.insert(agent.clone(), legs);
    }
    Ok(out)
}

/// The chosen alternative in words: the children chosen at each OR task.
pub fn describe_alternative(alternative: &BTreeMap<String, String>) -> String {
    if alternative.is_empty() {
        return "(no choice)".into();
    }
    alternative.iter().map(|(task, child)| format!("{task} -> {child}")).collect::<Vec<_>>().join(", ")
}

/// The text form: the chosen plan, every alternative's cost, and each vehicle's
/// schedules as the paper's (name, start, end) tuples.
pub fn to_text(plan: &MissionPlan) -> String {
    let r = &plan.report;
    let mut s = String::new();
    s.push_str(&format!(
        "chosen plan: {}  (cost {:.1}, duration {:.1} s, quality {:.2})\n",
        describe_alternative(&r.alternative),
        r.cost,
        r.duration,
        r.quality
    ));
    if let Some(all) = &r.alternatives {
        s.push_str("alternatives:\n");
        for a in all {
            s.push_str(&format!("  {:<60} cost {:>9.1}  duration {:>7.1} s  quality {:.2}\n", describe_alternative(&a.alternative), a.cost, a.duration, a.quality));
        }
    }
    for i in &plan.impossible {
        s.push_str(&format!("impossible: {} -> {}: {}: {}\n", i.task, i.alternative, i.method, i.why));
    }
    for (title, schedules) in [("initial", &r.initial), ("final", &r.final_)] {
        for (agent, entries) in schedules {
            let tuples: Vec<String> = entries.iter().map(|e| format!("({}, {}, {})", e.name, trim(e.start_s), trim(e.end_s))).collect();
            s.push_str(&format!("{agent} {title}: {}\n", tuples.join(", ")));
        }
    }
    s
}

fn trim(x: f64) -> String {
    let r = (x * 10.0).round() / 10.0;
    if (r - r.round()).abs() < 1e-9 { format!("{}", r.round() as i64) } else { format!("{r:.1}") }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::geometry::default_plan_options;
    use world::scenario::Override;

    fn chosen(sets: &[&str]) -> (String, MissionPlan) {
        let overrides: Vec<Override> = sets.iter().map(|s| s.parse().unwrap()).collect();
        let scenario = Scenario::load_or_builtin(None, &overrides).unwrap();
        let tree = super::super::load_mission(None).unwrap();
        let criteria = super::super::load_criteria(None).unwrap();
        let plan = plan(&scenario, &tree, &criteria, &default_plan_options()).unwrap();
        (plan.report.alternative.get("reach_valve").cloned().unwrap_or_default(), plan)
    }

    #[test]
    fn the_papers_three_outcomes_follow_the_energy_figures() {
        let (a, p) = chosen(&[]);
        assert_eq!(a, "ride_all_the_way", "{}", to_text(&p));
        let (a, p) = chosen(&["uav.energy_per_m_carrying=20"]);
        assert_eq!(a, "ride_and_lift", "{}", to_text(&p));
        let (a, p) = chosen(&["uav.energy_per_m=1"]);
        assert_eq!(a, "fly_alone", "{}", to_text(&p));
    }

    #[test]
    fn every_alternative_is_rated_and_the_chosen_one_is_the_cheapest() {
        let (_, p) = chosen(&[]);
        let all = p.report.alternatives.as_ref().unwrap();
        assert_eq!(all.len(), 3, "{}", to_text(&p));
        let cheapest = all.iter().map(|a| a.cost).fold(f64::INFINITY, f64::min);
        assert!((p.report.cost - cheapest).abs() < 1e-6 * cheapest.max(1.0), "{}", to_text(&p));
        // The ride: about 148 m driven at E_UGV 1 plus the UAV's short hops at E_UAV 15.
        let ride = all.iter().find(|a| a.alternative.get("reach_valve").map(String::as_str) == Some("ride_all_the_way")).unwrap();
        assert!(ride.cost > 147.6 && ride.cost < 300.0, "{}", ride.cost);
        assert!(p.paths["ugv"].iter().map(Vec::len).sum::<usize>() >= 2);
    }

    #[test]
    fn an_impossible_alternative_is_named_with_its_reason_in_text_and_json() {
        // The UGV starts beyond the pipeline: nothing stands on its way to the valve, so
        // there is nothing to lift it over and ride_and_lift is impossible.
        let o: world::scenario::Override = "ugv.start=[20.0, 3.0, 0.0]".parse().unwrap();
        let scenario = Scenario::parse_with(world::scenario::VALVE_YARD_TOML, "east_start.toml", &[o]).unwrap();
        let tree = super::super::load_mission(None).unwrap();
        let criteria = super::super::load_criteria(None).unwrap();
        let p = plan(&scenario, &tree, &criteria, &default_plan_options()).unwrap();
        let lift = p.impossible.iter().find(|i| i.alternative == "ride_and_lift").unwrap_or_else(|| panic!("{}", to_text(&p)));
        assert_eq!(lift.task, "reach_valve");
        assert!(lift.why.contains("nothing to lift"), "{}", lift.why);
        assert!(to_text(&p).contains("impossible: reach_valve -> ride_and_lift: "), "{}", to_text(&p));
        let json = serde_json::to_value(&p).unwrap();
        let listed = json["impossible"].as_array().unwrap();
        assert!(listed.iter().any(|i| i["alternative"] == "ride_and_lift" && i["why"].as_str().is_some_and(|w| w.contains("nothing to lift"))), "{json}");
        // The other two are still rated, and none of them is listed as impossible.
        assert_eq!(p.report.alternatives.as_ref().unwrap().len(), 2);
        let (_, plain) = chosen(&[]);
        assert!(plain.impossible.is_empty(), "{:?}", plain.impossible);
    }

    #[test]
    fn a_scenario_without_the_missions_vehicles_is_refused() {
        let text = world::scenario::VALVE_YARD_TOML.replace("name = \"ugv\"", "name = \"rover\"");
        let scenario = Scenario::parse(&text, "t").unwrap();
        let tree = super::super::load_mission(None).unwrap();
        let criteria = super::super::load_criteria(None).unwrap();
        let e = plan(&scenario, &tree, &criteria, &default_plan_options()).unwrap_err().to_string();
        assert!(e.contains("`ugv`") && e.contains("rover"), "{e}");
    }
}
