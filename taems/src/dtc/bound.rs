//! The upper bound of the rating over the completions of a partial assignment: the
//! tightest of the optimistic totals, their linear value and the Lagrangian bound.

use super::dual::{Dual, Prices};
use super::problem::Problem;
use crate::qaf::Choice;

/// Buffers of one bound, owned by the search and reused between calls (a bound is
/// computed hundreds of times per search).
pub(super) struct Scratch {
    pub(super) q: Vec<f64>,
    pub(super) c: Vec<f64>,
    pub(super) d: Vec<f64>,
    lin: Vec<f64>,
    pub(super) dual: Dual,
}

impl Scratch {
    pub(super) fn new(p: &Problem<'_>) -> Scratch {
        let n = p.tree.nodes.len();
        let z = vec![0.0; n];
        Scratch { q: z.clone(), c: z.clone(), d: vec![0.0; n * p.n_agents], lin: z, dual: Dual::new(p, Prices::new(p)) }
    }
}

impl Problem<'_> {
    /// Upper bound of the rating over all completions of a partial assignment: the
    /// best quality, least cost and least per-agent durations any completion can have.
    pub(super) fn bound(&self, scratch: &mut Scratch, values: &[u32], decided: usize, prices: &mut Prices, steps: usize) -> f64 {
        self.optimistic(scratch, values, decided);
        let Scratch { q, c, d, lin, dual } = scratch;
        let r = self.tree.root.0;
        if q[r] <= 0.0 {
            return f64::NEG_INFINITY;
        }
        let totals = self.root_totals(q, c, d);
        let certainty = self.certainty_bound();
        // Both are upper bounds; the linear one does not pair the best quality of
        // one choice with the least cost of another.
        let plain = self.criteria.rate(totals.0, totals.1, totals.2, &self.ranges, certainty);
        let linear = self.criteria.rate_linear(lin[r], false, totals, &self.ranges, certainty);
        let dual = self.dual_bound(values, decided, (q, c, d), prices, steps, dual);
        let with_duration = self.criteria.rate_linear(dual, true, totals, &self.ranges, certainty);
        plain.min(linear).min(with_duration)
    }

    /// The root's optimistic quality, cost and makespan.
    pub(super) fn root_totals(&self, q: &[f64], c: &[f64], d: &[f64]) -> (f64, f64, f64) {
        let (na, r) = (self.n_agents, self.tree.root.0);
        (q[r], c[r], d[r * na..(r + 1) * na].iter().copied().fold(0.0, f64::max))
    }

    /// Certainty at its best (1) when it is rated: bounds assume it.
    pub(super) fn certainty_bound(&self) -> (f64, f64, f64) {
        if self.criteria.wants_certainty() { (1.0, 1.0, 1.0) } else { (0.0, 0.0, 0.0) }
    }

    /// The optimistic quality, cost, durations and linear value of every node
    /// under a partial assignment (into `scratch`).
    pub(super) fn optimistic(&self, scratch: &mut Scratch, values: &[u32], decided: usize) {
        let na = self.n_agents;
        let Scratch { q, c, d, lin, .. } = scratch;
        // Nodes under a `plain_and` task keep their static values: skip them.
        let reach = if self.enabled_inside[self.tree.root.0] { self.reach_over(&self.dual_order, values, decided) } else { Vec::new() };
        let (mut chosen, mut incs) = (Vec::new(), Vec::new());
        let (mut dur, mut maybe_d) = (vec![0.0; na], vec![0.0; na]);
        for &id in &self.dual_order {
            let i = id.0;
            if self.min_var[i] >= decided && !self.enabled_inside[i] {
                q[i] = self.q_hi[i];
                c[i] = self.c_lo[i];
                d[i * na..(i + 1) * na].copy_from_slice(&self.d_lo[i * na..(i + 1) * na]);
                lin[i] = self.lin_hi[i];
                continue;
            }
            let Some(qaf) = self.tree.qaf(id) else {
                // A method some of whose enablers are surely left out achieves nothing.
                let disabled = self.pairs_into[i].iter().any(|&j| reach[self.enable_pairs[j].0 .0] == Some(false));
                q[i] = if disabled { 0.0 } else { self.q_hi[i] };
                c[i] = self.c_lo[i];
                d[i * na..(i + 1) * na].copy_from_slice(&self.d_lo[i * na..(i + 1) * na]);
                lin[i] = self.alpha * q[i] - self.beta * c[i];
                continue;
            };
            let kids = self.tree.children(id);
            chosen.clear();
            incs.clear();
            dur.fill(0.0);
            maybe_d.fill(f64::INFINITY);
            let mut cost = 0.0;
            let mut maybe_c = f64::INFINITY;
            let mut any_sure = false;
            for (k, &ch) in kids.iter().enumerate() {
                let w = self.tree.node(ch).weight;
                let inc = match qaf.choice() {
                    Choice::All => Some(true),
                    _ => self.includes(values, decided, id, k),
                };
                incs.push(inc);
                if inc == Some(false) {
                    continue;
                }
                chosen.push(q[ch.0] * w);
                let cd = &d[ch.0 * na..(ch.0 + 1) * na];
                if inc == Some(true) {
                    any_sure = true;
                    cost += c[ch.0];
                    for a in 0..na {
                        dur[a] += cd[a];
                    }
                } else {
                    maybe_c = maybe_c.min(c[ch.0]);
                    for a in 0..na {
                        maybe_d[a] = maybe_d[a].min(cd[a]);
                    }
                }
            }
            // One undecided child at least will be taken when none is sure.
            if !any_sure && maybe_c.is_finite() {
                cost += maybe_c;
                for a in 0..na {
                    dur[a] += maybe_d[a];
                }
            }
            q[i] = match qaf.choice() {
                Choice::One => chosen.iter().copied().fold(0.0, f64::max),
                _ => qaf.combine_expected(&chosen),
            };
            if self.has_shared[i] {
                // Shared descendants could be counted twice: stay optimistic.
                cost = 0.0;
                dur.iter_mut().for_each(|x| *x = 0.0);
            }
            c[i] = cost;
            d[i * na..(i + 1) * na].copy_from_slice(&dur);
            lin[i] = self.linear_hi(id, &incs, lin, self.alpha * q[i] - self.beta * c[i]);
        }
    }
}
