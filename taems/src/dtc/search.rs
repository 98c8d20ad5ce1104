//! The exact best alternatives by branch and bound, and plain enumeration of them all.
//!
//! An alternative is fixed by the choices at the tasks whose QAF picks children
//! (one child for q_max-like QAFs, a non-empty subset for q_sum). The choices are
//! decision variables visited in depth-first order; a partial assignment is bounded by
//! an optimistic quality (undecided subtrees at their best, enables assumed met until
//! the enabler is surely out, facilitation assumed, hindering ignored), a
//! pessimistic-free cost and duration (only what is surely included), and the rating
//! is monotone in those, so pruning a branch whose bound is below the k-th best rating
//! found never loses an optimum (see `bound`). The tightest of these bounds is
//! Lagrangian (see `dual`): it prices the two things that couple otherwise separate
//! choices, the makespan (a max over agents) and enables between branches.

use super::alternative::Alternative;
use super::bound::Scratch;
use super::criteria::Criteria;
use super::dual::Prices;
use super::problem::Problem;
use super::stats::Stats;
use crate::model::Tree;

/// Price updates of the root's bound (see `Problem::dual_bound`).
const ROOT_DUAL_STEPS: usize = 200;
/// Steps of a branch's bound, from its parent's prices.
const BRANCH_DUAL_STEPS: usize = 2;

/// Why no alternative could be given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DtcError {
    /// Every way of doing the root gives quality 0.
    #[error("no alternative gives the root quality > 0")]
    NoAlternative,
    /// Enumeration asked for more alternatives than the limit.
    #[error("more than {0} alternatives; raise the limit or use the best-k search")]
    TooMany(usize),
}

struct Best {
    k: usize,
    found: Vec<Alternative>,
}

impl Best {
    fn is_full(&self) -> bool {
        self.found.len() >= self.k
    }
    /// A completion no better than the k-th best found would not be kept: ties
    /// with it are pruned too (the first one found stays).
    fn prune_at(&self) -> f64 {
        if self.is_full() { self.threshold() + 1e-12 } else { f64::NEG_INFINITY }
    }
    fn threshold(&self) -> f64 {
        if self.found.len() < self.k { f64::NEG_INFINITY } else { self.found[self.found.len() - 1].rating }
    }
    fn offer(&mut self, a: Alternative) {
        if a.rating <= self.threshold() && self.found.len() >= self.k {
            return;
        }
        if self.found.iter().any(|b| b.methods == a.methods) {
            return;
        }
        let at = self.found.partition_point(|b| b.rating >= a.rating);
        self.found.insert(at, a);
        self.found.truncate(self.k);
    }
}

fn branch(p: &Problem<'_>, scratch: &mut Scratch, values: &mut Vec<u32>, i: usize, prices: &Prices, fixed: &mut Vec<Option<u32>>, best: &mut Best) {
    if i == p.vars.len() {
        if let Some(a) = p.alternative(values) {
            best.offer(a);
        }
        return;
    }
    if !p.relevant(values, i) {
        values[i] = 0;
        branch(p, scratch, values, i + 1, prices, fixed, best);
        return;
    }
    if let Some(v) = fixed[i] {
        values[i] = v;
        branch(p, scratch, values, i + 1, prices, fixed, best);
        return;
    }
    let mut newly = Vec::new();
    if best.is_full() {
        for (j, v) in p.fixable(scratch, values, i, prices, best.prune_at()) {
            if fixed[j].is_none() {
                fixed[j] = Some(v);
                newly.push(j);
            }
        }
    }
    if let Some(v) = fixed[i] {
        values[i] = v;
        branch(p, scratch, values, i + 1, prices, fixed, best);
    } else {
        let mut options: Vec<(f64, u32, Prices)> = (0..p.domain(i))
            .map(|v| {
                values[i] = v;
                let mut pr = prices.clone();
                (p.bound(scratch, values, i + 1, &mut pr, BRANCH_DUAL_STEPS), v, pr)
            })
            .collect();
        options.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        for (bound, v, pr) in options {
            if bound == f64::NEG_INFINITY || bound <= best.prune_at() {
                break;
            }
            values[i] = v;
            branch(p, scratch, values, i + 1, &pr, fixed, best);
        }
    }
    for j in newly {
        fixed[j] = None;
    }
}

/// The `k` best alternatives of the root by rating, best first (exact).
pub fn best_alternatives(tree: &Tree, stats: &Stats, criteria: &Criteria, k: usize) -> Result<Vec<Alternative>, DtcError> {
    let p = Problem::new(tree, stats, criteria);
    let mut best = Best { k: k.max(1), found: Vec::new() };
    let mut values = vec![0; p.vars.len()];
    let mut prices = Prices::new(&p);
    let mut scratch = Scratch::new(&p);
    p.bound(&mut scratch, &values, 0, &mut prices, ROOT_DUAL_STEPS);
    for candidate in p.candidates.take() {
        if let Some(a) = p.alternative(&candidate) {
            best.offer(a);
        }
    }
    let mut fixed = vec![None; p.vars.len()];
    branch(&p, &mut scratch, &mut values, 0, &prices, &mut fixed, &mut best);
    if best.found.is_empty() {
        return Err(DtcError::NoAlternative);
    }
    Ok(best.found)
}

/// The single best alternative.
pub fn best_alternative(tree: &Tree, stats: &Stats, criteria: &Criteria) -> Result<Alternative, DtcError> {
    best_alternatives(tree, stats, criteria, 1).map(|mut v| v.remove(0))
}

/// Every alternative (quality > 0), rated, best first; fails beyond `limit` of them.
pub fn all_alternatives(tree: &Tree, stats: &Stats, criteria: &Criteria, limit: usize) -> Result<Vec<Alternative>, DtcError> {
    let p = Problem::new(tree, stats, criteria);
    let mut out: Vec<Alternative> = Vec::new();
    let mut values = vec![0u32; p.vars.len()];
    loop {
        if let Some(a) = p.alternative(&values) {
            if !out.iter().any(|b| b.methods == a.methods) {
                if out.len() >= limit {
                    return Err(DtcError::TooMany(limit));
                }
                out.push(a);
            }
        }
        // Odometer increment over all variables.
        let mut i = 0;
        loop {
            if i == values.len() {
                out.sort_by(|a, b| b.rating.total_cmp(&a.rating));
                if out.is_empty() {
                    return Err(DtcError::NoAlternative);
                }
                return Ok(out);
            }
            values[i] += 1;
            if values[i] < p.domain(i) {
                break;
            }
            values[i] = 0;
            i += 1;
        }
    }
}
