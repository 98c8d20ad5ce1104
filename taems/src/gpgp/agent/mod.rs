//! The GPGP agent: one per vehicle, driven by messages and timeouts, emitting messages
//! and events. No I/O, no clock: the owner passes the time in.
//!
//! Stages (each ends with a barrier so agents move together):
//! 1. Init: the goal arrives; every agent sends its task view.
//! 2. Evaluate: each agent asks the owners of the non-local methods in its view (the
//!    referee: of every method) for estimates.
//! 3. Resolve: candidates of redundant methods bid to the referee; the referee picks one
//!    agent per redundant method and the best alternative, and awards both.
//! 4. Commit: each agent lays out its methods (the initial schedule), then in rounds
//!    offers commitments for every hard relationship from its methods to other agents'
//!    until no offer changes: the final schedule.
//! 5. Execute: the agent says which method to start when its enablers' commitments are
//!    met, reports met/missed commitments and reschedules on a miss or an early meet.
//!
//! Replanning (see `replan.rs`): when a method fails, methods become impossible, a peer
//! is lost or costs change, the agent enters a new epoch (`Event::Replanning`, and a
//! `Message::Replan` to the team) and runs stages 2–5 again on what is left: excluded
//! methods cannot be done, finished ones stay done at their real times (cost and duration
//! 0, their hard relationships already met), started ones are started again if still
//! wanted, and nothing new starts before the epoch began. Messages from a peer belong to
//! the epoch it last announced; stage messages of another epoch are dropped. Concurrent
//! replans converge on the union of the exclusions, of the lost peers and of what those
//! finished, in one epoch. A lost peer is out of the team for the rest of the mission (its
//! later messages are ignored); a `Replan` names the lost peers and the methods they
//! finished, so with three agents or more the ones that did not see a peer go silent
//! learn it too and stop waiting for it, and one that missed its last progress does not
//! wait for a method already done. An agent left alone is its own referee and its
//! barriers complete at once.
//!
//! Any number of agents: every stage message goes to the agents concerned (barriers, views,
//! replans and progress to every peer; requests and replies to a method's owner; bids to
//! the referee; commitments to the target method's owner), and every wait is over the
//! peers still in the team.

mod coordination;
mod execution;
mod replan;

use super::evaluator::Evaluator;
use super::message::{Envelope, Message, Stage, Transmit};
use super::transport::{TrafficStats, Transport};
use crate::dtc::{Alternative, Criteria, Estimate, Stats};
use crate::model::{AgentView, NodeId, Tree};
use crate::schedule::{Plan, ScheduleEntry, Timed};
use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};

/// Tunables of an agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentConfig {
    /// Time before an unacknowledged message is sent again, seconds.
    pub retransmit_s: f64,
    /// Sends of one message before its peer counts as unreachable.
    pub max_sends: u32,
    /// Longest wait in one coordination stage, seconds.
    pub stage_timeout_s: f64,
    /// A commitment missed or met early by more than this triggers rescheduling, seconds.
    pub tolerance_s: f64,
    /// Most commitment rounds before giving up.
    pub max_rounds: u32,
}

impl Default for AgentConfig {
    fn default() -> Self {
        AgentConfig { retransmit_s: 0.2, max_sends: 40, stage_timeout_s: 30.0, tolerance_s: 1.0, max_rounds: 64 }
    }
}

/// Why an agent cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AgentError {
    /// The name is not an agent of the tree.
    #[error("`{0}` is not an agent of the mission")]
    UnknownAgent(String),
}

/// Why coordination or execution stopped.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Failure {
    /// A peer never acknowledged a message before it joined the mission (one that joined
    /// and then goes silent is lost instead: the team replans without it).
    PeerUnreachable(String),
    /// A stage took longer than the stage timeout.
    StageTimeout(Stage),
    /// A peer coordinates a different mission (digest mismatch).
    MissionMismatch(String),
    /// No alternative gives the mission quality.
    NoAlternative(String),
    /// Commitments never settled.
    NoConsistentSchedule,
    /// Someone aborted.
    Aborted {
        /// Who.
        by: String,
        /// Why.
        reason: String,
    },
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::PeerUnreachable(p) => write!(f, "peer `{p}` is unreachable"),
            Failure::StageTimeout(s) => write!(f, "stage {s:?} timed out"),
            Failure::MissionMismatch(p) => write!(f, "peer `{p}` coordinates a different mission"),
            Failure::NoAlternative(m) => write!(f, "no alternative: {m}"),
            Failure::NoConsistentSchedule => write!(f, "commitments did not settle"),
            Failure::Aborted { by, reason } => write!(f, "aborted by `{by}`: {reason}"),
        }
    }
}

/// What the agent tells its owner.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A new stage began.
    StageEntered(Stage),
    /// This agent's initial schedule (own methods, no commitments yet).
    InitialSchedule(Vec<ScheduleEntry>),
    /// This agent's final schedule and the chosen alternative, once per epoch.
    FinalSchedule {
        /// Entries with slack (methods finished in earlier epochs at their real times).
        entries: Vec<ScheduleEntry>,
        /// (q_max-like task, chosen child) pairs.
        alternative: Vec<(String, String)>,
        /// The replanning epoch this schedule belongs to (0 = the first plan).
        epoch: u32,
    },
    /// A replan began (a new epoch): the owner must stop the method it is running (it
    /// will be started again if the new plan still wants it) and keep the vehicle safe
    /// meanwhile.
    Replanning {
        /// The new epoch.
        epoch: u32,
        /// Why (the peer's reason, prefixed with its name, when a peer started it).
        reason: String,
        /// Every method excluded so far, sorted.
        excluded: Vec<String>,
    },
    /// Start this method now.
    StartMethod {
        /// Method label.
        label: String,
        /// Human name.
        name: String,
        /// Planned start, seconds.
        planned_start_s: f64,
        /// Planned end, seconds.
        planned_end_s: f64,
    },
    /// The remaining schedule changed during execution.
    Rescheduled(Vec<ScheduleEntry>),
    /// A commitment to this agent was missed.
    CommitmentMissed {
        /// Source method.
        from: String,
        /// Target method (ours).
        to: String,
        /// What had been promised, seconds.
        promised_s: f64,
    },
    /// A peer started or finished a method.
    PeerProgress {
        /// Peer.
        agent: String,
        /// Method.
        label: String,
        /// Finished or started.
        finished: bool,
        /// When.
        time_s: f64,
    },
    /// Every method of this agent finished.
    OwnPartDone,
    /// Every agent finished.
    Completed,
    /// Coordination or execution stopped.
    Failed(Failure),
}

/// A commitment from one of our methods to another agent's, or to us.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Promise {
    pub time_s: f64,
    pub met_s: Option<f64>,
    pub reported_missed: bool,
}

/// One GPGP agent. See the module documentation for the stages and
/// `AgentConfig` for the tunables.
pub struct Agent {
    pub(super) name: String,
    pub(super) tree: Tree,
    pub(super) criteria: Criteria,
    pub(super) evaluator: Box<dyn Evaluator>,
    pub(super) config: AgentConfig,
    pub(super) peers: Vec<String>,
    pub(super) referee: String,
    pub(super) transport: Transport,
    pub(super) events: VecDeque<Event>,
    pub(super) stage: Stage,
    pub(super) stage_started_s: f64,
    pub(super) view: AgentView,
    pub(super) own: HashMap<NodeId, Option<Estimate>>,
    pub(super) views_from: BTreeSet<String>,
    pub(super) requested: BTreeSet<NodeId>,
    pub(super) nonlocal: HashMap<NodeId, Option<Estimate>>,
    pub(super) barriers: BTreeMap<(Stage, u32), BTreeMap<String, bool>>,
    pub(super) bids: HashMap<NodeId, BTreeMap<String, Option<Estimate>>>,
    pub(super) award: Option<(Vec<(String, String)>, Vec<(String, String)>)>,
    pub(super) plan: Option<Plan>,
    pub(super) alternative: Option<Alternative>,
    pub(super) choices: Vec<(String, String)>,
    pub(super) round: u32,
    pub(super) sent_offers: HashMap<(NodeId, NodeId), f64>,
    pub(super) inbound: HashMap<(NodeId, NodeId), Promise>,
    pub(super) outbound: HashMap<(NodeId, NodeId), Promise>,
    pub(super) times: Vec<Timed>,
    pub(super) started: HashMap<NodeId, f64>,
    pub(super) finished: HashMap<NodeId, f64>,
    pub(super) announced: Option<NodeId>,
    pub(super) done_peers: BTreeSet<String>,
    pub(super) own_done: bool,
    /// Replanning epoch (0 = the first plan) and when this agent entered it.
    pub(super) epoch: u32,
    pub(super) epoch_start_s: f64,
    pub(super) excluded: BTreeSet<String>,
    /// Peers out of the team for the rest of the mission.
    pub(super) lost: BTreeSet<String>,
    /// The last announcement (epoch, exclusions, lost peers, what they finished) of each peer.
    pub(super) peer_epoch: BTreeMap<String, replan::Announcement>,
    /// Who finished each finished method.
    pub(super) done_by: HashMap<NodeId, String>,
    /// A replan asked for before coordination started.
    pub(super) pending_replan: Option<String>,
}

impl std::fmt::Debug for Agent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Agent").field("name", &self.name).field("stage", &self.stage).finish_non_exhaustive()
    }
}

impl Agent {
    /// An agent named `name` of `tree`; its peers are the tree's other agents and the
    /// referee is the agent whose name sorts first.
    pub fn new(
        name: &str,
        tree: Tree,
        criteria: Criteria,
        evaluator: Box<dyn Evaluator>,
        config: AgentConfig,
    ) -> Result<Agent, AgentError> {
        if !tree.agents.iter().any(|a| a == name) {
            return Err(AgentError::UnknownAgent(name.to_string()));
        }
        let peers: Vec<String> = tree.agents.iter().filter(|a| *a != name).cloned().collect();
        let referee = tree.agents.iter().min().cloned().unwrap_or_else(|| name.to_string());
        let transport = Transport::new(&peers, config.retransmit_s, config.max_sends);
        Ok(Agent {
            name: name.to_string(),
            tree,
            criteria,
            evaluator,
            config,
            peers,
            referee,
            transport,
            events: VecDeque::new(),
            stage: Stage::Idle,
            stage_started_s: 0.0,
            view: AgentView::default(),
            own: HashMap::new(),
            views_from: BTreeSet::new(),
            requested: BTreeSet::new(),
            nonlocal: HashMap::new(),
            barriers: BTreeMap::new(),
            bids: HashMap::new(),
            award: None,
            plan: None,
            alternative: None,
            choices: Vec::new(),
            round: 0,
            sent_offers: HashMap::new(),
            inbound: HashMap::new(),
            outbound: HashMap::new(),
            times: Vec::new(),
            started: HashMap::new(),
            finished: HashMap::new(),
            announced: None,
            done_peers: BTreeSet::new(),
            own_done: false,
            epoch: 0,
            epoch_start_s: 0.0,
            excluded: BTreeSet::new(),
            lost: BTreeSet::new(),
            peer_epoch: BTreeMap::new(),
            done_by: HashMap::new(),
            pending_replan: None,
        })
    }

    /// This agent's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The current stage.
    pub fn stage(&self) -> Stage {
        self.stage
    }

    /// The mission tree.
    pub fn tree(&self) -> &Tree {
        &self.tree
    }

    /// Expected (quality, cost) of the adopted alternative, once awarded.
    pub fn outcome(&self) -> Option<(f64, f64)> {
        self.alternative.as_ref().map(|a| (a.quality, a.cost))
    }

    /// The final (or, during execution, latest) schedule of this agent.
    pub fn schedule(&self) -> Vec<ScheduleEntry> {
        self.plan.as_ref().map(|p| p.entries(&self.name, &self.times)).unwrap_or_default()
    }

    /// Starts coordinating: sends the goal to every peer. Calling it on several agents,
    /// or after a goal arrived, is harmless.
    pub fn start(&mut self, now_s: f64) {
        if self.stage != Stage::Idle {
            return;
        }
        let goal = Message::Goal { mission: self.tree.mission.clone(), digest: self.tree.digest() };
        for p in self.peers.clone() {
            self.transport.send(now_s, &p, goal.clone());
        }
        self.enter_init(now_s);
        // An agent with no peer has every view it waits for: nothing else would move it on.
        self.advance(now_s);
    }

    /// Takes a message from peer `from`.
    pub fn handle_message(&mut self, now_s: f64, from: &str, envelope: Envelope) {
        for m in self.transport.receive(from, envelope) {
            self.dispatch(now_s, from, m);
        }
        self.advance(now_s);
    }

    /// Retransmits, checks stage timeouts and commitments, starts methods that are due.
    /// A peer that stops acknowledging is lost ([`Agent::peer_lost`]); one that never
    /// joined is a failure.
    pub fn handle_timeout(&mut self, now_s: f64) {
        if let Some(peer) = self.transport.handle_timeout(now_s) {
            // A peer that never joined leaves no team to replan with.
            if !self.views_from.contains(&peer) {
                self.fail(now_s, Failure::PeerUnreachable(peer));
                return;
            }
            self.peer_lost(now_s, &peer, "it stopped acknowledging messages");
        }
        if self.stage < Stage::Execute
            && self.stage > Stage::Idle
            && now_s > self.stage_started_s + self.config.stage_timeout_s
        {
            self.fail(now_s, Failure::StageTimeout(self.stage));
            return;
        }
        self.advance(now_s);
        if self.stage == Stage::Execute {
            self.check_commitments(now_s);
            self.try_start(now_s);
        }
    }

    /// The next message to send.
    pub fn poll_transmit(&mut self) -> Option<Transmit> {
        self.transport.poll_transmit()
    }

    /// When `handle_timeout` must be called next (absolute seconds).
    pub fn poll_timeout(&self) -> Option<f64> {
        let mut t = self.transport.poll_timeout();
        let mut merge = |v: f64| t = Some(t.map_or(v, |x: f64| x.min(v)));
        if self.stage > Stage::Idle && self.stage < Stage::Execute {
            merge(self.stage_started_s + self.config.stage_timeout_s + 1e-6);
        }
        if self.stage == Stage::Execute {
            if let Some(v) = self.execution_deadline() {
                merge(v);
            }
        }
        t
    }

    /// The next event for the owner.
    pub fn poll_event(&mut self) -> Option<Event> {
        self.events.pop_front()
    }

    /// Whether nothing is waiting to be sent or acknowledged.
    pub fn quiet(&self) -> bool {
        self.transport.idle()
    }

    /// What this agent sent so far: messages, retransmissions, acknowledgements.
    pub fn traffic(&self) -> TrafficStats {
        self.transport.stats()
    }

    /// Aborts the mission and tells every peer.
    pub fn abort(&mut self, now_s: f64, reason: &str) {
        if self.stage == Stage::Failed {
            return;
        }
        let by = self.name.clone();
        self.fail(now_s, Failure::Aborted { by, reason: reason.to_string() });
    }

    pub(super) fn broadcast(&mut self, now_s: f64, m: Message) {
        for p in self.peers.clone() {
            self.transport.send(now_s, &p, m.clone());
        }
    }

    pub(super) fn enter(&mut self, now_s: f64, stage: Stage) {
        self.stage = stage;
        self.stage_started_s = now_s;
        self.events.push_back(Event::StageEntered(stage));
        tracing::debug!(agent = %self.name, ?stage, now_s, "stage");
    }

    pub(super) fn fail(&mut self, now_s: f64, failure: Failure) {
        if self.stage == Stage::Failed {
            return;
        }
        tracing::warn!(agent = %self.name, %failure, "coordination failed");
        let tell = !matches!(failure, Failure::Aborted { ref by, .. } if *by != self.name);
        if tell {
            let reason = failure.to_string();
            self.broadcast(now_s, Message::Abort { reason });
        }
        self.stage = Stage::Failed;
        self.events.push_back(Event::Failed(failure));
    }

    fn dispatch(&mut self, now_s: f64, from: &str, m: Message) {
        if self.stage == Stage::Failed || self.lost.contains(from) {
            return;
        }
        if Self::is_stage_message(&m) && !self.in_our_epoch(from) {
            tracing::debug!(agent = %self.name, %from, epoch = self.epoch, "dropped a message of another epoch");
            return;
        }
        match m {
            Message::Goal { digest, .. } => {
                if digest != self.tree.digest() {
                    self.fail(now_s, Failure::MissionMismatch(from.to_string()));
                } else if self.stage == Stage::Idle {
                    self.enter_init(now_s);
                }
            }
            Message::TaskView { .. } => {
                self.views_from.insert(from.to_string());
            }
            Message::NonLocalRequest { labels } => self.answer_requests(now_s, from, &labels),
            Message::NonLocalReply { label, estimate } => {
                if let Some(id) = self.tree.find(&label) {
                    if self.requested.contains(&id) {
                        self.nonlocal.insert(id, estimate);
                    }
                }
            }
            Message::Bid { label, estimate } => {
                if let Some(id) = self.tree.find(&label) {
                    self.bids.entry(id).or_default().insert(from.to_string(), estimate);
                }
            }
            Message::Award { alternative, assignments } => {
                if self.award.is_none() {
                    self.award = Some((alternative, assignments));
                }
            }
            Message::Commitment { kind, from: src, to: dst, round, time_s } => {
                self.on_commitment(now_s, from, kind, &src, &dst, round, time_s)
            }
            Message::Schedule { .. } => {}
            Message::Progress { label, finished, time_s } => {
                if finished {
                    if let Some(id) = self.tree.find(&label) {
                        self.finished.entry(id).or_insert(time_s);
                        self.done_by.entry(id).or_insert_with(|| from.to_string());
                    }
                }
                self.events.push_back(Event::PeerProgress { agent: from.to_string(), label, finished, time_s });
            }
            Message::Abort { reason } => {
                self.fail(now_s, Failure::Aborted { by: from.to_string(), reason });
            }
            Message::Barrier { stage, round, changed } => {
                if stage == Stage::Done {
                    self.done_peers.insert(from.to_string());
                } else {
                    self.barriers.entry((stage, round)).or_default().insert(from.to_string(), changed);
                }
            }
            Message::Replan { epoch, excluded, reason, lost, finished } => {
                let announcement = replan::Announcement::new(epoch, &excluded, &lost, &finished, &reason);
                self.on_replan(now_s, from, announcement);
            }
            Message::Ack { .. } => {}
        }
    }

    /// Whether every peer passed the barrier `(stage, round)`; with their `changed` flags.
    pub(super) fn barrier_complete(&self, stage: Stage, round: u32) -> Option<bool> {
        if self.peers.is_empty() {
            return Some(false);
        }
        let got = self.barriers.get(&(stage, round))?;
        self.peers.iter().all(|p| got.contains_key(p)).then(|| got.values().any(|c| *c))
    }

    pub(super) fn stats(&self) -> Stats {
        let mut stats = Stats::from_tree(&self.tree);
        for (&id, e) in self.own.iter().chain(self.nonlocal.iter()) {
            stats.set_estimate(id, *e);
        }
        self.settle(&mut stats);
        stats
    }
}
