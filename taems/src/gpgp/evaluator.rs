//! Where estimates of a method's quality, cost and duration come from.

use std::collections::BTreeSet;

use crate::dtc::Estimate;
use crate::model::{NodeId, Tree};

/// Estimates the methods an agent owns (the owner implements it, e.g. with a path
/// planner and the vehicle's state). `None` means the agent cannot do the method.
pub trait Evaluator {
    /// Estimate of `method` of `tree`, done by this agent.
    fn evaluate(&mut self, tree: &Tree, method: NodeId) -> Option<Estimate>;

    /// Called when a new replanning epoch begins, before any method is evaluated again:
    /// an evaluator that caches must forget and re-cost from the vehicle's state now.
    /// `excluded` are the methods nobody can do any more (they will not be asked for).
    fn begin_epoch(&mut self, _epoch: u32, _excluded: &BTreeSet<String>) {}
}

/// Takes every estimate from the mission file: the expected values of the method's
/// outcomes.
#[derive(Debug, Clone, Copy, Default)]
pub struct FileEvaluator;

impl Evaluator for FileEvaluator {
    fn evaluate(&mut self, tree: &Tree, method: NodeId) -> Option<Estimate> {
        let m = tree.method(method)?;
        let (q, d, c) = m.global_outcome();
        Some(Estimate { quality: q.expected(), cost: c.expected(), duration_s: d.expected() })
    }
}

impl<F> Evaluator for F
where
    F: FnMut(&Tree, NodeId) -> Option<Estimate>,
{
    fn evaluate(&mut self, tree: &Tree, method: NodeId) -> Option<Estimate> {
        self(tree, method)
    }
}
