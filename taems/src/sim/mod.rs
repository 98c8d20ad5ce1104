//! In-process coordination: every agent of a mission as its own [`Agent`], talking only
//! through an in-memory [`Bus`] with a simulated clock.

mod bus;
mod report;

pub use bus::{Bus, BusConfig};
pub use report::{rate_alternatives, RatedAlternative, Report};

use crate::dtc::{Criteria, Stats};
use crate::gpgp::{Agent, AgentConfig, Evaluator, Event, Failure, FileEvaluator, Stage};
use crate::model::{NodeId, Tree};
use crate::schedule::ScheduleEntry;
use std::collections::BTreeMap;

/// Simulated seconds after which a run that has not settled is abandoned.
const SIM_LIMIT_S: f64 = 100_000.0;
/// Most bus steps of one run.
const STEP_LIMIT: usize = 2_000_000;

/// Why an in-process run failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// An agent could not be built.
    #[error("agent `{0}`: {1}")]
    Agent(String, String),
    /// An agent reported a failure.
    #[error("agent `{agent}` failed: {failure}")]
    Failed {
        /// Which agent.
        agent: String,
        /// What happened.
        failure: Failure,
    },
    /// The run did not settle within the simulated time or step budget.
    #[error("coordination did not finish (stuck agents: {0})")]
    Stuck(String),
}

fn build_agents(
    tree: &Tree,
    criteria: &Criteria,
    mut evaluators: BTreeMap<String, Box<dyn Evaluator>>,
    config: AgentConfig,
) -> Result<Vec<Agent>, SimError> {
    tree.agents
        .iter()
        .map(|name| {
            let ev = evaluators.remove(name).unwrap_or_else(|| Box::new(FileEvaluator));
            Agent::new(name, tree.clone(), *criteria, ev, config).map_err(|e| SimError::Agent(name.clone(), e.to_string()))
        })
        .collect()
}

/// Per-agent outcome of a run.
#[derive(Debug, Clone, Default)]
struct Collected {
    initial: BTreeMap<String, Vec<ScheduleEntry>>,
    finals: BTreeMap<String, Vec<ScheduleEntry>>,
    alternative: Vec<(String, String)>,
}

fn collect(tree: &Tree, bus: &Bus) -> Result<Collected, SimError> {
    let mut c = Collected::default();
    for (_, agent, e) in &bus.events {
        match e {
            Event::InitialSchedule(v) => {
                c.initial.insert(agent.clone(), v.clone());
            }
            // A replan's schedule replaces the earlier one.
            Event::FinalSchedule { entries, alternative, .. } => {
                c.finals.insert(agent.clone(), entries.clone());
                c.alternative = alternative.clone();
            }
            Event::Failed(f) => return Err(SimError::Failed { agent: agent.clone(), failure: f.clone() }),
            _ => {}
        }
    }
    let missing: Vec<&str> = tree.agents.iter().filter(|a| !c.finals.contains_key(*a)).map(String::as_str).collect();
    if !missing.is_empty() {
        return Err(SimError::Stuck(missing.join(", ")));
    }
    Ok(c)
}

/// Runs the whole coordination among the agents of `tree` over a simulated bus and
/// returns every agent's initial and final schedule. `evaluators` maps agent names to
/// their evaluators (missing ones use the file's values).
pub fn coordinate(
    tree: &Tree,
    criteria: &Criteria,
    evaluators: BTreeMap<String, Box<dyn Evaluator>>,
    bus: BusConfig,
) -> Result<Report, SimError> {
    coordinate_with(tree, criteria, evaluators, bus, AgentConfig::default())
}

/// [`coordinate`] with explicit agent tunables.
pub fn coordinate_with(
    tree: &Tree,
    criteria: &Criteria,
    evaluators: BTreeMap<String, Box<dyn Evaluator>>,
    bus_config: BusConfig,
    agent_config: AgentConfig,
) -> Result<Report, SimError> {
    let agents = build_agents(tree, criteria, evaluators, agent_config)?;
    let mut bus = Bus::new(agents, bus_config);
    if let Some(first) = tree.agents.first() {
        bus.start(first);
    }
    let mut steps = 0;
    while steps < STEP_LIMIT {
        let settled = tree.agents.iter().all(|a| bus.agent(a).is_none_or(|x| x.stage() >= Stage::Execute));
        if settled {
            break;
        }
        if !bus.step(SIM_LIMIT_S) {
            break;
        }
        steps += 1;
    }
    let c = collect(tree, &bus)?;
    Ok(Report::build(tree, &bus, c.initial, c.finals, c.alternative))
}

/// What happened to every method during a simulated execution.
#[derive(Debug, Clone, PartialEq)]
pub struct Execution {
    /// The coordination result.
    pub report: Report,
    /// Actual (label, agent, start, end) of every executed method.
    pub trace: Vec<(String, String, f64, f64)>,
    /// Every event with its time and agent.
    pub events: Vec<(f64, String, Event)>,
}

/// Coordinates, then executes: each `StartMethod` is started at once and finishes
/// after `actual_s(label)` (the owner's reality, which may differ from the plan); on
/// `Replanning` the agent's running method is stopped.
pub fn coordinate_and_execute(
    tree: &Tree,
    criteria: &Criteria,
    evaluators: BTreeMap<String, Box<dyn Evaluator>>,
    bus_config: BusConfig,
    agent_config: AgentConfig,
    actual_s: &dyn Fn(&str) -> f64,
) -> Result<Execution, SimError> {
    let agents = build_agents(tree, criteria, evaluators, agent_config)?;
    let mut bus = Bus::new(agents, bus_config);
    if let Some(first) = tree.agents.first() {
        bus.start(first);
    }
    let mut seen = 0;
    let mut starts: BTreeMap<String, (String, f64)> = BTreeMap::new();
    let mut trace = Vec::new();
    let mut steps = 0;
    while steps < STEP_LIMIT {
        let done = tree.agents.iter().all(|a| bus.agent(a).is_none_or(|x| x.stage() >= Stage::Done));
        if done {
            break;
        }
        if !bus.step(SIM_LIMIT_S) {
            break;
        }
        steps += 1;
        while seen < bus.events.len() {
            let (t, agent, e) = bus.events[seen].clone();
            seen += 1;
            match e {
                Event::StartMethod { label, .. } => {
                    starts.insert(label.clone(), (agent.clone(), t));
                    bus.report_start(&agent, &label);
                    bus.finish_later(&agent, &label, actual_s(&label));
                }
                Event::Replanning { .. } => bus.stop(&agent),
                Event::Failed(f) => return Err(SimError::Failed { agent, failure: f }),
                _ => {}
            }
        }
    }
    let finish: BTreeMap<String, f64> = bus.finished.iter().map(|(_, l, t)| (l.clone(), *t)).collect();
    for (label, (agent, start)) in &starts {
        let end = finish.get(label).copied().unwrap_or(*start + actual_s(label));
        trace.push((label.clone(), agent.clone(), *start, end));
    }
    trace.sort_by(|a, b| a.2.total_cmp(&b.2));
    let c = collect(tree, &bus)?;
    let stuck: Vec<&str> = tree.agents.iter().filter(|a| bus.agent(a).is_some_and(|x| x.stage() != Stage::Done)).map(String::as_str).collect();
    if !stuck.is_empty() {
        return Err(SimError::Stuck(stuck.join(", ")));
    }
    let report = Report::build(tree, &bus, c.initial, c.finals, c.alternative);
    Ok(Execution { report, trace, events: bus.events })
}

/// Stats with every method estimated by its first agent's evaluator (for rating all
/// alternatives the way the agents would see them).
pub fn estimated_stats(tree: &Tree, evaluators: &mut BTreeMap<String, Box<dyn Evaluator>>) -> Stats {
    let mut stats = Stats::from_tree(tree);
    for m in tree.methods_in_order() {
        let agent = &tree.agents_of(m)[0];
        if let Some(ev) = evaluators.get_mut(agent) {
            let e = ev.evaluate(tree, m);
            stats.set_estimate(m, e);
        }
    }
    stats
}

/// Labels of methods (for callers that only hold ids).
pub fn labels(tree: &Tree, ids: &[NodeId]) -> Vec<String> {
    ids.iter().map(|i| tree.label(*i).to_string()).collect()
}
