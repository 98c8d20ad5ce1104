//! Alternatives and the exact best ones by branch and bound.
//!
//! An alternative is fixed by the choices at the tasks whose QAF picks children
//! (one child for q_max-like QAFs, a non-empty subset for q_sum). The choices are
//! decision variables visited in depth-first order; a partial assignment is bounded by
//! an optimistic quality (undecided subtrees at their best, enables assumed met,
//! facilitation assumed, hindering ignored), a pessimistic-free cost and duration
//! (only what is surely included), and the rating is monotone in those, so pruning a
//! branch whose bound is below the k-th best rating found never loses an optimum.

use super::criteria::{Criteria, Ranges};
use super::stats::Stats;
use crate::distribution::Distribution;
use crate::model::{NodeId, NodeKind, Tree};
use crate::nle::{self, Qcd};
use crate::qaf::{Choice, Qaf};

/// Support points kept when distributions are combined for certainty ratings.
const CLUSTER_POINTS: usize = 16;

/// A rated alternative.
#[derive(Debug, Clone, PartialEq)]
pub struct Alternative {
    /// Its methods, in depth-first listed order.
    pub methods: Vec<NodeId>,
    /// For each reached choosing task: the chosen children, in listed order.
    pub choices: Vec<(NodeId, Vec<NodeId>)>,
    /// Expected quality (after interrelationships).
    pub quality: f64,
    /// Expected cost.
    pub cost: f64,
    /// Estimated duration: the longest per-agent total (agents work in parallel).
    pub duration_s: f64,
    /// Rating under the criteria.
    pub rating: f64,
}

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

#[derive(Debug, Clone, Copy)]
struct Var {
    task: NodeId,
    /// For a subset choice: the child this variable includes or not.
    child: Option<usize>,
}

/// The precomputed problem: variables, orders, static bounds.
struct Problem<'a> {
    tree: &'a Tree,
    stats: &'a Stats,
    criteria: &'a Criteria,
    vars: Vec<Var>,
    /// First variable index of each task (usize::MAX if none).
    var_of: Vec<usize>,
    /// Smallest variable index in each node's subtree.
    min_var: Vec<usize>,
    post_order: Vec<NodeId>,
    affecting: Vec<Vec<usize>>,
    agent_index: Vec<usize>,
    n_agents: usize,
    base: Vec<Qcd>,
    q_hi: Vec<f64>,
    c_lo: Vec<f64>,
    /// Least per-agent durations of any alternative of each node (n × agents).
    d_lo: Vec<f64>,
    has_shared: Vec<bool>,
    ranges: Ranges,
    /// The rating's weights of quality and cost (see `Criteria::linear_weights`).
    alpha: f64,
    beta: f64,
    /// The weight of duration, spread evenly over the agents (the makespan is at
    /// least the agents' mean busy time).
    gamma_per_agent: f64,
    /// Highest α·q − β·c any alternative of each node can have.
    lin_hi: Vec<f64>,
    /// Highest α·q − β·c − γ·(mean of the agents' durations) of each node.
    lin_d_hi: Vec<f64>,
}

impl<'a> Problem<'a> {
    fn new(tree: &'a Tree, stats: &'a Stats, criteria: &'a Criteria) -> Self {
        let n = tree.nodes.len();
        let mut post_order = Vec::with_capacity(n);
        let mut pre_order = Vec::with_capacity(n);
        let mut seen = vec![false; n];
        let mut stack = vec![(tree.root, false)];
        while let Some((id, expanded)) = stack.pop() {
            if expanded {
                post_order.push(id);
                continue;
            }
            if std::mem::replace(&mut seen[id.0], true) {
                continue;
            }
            pre_order.push(id);
            stack.push((id, true));
            for &c in tree.children(id).iter().rev() {
                if !seen[c.0] {
                    stack.push((c, false));
                }
            }
        }
        let mut vars = Vec::new();
        let mut var_of = vec![usize::MAX; n];
        for &id in &pre_order {
            if let Some(q) = tree.qaf(id) {
                let k = tree.children(id).len();
                match q.choice() {
                    Choice::All => {}
                    Choice::One if k > 1 => {
                        var_of[id.0] = vars.len();
                        vars.push(Var { task: id, child: None });
                    }
                    Choice::One => {}
                    Choice::Subset => {
                        var_of[id.0] = vars.len();
                        for i in 0..k {
                            vars.push(Var { task: id, child: Some(i) });
                        }
                    }
                }
            }
        }
        let agent_index: Vec<usize> = (0..n)
            .map(|i| {
                stats.get(NodeId(i)).and_then(|s| tree.agents.iter().position(|a| *a == s.agent)).unwrap_or(0)
            })
            .collect();
        let base: Vec<Qcd> = (0..n)
            .map(|i| match stats.get(NodeId(i)) {
                Some(s) => Qcd { quality: s.quality.expected(), cost: s.cost.expected(), duration_s: s.duration_s.expected() },
                None => Qcd::default(),
            })
            .collect();
        let affecting = nle::affecting(tree);
        let mut p = Problem {
            tree,
            stats,
            criteria,
            vars,
            var_of,
            min_var: vec![usize::MAX; n],
            post_order,
            affecting,
            agent_index,
            n_agents: tree.agents.len().max(1),
            base,
            q_hi: vec![0.0; n],
            c_lo: vec![0.0; n],
            d_lo: vec![0.0; n * tree.agents.len().max(1)],
            has_shared: vec![false; n],
            ranges: Ranges { quality: (0.0, 1.0), cost: (0.0, 1.0), duration: (0.0, 1.0) },
            alpha: 0.0,
            beta: 0.0,
            gamma_per_agent: 0.0,
            lin_hi: vec![0.0; n],
            lin_d_hi: vec![0.0; n],
        };
        p.static_bounds();
        let (alpha, beta, gamma) = criteria.linear_weights(&p.ranges);
        (p.alpha, p.beta, p.gamma_per_agent) = (alpha, beta, gamma / p.n_agents as f64);
        let (mut lin, mut lin_d) = (vec![0.0; n], vec![0.0; n]);
        let na = p.n_agents;
        for &id in &p.post_order {
            let includes = vec![None; tree.children(id).len()];
            let (q, c) = (p.q_hi[id.0], p.c_lo[id.0]);
            let busy: f64 = p.d_lo[id.0 * na..(id.0 + 1) * na].iter().sum();
            lin[id.0] = p.linear_hi(id, &includes, &lin, p.alpha * q - p.beta * c);
            lin_d[id.0] = p.linear_hi(id, &includes, &lin_d, p.alpha * q - p.beta * c - p.gamma_per_agent * busy);
        }
        (p.lin_hi, p.lin_d_hi) = (lin, lin_d);
        p
    }

    /// Highest linear value (α·q − β·c, maybe − γ·duration) of node `id` given its
    /// children's (`lin`) and which of them are in (`includes`: sure, out, or
    /// undecided), never above `own`, the value at the node's own optimistic
    /// quality, cost and durations. Sums and single choices add or pick their
    /// children's values; any other QAF, weights, or a shared descendant keep `own`.
    fn linear_hi(&self, id: NodeId, includes: &[Option<bool>], lin: &[f64], own: f64) -> f64 {
        let Some(qaf) = self.tree.qaf(id) else { return own };
        let kids = self.tree.children(id);
        if self.has_shared[id.0] || kids.iter().any(|k| (self.tree.node(*k).weight - 1.0).abs() > 1e-12) {
            return own;
        }
        let of = |k: usize| lin[kids[k].0];
        let combined = match qaf {
            Qaf::SumAll | Qaf::SeqSum => (0..kids.len()).map(of).sum::<f64>(),
            Qaf::Max | Qaf::ExactlyOne | Qaf::Last => {
                (0..kids.len()).filter(|&k| includes[k] != Some(false)).map(of).fold(f64::NEG_INFINITY, f64::max)
            }
            Qaf::Sum => {
                let sure: f64 = (0..kids.len()).filter(|&k| includes[k] == Some(true)).map(of).sum();
                let maybe: Vec<f64> = (0..kids.len()).filter(|&k| includes[k].is_none()).map(of).collect();
                let gain: f64 = maybe.iter().map(|v| v.max(0.0)).sum();
                let any_sure = includes.iter().any(|i| *i == Some(true));
                // One child at least is taken.
                if any_sure || maybe.iter().any(|v| *v > 0.0) { sure + gain } else { maybe.iter().copied().fold(f64::NEG_INFINITY, f64::max) }
            }
            _ => return own,
        };
        if combined.is_finite() { combined.min(own) } else { own }
    }

    /// Optimistic per-method values: every facilitation fires, nothing hinders.
    fn optimistic_method(&self, m: NodeId) -> Qcd {
        let mut x = self.base[m.0];
        for &k in &self.affecting[m.0] {
            if let crate::model::NleKind::Facilitates(p) = &self.tree.nles[k].kind {
                x = nle::facilitate(x, p);
            }
        }
        x
    }

    fn static_bounds(&mut self) {
        let n = self.tree.nodes.len();
        let mut c_hi = vec![0.0; n];
        let mut d_hi = vec![0.0; n];
        for &id in &self.post_order.clone() {
            let node = self.tree.node(id);
            self.has_shared[id.0] = node.supertasks.len() > 1;
            self.min_var[id.0] = self.var_of[id.0];
            match &node.kind {
                NodeKind::Method(_) => {
                    let x = self.optimistic_method(id);
                    self.q_hi[id.0] = x.quality;
                    self.c_lo[id.0] = x.cost;
                    self.d_lo[id.0 * self.n_agents + self.agent_index[id.0]] = x.duration_s;
                    c_hi[id.0] = self.base[id.0].cost.max(x.cost) * hinder_bound(self.tree, &self.affecting[id.0], true);
                    d_hi[id.0] = self.base[id.0].duration_s * hinder_bound(self.tree, &self.affecting[id.0], false);
                }
                NodeKind::Task(t) => {
                    let kids = &t.subtasks;
                    for &c in kids {
                        self.min_var[id.0] = self.min_var[id.0].min(self.min_var[c.0]);
                        self.has_shared[id.0] |= self.has_shared[c.0];
                    }
                    let qs: Vec<f64> = kids.iter().map(|c| self.q_hi[c.0] * self.tree.node(*c).weight).collect();
                    let (q, c) = match t.qaf.choice() {
                        Choice::All => (t.qaf.combine_expected(&qs), kids.iter().map(|c| self.c_lo[c.0]).sum()),
                        Choice::One => (
                            qs.iter().copied().fold(0.0, f64::max),
                            kids.iter().map(|c| self.c_lo[c.0]).fold(f64::INFINITY, f64::min),
                        ),
                        Choice::Subset => (t.qaf.combine_expected(&qs), kids.iter().map(|c| self.c_lo[c.0]).fold(f64::INFINITY, f64::min)),
                    };
                    self.q_hi[id.0] = q;
                    self.c_lo[id.0] = if c.is_finite() { c } else { 0.0 };
                    let na = self.n_agents;
                    let mut dl = vec![0.0; na];
                    match t.qaf.choice() {
                        Choice::All => {
                            for c in kids {
                                for a in 0..na {
                                    dl[a] += self.d_lo[c.0 * na + a];
                                }
                            }
                        }
                        Choice::One | Choice::Subset => {
                            dl = vec![f64::INFINITY; na];
                            for c in kids {
                                for a in 0..na {
                                    dl[a] = dl[a].min(self.d_lo[c.0 * na + a]);
                                }
                            }
                        }
                    }
                    if self.has_shared[id.0] {
                        dl = vec![0.0; na];
                        self.c_lo[id.0] = 0.0;
                    }
                    self.d_lo[id.0 * na..(id.0 + 1) * na].copy_from_slice(&dl);
                    c_hi[id.0] = kids.iter().map(|c| c_hi[c.0]).sum();
                    d_hi[id.0] = kids.iter().map(|c| d_hi[c.0]).sum();
                }
            }
        }
        let r = self.tree.root.0;
        self.ranges = Ranges {
            quality: (0.0, self.q_hi[r]),
            cost: (if self.has_shared[r] { 0.0 } else { self.c_lo[r] }, c_hi[r]),
            duration: (0.0, d_hi[r]),
        };
    }

    /// Whether `child` (index in `task`'s list) is included under the assignment;
    /// `None` when it depends on an undecided variable.
    fn includes(&self, values: &[u32], decided: usize, task: NodeId, child: usize) -> Option<bool> {
        let Some(q) = self.tree.qaf(task) else { return Some(false) };
        let v = self.var_of[task.0];
        match q.choice() {
            Choice::All => Some(true),
            Choice::One if v == usize::MAX => Some(true),
            Choice::One => (v < decided).then(|| values[v] as usize == child),
            Choice::Subset => (v + child < decided).then(|| values[v + child] == 1),
        }
    }

    /// Reach of every node: Some(true) surely, Some(false) surely not, None maybe.
    fn reach(&self, values: &[u32], decided: usize) -> Vec<Option<bool>> {
        let n = self.tree.nodes.len();
        let mut reach = vec![Some(false); n];
        reach[self.tree.root.0] = Some(true);
        // Reverse post-order visits parents before children.
        for &id in self.post_order.iter().rev() {
            let r = reach[id.0];
            if r == Some(false) {
                continue;
            }
            for (i, &c) in self.tree.children(id).iter().enumerate() {
                let inc = self.includes(values, decided, id, i);
                let cr = match (r, inc) {
                    (_, Some(false)) => Some(false),
                    (Some(true), Some(true)) => Some(true),
                    _ => None,
                };
                reach[c.0] = match (reach[c.0], cr) {
                    (Some(true), _) | (_, Some(true)) => Some(true),
                    (None, _) | (_, None) => None,
                    _ => Some(false),
                };
            }
        }
        reach
    }

    /// Upper bound of the rating over all completions of a partial assignment: the
    /// best quality, least cost and least per-agent durations any completion can have.
    fn bound(&self, values: &[u32], decided: usize) -> f64 {
        let n = self.tree.nodes.len();
        let na = self.n_agents;
        let mut q = vec![0.0; n];
        let mut c = vec![0.0; n];
        let mut d = vec![0.0; n * na];
        let (mut lin, mut lin_d) = (vec![0.0; n], vec![0.0; n]);
        for &id in &self.post_order {
            let i = id.0;
            if self.min_var[i] >= decided {
                q[i] = self.q_hi[i];
                c[i] = self.c_lo[i];
                d[i * na..(i + 1) * na].copy_from_slice(&self.d_lo[i * na..(i + 1) * na]);
                lin[i] = self.lin_hi[i];
                lin_d[i] = self.lin_d_hi[i];
                continue;
            }
            let Some(qaf) = self.tree.qaf(id) else { continue };
            let kids = self.tree.children(id);
            let mut chosen = Vec::with_capacity(kids.len());
            let mut cost = 0.0;
            let mut dur = vec![0.0; na];
            let mut maybe_c = f64::INFINITY;
            let mut maybe_d = vec![f64::INFINITY; na];
            let mut any_sure = false;
            let mut incs = Vec::with_capacity(kids.len());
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
            let own = self.alpha * q[i] - self.beta * c[i];
            let busy: f64 = d[i * na..(i + 1) * na].iter().sum();
            lin[i] = self.linear_hi(id, &incs, &lin, own);
            lin_d[i] = self.linear_hi(id, &incs, &lin_d, own - self.gamma_per_agent * busy);
        }
        let r = self.tree.root.0;
        if q[r] <= 0.0 {
            return f64::NEG_INFINITY;
        }
        let dmax = d[r * na..(r + 1) * na].iter().copied().fold(0.0, f64::max);
        let certainty = if self.criteria.wants_certainty() { (1.0, 1.0, 1.0) } else { (0.0, 0.0, 0.0) };
        // Both are upper bounds; the linear one does not pair the best quality of
        // one choice with the least cost of another.
        let plain = self.criteria.rate(q[r], c[r], dmax, &self.ranges, certainty);
        let values = (q[r], c[r], dmax);
        let linear = self.criteria.rate_linear(lin[r], false, values, &self.ranges, certainty);
        let with_duration = self.criteria.rate_linear(lin_d[r], true, values, &self.ranges, certainty);
        plain.min(linear).min(with_duration)
    }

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

    fn alternative(&self, values: &[u32]) -> Option<Alternative> {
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

    fn domain(&self, i: usize) -> u32 {
        match self.vars[i].child {
            Some(_) => 2,
            None => self.tree.children(self.vars[i].task).len() as u32,
        }
    }

    /// Whether variable `i` matters (its task may be reached) under decisions `[0, i)`.
    fn relevant(&self, values: &[u32], i: usize) -> bool {
        self.reach(values, i)[self.vars[i].task.0] != Some(false)
    }
}

/// Upper factor of hindering on a method (cost or duration): every hinders fires.
fn hinder_bound(tree: &Tree, affecting: &[usize], cost: bool) -> f64 {
    let mut f = 1.0;
    for &k in affecting {
        if let crate::model::NleKind::Hinders(p) = &tree.nles[k].kind {
            f *= 1.0 + if cost { p.cost.max_value() } else { p.duration.max_value() }.max(0.0);
        }
    }
    f
}

struct Best {
    k: usize,
    found: Vec<Alternative>,
}

impl Best {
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

fn branch(p: &Problem<'_>, values: &mut Vec<u32>, i: usize, best: &mut Best) {
    if i == p.vars.len() {
        if let Some(a) = p.alternative(values) {
            best.offer(a);
        }
        return;
    }
    if !p.relevant(values, i) {
        values[i] = 0;
        branch(p, values, i + 1, best);
        return;
    }
    let mut options: Vec<(f64, u32)> = (0..p.domain(i))
        .map(|v| {
            values[i] = v;
            (p.bound(values, i + 1), v)
        })
        .collect();
    options.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    for (bound, v) in options {
        if bound == f64::NEG_INFINITY || bound < best.threshold() - 1e-12 {
            break;
        }
        values[i] = v;
        branch(p, values, i + 1, best);
    }
}

/// The `k` best alternatives of the root by rating, best first (exact).
pub fn best_alternatives(tree: &Tree, stats: &Stats, criteria: &Criteria, k: usize) -> Result<Vec<Alternative>, DtcError> {
    let p = Problem::new(tree, stats, criteria);
    let mut best = Best { k: k.max(1), found: Vec::new() };
    let mut values = vec![0; p.vars.len()];
    branch(&p, &mut values, 0, &mut best);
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

/// The `{task label: chosen child label}` map of an alternative (subsets joined by `+`).
pub fn choice_labels(tree: &Tree, alt: &Alternative) -> Vec<(String, String)> {
    alt.choices
        .iter()
        .map(|(t, kids)| {
            let names: Vec<&str> = kids.iter().map(|c| tree.label(*c)).collect();
            (tree.label(*t).to_string(), names.join("+"))
        })
        .collect()
}

/// The methods of the alternative given by `{task label: chosen child label}` pairs
/// (as [`choice_labels`] writes them); a choosing task without an entry takes its first
/// child.
pub fn methods_of_choices(tree: &Tree, choices: &[(String, String)]) -> Vec<NodeId> {
    let map: std::collections::HashMap<&str, Vec<&str>> =
        choices.iter().map(|(t, c)| (t.as_str(), c.split('+').collect())).collect();
    let mut active = vec![false; tree.nodes.len()];
    let mut stack = vec![tree.root];
    while let Some(id) = stack.pop() {
        if std::mem::replace(&mut active[id.0], true) {
            continue;
        }
        let Some(q) = tree.qaf(id) else { continue };
        let kids = tree.children(id);
        match q.choice() {
            Choice::All => stack.extend(kids.iter().copied()),
            Choice::One | Choice::Subset => match map.get(tree.label(id)) {
                Some(names) => stack.extend(kids.iter().copied().filter(|c| names.contains(&tree.label(*c)))),
                None => stack.extend(kids.first().copied()),
            },
        }
    }
    tree.methods_in_order().into_iter().filter(|m| active[m.0]).collect()
}
