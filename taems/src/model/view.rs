//! An agent's view of the mission: its own methods plus their direct predecessors and
//! successors, with what belongs to other agents marked non-local.

use super::{NodeId, Tree};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;

/// One node in an agent's view.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViewEntry {
    /// Node label.
    pub label: String,
    /// False when the node (or every method under it) belongs to other agents.
    pub local: bool,
}

/// The nodes an agent sees.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AgentView {
    /// Entries in node order.
    pub entries: Vec<ViewEntry>,
}

impl AgentView {
    /// Builds the view of `agent`: its methods, their supertasks, and the nodes linked to
    /// either by an interrelationship (both directions).
    pub fn of(tree: &Tree, agent: &str) -> Self {
        let own: Vec<NodeId> = (0..tree.nodes.len())
            .map(NodeId)
            .filter(|&id| tree.agents_of(id).iter().any(|a| a == agent))
            .collect();
        let mut members: BTreeSet<NodeId> = own.iter().copied().collect();
        for &m in &own {
            members.extend(tree.node(m).supertasks.iter().copied());
        }
        let core: Vec<NodeId> = members.iter().copied().collect();
        for e in &tree.nles {
            let (Some(f), Some(t)) = (e.from_node(), e.to_node()) else { continue };
            if core.contains(&f) {
                members.insert(t);
            }
            if core.contains(&t) {
                members.insert(f);
            }
        }
        let entries = members
            .into_iter()
            .map(|id| ViewEntry {
                label: tree.label(id).to_string(),
                local: tree
                    .methods_under(id)
                    .iter()
                    .any(|&m| tree.agents_of(m).iter().any(|a| a == agent)),
            })
            .collect();
        Self { entries }
    }

    /// Methods under non-local entries that `agent` cannot execute: the ones whose
    /// estimates it must ask other agents for.
    pub fn non_local_methods(&self, tree: &Tree, agent: &str) -> Vec<NodeId> {
        let mut out = BTreeSet::new();
        for e in self.entries.iter().filter(|e| !e.local) {
            if let Some(id) = tree.find(&e.label) {
                for m in tree.methods_under(id) {
                    if !tree.agents_of(m).iter().any(|a| a == agent) {
                        out.insert(m);
                    }
                }
            }
        }
        out.into_iter().collect()
    }
}
