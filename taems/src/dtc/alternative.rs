//! What an alternative is: the chosen children at the choosing tasks and the methods
//! and rated values that follow; to and from `{task: child}` labels.

use crate::model::{NodeId, Tree};
use crate::qaf::Choice;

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
