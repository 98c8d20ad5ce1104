//! What agents say to each other. Every variant maps onto one coordination message kind
//! of the wire dialect; `TaskView`, `NonLocalRequest`, `Award`, `Schedule` and `Replan`
//! carry lists.

use crate::dtc::Estimate;
use crate::model::ViewEntry;
use crate::schedule::ScheduleEntry;
use serde::{Deserialize, Serialize};

/// A sequenced message. Every message except `Ack` is acknowledged by the receiver and
/// retransmitted by the sender until it is; `seq` (per sender→receiver pair, from 1)
/// lets the receiver drop duplicates and restore order. `Ack` travels with `seq = 0`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    /// Sequence number, 1-based, per ordered pair of agents; 0 for `Ack`.
    pub seq: u32,
    /// The message.
    pub message: Message,
}

/// A message to send: the owner delivers `envelope` to agent `to`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transmit {
    /// Receiving agent's name.
    pub to: String,
    /// What to deliver.
    pub envelope: Envelope,
}

/// The stages of the coordination, in order. Agents in a stage wait for each other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Stage {
    /// Not started.
    Idle,
    /// Goal received; task views exchanged.
    Init,
    /// Non-local tasks evaluated by their owners.
    Evaluate,
    /// Redundant tasks resolved by the referee; the alternative is fixed.
    Resolve,
    /// Commitments for hard relationships exchanged in rounds until consistent.
    Commit,
    /// Final schedule fixed; executing and monitoring.
    Execute,
    /// Every method of the schedule finished.
    Done,
    /// Aborted or failed.
    Failed,
}

/// Commitment message kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CommitmentKind {
    /// The source's agent promises the source finishes (plus delay) by `time_s`.
    Offer,
    /// The target's agent accepts the offer.
    Accept,
    /// The source finished; the target may start from `time_s`.
    Met,
    /// The promise will not be kept; `time_s` is the new expected time.
    Missed,
}

/// Coordination messages.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Message {
    /// Start coordinating this mission (the digest proves both sides have the same tree).
    Goal {
        /// Mission label.
        mission: String,
        /// [`crate::Tree::digest`] of the sender's tree.
        digest: u64,
    },
    /// The sender's view: its methods and their direct neighbours.
    TaskView {
        /// View entries.
        entries: Vec<ViewEntry>,
    },
    /// Please estimate these methods of yours.
    NonLocalRequest {
        /// Method labels.
        labels: Vec<String>,
    },
    /// Estimates for one requested method (one reply per label; `None` = cannot do it).
    NonLocalReply {
        /// Method label.
        label: String,
        /// The estimate.
        estimate: Option<Estimate>,
    },
    /// To the referee: I can do this redundant method at this estimate.
    Bid {
        /// Method label.
        label: String,
        /// The estimate (`None` = cannot).
        estimate: Option<Estimate>,
    },
    /// From the referee: the chosen alternative and who does each redundant method.
    Award {
        /// (q_max-like task, chosen child) pairs on the chosen path.
        alternative: Vec<(String, String)>,
        /// (redundant method, winning agent) pairs.
        assignments: Vec<(String, String)>,
    },
    /// A commitment about a hard relationship from method `from` to method `to`.
    Commitment {
        /// Offer, accept, met or missed.
        kind: CommitmentKind,
        /// Source method label.
        from: String,
        /// Target method label.
        to: String,
        /// Commitment round (offers and accepts) or 0.
        round: u32,
        /// Time the target may start, seconds.
        time_s: f64,
    },
    /// The sender's schedule, for information.
    Schedule {
        /// Final (after commitments) or initial.
        is_final: bool,
        /// Entries.
        entries: Vec<ScheduleEntry>,
    },
    /// A method of the sender started or finished.
    Progress {
        /// Method label.
        label: String,
        /// Finished (true) or started.
        finished: bool,
        /// When, seconds.
        time_s: f64,
    },
    /// Stop the mission.
    Abort {
        /// Why.
        reason: String,
    },
    /// The sender finished `stage` (for `Commit`, round `round`; `changed` tells whether
    /// its commitments changed in that round).
    Barrier {
        /// Stage finished.
        stage: Stage,
        /// Commitment round, else 0.
        round: u32,
        /// Whether the sender's offers changed in this round.
        changed: bool,
    },
    /// The sender entered replanning epoch `epoch`; these labels are excluded and these
    /// peers are out of the team; why. Stage messages that follow it from the same sender
    /// belong to that epoch.
    Replan {
        /// The new epoch (0 is the first plan).
        epoch: u32,
        /// Every method label the sender excludes, sorted.
        excluded: Vec<String>,
        /// Why the sender replans.
        reason: String,
        /// Every agent the sender counts as lost, sorted (absent in the JSON of senders
        /// that predate it: none).
        #[serde(default)]
        lost: Vec<String>,
        /// The methods the lost agents finished, as far as the sender heard, by label (a
        /// survivor may have missed the last progress of a peer that died).
        #[serde(default)]
        finished: Vec<Finished>,
    },
    /// Acknowledges the sender's message `seq`.
    Ack {
        /// Acknowledged sequence number.
        seq: u32,
    },
}

/// A method a peer finished, as a [`Message::Replan`] passes it on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Finished {
    /// Method label.
    pub label: String,
    /// Who finished it.
    pub agent: String,
    /// When, seconds.
    pub time_s: f64,
}
