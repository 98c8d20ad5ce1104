//! Tasks, methods, outcomes and resources.

use crate::distribution::Distribution;
use crate::qaf::Qaf;

/// Index of a node in [`crate::Tree::nodes`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(pub usize);

/// A task or a method.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// Unique label.
    pub label: String,
    /// Human wording (defaults to the label).
    pub name: String,
    /// Parents (a DAG: several are allowed).
    pub supertasks: Vec<NodeId>,
    /// Own earliest start time, seconds.
    pub earliest_start_s: Option<f64>,
    /// Own deadline, seconds.
    pub deadline_s: Option<f64>,
    /// Weighting factor applied by the parent's QAF (default 1).
    pub weight: f64,
    /// Task or method specifics.
    pub kind: NodeKind,
}

/// What a node is.
#[derive(Debug, Clone, PartialEq)]
pub enum NodeKind {
    /// An inner node whose quality comes from its children.
    Task(Task),
    /// An executable leaf.
    Method(Method),
}

/// A task: a QAF over ordered subtasks.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// How children's qualities combine.
    pub qaf: Qaf,
    /// Children in listed order.
    pub subtasks: Vec<NodeId>,
}

/// A method: an action one of `agents` executes.
#[derive(Debug, Clone, PartialEq)]
pub struct Method {
    /// Agents able to execute it (more than one = redundant; a referee picks one).
    pub agents: Vec<String>,
    /// Possible outcomes; densities sum to 1.
    pub outcomes: Vec<Outcome>,
}

/// One possible outcome of a method.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// Outcome name (NLEs may fire only for a named outcome).
    pub name: String,
    /// Probability of this outcome.
    pub density: f64,
    /// Quality achieved.
    pub quality: Distribution,
    /// Duration, seconds.
    pub duration_s: Distribution,
    /// Cost.
    pub cost: Distribution,
}

impl Method {
    /// The outcomes collapsed into one: mixture of quality, duration and cost.
    pub fn global_outcome(&self) -> (Distribution, Distribution, Distribution) {
        let q: Vec<(f64, &Distribution)> = self.outcomes.iter().map(|o| (o.density, &o.quality)).collect();
        let d: Vec<(f64, &Distribution)> = self.outcomes.iter().map(|o| (o.density, &o.duration_s)).collect();
        let c: Vec<(f64, &Distribution)> = self.outcomes.iter().map(|o| (o.density, &o.cost)).collect();
        (Distribution::mixture(&q), Distribution::mixture(&d), Distribution::mixture(&c))
    }

    /// Probability of the named outcome (0 if there is none of that name).
    pub fn outcome_density(&self, name: &str) -> f64 {
        self.outcomes.iter().filter(|o| o.name == name).map(|o| o.density).sum()
    }
}

/// A consumable or non-consumable resource.
#[derive(Debug, Clone, PartialEq)]
pub struct Resource {
    /// Unique label.
    pub label: String,
    /// Consumable resources keep what is taken; non-consumable ones return to `state`.
    pub consumable: bool,
    /// Initial amount.
    pub state: f64,
    /// At or below this the resource is insufficient.
    pub depleted_at: f64,
    /// At or above this the resource is overloaded.
    pub overloaded_at: f64,
}

impl Resource {
    /// Whether `level` is inside (depleted_at, overloaded_at).
    pub fn sufficient(&self, level: f64) -> bool {
        level > self.depleted_at && level < self.overloaded_at
    }
}
