//! The format-neutral intermediate form both parsers fill, and its resolution into a
//! validated [`Tree`].

use super::error::{ParseError, Pos};
use crate::distribution::{Distribution, PROBABILITY_TOLERANCE};
use crate::model::{
    Endpoint, Method, Nle, NleKind, Node, NodeId, NodeKind, Outcome, Powers, Resource,
    ResourceUse, Task, Tree, UseModel,
};
use crate::qaf::Qaf;
use std::collections::{HashMap, HashSet};

/// A label with where it was written.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Located {
    pub text: String,
    pub pos: Pos,
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct DraftOutcome {
    pub name: String,
    pub density: f64,
    pub quality: Distribution,
    pub duration_s: Distribution,
    pub cost: Distribution,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct DraftNode {
    pub label: Located,
    pub is_method: bool,
    pub name: Option<String>,
    pub supertasks: Vec<Located>,
    pub subtasks: Vec<Located>,
    pub qaf: Option<(Qaf, Pos)>,
    pub agents: Vec<Located>,
    pub outcomes: Vec<DraftOutcome>,
    pub earliest_start_s: Option<f64>,
    pub deadline_s: Option<f64>,
    pub weight: Option<f64>,
    /// Declared as the root (`spec_task_group` or the TOML `mission.root`).
    pub group: bool,
}

impl Default for Located {
    fn default() -> Self {
        Located { text: String::new(), pos: Pos::default() }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct DraftNle {
    pub label: Located,
    pub kind: String,
    pub from: Located,
    pub to: Located,
    pub from_outcome: Option<Located>,
    pub delay_s: Distribution,
    pub powers: Powers,
    pub amount: Distribution,
    pub model: UseModel,
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct DraftResource {
    pub label: Located,
    pub consumable: bool,
    pub state: f64,
    pub depleted_at: f64,
    pub overloaded_at: f64,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Draft {
    pub mission: Option<String>,
    pub agents: Vec<Located>,
    pub nodes: Vec<DraftNode>,
    pub nles: Vec<DraftNle>,
    pub resources: Vec<DraftResource>,
}

struct Ctx<'a> {
    file: &'a str,
}

impl Ctx<'_> {
    fn err(&self, pos: Pos, msg: impl Into<String>, node: &str) -> ParseError {
        ParseError::new(self.file, pos, msg, if node.is_empty() { None } else { Some(node) })
    }
}

impl Draft {
    /// Resolves labels and validates; `file` names the source in errors.
    pub(crate) fn build(self, file: &str) -> Result<Tree, ParseError> {
        let cx = Ctx { file };
        let mut index: HashMap<String, usize> = HashMap::new();
        for (i, n) in self.nodes.iter().enumerate() {
            if n.label.text.is_empty() {
                return Err(cx.err(n.label.pos, "node without a label", ""));
            }
            if index.insert(n.label.text.clone(), i).is_some() {
                return Err(cx.err(n.label.pos, "duplicate label", &n.label.text));
            }
        }
        let mut resource_index: HashMap<String, usize> = HashMap::new();
        for (i, r) in self.resources.iter().enumerate() {
            if index.contains_key(&r.label.text) || resource_index.insert(r.label.text.clone(), i).is_some() {
                return Err(cx.err(r.label.pos, "duplicate label", &r.label.text));
            }
            if r.depleted_at >= r.overloaded_at {
                return Err(cx.err(r.label.pos, "depleted_at must be below overloaded_at", &r.label.text));
            }
        }
        let agents = self.resolve_agents(&cx)?;
        let lookup = |l: &Located, owner: &str| -> Result<usize, ParseError> {
            index.get(&l.text).copied().ok_or_else(|| cx.err(l.pos, format!("unknown label `{}`", l.text), owner))
        };

        // Parent/child edges from both directions; listed subtasks first, in order.
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); self.nodes.len()];
        let mut parents: Vec<Vec<usize>> = vec![Vec::new(); self.nodes.len()];
        for (i, n) in self.nodes.iter().enumerate() {
            if n.is_method && !n.subtasks.is_empty() {
                return Err(cx.err(n.subtasks[0].pos, "a method cannot have subtasks", &n.label.text));
            }
            for s in &n.subtasks {
                let c = lookup(s, &n.label.text)?;
                if children[i].contains(&c) {
                    return Err(cx.err(s.pos, format!("subtask `{}` listed twice", s.text), &n.label.text));
                }
                children[i].push(c);
                parents[c].push(i);
            }
        }
        for (i, n) in self.nodes.iter().enumerate() {
            for s in &n.supertasks {
                let p = lookup(s, &n.label.text)?;
                if self.nodes[p].is_method {
                    return Err(cx.err(s.pos, format!("supertask `{}` is a method", s.text), &n.label.text));
                }
                if !children[p].contains(&i) {
                    children[p].push(i);
                    parents[i].push(p);
                }
            }
        }

        let mut nodes = Vec::with_capacity(self.nodes.len());
        for (i, n) in self.nodes.iter().enumerate() {
            nodes.push(self.build_node(&cx, i, n, &children, &parents)?);
        }
        let root = self.find_root(&cx, &parents)?;
        check_acyclic_and_reachable(&cx, &self.nodes, &children, root)?;

        let mut nles = Vec::with_capacity(self.nles.len());
        let mut nle_labels = HashSet::new();
        for e in &self.nles {
            if !nle_labels.insert(e.label.text.clone()) || index.contains_key(&e.label.text) {
                return Err(cx.err(e.label.pos, "duplicate label", &e.label.text));
            }
            nles.push(build_nle(&cx, e, &index, &resource_index, &self.nodes)?);
        }
        check_enables_acyclic(&cx, &self.nles, &nles, self.nodes.len())?;

        let resources = self
            .resources
            .iter()
            .map(|r| Resource {
                label: r.label.text.clone(),
                consumable: r.consumable,
                state: r.state,
                depleted_at: r.depleted_at,
                overloaded_at: r.overloaded_at,
            })
            .collect();
        let mission = self.mission.clone().unwrap_or_else(|| self.nodes[root].label.text.clone());
        Ok(Tree::from_parts(mission, NodeId(root), nodes, agents, nles, resources))
    }

    fn resolve_agents(&self, cx: &Ctx<'_>) -> Result<Vec<String>, ParseError> {
        let mut agents: Vec<String> = Vec::new();
        for a in &self.agents {
            if agents.contains(&a.text) {
                return Err(cx.err(a.pos, "duplicate agent", &a.text));
            }
            agents.push(a.text.clone());
        }
        let declared = !agents.is_empty();
        for n in self.nodes.iter().filter(|n| n.is_method) {
            if n.agents.is_empty() {
                return Err(cx.err(n.label.pos, "method without an agent", &n.label.text));
            }
            for a in &n.agents {
                if !agents.contains(&a.text) {
                    if declared {
                        return Err(cx.err(a.pos, format!("unknown agent `{}`", a.text), &n.label.text));
                    }
                    agents.push(a.text.clone());
                }
            }
        }
        Ok(agents)
    }

    fn build_node(
        &self,
        cx: &Ctx<'_>,
        i: usize,
        n: &DraftNode,
        children: &[Vec<usize>],
        parents: &[Vec<usize>],
    ) -> Result<Node, ParseError> {
        let label = &n.label.text;
        for (v, what) in [(n.earliest_start_s, "earliest start"), (n.deadline_s, "deadline")] {
            if v.is_some_and(|v| !v.is_finite() || v < 0.0) {
                return Err(cx.err(n.label.pos, format!("{what} must be a non-negative number"), label));
            }
        }
        if n.weight.is_some_and(|w| !w.is_finite() || w < 0.0) {
            return Err(cx.err(n.label.pos, "weight must be a non-negative number", label));
        }
        let kind = if n.is_method {
            if let Some((_, pos)) = n.qaf {
                return Err(cx.err(pos, "a method cannot have a QAF", label));
            }
            if n.agents.iter().map(|a| &a.text).collect::<HashSet<_>>().len() != n.agents.len() {
                return Err(cx.err(n.label.pos, "agent listed twice", label));
            }
            NodeKind::Method(Method {
                agents: n.agents.iter().map(|a| a.text.clone()).collect(),
                outcomes: build_outcomes(cx, n)?,
            })
        } else {
            let Some((qaf, _)) = n.qaf else {
                return Err(cx.err(n.label.pos, "task without a QAF", label));
            };
            if children[i].is_empty() {
                return Err(cx.err(n.label.pos, "task without subtasks", label));
            }
            NodeKind::Task(Task { qaf, subtasks: children[i].iter().map(|&c| NodeId(c)).collect() })
        };
        Ok(Node {
            label: label.clone(),
            name: n.name.clone().unwrap_or_else(|| label.clone()),
            supertasks: parents[i].iter().map(|&p| NodeId(p)).collect(),
            earliest_start_s: n.earliest_start_s,
            deadline_s: n.deadline_s,
            weight: n.weight.unwrap_or(1.0),
            kind,
        })
    }

    fn find_root(&self, cx: &Ctx<'_>, parents: &[Vec<usize>]) -> Result<usize, ParseError> {
        if self.nodes.is_empty() {
            return Err(cx.err(Pos { line: 1, column: 1 }, "no tasks or methods", ""));
        }
        let groups: Vec<usize> = (0..self.nodes.len()).filter(|&i| self.nodes[i].group).collect();
        if groups.len() > 1 {
            let n = &self.nodes[groups[1]];
            return Err(cx.err(n.label.pos, "more than one root task group", &n.label.text));
        }
        if let Some(&g) = groups.first() {
            let n = &self.nodes[g];
            if n.is_method {
                return Err(cx.err(n.label.pos, "the root must be a task", &n.label.text));
            }
            if let Some(&p) = parents[g].first() {
                return Err(cx.err(n.label.pos, format!("the root has a supertask `{}`", self.nodes[p].label.text), &n.label.text));
            }
            return Ok(g);
        }
        let roots: Vec<usize> = (0..self.nodes.len()).filter(|&i| parents[i].is_empty()).collect();
        match roots.as_slice() {
            [r] => Ok(*r),
            [] => Err(cx.err(self.nodes[0].label.pos, "no root task (every node has a supertask)", "")),
            [_, second, ..] => {
                let n = &self.nodes[*second];
                Err(cx.err(n.label.pos, "several nodes without supertasks; mark the root task group", &n.label.text))
            }
        }
    }
}

fn build_outcomes(cx: &Ctx<'_>, n: &DraftNode) -> Result<Vec<Outcome>, ParseError> {
    let label = &n.label.text;
    if n.outcomes.is_empty() {
        return Err(cx.err(n.label.pos, "method without outcomes", label));
    }
    let mut names = HashSet::new();
    let mut total = 0.0;
    let mut out = Vec::with_capacity(n.outcomes.len());
    for o in &n.outcomes {
        if !names.insert(o.name.as_str()) {
            return Err(cx.err(n.label.pos, format!("duplicate outcome `{}`", o.name), label));
        }
        if !o.density.is_finite() || o.density < 0.0 {
            return Err(cx.err(n.label.pos, format!("outcome `{}` has an invalid density", o.name), label));
        }
        for (d, what) in [(&o.duration_s, "duration"), (&o.cost, "cost"), (&o.quality, "quality")] {
            if d.min_value() < 0.0 {
                return Err(cx.err(n.label.pos, format!("outcome `{}` has a negative {what}", o.name), label));
            }
        }
        total += o.density;
        out.push(Outcome {
            name: o.name.clone(),
            density: o.density,
            quality: o.quality.clone(),
            duration_s: o.duration_s.clone(),
            cost: o.cost.clone(),
        });
    }
    if (total - 1.0).abs() > PROBABILITY_TOLERANCE {
        return Err(cx.err(n.label.pos, format!("outcome densities sum to {total}, not 1"), label));
    }
    Ok(out)
}

fn build_nle(
    cx: &Ctx<'_>,
    e: &DraftNle,
    index: &HashMap<String, usize>,
    resources: &HashMap<String, usize>,
    nodes: &[DraftNode],
) -> Result<Nle, ParseError> {
    let label = &e.label.text;
    let node = |l: &Located| {
        index.get(&l.text).map(|&i| Endpoint::Node(NodeId(i))).ok_or_else(|| {
            let what = if resources.contains_key(&l.text) { "expected a task or method, found resource" } else { "unknown label" };
            cx.err(l.pos, format!("{what} `{}`", l.text), label)
        })
    };
    let resource = |l: &Located| {
        resources
            .get(&l.text)
            .map(|&i| Endpoint::Resource(i))
            .ok_or_else(|| cx.err(l.pos, format!("unknown resource `{}`", l.text), label))
    };
    let (kind, from, to) = match e.kind.as_str() {
        "enables" => (NleKind::Enables, node(&e.from)?, node(&e.to)?),
        "disables" => (NleKind::Disables, node(&e.from)?, node(&e.to)?),
        "facilitates" => (NleKind::Facilitates(e.powers.clone()), node(&e.from)?, node(&e.to)?),
        "hinders" => (NleKind::Hinders(e.powers.clone()), node(&e.from)?, node(&e.to)?),
        "consumes" | "uses" => (
            NleKind::Consumes(ResourceUse { amount: e.amount.clone(), model: e.model }),
            node(&e.from)?,
            resource(&e.to)?,
        ),
        "produces" => (
            NleKind::Produces(ResourceUse { amount: e.amount.clone(), model: e.model }),
            node(&e.from)?,
            resource(&e.to)?,
        ),
        "limits" => (NleKind::Limits(e.powers.clone()), resource(&e.from)?, node(&e.to)?),
        other => return Err(cx.err(e.label.pos, format!("unknown interrelationship kind `{other}`"), label)),
    };
    if let (Some(o), Endpoint::Node(NodeId(src))) = (&e.from_outcome, from) {
        let n = &nodes[src];
        if n.is_method && !n.outcomes.iter().any(|x| x.name == o.text) {
            return Err(cx.err(o.pos, format!("`{}` has no outcome `{}`", n.label.text, o.text), label));
        }
    }
    if from == to {
        return Err(cx.err(e.from.pos, "an interrelationship cannot point at its own source", label));
    }
    if e.delay_s.min_value() < 0.0 {
        return Err(cx.err(e.label.pos, "negative delay", label));
    }
    Ok(Nle { label: label.clone(), kind, from, to, from_outcome: e.from_outcome.as_ref().map(|o| o.text.clone()), delay_s: e.delay_s.clone() })
}

fn check_acyclic_and_reachable(
    cx: &Ctx<'_>,
    nodes: &[DraftNode],
    children: &[Vec<usize>],
    root: usize,
) -> Result<(), ParseError> {
    // 0 = unvisited, 1 = on stack, 2 = done.
    let mut state = vec![0u8; nodes.len()];
    let mut stack = vec![(root, 0usize)];
    state[root] = 1;
    while let Some((n, i)) = stack.pop() {
        if let Some(&c) = children[n].get(i) {
            stack.push((n, i + 1));
            match state[c] {
                0 => {
                    state[c] = 1;
                    stack.push((c, 0));
                }
                1 => return Err(cx.err(nodes[c].label.pos, "cycle of subtasks", &nodes[c].label.text)),
                _ => {}
            }
        } else {
            state[n] = 2;
        }
    }
    if let Some(i) = state.iter().position(|&s| s == 0) {
        return Err(cx.err(nodes[i].label.pos, "not reachable from the root task", &nodes[i].label.text));
    }
    Ok(())
}

fn check_enables_acyclic(cx: &Ctx<'_>, drafts: &[DraftNle], nles: &[Nle], n: usize) -> Result<(), ParseError> {
    let mut out: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n];
    for (k, e) in nles.iter().enumerate() {
        if let (NleKind::Enables, Some(f), Some(t)) = (&e.kind, e.from_node(), e.to_node()) {
            out[f.0].push((t.0, k));
        }
    }
    let mut state = vec![0u8; n];
    for start in 0..n {
        if state[start] != 0 {
            continue;
        }
        let mut stack = vec![(start, 0usize)];
        state[start] = 1;
        while let Some((v, i)) = stack.pop() {
            if let Some(&(w, k)) = out[v].get(i) {
                stack.push((v, i + 1));
                match state[w] {
                    0 => {
                        state[w] = 1;
                        stack.push((w, 0));
                    }
                    1 => return Err(cx.err(drafts[k].label.pos, "cycle of enables", &drafts[k].label.text)),
                    _ => {}
                }
            } else {
                state[v] = 2;
            }
        }
    }
    Ok(())
}
