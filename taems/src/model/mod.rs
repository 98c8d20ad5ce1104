//! The task structure: tasks and methods in a DAG, agents, interrelationships, resources.

mod nle;
mod node;
mod view;

pub use nle::{Endpoint, Nle, NleKind, Powers, ResourceUse, UseModel};
pub use node::{Method, Node, NodeId, NodeKind, Outcome, Resource, Task};
pub use view::{AgentView, ViewEntry};

use crate::qaf::Qaf;
use std::collections::HashMap;

/// A whole mission: every node, agent, interrelationship and resource, resolved and
/// validated. Built only by the parsers (see [`crate::format`]) or [`Tree::from_parts`].
#[derive(Debug, Clone, PartialEq)]
pub struct Tree {
    /// Label of the mission (defaults to the root task's label).
    pub mission: String,
    /// The root task.
    pub root: NodeId,
    /// Every task and method; `NodeId` indexes this vector.
    pub nodes: Vec<Node>,
    /// Agents in declaration order.
    pub agents: Vec<String>,
    /// Interrelationships (non-local effects).
    pub nles: Vec<Nle>,
    /// Resources.
    pub resources: Vec<Resource>,
    index: HashMap<String, NodeId>,
}

impl Tree {
    /// Assembles a tree from already resolved parts (labels must be unique).
    pub fn from_parts(
        mission: String,
        root: NodeId,
        nodes: Vec<Node>,
        agents: Vec<String>,
        nles: Vec<Nle>,
        resources: Vec<Resource>,
    ) -> Self {
        let index = nodes.iter().enumerate().map(|(i, n)| (n.label.clone(), NodeId(i))).collect();
        Self { mission, root, nodes, agents, nles, resources, index }
    }

    /// The node with this label.
    pub fn find(&self, label: &str) -> Option<NodeId> {
        self.index.get(label).copied()
    }

    /// The node behind an id.
    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id.0]
    }

    /// Label of a node.
    pub fn label(&self, id: NodeId) -> &str {
        &self.nodes[id.0].label
    }

    /// The method behind an id, if it is one.
    pub fn method(&self, id: NodeId) -> Option<&Method> {
        match &self.nodes[id.0].kind {
            NodeKind::Method(m) => Some(m),
            NodeKind::Task(_) => None,
        }
    }

    /// The QAF of a task (None for a method).
    pub fn qaf(&self, id: NodeId) -> Option<Qaf> {
        match &self.nodes[id.0].kind {
            NodeKind::Task(t) => Some(t.qaf),
            NodeKind::Method(_) => None,
        }
    }

    /// Children of a task in listed order (empty for a method).
    pub fn children(&self, id: NodeId) -> &[NodeId] {
        match &self.nodes[id.0].kind {
            NodeKind::Task(t) => &t.subtasks,
            NodeKind::Method(_) => &[],
        }
    }

    /// All method ids in depth-first listed order from the root (each once).
    pub fn methods_in_order(&self) -> Vec<NodeId> {
        let mut seen = vec![false; self.nodes.len()];
        let mut out = Vec::new();
        self.dfs(self.root, &mut seen, &mut out);
        out
    }

    fn dfs(&self, id: NodeId, seen: &mut [bool], out: &mut Vec<NodeId>) {
        if std::mem::replace(&mut seen[id.0], true) {
            return;
        }
        match &self.nodes[id.0].kind {
            NodeKind::Method(_) => out.push(id),
            NodeKind::Task(t) => {
                for &c in &t.subtasks {
                    self.dfs(c, seen, out);
                }
            }
        }
    }

    /// Methods under `id` (itself if it is a method), depth first, each once.
    pub fn methods_under(&self, id: NodeId) -> Vec<NodeId> {
        let mut seen = vec![false; self.nodes.len()];
        let mut out = Vec::new();
        self.dfs(id, &mut seen, &mut out);
        out
    }

    /// Effective earliest start: the latest EST over the node and its ancestors.
    pub fn composed_earliest_start_s(&self, id: NodeId) -> f64 {
        self.compose(id, &|n: &Node| n.earliest_start_s, f64::max).unwrap_or(0.0)
    }

    /// Effective deadline: the earliest deadline over the node and its ancestors.
    pub fn composed_deadline_s(&self, id: NodeId) -> Option<f64> {
        self.compose(id, &|n: &Node| n.deadline_s, f64::min)
    }

    fn compose(
        &self,
        id: NodeId,
        get: &dyn Fn(&Node) -> Option<f64>,
        pick: fn(f64, f64) -> f64,
    ) -> Option<f64> {
        let mut best: Option<f64> = None;
        let mut stack = vec![id];
        let mut seen = vec![false; self.nodes.len()];
        while let Some(n) = stack.pop() {
            if std::mem::replace(&mut seen[n.0], true) {
                continue;
            }
            let node = &self.nodes[n.0];
            if let Some(v) = get(node) {
                best = Some(best.map_or(v, |b| pick(b, v)));
            }
            stack.extend(node.supertasks.iter().copied());
        }
        best
    }

    /// The agents that may execute a method (empty for a task).
    pub fn agents_of(&self, id: NodeId) -> &[String] {
        self.method(id).map(|m| m.agents.as_slice()).unwrap_or(&[])
    }

    /// A stable 64-bit digest of the tree's labels and structure, so agents can check
    /// they coordinate over the same mission.
    pub fn digest(&self) -> u64 {
        // FNV-1a over labels, kinds and edges: stable across runs and platforms.
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |s: &str| {
            for b in s.bytes().chain(std::iter::once(0xff)) {
                h ^= u64::from(b);
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        };
        eat(&self.mission);
        for n in &self.nodes {
            eat(&n.label);
            match &n.kind {
                NodeKind::Task(t) => {
                    eat(t.qaf.name());
                    for c in &t.subtasks {
                        eat(&self.nodes[c.0].label);
                    }
                }
                NodeKind::Method(m) => {
                    for a in &m.agents {
                        eat(a);
                    }
                }
            }
        }
        for e in &self.nles {
            eat(&e.label);
            eat(e.kind.name());
        }
        h
    }
}
