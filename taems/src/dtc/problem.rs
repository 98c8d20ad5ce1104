//! The precomputed search problem: decision variables, node orders and the static
//! bounds of every subtree, from which the bounds of partial assignments start.

use super::criteria::{Criteria, Ranges};
use super::stats::Stats;
use crate::model::{NodeId, NodeKind, Tree};
use crate::nle::{self, Qcd};
use crate::qaf::{Choice, Qaf};

#[derive(Debug, Clone, Copy)]
pub(super) struct Var {
    pub(super) task: NodeId,
    /// For a subset choice: the child this variable includes or not.
    pub(super) child: Option<usize>,
}

/// The precomputed problem: variables, orders, static bounds.
pub(super) struct Problem<'a> {
    /// Distinct choices of the root bound's maximisers.
    pub(super) candidates: std::cell::RefCell<Vec<Vec<u32>>>,
    pub(super) tree: &'a Tree,
    pub(super) stats: &'a Stats,
    pub(super) criteria: &'a Criteria,
    pub(super) vars: Vec<Var>,
    /// First variable index of each task (usize::MAX if none).
    pub(super) var_of: Vec<usize>,
    /// Smallest variable index in each node's subtree.
    pub(super) min_var: Vec<usize>,
    pub(super) post_order: Vec<NodeId>,
    pub(super) affecting: Vec<Vec<usize>>,
    pub(super) agent_index: Vec<usize>,
    pub(super) n_agents: usize,
    pub(super) base: Vec<Qcd>,
    pub(super) q_hi: Vec<f64>,
    pub(super) c_lo: Vec<f64>,
    /// Least per-agent durations of any alternative of each node (n × agents).
    pub(super) d_lo: Vec<f64>,
    pub(super) has_shared: Vec<bool>,
    /// Whether a method in each node's subtree is the target of an enables (its
    /// optimistic quality drops to 0 once the enabler is surely left out).
    pub(super) enabled_inside: Vec<bool>,
    /// (enabler, enabled method) of every enables, through the tasks it targets.
    pub(super) enable_pairs: Vec<(NodeId, NodeId)>,
    /// Per node: the pairs it enables, and (for methods) the pairs enabling it.
    pub(super) pairs_from: Vec<Vec<usize>>,
    pub(super) pairs_into: Vec<Vec<usize>>,
    /// Index of each node's first parent-child edge (n + 1 entries).
    pub(super) edge_start: Vec<usize>,
    /// Tasks whose subtree has only AND-sums of methods with nothing to choose, no
    /// shared node, weight or enables end: their value at any prices follows from
    /// their own totals, so the Lagrangian passes treat them as leaves.
    pub(super) plain_and: Vec<bool>,
    /// Post-order without the nodes under a `plain_and` task.
    pub(super) dual_order: Vec<NodeId>,
    /// Tasks whose every ancestor is an AND-sum with one parent and unit weights
    /// (a change of their value reaches the root as it is), and those ancestors.
    pub(super) sum_chain: Vec<bool>,
    pub(super) ancestors: Vec<Vec<NodeId>>,
    pub(super) ranges: Ranges,
    /// The rating's weights of quality and cost (see `Criteria::linear_weights`).
    pub(super) alpha: f64,
    pub(super) beta: f64,
    /// The rating's weight of duration (the makespan).
    pub(super) gamma: f64,
    /// Highest α·q − β·c any alternative of each node can have.
    pub(super) lin_hi: Vec<f64>,
}

impl<'a> Problem<'a> {
    pub(super) fn new(tree: &'a Tree, stats: &'a Stats, criteria: &'a Criteria) -> Self {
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
            candidates: std::cell::RefCell::new(Vec::new()),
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
            enabled_inside: vec![false; n],
            enable_pairs: Vec::new(),
            pairs_from: vec![Vec::new(); n],
            pairs_into: vec![Vec::new(); n],
            plain_and: vec![false; n],
            dual_order: Vec::new(),
            sum_chain: vec![false; n],
            ancestors: vec![Vec::new(); n],
            edge_start: std::iter::once(0)
                .chain((0..n).scan(0, |acc, i| {
                    *acc += tree.children(NodeId(i)).len();
                    Some(*acc)
                }))
                .collect(),
            ranges: Ranges { quality: (0.0, 1.0), cost: (0.0, 1.0), duration: (0.0, 1.0) },
            alpha: 0.0,
            beta: 0.0,
            gamma: 0.0,
            lin_hi: vec![0.0; n],
        };
        p.static_bounds();
        p.find_plain_and();
        p.find_sum_chains();
        for m in 0..n {
            if tree.qaf(NodeId(m)).is_some() {
                continue;
            }
            for &k in &p.affecting[m] {
                let e = &tree.nles[k];
                if let (crate::model::NleKind::Enables, Some(src)) = (&e.kind, e.from_node()) {
                    let j = p.enable_pairs.len();
                    p.enable_pairs.push((src, NodeId(m)));
                    p.pairs_from[src.0].push(j);
                    p.pairs_into[m].push(j);
                }
            }
        }
        (p.alpha, p.beta, p.gamma) = criteria.linear_weights(&p.ranges);
        let mut lin = vec![0.0; n];
        for &id in &p.post_order {
            let includes = vec![None; tree.children(id).len()];
            lin[id.0] = p.linear_hi(id, &includes, &lin, p.alpha * p.q_hi[id.0] - p.beta * p.c_lo[id.0]);
        }
        p.lin_hi = lin;
        p
    }

    /// Whether a node's quality counts once in its parent's (weight 1).
    pub(super) fn unit_weight(&self, id: NodeId) -> bool {
        (self.tree.node(id).weight - 1.0).abs() <= 1e-12
    }

    /// Sets `sum_chain` and `ancestors`.
    fn find_sum_chains(&mut self) {
        let tree = self.tree;
        let r = tree.root;
        self.sum_chain[r.0] = true;
        for &id in self.post_order.iter().rev() {
            let node = tree.node(id);
            if id == r {
                continue;
            }
            let [parent] = node.supertasks[..] else { continue };
            let sums = matches!(tree.qaf(parent), Some(Qaf::SumAll | Qaf::SeqSum)) && !self.has_shared[parent.0];
            self.sum_chain[id.0] = self.sum_chain[parent.0] && sums && self.unit_weight(id);
            if self.sum_chain[id.0] {
                let mut up = self.ancestors[parent.0].clone();
                up.push(parent);
                self.ancestors[id.0] = up;
            }
        }
    }

    /// Sets `plain_and` and `dual_order` (after `enabled_inside`).
    fn find_plain_and(&mut self) {
        let tree = self.tree;
        let mut plain = vec![false; tree.nodes.len()];
        let mut ends = vec![false; tree.nodes.len()];
        for e in &tree.nles {
            for end in [e.from_node(), e.to_node()].into_iter().flatten() {
                ends[end.0] = true;
            }
        }
        for &id in &self.post_order {
            let i = id.0;
            let node = tree.node(id);
            let simple = !ends[i] && node.supertasks.len() <= 1 && !self.enabled_inside[i];
            plain[i] = simple
                && match tree.qaf(id) {
                    None => true,
                    Some(q) => {
                        matches!(q, Qaf::SumAll | Qaf::SeqSum)
                            && tree.children(id).iter().all(|c| plain[c.0] && self.unit_weight(*c))
                    }
                };
        }
        // Only tasks become leaves; methods are leaves already.
        for (i, p) in plain.iter_mut().enumerate() {
            *p &= tree.qaf(NodeId(i)).is_some();
        }
        let mut hidden = vec![false; tree.nodes.len()];
        for &id in self.post_order.iter().rev() {
            if hidden[id.0] || plain[id.0] {
                for c in tree.children(id) {
                    hidden[c.0] = true;
                }
            }
        }
        self.dual_order = self.post_order.iter().copied().filter(|id| !hidden[id.0]).collect();
        self.plain_and = plain;
    }

    /// Highest linear value α·q − β·c of node `id` given its
    /// children's (`lin`) and which of them are in (`includes`: sure, out, or
    /// undecided), never above `own`, the value at the node's own optimistic
    /// quality, cost and durations. Sums and single choices add or pick their
    /// children's values; any other QAF, weights, or a shared descendant keep `own`.
    pub(super) fn linear_hi(&self, id: NodeId, includes: &[Option<bool>], lin: &[f64], own: f64) -> f64 {
        let Some(qaf) = self.tree.qaf(id) else { return own };
        let kids = self.tree.children(id);
        if self.has_shared[id.0] || !kids.iter().all(|k| self.unit_weight(*k)) {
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
            self.enabled_inside[id.0] = match &node.kind {
                NodeKind::Method(_) => {
                    self.affecting[id.0].iter().any(|&k| matches!(self.tree.nles[k].kind, crate::model::NleKind::Enables))
                }
                NodeKind::Task(t) => t.subtasks.iter().any(|c| self.enabled_inside[c.0]),
            };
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
    pub(super) fn includes(&self, values: &[u32], decided: usize, task: NodeId, child: usize) -> Option<bool> {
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
    pub(super) fn reach(&self, values: &[u32], decided: usize) -> Vec<Option<bool>> {
        self.reach_over(&self.post_order, values, decided)
    }

    /// [`Problem::reach`] for the nodes of `order` (a post-order closed under
    /// parents); the others stay `Some(false)`.
    pub(super) fn reach_over(&self, order: &[NodeId], values: &[u32], decided: usize) -> Vec<Option<bool>> {
        let n = self.tree.nodes.len();
        let mut reach = vec![Some(false); n];
        reach[self.tree.root.0] = Some(true);
        // Reverse post-order visits parents before children.
        for &id in order.iter().rev() {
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

    pub(super) fn domain(&self, i: usize) -> u32 {
        match self.vars[i].child {
            Some(_) => 2,
            None => self.tree.children(self.vars[i].task).len() as u32,
        }
    }

    /// Whether variable `i` matters (its task may be reached) under decisions `[0, i)`.
    pub(super) fn relevant(&self, values: &[u32], i: usize) -> bool {
        self.reach_over(&self.dual_order, values, i)[self.vars[i].task.0] != Some(false)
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
