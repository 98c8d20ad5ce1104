//! Alternatives and the exact best ones by branch and bound.
//!
//! An alternative is fixed by the choices at the tasks whose QAF picks children
//! (one child for q_max-like QAFs, a non-empty subset for q_sum). The choices are
//! decision variables visited in depth-first order; a partial assignment is bounded by
//! an optimistic quality (undecided subtrees at their best, enables assumed met until
//! the enabler is surely out, facilitation assumed, hindering ignored), a
//! pessimistic-free cost and duration (only what is surely included), and the rating
//! is monotone in those, so pruning a branch whose bound is below the k-th best rating
//! found never loses an optimum. The tightest of these bounds is Lagrangian (see
//! `Problem::dual_bound`): it prices the two things that couple otherwise separate
//! choices, the makespan (a max over agents) and enables between branches.

use super::criteria::{Criteria, Ranges};
use super::stats::Stats;
use crate::distribution::Distribution;
use crate::model::{NodeId, NodeKind, Tree};
use crate::nle::{self, Qcd};
use crate::qaf::{Choice, Qaf};

/// Support points kept when distributions are combined for certainty ratings.
const CLUSTER_POINTS: usize = 16;

/// Price updates of the root's bound (see `Problem::dual_bound`).
const ROOT_DUAL_STEPS: usize = 200;
/// Most root maximisers tried as first alternatives.
const MAX_CANDIDATES: usize = 32;
/// Price updates without progress after which the prices are taken as found.
const STALL_STEPS: usize = 20;
/// Steps of a branch's bound, from its parent's prices.
const BRANCH_DUAL_STEPS: usize = 2;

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
    spare: std::cell::RefCell<Option<Scratch>>,
    /// Distinct choices of the root bound's maximisers.
    candidates: std::cell::RefCell<Vec<Vec<u32>>>,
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
    /// Whether a method in each node's subtree is the target of an enables (its
    /// optimistic quality drops to 0 once the enabler is surely left out).
    enabled_inside: Vec<bool>,
    /// (enabler, enabled method) of every enables, through the tasks it targets.
    enable_pairs: Vec<(NodeId, NodeId)>,
    /// Per node: the pairs it enables, and (for methods) the pairs enabling it.
    pairs_from: Vec<Vec<usize>>,
    pairs_into: Vec<Vec<usize>>,
    /// Index of each node's first parent-child edge (n + 1 entries).
    edge_start: Vec<usize>,
    /// Tasks whose subtree has only AND-sums of methods with nothing to choose, no
    /// shared node, weight or enables end: their value at any prices follows from
    /// their own totals, so the Lagrangian passes treat them as leaves.
    plain_and: Vec<bool>,
    /// Post-order without the nodes under a `plain_and` task.
    dual_order: Vec<NodeId>,
    /// Tasks whose every ancestor is an AND-sum with one parent and unit weights
    /// (a change of their value reaches the root as it is), and those ancestors.
    sum_chain: Vec<bool>,
    ancestors: Vec<Vec<NodeId>>,
    ranges: Ranges,
    /// The rating's weights of quality and cost (see `Criteria::linear_weights`).
    alpha: f64,
    beta: f64,
    /// The rating's weight of duration (the makespan).
    gamma: f64,
    /// Highest α·q − β·c any alternative of each node can have.
    lin_hi: Vec<f64>,
}

/// The Lagrangian prices of a bound (see `Problem::dual_bound`); a branch starts
/// from its parent's best ones.
#[derive(Debug, Clone)]
struct Prices {
    /// Weight of each agent's busy time.
    lambda: Vec<f64>,
    /// Price of each enables pair.
    mu: Vec<f64>,
}

impl Prices {
    fn new(p: &Problem<'_>) -> Prices {
        Prices {
            lambda: vec![1.0 / p.n_agents as f64; p.n_agents],
            mu: vec![0.0; p.enable_pairs.len()],
        }
    }
}

/// Buffers of one bound, kept between calls (a bound is computed hundreds of
/// times per search).
struct Scratch {
    q: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
    lin: Vec<f64>,
    dual: Dual,
}

impl Scratch {
    fn new(p: &Problem<'_>) -> Scratch {
        let n = p.tree.nodes.len();
        let z = vec![0.0; n];
        Scratch { q: z.clone(), c: z.clone(), d: vec![0.0; n * p.n_agents], lin: z, dual: Dual::new(p, Prices::new(p)) }
    }
}

/// How a node takes part in the maximiser of a Lagrangian pass.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    /// Not in the alternative.
    Out,
    /// In, with quality > 0 (its quality counts).
    Alive,
    /// In, with quality 0 (only its cost and time count).
    Dead,
}

/// Scratch of one Lagrangian bound.
struct Dual {
    prices: Prices,
    /// Highest relaxed value of each node when it achieves quality (−∞ if it cannot).
    alive: Vec<f64>,
    /// Highest relaxed value of each node when its quality does not count.
    dead: Vec<f64>,
    /// Per parent-child edge: the child's mode in the maximiser of the parent
    /// alive, and of the parent dead.
    pick_alive: Vec<Mode>,
    pick_dead: Vec<Mode>,
    /// Most that each node's subtree's sources can earn.
    earn: Vec<f64>,
    /// Nodes whose value is their own bound (the maximiser inside is unknown).
    capped: Vec<bool>,
    mode: Vec<Mode>,
}

impl Dual {
    fn new(p: &Problem<'_>, prices: Prices) -> Dual {
        let n = p.tree.nodes.len();
        let edges = p.edge_start[n];
        Dual {
            prices,
            alive: vec![0.0; n],
            dead: vec![0.0; n],
            pick_alive: vec![Mode::Out; edges],
            pick_dead: vec![Mode::Out; edges],
            earn: vec![0.0; n],
            capped: vec![false; n],
            mode: vec![Mode::Out; n],
        }
    }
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
            spare: std::cell::RefCell::new(None),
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
    fn unit_weight(&self, id: NodeId) -> bool {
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
    fn linear_hi(&self, id: NodeId, includes: &[Option<bool>], lin: &[f64], own: f64) -> f64 {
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
        self.reach_over(&self.post_order, values, decided)
    }

    /// [`Problem::reach`] for the nodes of `order` (a post-order closed under
    /// parents); the others stay `Some(false)`.
    fn reach_over(&self, order: &[NodeId], values: &[u32], decided: usize) -> Vec<Option<bool>> {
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

    /// Upper bound of the rating over all completions of a partial assignment: the
    /// best quality, least cost and least per-agent durations any completion can have.
    fn bound(&self, values: &[u32], decided: usize, prices: &mut Prices, steps: usize) -> f64 {
        let mut scratch = self.spare.take().unwrap_or_else(|| Scratch::new(self));
        let b = self.bound_in(&mut scratch, values, decided, prices, steps);
        self.spare.replace(Some(scratch));
        b
    }

    fn bound_in(&self, scratch: &mut Scratch, values: &[u32], decided: usize, prices: &mut Prices, steps: usize) -> f64 {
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
    fn root_totals(&self, q: &[f64], c: &[f64], d: &[f64]) -> (f64, f64, f64) {
        let (na, r) = (self.n_agents, self.tree.root.0);
        (q[r], c[r], d[r * na..(r + 1) * na].iter().copied().fold(0.0, f64::max))
    }

    /// Certainty at its best (1) when it is rated: bounds assume it.
    fn certainty_bound(&self) -> (f64, f64, f64) {
        if self.criteria.wants_certainty() { (1.0, 1.0, 1.0) } else { (0.0, 0.0, 0.0) }
    }

    /// The undecided choices a branch need not try: with the branch's prices, a
    /// choice under a chain of sums (whose value change reaches the root unchanged)
    /// that loses more than the bound's margin over `threshold` when switched away
    /// from the prices' favourite child stays at that child (reduced-cost fixing).
    fn fixable(&self, values: &[u32], decided: usize, prices: &Prices, threshold: f64) -> Vec<(usize, u32)> {
        let mut scratch = self.spare.take().unwrap_or_else(|| Scratch::new(self));
        self.optimistic(&mut scratch, values, decided);
        let Scratch { q, c, d, dual, .. } = &mut scratch;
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
        self.spare.replace(Some(scratch));
        out
    }

    /// The optimistic quality, cost, durations and linear value of every node
    /// under a partial assignment (into `scratch`).
    fn optimistic(&self, scratch: &mut Scratch, values: &[u32], decided: usize) {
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

    /// Least upper bound found of α·q − β·c − γ·makespan over the completions of a
    /// partial assignment, by Lagrangian relaxation of what couples the choices:
    /// - the makespan is at least Σ λ_a·d_a for any agent weights λ (λ ≥ 0, Σ λ = 1);
    /// - an enabled method counts its quality only if its enabler is in
    ///   (y ≤ reached(source)); relaxed with a price μ ≥ 0 that the method pays
    ///   for its quality and the source earns when it is in.
    ///
    /// Then every value adds up over the tree like quality and cost, and each
    /// (λ, μ) gives a valid bound; a few subgradient steps look for the tightest.
    fn dual_bound(&self, values: &[u32], decided: usize, (q, c, d): (&[f64], &[f64], &[f64]), prices: &mut Prices, steps: usize, dual: &mut Dual) -> f64 {
        dual.prices.clone_from(prices);
        let mut best = f64::INFINITY;
        let mut stalled = 0;
        for step in 0..steps {
            let v = self.dual_pass(values, decided, (q, c, d), dual);
            if v < best - 1e-12 {
                stalled = 0;
            } else {
                stalled += 1;
                if stalled >= STALL_STEPS {
                    break;
                }
            }
            if v < best {
                best = v;
                prices.clone_from(&dual.prices);
            }
            if step + 1 == steps {
                break;
            }
            // Branches start from their parent's prices: smaller steps.
            let size = if decided == 0 { 1.0 } else { 0.3 } / (step as f64 + 1.0);
            let moved = self.dual_step(dual, d, size);
            if decided == 0 {
                self.keep_candidate(&dual.mode);
            }
            if !moved {
                break;
            }
        }
        best
    }

    /// Keeps the choices of a root maximiser (often a good alternative: the search
    /// starts with it as the one to beat).
    fn keep_candidate(&self, mode: &[Mode]) {
        let values: Vec<u32> = self
            .vars
            .iter()
            .map(|v| {
                let kids = self.tree.children(v.task);
                match v.child {
                    None => kids.iter().position(|c| mode[c.0] != Mode::Out).unwrap_or(0) as u32,
                    Some(k) => u32::from(mode[kids[k].0] != Mode::Out),
                }
            })
            .collect();
        let mut seen = self.candidates.borrow_mut();
        if !seen.contains(&values) && seen.len() < MAX_CANDIDATES {
            seen.push(values);
        }
    }

    /// One subgradient step on λ and μ from the last pass's maximiser; false when
    /// nothing is left to move (the bound is then the best these prices give).
    fn dual_step(&self, dual: &mut Dual, d: &[f64], shrink: f64) -> bool {
        let na = self.n_agents;
        // Trace the maximiser down from the root, parents before children.
        dual.mode.iter_mut().for_each(|m| *m = Mode::Out);
        dual.mode[self.tree.root.0] = Mode::Alive;
        let mut load = vec![0.0; na];
        for &id in self.dual_order.iter().rev() {
            let i = id.0;
            let picks = match dual.mode[i] {
                Mode::Out => continue,
                Mode::Alive => &dual.pick_alive,
                Mode::Dead => &dual.pick_dead,
            };
            let kids = self.tree.children(id);
            if kids.is_empty() || dual.capped[i] || self.plain_and[i] {
                load.iter_mut().zip(&d[i * na..(i + 1) * na]).for_each(|(l, x)| *l += x);
                continue;
            }
            for (k, c) in kids.iter().enumerate() {
                let m = picks[self.edge_start[i] + k];
                // A shared node takes the strongest mode any parent gives it.
                if m == Mode::Alive || dual.mode[c.0] == Mode::Out {
                    dual.mode[c.0] = m;
                }
            }
        }
        let mut moved = false;
        for (j, &(src, target)) in self.enable_pairs.iter().enumerate() {
            // +1: the source is in but the target gets nothing (lower the price);
            // −1: the target counts without its source (raise it).
            let slack = (dual.mode[src.0] != Mode::Out) as i8 - (dual.mode[target.0] == Mode::Alive) as i8;
            let mu = &mut dual.prices.mu[j];
            if slack == 0 || (slack > 0 && *mu == 0.0) {
                continue;
            }
            // A price may have to cover a whole branch's value, not just the
            // target's quality: the steps start at twice that.
            let step = 2.0 * self.alpha * self.q_hi[target.0] * shrink;
            *mu = (*mu - step * slack as f64).max(0.0);
            moved = true;
        }
        if na > 1 && self.gamma > 0.0 {
            let (mn, mx) = load.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
            if mx - mn > 1e-12 {
                // Weigh the busy agents more.
                let lambda = &mut dual.prices.lambda;
                for (l, &x) in lambda.iter_mut().zip(&load) {
                    *l *= (shrink * (x - mn) / (mx - mn)).exp();
                }
                let s: f64 = lambda.iter().sum();
                lambda.iter_mut().for_each(|l| *l /= s);
                moved = true;
            }
        }
        moved
    }

    /// One pass of [`Problem::dual_bound`] at the prices in `dual`: each node's
    /// highest relaxed value alive and dead, and the children's modes that reach
    /// them; returns the root's alive value (an alternative needs root quality).
    fn dual_pass(&self, values: &[u32], decided: usize, (q, c, d): (&[f64], &[f64], &[f64]), dual: &mut Dual) -> f64 {
        let na = self.n_agents;
        let Dual { prices: Prices { lambda, mu, .. }, alive, dead, earn, pick_alive, pick_dead, capped, .. } = dual;
        for &id in &self.dual_order {
            let i = id.0;
            let weighted: f64 = d[i * na..(i + 1) * na].iter().zip(lambda.iter()).map(|(x, l)| x * l).sum();
            if self.plain_and[i] {
                // Its own values are exact (see `plain_and`).
                capped[i] = false;
                dead[i] = -self.beta * c[i] - self.gamma * weighted;
                alive[i] = if q[i] > 0.0 { dead[i] + self.alpha * q[i] } else { f64::NEG_INFINITY };
                earn[i] = 0.0;
                continue;
            }
            let earned: f64 = self.pairs_from[i].iter().map(|&j| mu[j]).sum();
            let kids = self.tree.children(id);
            earn[i] = earned + kids.iter().map(|k| earn[k.0]).sum::<f64>();
            // The node's own optimistic values, plus whatever its subtree's sources
            // can earn, bound both values.
            let own_dead = -self.beta * c[i] - self.gamma * weighted + earn[i];
            let own_alive = if q[i] > 0.0 { own_dead + self.alpha * q[i] } else { f64::NEG_INFINITY };
            capped[i] = true;
            alive[i] = own_alive;
            dead[i] = own_dead;
            let Some(qaf) = self.tree.qaf(id) else {
                capped[i] = false;
                let price: f64 = self.pairs_into[i].iter().map(|&j| mu[j]).sum();
                alive[i] = own_alive - price;
                continue;
            };
            if self.has_shared[i] || !kids.iter().all(|k| self.unit_weight(*k)) {
                continue;
            }
            let e0 = self.edge_start[i];
            let inc = |k: usize| match qaf.choice() {
                Choice::All => Some(true),
                _ => self.includes(values, decided, id, k),
            };
            let (mut a, mut z) = (0.0, 0.0);
            match qaf {
                // AND: alive when every child is.
                Qaf::SumAll | Qaf::SeqSum => {
                    for (k, ch) in kids.iter().enumerate() {
                        a += alive[ch.0];
                        z += dead[ch.0];
                        pick_alive[e0 + k] = Mode::Alive;
                        pick_dead[e0 + k] = Mode::Dead;
                    }
                    // (Dead with live children is below `z`: their quality is lost
                    // anyway, and `dead` bounds a child's value without quality.)
                }
                // One child, alive with it.
                Qaf::Max | Qaf::ExactlyOne | Qaf::Last => {
                    let (mut ka, mut kz) = (usize::MAX, usize::MAX);
                    for k in (0..kids.len()).filter(|&k| inc(k) != Some(false)) {
                        if ka == usize::MAX || alive[kids[k].0] > alive[kids[ka].0] {
                            ka = k;
                        }
                        if kz == usize::MAX || dead[kids[k].0] > dead[kids[kz].0] {
                            kz = k;
                        }
                    }
                    if ka == usize::MAX {
                        continue;
                    }
                    (a, z) = (alive[kids[ka].0], dead[kids[kz].0]);
                    for k in 0..kids.len() {
                        pick_alive[e0 + k] = if k == ka { Mode::Alive } else { Mode::Out };
                        pick_dead[e0 + k] = if k == kz { Mode::Dead } else { Mode::Out };
                    }
                }
                // A subset: each child in (alive or dead) or out, an upper bound
                // that forgets "at least one".
                Qaf::Sum => {
                    for (k, ch) in kids.iter().enumerate() {
                        let sure = inc(k) == Some(true);
                        let out = if sure { f64::NEG_INFINITY } else { 0.0 };
                        let (va, vz) = (alive[ch.0], dead[ch.0]);
                        let (best, m) = if va >= vz { (va, Mode::Alive) } else { (vz, Mode::Dead) };
                        if inc(k) == Some(false) {
                            pick_alive[e0 + k] = Mode::Out;
                            pick_dead[e0 + k] = Mode::Out;
                            continue;
                        }
                        if best >= out {
                            a += best;
                            pick_alive[e0 + k] = m;
                        } else {
                            pick_alive[e0 + k] = Mode::Out;
                        }
                        if vz >= out {
                            z += vz;
                            pick_dead[e0 + k] = Mode::Dead;
                        } else {
                            pick_dead[e0 + k] = Mode::Out;
                        }
                    }
                }
                _ => continue,
            }
            a += earned;
            z += earned;
            // The own bound binds only when it is below the children's (beyond
            // rounding: sums of the same numbers in another order).
            let tol = 1e-9 * (1.0 + own_dead.abs() + own_alive.abs().min(1e300));
            capped[i] = a > own_alive + tol || z > own_dead + tol;
            alive[i] = a.min(own_alive);
            dead[i] = z.min(own_dead);
        }
        alive[self.tree.root.0]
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

fn branch(p: &Problem<'_>, values: &mut Vec<u32>, i: usize, prices: &Prices, fixed: &mut Vec<Option<u32>>, best: &mut Best) {
    if i == p.vars.len() {
        if let Some(a) = p.alternative(values) {
            best.offer(a);
        }
        return;
    }
    if !p.relevant(values, i) {
        values[i] = 0;
        branch(p, values, i + 1, prices, fixed, best);
        return;
    }
    if let Some(v) = fixed[i] {
        values[i] = v;
        branch(p, values, i + 1, prices, fixed, best);
        return;
    }
    let mut newly = Vec::new();
    if best.is_full() {
        for (j, v) in p.fixable(values, i, prices, best.prune_at()) {
            if fixed[j].is_none() {
                fixed[j] = Some(v);
                newly.push(j);
            }
        }
    }
    if let Some(v) = fixed[i] {
        values[i] = v;
        branch(p, values, i + 1, prices, fixed, best);
    } else {
        let mut options: Vec<(f64, u32, Prices)> = (0..p.domain(i))
            .map(|v| {
                values[i] = v;
                let mut pr = prices.clone();
                (p.bound(values, i + 1, &mut pr, BRANCH_DUAL_STEPS), v, pr)
            })
            .collect();
        options.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        for (bound, v, pr) in options {
            if bound == f64::NEG_INFINITY || bound <= best.prune_at() {
                break;
            }
            values[i] = v;
            branch(p, values, i + 1, &pr, fixed, best);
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
    p.bound(&values, 0, &mut prices, ROOT_DUAL_STEPS);
    for candidate in p.candidates.take() {
        if let Some(a) = p.alternative(&candidate) {
            best.offer(a);
        }
    }
    let mut fixed = vec![None; p.vars.len()];
    branch(&p, &mut values, 0, &prices, &mut fixed, &mut best);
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
