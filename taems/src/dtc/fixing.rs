//! Reduced-cost fixing: the undecided choices whose switch away from the Lagrangian
//! maximiser's child would cost a branch more than it can gain.

use super::bound::Scratch;
use super::dual::Prices;
use super::problem::Problem;

impl Problem<'_> {
    /// The undecided choices a branch need not try: with the branch's prices, a
    /// choice under a chain of sums (whose value change reaches the root unchanged)
    /// that loses more than the bound's margin over `threshold` when switched away
    /// from the prices' favourite child stays at that child (reduced-cost fixing).
    pub(super) fn fixable(&self, scratch: &mut Scratch, values: &[u32], decided: usize, prices: &Prices, threshold: f64) -> Vec<(usize, u32)> {
        self.optimistic(scratch, values, decided);
        let Scratch { q, c, d, dual, .. } = scratch;
        let r = self.tree.root.0;
        let mut out = Vec::new();
        if q[r] > 0.0 {
            dual.prices.clone_from(prices);
            let root = self.dual_pass(values, decided, (q, c, d), dual);
            let totals = self.root_totals(q, c, d);
            let certainty = self.certainty_bound();
            for (j, var) in self.vars.iter().enumerate().skip(decided) {
                let t = var.task;
                if var.child.is_some() || !self.sum_chain[t.0] || self.ancestors[t.0].iter().chain([&t]).any(|a| dual.capped[a.0]) {
                    continue;
                }
                let kids = self.tree.children(t);
                let Some(favourite) = (0..kids.len()).max_by(|&a, &b| dual.alive[kids[a].0].total_cmp(&dual.alive[kids[b].0]).then(b.cmp(&a))) else {
                    continue;
                };
                let runner_up = (0..kids.len()).filter(|&k| k != favourite).map(|k| dual.alive[kids[k].0]).fold(f64::NEG_INFINITY, f64::max);
                let switched = root - (dual.alive[kids[favourite].0] - runner_up);
                if self.criteria.rate_linear(switched, true, totals, &self.ranges, certainty) <= threshold {
                    out.push((j, favourite as u32));
                }
            }
        }
        out
    }
}
