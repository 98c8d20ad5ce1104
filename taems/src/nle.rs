//! Effects of interrelationships on a method's quality, cost and duration.

use crate::model::{Endpoint, NleKind, NodeId, Powers, Tree, UseModel};
use serde::{Deserialize, Serialize};

/// Expected quality, cost and duration of a method or alternative.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Qcd {
    /// Expected quality.
    pub quality: f64,
    /// Expected cost.
    pub cost: f64,
    /// Expected duration, seconds.
    pub duration_s: f64,
}

/// Expected value of the three powers.
fn power_ev(p: &Powers) -> (f64, f64, f64) {
    (p.quality.expected(), p.duration.expected(), p.cost.expected())
}

/// Facilitation: quality × (1 + qp), duration × max(0, 1 − dp), cost × max(0, 1 − cp).
pub fn facilitate(x: Qcd, p: &Powers) -> Qcd {
    let (qp, dp, cp) = power_ev(p);
    Qcd {
        quality: x.quality * (1.0 + qp),
        duration_s: x.duration_s * (1.0 - dp).max(0.0),
        cost: x.cost * (1.0 - cp).max(0.0),
    }
}

/// Hindering (and limits): quality × max(0, 1 − qp), duration × (1 + dp), cost × (1 + cp).
pub fn hinder(x: Qcd, p: &Powers) -> Qcd {
    let (qp, dp, cp) = power_ev(p);
    Qcd {
        quality: x.quality * (1.0 - qp).max(0.0),
        duration_s: x.duration_s * (1.0 + dp),
        cost: x.cost * (1.0 + cp),
    }
}

/// Blends an effect that happens with probability `p`: `p·with + (1 − p)·without`.
fn blend(p: f64, with: Qcd, without: Qcd) -> Qcd {
    Qcd {
        quality: p * with.quality + (1.0 - p) * without.quality,
        cost: p * with.cost + (1.0 - p) * without.cost,
        duration_s: p * with.duration_s + (1.0 - p) * without.duration_s,
    }
}

/// What is known about the other nodes when a method's effective values are computed.
pub trait NleContext {
    /// Probability the node achieves quality > 0 (0 if it is not part of the plan).
    fn achieves(&self, node: NodeId) -> f64;
}

/// Probability that NLE `i` fires given the source achieves quality: the density of its
/// `from_outcome` when the source is a method, else 1.
fn outcome_probability(tree: &Tree, source: NodeId, from_outcome: Option<&str>) -> f64 {
    match (from_outcome, tree.method(source)) {
        (Some(name), Some(m)) => m.outcome_density(name),
        _ => 1.0,
    }
}

/// Whether `node` is `target` or lies under it.
fn is_under(tree: &Tree, node: NodeId, target: NodeId) -> bool {
    // Up a chain of single parents without allocating (most nodes have one);
    // the general walk only where a node is shared.
    let mut n = node;
    loop {
        if n == target {
            return true;
        }
        match tree.node(n).supertasks.as_slice() {
            [] => return false,
            [parent] => n = *parent,
            _ => break,
        }
    }
    let mut stack = vec![n];
    let mut seen = vec![false; tree.nodes.len()];
    while let Some(n) = stack.pop() {
        if n == target {
            return true;
        }
        if !std::mem::replace(&mut seen[n.0], true) {
            stack.extend(tree.node(n).supertasks.iter().copied());
        }
    }
    false
}

/// Applies one node-to-node NLE that fires with probability `fires` (0 for none).
pub fn apply_fired(x: Qcd, kind: &NleKind, fires: f64) -> Qcd {
    match kind {
        NleKind::Enables => Qcd { quality: x.quality * fires, ..x },
        NleKind::Facilitates(p) => blend(fires, facilitate(x, p), x),
        NleKind::Hinders(p) => blend(fires, hinder(x, p), x),
        NleKind::Disables | NleKind::Consumes(_) | NleKind::Produces(_) | NleKind::Limits(_) => x,
    }
}

/// Probability an NLE fires when its source achieves quality with probability
/// `source_achieves`: that times the density of its `from_outcome`, if any.
pub fn fire_probability(tree: &Tree, nle: &crate::model::Nle, source_achieves: f64) -> f64 {
    match nle.from_node() {
        Some(src) => source_achieves * outcome_probability(tree, src, nle.from_outcome.as_deref()),
        None => 0.0,
    }
}

/// For every node, the node-to-node NLEs that target it or one of its ancestors.
pub fn affecting(tree: &Tree) -> Vec<Vec<usize>> {
    // Down from each target, so the cost is the targets' subtrees, not nodes × NLEs.
    let mut out = vec![Vec::new(); tree.nodes.len()];
    let mut mark = vec![usize::MAX; tree.nodes.len()];
    for (k, e) in tree.nles.iter().enumerate() {
        let (Some(_), Some(to)) = (e.from_node(), e.to_node()) else { continue };
        let mut stack = vec![to];
        while let Some(n) = stack.pop() {
            if std::mem::replace(&mut mark[n.0], k) == k {
                continue;
            }
            out[n.0].push(k);
            stack.extend(tree.children(n).iter().copied());
        }
    }
    out
}

/// Effective expected values of `method` with every node-to-node NLE that targets it (or
/// an ancestor) applied: enables zero its quality unless the source achieves quality;
/// facilitates/hinders apply in proportion to the chance that they fire. Disables are
/// left to the scheduler (the target is ordered before its disabler).
pub fn effective(tree: &Tree, method: NodeId, base: Qcd, ctx: &dyn NleContext) -> Qcd {
    let mut x = base;
    for e in &tree.nles {
        let (Endpoint::Node(from), Endpoint::Node(to)) = (e.from, e.to) else { continue };
        if !is_under(tree, method, to) {
            continue;
        }
        let fires = ctx.achieves(from) * outcome_probability(tree, from, e.from_outcome.as_deref());
        x = apply_fired(x, &e.kind, fires);
    }
    x
}

/// Resource levels after the given methods ran with the given expected durations:
/// consumes take, produces add (per second of duration or per execution).
pub fn resource_levels(tree: &Tree, executed: &[(NodeId, f64)]) -> Vec<f64> {
    if tree.resources.is_empty() {
        return Vec::new();
    }
    let mut levels: Vec<f64> = tree.resources.iter().map(|r| r.state).collect();
    for e in &tree.nles {
        let (sign, usage) = match &e.kind {
            NleKind::Consumes(u) => (-1.0, u),
            NleKind::Produces(u) => (1.0, u),
            _ => continue,
        };
        let (Endpoint::Node(from), Endpoint::Resource(r)) = (e.from, e.to) else { continue };
        for &(m, duration_s) in executed.iter().filter(|(m, _)| is_under(tree, *m, from)) {
            let _ = m;
            let amount = usage.amount.expected();
            let total = match usage.model {
                UseModel::PerTimeUnit => amount * duration_s,
                UseModel::DurationIndependent => amount,
            };
            let p = outcome_probability(tree, from, e.from_outcome.as_deref());
            levels[r] += sign * total * p;
        }
    }
    levels
}

/// Applies the `limits` of every resource that `levels` leave insufficient to `method`.
pub fn apply_limits(tree: &Tree, method: NodeId, x: Qcd, levels: &[f64]) -> Qcd {
    let mut x = x;
    if levels.is_empty() {
        return x;
    }
    for e in &tree.nles {
        let NleKind::Limits(p) = &e.kind else { continue };
        let (Endpoint::Resource(r), Endpoint::Node(to)) = (e.from, e.to) else { continue };
        if is_under(tree, method, to) && !tree.resources[r].sufficient(levels[r]) {
            x = hinder(x, p);
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distribution::Distribution;

    fn powers(q: f64, d: f64, c: f64) -> Powers {
        Powers { quality: Distribution::point(q), duration: Distribution::point(d), cost: Distribution::point(c) }
    }
    const X: Qcd = Qcd { quality: 10.0, cost: 4.0, duration_s: 20.0 };

    #[test]
    fn facilitates_raises_quality_cuts_time_and_cost() {
        let y = facilitate(X, &powers(0.5, 0.25, 0.5));
        assert_eq!(y, Qcd { quality: 15.0, cost: 2.0, duration_s: 15.0 });
        // Powers above 1 never make durations negative.
        let z = facilitate(X, &powers(0.0, 2.0, 3.0));
        assert_eq!((z.duration_s, z.cost), (0.0, 0.0));
    }

    #[test]
    fn hinders_is_the_mirror() {
        let y = hinder(X, &powers(0.5, 0.25, 0.5));
        assert_eq!(y, Qcd { quality: 5.0, cost: 6.0, duration_s: 25.0 });
        assert_eq!(hinder(X, &powers(2.0, 0.0, 0.0)).quality, 0.0);
    }

    #[test]
    fn blend_is_linear() {
        let y = blend(0.25, Qcd { quality: 4.0, cost: 0.0, duration_s: 0.0 }, Qcd::default());
        assert_eq!(y.quality, 1.0);
    }
}
