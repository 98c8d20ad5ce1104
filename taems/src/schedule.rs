//! Timed schedules: an alternative's methods ordered on each agent's single timeline,
//! honouring enables/disables with their delays, listed order under q_seq_* tasks,
//! earliest start times, commitments from other agents; waiting becomes `slack`.
//! Work of different agents runs in parallel, so a schedule's duration is the latest end
//! over agents, never a sum.

use crate::dtc::Stats;
use crate::model::{NleKind, NodeId, Tree};
use crate::nle::{self, NleContext, Qcd};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BinaryHeap, HashMap};

/// Label of waiting entries.
pub const SLACK: &str = "slack";

/// One entry of a timed schedule; `label` is `"slack"` for waiting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScheduleEntry {
    /// Method label, or `"slack"`.
    pub label: String,
    /// Human name of the method (`"slack"` for waiting).
    pub name: String,
    /// Start, seconds.
    #[serde(rename = "start")]
    pub start_s: f64,
    /// End, seconds.
    #[serde(rename = "end")]
    pub end_s: f64,
}

/// `to` may start only at `from`'s end plus `lag_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct Precedence {
    /// Earlier method.
    pub from: NodeId,
    /// Later method.
    pub to: NodeId,
    /// Lag after `from` ends, seconds (negative: may overlap).
    pub lag_s: f64,
    /// What it comes from (an NLE label or `seq:<task>`).
    pub reason: String,
}

/// When one method runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timed {
    /// The method.
    pub method: NodeId,
    /// Start, seconds.
    pub start_s: f64,
    /// End, seconds.
    pub end_s: f64,
}

/// Why ordering failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScheduleError {
    /// The precedences form a cycle (e.g. enables against a q_seq order).
    #[error("the ordering constraints form a cycle through `{0}`")]
    Cycle(String),
}

/// An alternative laid out for scheduling: who does what, for how long, in which order.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Methods in the global order (respects every precedence).
    pub order: Vec<NodeId>,
    /// Executing agent of each method.
    pub agent: HashMap<NodeId, String>,
    /// Expected duration of each method (after soft interrelationships).
    pub duration_s: HashMap<NodeId, f64>,
    /// Expected quality and cost of each method (after soft interrelationships).
    pub values: HashMap<NodeId, Qcd>,
    /// Every precedence between methods of the plan.
    pub precedences: Vec<Precedence>,
    /// Composed earliest start of each method.
    pub earliest_start_s: HashMap<NodeId, f64>,
    /// Composed deadline of each method.
    pub deadline_s: HashMap<NodeId, f64>,
    /// Methods already done (see [`Plan::resume`]): their real times, never laid out again.
    pub fixed: HashMap<NodeId, Timed>,
    names: HashMap<NodeId, (String, String)>,
}

struct InPlan<'a>(&'a [bool]);
impl NleContext for InPlan<'_> {
    fn achieves(&self, node: NodeId) -> f64 {
        if self.0[node.0] { 1.0 } else { 0.0 }
    }
}

impl Plan {
    /// Lays out `methods` (an alternative) with the stats' agents and durations.
    pub fn new(tree: &Tree, stats: &Stats, methods: &[NodeId]) -> Result<Plan, ScheduleError> {
        let n = tree.nodes.len();
        let mut in_plan = vec![false; n];
        for m in methods {
            in_plan[m.0] = true;
        }
        // A task is in the plan when one of its methods is.
        for id in (0..n).map(NodeId) {
            if tree.qaf(id).is_some() {
                in_plan[id.0] = tree.methods_under(id).iter().any(|m| methods.contains(m));
            }
        }
        let under = |node: NodeId| -> Vec<NodeId> {
            tree.methods_under(node).into_iter().filter(|m| in_plan[m.0] && tree.method(*m).is_some()).collect()
        };
        let mut precedences = Vec::new();
        for e in &tree.nles {
            let (Some(f), Some(t)) = (e.from_node(), e.to_node()) else { continue };
            let lag = e.delay_s.expected();
            let (src, dst, lag) = match e.kind {
                NleKind::Enables => (under(f), under(t), lag),
                // The target must be done before its disabler takes effect.
                NleKind::Disables => (under(t), under(f), -lag),
                _ => continue,
            };
            for &a in &src {
                for &b in &dst {
                    if a != b {
                        precedences.push(Precedence { from: a, to: b, lag_s: lag, reason: e.label.clone() });
                    }
                }
            }
        }
        for id in (0..n).map(NodeId) {
            let Some(q) = tree.qaf(id) else { continue };
            if !q.sequenced() || !in_plan[id.0] {
                continue;
            }
            let kids: Vec<Vec<NodeId>> = tree.children(id).iter().map(|&c| under(c)).filter(|v| !v.is_empty()).collect();
            for pair in kids.windows(2) {
                for &a in &pair[0] {
                    for &b in &pair[1] {
                        precedences.push(Precedence { from: a, to: b, lag_s: 0.0, reason: format!("seq:{}", tree.label(id)) });
                    }
                }
            }
        }
        // One precedence per ordered pair, with the largest lag: commitments are keyed by
        // the pair, so two would disagree about the promised time.
        let mut merged: Vec<Precedence> = Vec::with_capacity(precedences.len());
        let mut at: HashMap<(NodeId, NodeId), usize> = HashMap::new();
        for p in precedences {
            match at.get(&(p.from, p.to)) {
                Some(&i) if merged[i].lag_s >= p.lag_s => {}
                Some(&i) => merged[i] = p,
                None => {
                    at.insert((p.from, p.to), merged.len());
                    merged.push(p);
                }
            }
        }
        let precedences = merged;
        let dfs: Vec<NodeId> = tree.methods_in_order().into_iter().filter(|m| in_plan[m.0]).collect();
        // Soft relationships: on one agent, run a facilitator before what it helps and a
        // hinderer after what it hurts, whenever the hard constraints allow it.
        let agent_of = |m: NodeId| stats.get(m).map(|s| s.agent.clone());
        let mut ordering = precedences.clone();
        for e in &tree.nles {
            let (Some(f), Some(t)) = (e.from_node(), e.to_node()) else { continue };
            let (first, then) = match e.kind {
                NleKind::Facilitates(_) => (under(f), under(t)),
                NleKind::Hinders(_) => (under(t), under(f)),
                _ => continue,
            };
            for &a in &first {
                for &b in &then {
                    if a == b || agent_of(a) != agent_of(b) {
                        continue;
                    }
                    ordering.push(Precedence { from: a, to: b, lag_s: 0.0, reason: e.label.clone() });
                    if topological(tree, &dfs, &ordering).is_err() {
                        ordering.pop();
                    }
                }
            }
        }
        let order = topological(tree, &dfs, &ordering)?;
        let ctx = InPlan(&in_plan);
        let mut agent = HashMap::new();
        let mut duration_s = HashMap::new();
        let mut values = HashMap::new();
        let mut earliest_start_s = HashMap::new();
        let mut deadline_s = HashMap::new();
        let mut names = HashMap::new();
        for &m in &order {
            let Some(s) = stats.get(m) else { continue };
            let base = Qcd { quality: s.quality.expected(), cost: s.cost.expected(), duration_s: s.duration_s.expected() };
            let x = nle::effective(tree, m, base, &ctx);
            agent.insert(m, s.agent.clone());
            duration_s.insert(m, x.duration_s);
            values.insert(m, x);
            earliest_start_s.insert(m, tree.composed_earliest_start_s(m));
            if let Some(d) = tree.composed_deadline_s(m) {
                deadline_s.insert(m, d);
            }
            let node = tree.node(m);
            names.insert(m, (node.label.clone(), node.name.clone()));
        }
        Ok(Plan { order, agent, duration_s, values, precedences, earliest_start_s, deadline_s, fixed: HashMap::new(), names })
    }

    /// The plan continued after part of the mission ran: `done` methods (with their real
    /// times) keep them and are not run again, a precedence from one of them is already
    /// met (it becomes an earliest start, so no commitment is needed for it), and nothing
    /// else starts before `now_s`.
    pub fn resume(mut self, done: &HashMap<NodeId, Timed>, now_s: f64) -> Plan {
        let fixed: HashMap<NodeId, Timed> = done.iter().filter(|(m, _)| self.agent.contains_key(m)).map(|(&m, &t)| (m, t)).collect();
        for &m in &self.order {
            if fixed.contains_key(&m) {
                continue;
            }
            let mut es = self.earliest_start_s.get(&m).copied().unwrap_or(0.0).max(now_s);
            for p in self.precedences.iter().filter(|p| p.to == m) {
                if let Some(t) = fixed.get(&p.from) {
                    es = es.max(t.end_s + p.lag_s);
                }
            }
            self.earliest_start_s.insert(m, es);
        }
        self.precedences.retain(|p| !fixed.contains_key(&p.from) && !fixed.contains_key(&p.to));
        for (m, t) in &fixed {
            self.duration_s.insert(*m, t.end_s - t.start_s);
        }
        // Done methods first, as they ran, so every timeline stays in time order.
        let mut done_first: Vec<NodeId> = self.order.iter().copied().filter(|m| fixed.contains_key(m)).collect();
        done_first.sort_by(|a, b| fixed[a].start_s.total_cmp(&fixed[b].start_s).then(fixed[a].end_s.total_cmp(&fixed[b].end_s)));
        done_first.extend(self.order.iter().copied().filter(|m| !fixed.contains_key(m)));
        self.order = done_first;
        self.fixed = fixed;
        self
    }

    /// Agents that have methods in the plan, sorted.
    pub fn agents(&self) -> Vec<String> {
        let mut v: Vec<String> = self.agent.values().cloned().collect();
        v.sort();
        v.dedup();
        v
    }

    /// The methods of one agent, in order.
    pub fn methods_of(&self, agent: &str) -> Vec<NodeId> {
        self.order.iter().copied().filter(|m| self.agent[m] == agent).collect()
    }

    /// Times for everything, all precedences honoured (the consistent global answer).
    pub fn all_times(&self) -> Vec<Timed> {
        self.lay_out(&self.order, |_| true, &HashMap::new())
    }

    /// Times for `agent`'s methods given the commitments to it: `commitments[m]` is the
    /// time method `m` may start at the earliest. Precedences from other agents are
    /// only honoured through commitments.
    pub fn agent_times(&self, agent: &str, commitments: &HashMap<NodeId, f64>) -> Vec<Timed> {
        let mine = self.methods_of(agent);
        self.lay_out(&mine, |p: &Precedence| self.agent[&p.from] == agent && self.agent[&p.to] == agent, commitments)
    }

    fn lay_out(
        &self,
        methods: &[NodeId],
        honour: impl Fn(&Precedence) -> bool,
        commitments: &HashMap<NodeId, f64>,
    ) -> Vec<Timed> {
        let mut free: HashMap<&str, f64> = HashMap::new();
        let mut end: HashMap<NodeId, f64> = HashMap::new();
        let mut out = Vec::with_capacity(methods.len());
        for &m in methods {
            let a = self.agent[&m].as_str();
            if let Some(&t) = self.fixed.get(&m) {
                end.insert(m, t.end_s);
                free.insert(a, free.get(a).copied().unwrap_or(0.0).max(t.end_s));
                out.push(t);
                continue;
            }
            let mut start = free.get(a).copied().unwrap_or(0.0).max(self.earliest_start_s[&m]);
            if let Some(&t) = commitments.get(&m) {
                start = start.max(t);
            }
            for p in self.precedences.iter().filter(|p| p.to == m && honour(p)) {
                if let Some(&e) = end.get(&p.from) {
                    start = start.max(e + p.lag_s);
                }
            }
            let finish = start + self.duration_s[&m];
            end.insert(m, finish);
            free.insert(a, finish);
            out.push(Timed { method: m, start_s: start, end_s: finish });
        }
        out
    }

    /// Cross-agent precedences out of `agent`'s methods: (precedence, promised time the
    /// target may start) from the given times of `agent`.
    pub fn offers<'p>(&'p self, agent: &str, times: &[Timed]) -> Vec<(&'p Precedence, f64)> {
        let end: HashMap<NodeId, f64> = times.iter().map(|t| (t.method, t.end_s)).collect();
        self.precedences
            .iter()
            .filter(|p| self.agent[&p.from] == agent && self.agent[&p.to] != agent)
            .filter_map(|p| end.get(&p.from).map(|e| (p, e + p.lag_s)))
            .collect()
    }

    /// Entries of one agent's schedule, with `slack` where it waits.
    pub fn entries(&self, agent: &str, times: &[Timed]) -> Vec<ScheduleEntry> {
        let mut out = Vec::new();
        let mut free = 0.0;
        for t in times.iter().filter(|t| self.agent[&t.method] == agent) {
            if t.start_s > free + 1e-9 {
                out.push(ScheduleEntry { label: SLACK.into(), name: SLACK.into(), start_s: free, end_s: t.start_s });
            }
            let (label, name) = self.names[&t.method].clone();
            out.push(ScheduleEntry { label, name, start_s: t.start_s, end_s: t.end_s });
            free = t.end_s;
        }
        out
    }

    /// Every agent's entries, by agent.
    pub fn all_entries(&self, times: &[Timed]) -> BTreeMap<String, Vec<ScheduleEntry>> {
        self.agents().into_iter().map(|a| {
            let e = self.entries(&a, times);
            (a, e)
        }).collect()
    }

    /// Methods that end after their composed deadline.
    pub fn late(&self, times: &[Timed]) -> Vec<NodeId> {
        times.iter().filter(|t| self.deadline_s.get(&t.method).is_some_and(|d| t.end_s > d + 1e-9)).map(|t| t.method).collect()
    }

    /// Latest end over all the given times (0 for none).
    pub fn makespan_s(times: &[Timed]) -> f64 {
        times.iter().map(|t| t.end_s).fold(0.0, f64::max)
    }
}

/// Kahn's algorithm, ties broken by depth-first listed order.
fn topological(tree: &Tree, dfs: &[NodeId], precedences: &[Precedence]) -> Result<Vec<NodeId>, ScheduleError> {
    let rank: HashMap<NodeId, usize> = dfs.iter().enumerate().map(|(i, m)| (*m, i)).collect();
    let mut indegree = vec![0usize; dfs.len()];
    let mut out_edges: Vec<Vec<usize>> = vec![Vec::new(); dfs.len()];
    for p in precedences {
        let (Some(&a), Some(&b)) = (rank.get(&p.from), rank.get(&p.to)) else { continue };
        out_edges[a].push(b);
        indegree[b] += 1;
    }
    let mut ready: BinaryHeap<std::cmp::Reverse<usize>> =
        (0..dfs.len()).filter(|&i| indegree[i] == 0).map(std::cmp::Reverse).collect();
    let mut order = Vec::with_capacity(dfs.len());
    while let Some(std::cmp::Reverse(i)) = ready.pop() {
        order.push(dfs[i]);
        for &j in &out_edges[i] {
            indegree[j] -= 1;
            if indegree[j] == 0 {
                ready.push(std::cmp::Reverse(j));
            }
        }
    }
    if order.len() < dfs.len() {
        let stuck = (0..dfs.len()).find(|&i| indegree[i] > 0).map(|i| tree.label(dfs[i]).to_string()).unwrap_or_default();
        return Err(ScheduleError::Cycle(stuck));
    }
    Ok(order)
}
