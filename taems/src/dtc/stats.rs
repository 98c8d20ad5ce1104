//! Per-method quality/cost/duration inputs of the scheduler and who executes each.

use crate::distribution::Distribution;
use crate::model::{NodeId, NodeKind, Tree};
use serde::{Deserialize, Serialize};

/// What the scheduler assumes about one method.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodStats {
    /// Quality distribution (outcomes collapsed).
    pub quality: Distribution,
    /// Cost distribution.
    pub cost: Distribution,
    /// Duration distribution, seconds.
    pub duration_s: Distribution,
    /// The agent that executes it.
    pub agent: String,
}

/// Expected quality, cost and duration of a method as its owner estimates them (what
/// [`Stats::set_estimate`] takes; GPGP agents exchange it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Expected quality (> 0 to be useful).
    pub quality: f64,
    /// Expected cost.
    pub cost: f64,
    /// Expected duration, seconds.
    pub duration_s: f64,
}

/// Inputs for every method, indexed by node (None for tasks).
#[derive(Debug, Clone, PartialEq)]
pub struct Stats {
    methods: Vec<Option<MethodStats>>,
}

impl Stats {
    /// The file's outcomes, each method assigned to its first listed agent.
    pub fn from_tree(tree: &Tree) -> Self {
        let methods = tree
            .nodes
            .iter()
            .map(|n| match &n.kind {
                NodeKind::Task(_) => None,
                NodeKind::Method(m) => {
                    let (quality, duration_s, cost) = m.global_outcome();
                    Some(MethodStats { quality, cost, duration_s, agent: m.agents[0].clone() })
                }
            })
            .collect();
        Self { methods }
    }

    /// Stats of a method (None for a task).
    pub fn get(&self, id: NodeId) -> Option<&MethodStats> {
        self.methods.get(id.0).and_then(Option::as_ref)
    }

    /// Replaces a method's stats with an owner's estimate; `None` means it cannot be
    /// done (quality 0).
    pub fn set_estimate(&mut self, id: NodeId, estimate: Option<Estimate>) {
        if let Some(Some(s)) = self.methods.get_mut(id.0) {
            match estimate {
                Some(e) => {
                    s.quality = Distribution::point(e.quality.max(0.0));
                    s.cost = Distribution::point(e.cost.max(0.0));
                    s.duration_s = Distribution::point(e.duration_s.max(0.0));
                }
                None => s.quality = Distribution::point(0.0),
            }
        }
    }

    /// Assigns a method to an agent.
    pub fn assign(&mut self, id: NodeId, agent: &str) {
        if let Some(Some(s)) = self.methods.get_mut(id.0) {
            s.agent = agent.to_string();
        }
    }
}
