//! Exact values of a full assignment: its active nodes, interrelationships and
//! resource limits applied, rated as an [`Alternative`].

use super::alternative::Alternative;
use super::criteria::Criteria;
use super::problem::Problem;
use super::stats::Stats;
use crate::distribution::Distribution;
use crate::model::{NodeId, Tree};
use crate::nle::{self, Qcd};
use crate::qaf::Choice;

/// Support points kept when distributions are combined for certainty ratings.
const CLUSTER_POINTS: usize = 16;

impl Problem<'_> {
    /// The set of active nodes of a full assignment (None if a subset choice is empty).
    fn active(&self, values: &[u32]) -> Option<Vec<bool>> {
        let reach = self.reach(values, self.vars.len());
        for (i, var) in self.vars.iter().enumerate() {
            if var.child == Some(0) && reach[var.task.0] == Some(true) {
                let k = self.tree.children(var.task).len();
                if (0..k).all(|j| values[i + j] == 0) {
                    return None;
                }
            }
        }
        Some(reach.into_iter().map(|r| r == Some(true)).collect())
    }

    /// Exact expected values of an active set: enables, facilitation, hindering and
    /// resource limits applied until the achieved set is stable.
    fn evaluate(&self, active: &[bool]) -> (Vec<f64>, Vec<Qcd>) {
        let n = self.tree.nodes.len();
        let mut achieves: Vec<f64> = active.iter().map(|&a| if a { 1.0 } else { 0.0 }).collect();
        let mut q = vec![0.0; n];
        let mut eff = vec![Qcd::default(); n];
        let passes = self.tree.nles.len() + 2;
        for _ in 0..passes {
            for &id in &self.post_order {
                if !active[id.0] {
                    q[id.0] = 0.0;
                    continue;
                }
                match self.tree.qaf(id) {
                    None => {
                        let mut x = self.base[id.0];
                        for &k in &self.affecting[id.0] {
                            let e = &self.tree.nles[k];
                            let src = e.from_node().map_or(0.0, |s| achieves[s.0]);
                            x = nle::apply_fired(x, &e.kind, nle::fire_probability(self.tree, e, src));
                        }
                        eff[id.0] = x;
                        q[id.0] = x.quality;
                    }
                    Some(qaf) => {
                        let kids = self.tree.children(id);
                        let chosen: Vec<f64> = match qaf.choice() {
                            Choice::All => kids.iter().map(|c| q[c.0] * self.tree.node(*c).weight).collect(),
                            _ => kids.iter().filter(|c| active[c.0]).map(|c| q[c.0] * self.tree.node(*c).weight).collect(),
                        };
                        q[id.0] = qaf.combine_expected(&chosen);
                    }
                }
            }
            let next: Vec<f64> = (0..n).map(|i| if active[i] && q[i] > 0.0 { 1.0 } else { 0.0 }).collect();
            if next == achieves {
                break;
            }
            achieves = next;
        }
        if !self.tree.resources.is_empty() {
            let executed: Vec<(NodeId, f64)> = (0..n)
                .filter(|&i| active[i] && self.stats.get(NodeId(i)).is_some())
                .map(|i| (NodeId(i), eff[i].duration_s))
                .collect();
            let levels = nle::resource_levels(self.tree, &executed);
            for &(m, _) in &executed {
                eff[m.0] = nle::apply_limits(self.tree, m, eff[m.0], &levels);
                q[m.0] = eff[m.0].quality;
            }
            // Re-accumulate qualities after limits.
            for &id in &self.post_order {
                if let (true, Some(qaf)) = (active[id.0], self.tree.qaf(id)) {
                    let kids = self.tree.children(id);
                    let chosen: Vec<f64> = match qaf.choice() {
                        Choice::All => kids.iter().map(|c| q[c.0] * self.tree.node(*c).weight).collect(),
                        _ => kids.iter().filter(|c| active[c.0]).map(|c| q[c.0] * self.tree.node(*c).weight).collect(),
                    };
                    q[id.0] = qaf.combine_expected(&chosen);
                }
            }
        }
        (q, eff)
    }

    pub(super) fn alternative(&self, values: &[u32]) -> Option<Alternative> {
        let active = self.active(values)?;
        let (q, eff) = self.evaluate(&active);
        let quality = q[self.tree.root.0];
        if quality <= 0.0 {
            return None;
        }
        let methods: Vec<NodeId> =
            self.tree.methods_in_order().into_iter().filter(|m| active[m.0]).collect();
        let cost: f64 = methods.iter().map(|m| eff[m.0].cost).sum();
        let mut per_agent = vec![0.0; self.n_agents];
        for m in &methods {
            per_agent[self.agent_index[m.0]] += eff[m.0].duration_s;
        }
        let duration_s = per_agent.iter().copied().fold(0.0, f64::max);
        let certainty = if self.criteria.wants_certainty() { self.certainty(&active, &methods) } else { (0.0, 0.0, 0.0) };
        let rating = self.criteria.rate(quality, cost, duration_s, &self.ranges, certainty);
        let mut choices = Vec::new();
        for &id in self.post_order.iter().rev() {
            if active[id.0] && self.var_of[id.0] != usize::MAX {
                let kids: Vec<NodeId> = self.tree.children(id).iter().copied().filter(|c| active[c.0]).collect();
                choices.push((id, kids));
            }
        }
        Some(Alternative { methods, choices, quality, cost, duration_s, rating })
    }

    /// P(meeting each threshold) (or P(better than the mean) when no threshold is set),
    /// from the combined distributions of the active set.
    fn certainty(&self, active: &[bool], methods: &[NodeId]) -> (f64, f64, f64) {
        let n = self.tree.nodes.len();
        let mut qd: Vec<Option<Distribution>> = vec![None; n];
        for &id in &self.post_order {
            if !active[id.0] {
                continue;
            }
            let d = match self.tree.qaf(id) {
                None => self.stats.get(id).map(|s| s.quality.clone()).unwrap_or_default(),
                Some(qaf) => {
                    let kids = self.tree.children(id);
                    let chosen: Vec<Distribution> = kids
                        .iter()
                        .filter(|c| qaf.choice() == Choice::All || active[c.0])
                        .map(|c| qd[c.0].clone().unwrap_or_default().scale(self.tree.node(*c).weight))
                        .collect();
                    qaf.combine_distributions(&chosen).cluster(CLUSTER_POINTS)
                }
            };
            qd[id.0] = Some(d);
        }
        let quality = qd[self.tree.root.0].clone().unwrap_or_default();
        let mut cost = Distribution::point(0.0);
        let mut per_agent = vec![Distribution::point(0.0); self.n_agents];
        for &m in methods {
            if let Some(s) = self.stats.get(m) {
                cost = Distribution::sum_of([&cost, &s.cost]).cluster(CLUSTER_POINTS);
                let a = &mut per_agent[self.agent_index[m.0]];
                *a = Distribution::sum_of([&*a, &s.duration_s]).cluster(CLUSTER_POINTS);
            }
        }
        let duration = Distribution::max_of(&per_agent).cluster(CLUSTER_POINTS);
        let t = &self.criteria.threshold;
        (
            quality.prob_at_least(t.quality_min.unwrap_or(quality.expected())),
            cost.prob_at_most(t.cost_max.unwrap_or(cost.expected())),
            duration.prob_at_most(t.duration_max.unwrap_or(duration.expected())),
        )
    }
}

/// Expected quality/cost/duration of an arbitrary set of methods (as if exactly those
/// ran): tasks under an AND-like QAF with a missing child achieve 0, an enabled method
/// whose enabler is missing achieves 0.
pub fn evaluate_methods(tree: &Tree, stats: &Stats, methods: &[NodeId]) -> Qcd {
    let criteria = Criteria::default();
    let p = Problem::new(tree, stats, &criteria);
    let n = tree.nodes.len();
    let mut active = vec![false; n];
    for m in methods {
        active[m.0] = true;
    }
    for &id in &p.post_order {
        if tree.qaf(id).is_some() {
            active[id.0] = tree.children(id).iter().any(|c| active[c.0]);
        }
    }
    let (q, eff) = p.evaluate(&active);
    let mut per_agent = vec![0.0; p.n_agents];
    for m in methods {
        per_agent[p.agent_index[m.0]] += eff[m.0].duration_s;
    }
    Qcd {
        quality: q[tree.root.0],
        cost: methods.iter().map(|m| eff[m.0].cost).sum(),
        duration_s: per_agent.iter().copied().fold(0.0, f64::max),
    }
}
