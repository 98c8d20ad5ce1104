//! Interrelationships (non-local effects) as data; their effects are in [`crate::nle`].

use super::NodeId;
use crate::distribution::Distribution;

/// What an NLE points at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Endpoint {
    /// A task or method.
    Node(NodeId),
    /// Index into [`crate::Tree::resources`].
    Resource(usize),
}

/// An interrelationship from a source to a target.
#[derive(Debug, Clone, PartialEq)]
pub struct Nle {
    /// Unique label.
    pub label: String,
    /// Kind and parameters.
    pub kind: NleKind,
    /// Source (a node; a resource for `limits`).
    pub from: Endpoint,
    /// Target (a node; a resource for `consumes`/`produces`).
    pub to: Endpoint,
    /// Fires only if the source ends in this outcome.
    pub from_outcome: Option<String>,
    /// Delay after the source achieves quality, seconds.
    pub delay_s: Distribution,
}

/// Quality, duration and cost powers of a soft or limits relationship.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Powers {
    /// Quality power.
    pub quality: Distribution,
    /// Duration power.
    pub duration: Distribution,
    /// Cost power.
    pub cost: Distribution,
}

/// How a resource amount relates to the method's duration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UseModel {
    /// Amount per second of the method's duration (the classic default).
    #[default]
    PerTimeUnit,
    /// Fixed amount per execution.
    DurationIndependent,
}

/// A consumes/produces amount.
#[derive(Debug, Clone, PartialEq)]
pub struct ResourceUse {
    /// Amount (per second or per execution).
    pub amount: Distribution,
    /// Per time unit or fixed.
    pub model: UseModel,
}

/// The kinds of interrelationship.
#[derive(Debug, Clone, PartialEq)]
pub enum NleKind {
    /// Hard: the target achieves nothing until the source has quality (+ delay).
    Enables,
    /// Hard: once the source has quality (+ delay), the target achieves nothing.
    Disables,
    /// Soft, positive.
    Facilitates(Powers),
    /// Soft, negative.
    Hinders(Powers),
    /// Source method takes from the target resource.
    Consumes(ResourceUse),
    /// Source method adds to the target resource.
    Produces(ResourceUse),
    /// While the source resource is insufficient, the target is degraded.
    Limits(Powers),
}

impl NleKind {
    /// The keyword used in both file formats.
    pub fn name(&self) -> &'static str {
        match self {
            NleKind::Enables => "enables",
            NleKind::Disables => "disables",
            NleKind::Facilitates(_) => "facilitates",
            NleKind::Hinders(_) => "hinders",
            NleKind::Consumes(_) => "consumes",
            NleKind::Produces(_) => "produces",
            NleKind::Limits(_) => "limits",
        }
    }
}

impl Nle {
    /// The source node, if the source is a node.
    pub fn from_node(&self) -> Option<NodeId> {
        match self.from {
            Endpoint::Node(n) => Some(n),
            Endpoint::Resource(_) => None,
        }
    }

    /// The target node, if the target is a node.
    pub fn to_node(&self) -> Option<NodeId> {
        match self.to {
            Endpoint::Node(n) => Some(n),
            Endpoint::Resource(_) => None,
        }
    }
}
