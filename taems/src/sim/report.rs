//! The JSON report of a coordination run (a stable contract for other tools).

use super::bus::Bus;
use crate::dtc::{self, Criteria, DtcError, Stats};
use crate::gpgp::Agent;
use crate::model::Tree;
use crate::schedule::{Plan, ScheduleEntry};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Initial and final schedules of every agent, the chosen alternative and its values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Agent → its initial schedule (own methods, before commitments).
    pub initial: BTreeMap<String, Vec<ScheduleEntry>>,
    /// Agent → its final schedule (with slack).
    #[serde(rename = "final")]
    pub final_: BTreeMap<String, Vec<ScheduleEntry>>,
    /// Choosing task → chosen child, on the chosen path.
    pub alternative: BTreeMap<String, String>,
    /// Expected quality.
    pub quality: f64,
    /// Expected cost.
    pub cost: f64,
    /// Latest end over the final schedules, seconds.
    pub duration: f64,
    /// Every alternative rated (only on request).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alternatives: Option<Vec<RatedAlternative>>,
}

/// One alternative with its values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RatedAlternative {
    /// Choosing task → chosen child.
    pub alternative: BTreeMap<String, String>,
    /// Expected quality.
    pub quality: f64,
    /// Expected cost.
    pub cost: f64,
    /// Makespan of its consistent schedule, seconds.
    pub duration: f64,
}

impl Report {
    pub(super) fn build(
        tree: &Tree,
        bus: &Bus,
        initial: BTreeMap<String, Vec<ScheduleEntry>>,
        final_: BTreeMap<String, Vec<ScheduleEntry>>,
        alternative: Vec<(String, String)>,
    ) -> Report {
        // The referee's view of the outcome (after a peer is lost, the one that took over).
        let agents: Vec<&Agent> = tree.agents.iter().filter_map(|a| bus.agent(a)).collect();
        let referee = agents.iter().find(|a| a.referee() == a.name()).or(agents.first());
        let (quality, cost) = referee.and_then(|a| a.outcome()).unwrap_or((0.0, 0.0));
        let duration = final_.values().flatten().map(|e| e.end_s).fold(0.0, f64::max);
        Report { initial, final_, alternative: alternative.into_iter().collect(), quality, cost, duration, alternatives: None }
    }
}

/// Every alternative (up to `limit`) with quality, cost and scheduled makespan, best
/// rated first.
pub fn rate_alternatives(tree: &Tree, stats: &Stats, criteria: &Criteria, limit: usize) -> Result<Vec<RatedAlternative>, DtcError> {
    let all = dtc::all_alternatives(tree, stats, criteria, limit)?;
    Ok(all
        .into_iter()
        .map(|a| {
            let duration = Plan::new(tree, stats, &a.methods).map(|p| Plan::makespan_s(&p.all_times())).unwrap_or(f64::INFINITY);
            RatedAlternative {
                alternative: dtc::choice_labels(tree, &a).into_iter().collect(),
                quality: a.quality,
                cost: a.cost,
                duration,
            }
        })
        .collect())
}
