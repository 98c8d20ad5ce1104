//! The peer link: a sans-IO state machine carrying the agents' envelopes between companions.
//!
//! Feed it datagrams with [`PeerLink::handle_datagram`] and timer expiries with
//! [`PeerLink::handle_timeout`]; take what it wants to send with [`PeerLink::poll_transmit`],
//! when it next needs waking with [`PeerLink::poll_timeout`], and what happened with
//! [`PeerLink::poll_event`]. Time is always passed in; it never reads a clock except for
//! the MAVLink signature timestamps (wall time by definition).
//!
//! Behaviour:
//! - it sends HEARTBEAT (onboard controller, autopilot invalid) every `heartbeat_interval`
//!   to the configured addresses and to every peer's last known address;
//! - a peer is any other system/component whose HEARTBEAT says onboard controller, or who
//!   sends us a coordination message; the first message to a new peer is COORD_HELLO with
//!   our agent name, and the peer is "up" once its HELLO arrives;
//! - every coordination message is acknowledged; unacknowledged ones are retransmitted
//!   with a doubling timeout up to `max_retries` times, then the peer is declared lost.
//!   The first timeout follows the peer's measured round trip (TCP's estimator, from
//!   `retransmit_initial` until there is a sample), and a message is resent at once when
//!   three messages sent after it were acknowledged first;
//! - per peer, messages are delivered exactly once and in the order sent (a bounded
//!   reordering window); chunked documents are reassembled;
//! - a peer silent for `peer_timeout` is declared lost; a lost peer stays lost until it
//!   restarts (a new epoch);
//! - with signing, unsigned and wrongly signed frames are refused and counted;
//! - vehicle states ([`PeerLink::publish_state`]) are a stream beside all that: sent once to
//!   every connected peer, never acknowledged or retransmitted; the newest state of each peer
//!   agent is kept with its arrival time ([`PeerLink::peer_states`]).

use std::collections::{HashMap, HashSet, VecDeque};
use std::net::SocketAddr;
use std::time::{Duration, Instant};

use mavlink::MavHeader;
use taems::gpgp::Envelope;

use super::chunk::{ReassemblyLimits, Reassembler};
use super::round_trip::RoundTrip;
use super::dialect::{COORD_ACK_DATA, COORD_VEHICLE_STATE_DATA, HEARTBEAT_DATA, MavAutopilot, MavMessage, MavModeFlag, MavState, MavType};
use super::payload::{self, CodecError, Received};
use super::vehicle_state::{self, PeerState, PeerStates, VehicleState};
use super::wire::{self, FrameOutcome, Signing};

/// MAV_COMP_ID_ONBOARD_COMPUTER, the default component id of a companion.
pub const DEFAULT_COMPONENT_ID: u8 = 191;
/// Messages a peer may send beyond the oldest one we have not delivered yet.
const RECEIVE_WINDOW: u16 = 64;
/// Dialect messages queued per peer beyond the send window before `send` refuses.
const MAX_BACKLOG: usize = 4096;

/// A system and component on the coordination link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PeerId {
    /// MAVLink system id (the vehicle's).
    pub system_id: u8,
    /// MAVLink component id.
    pub component_id: u8,
}

impl std::fmt::Display for PeerId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.system_id, self.component_id)
    }
}

/// Settings of a [`PeerLink`].
#[derive(Debug, Clone)]
pub struct LinkConfig {
    /// Our identity: the vehicle's system id and our component id.
    pub id: PeerId,
    /// Our agent's name (sent in COORD_HELLO).
    pub agent: String,
    /// Random number distinguishing this run of the link from earlier ones.
    pub epoch: u32,
    /// Addresses HEARTBEAT is sent to before any peer is known (peers, routers).
    pub announce_to: Vec<SocketAddr>,
    /// HEARTBEAT period.
    pub heartbeat_interval: Duration,
    /// A peer heard from for no longer than this is lost.
    pub peer_timeout: Duration,
    /// First retransmission timeout.
    pub retransmit_initial: Duration,
    /// Largest retransmission timeout (it doubles up to this).
    pub retransmit_max: Duration,
    /// Retransmissions of one message before its peer is declared lost.
    pub max_retries: u32,
    /// Unacknowledged messages in flight per peer.
    pub send_window: usize,
    /// 32-byte MAVLink 2 signing key; `None` = no signing.
    pub signing_key: Option<[u8; 32]>,
    /// Bounds of document reassembly.
    pub reassembly: ReassemblyLimits,
}

impl LinkConfig {
    /// Defaults for a companion: 2 Hz heartbeat, 4 s peer timeout (8 heartbeats: a peer is
    /// not lost by accident on a link dropping 20 % of its frames, and a vanished one is
    /// reported within 5 s), 200 ms first retransmission.
    pub fn new(id: PeerId, agent: impl Into<String>, epoch: u32) -> Self {
        Self {
            id,
            agent: agent.into(),
            epoch,
            announce_to: Vec::new(),
            heartbeat_interval: Duration::from_millis(500),
            peer_timeout: Duration::from_secs(4),
            retransmit_initial: Duration::from_millis(200),
            retransmit_max: Duration::from_secs(1),
            max_retries: 20,
            send_window: 32,
            signing_key: None,
            reassembly: ReassemblyLimits::default(),
        }
    }
}

/// Why a peer was declared lost.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LossReason {
    /// Nothing heard from it for this long.
    Silent(Duration),
    /// A message was not acknowledged after this many retransmissions.
    Unacknowledged(u32),
    /// It restarted (its link epoch changed), so its earlier state is gone.
    Restarted,
}

impl std::fmt::Display for LossReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Silent(d) => write!(f, "silent for {:.1} s", d.as_secs_f64()),
            Self::Unacknowledged(n) => write!(f, "a message stayed unacknowledged after {n} retransmissions"),
            Self::Restarted => write!(f, "it restarted"),
        }
    }
}

/// Something the link reports.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkEvent {
    /// A peer announced its agent name; payloads can be sent to it.
    PeerUp {
        /// Its ids.
        peer: PeerId,
        /// Its agent name.
        agent: String,
    },
    /// An agent envelope arrived (in the order the peer sent it).
    Received {
        /// Sender.
        from: PeerId,
        /// Sender's agent name.
        agent: String,
        /// The envelope, as the sending agent produced it.
        envelope: Envelope,
    },
    /// A peer is gone; nothing more will be delivered from or to it.
    PeerLost {
        /// Its ids.
        peer: PeerId,
        /// Its agent name, if it had announced one.
        agent: Option<String>,
        /// Why.
        reason: LossReason,
    },
}

/// A datagram to send.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Transmit {
    /// Where to.
    pub destination: SocketAddr,
    /// One MAVLink 2 frame.
    pub contents: Vec<u8>,
}

/// Counters of the link (for logs, tests and the run summary).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Frames that passed CRC and signature checks.
    pub frames_accepted: u64,
    /// Frames sent.
    pub frames_sent: u64,
    /// Frames refused for lacking a signature while signing is on.
    pub rejected_unsigned: u64,
    /// Frames refused for a wrong or replayed signature.
    pub rejected_bad_signature: u64,
    /// Frames with a valid CRC that did not decode.
    pub undecodable: u64,
    /// Coordination messages received again (dropped, re-acknowledged).
    pub duplicates: u64,
    /// Coordination messages addressed to another system.
    pub not_for_us: u64,
    /// Retransmissions.
    pub retransmissions: u64,
    /// Of those, the ones made at once because later messages were acknowledged first.
    pub fast_retransmissions: u64,
    /// Envelopes delivered as events.
    pub envelopes_delivered: u64,
    /// Coordination messages that did not fit any rule (chunk errors, beyond the window, from a lost peer).
    pub dropped: u64,
    /// Vehicle-state frames sent (one per peer address).
    pub states_sent: u64,
    /// Vehicle states taken into the peer-state table.
    pub states_received: u64,
    /// Vehicle states ignored: from a peer not up yet, of an old epoch, or not newer than the last.
    pub states_ignored: u64,
}

/// Why a send was refused.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// No such peer, or it has not announced itself yet, or it was lost.
    #[error("peer {0} is not connected")]
    UnknownPeer(PeerId),
    /// No peer has this agent name.
    #[error("no connected peer runs agent {0:?}")]
    UnknownAgent(String),
    /// Too much queued for a peer that does not acknowledge.
    #[error("more than {MAX_BACKLOG} messages queued for peer {0}")]
    Backlog(PeerId),
    /// The envelope cannot be encoded.
    #[error(transparent)]
    Codec(#[from] CodecError),
}

#[derive(Debug)]
struct InFlight {
    seq: u16,
    message: MavMessage,
    last_sent: Instant,
    timeout: Duration,
    /// Retransmissions on timeout (too many: the peer is lost).
    retries: u32,
    /// Sent more than once (then its acknowledgement says nothing of the round trip).
    resent: bool,
    /// Acknowledgements of messages sent after this one, since it was last sent.
    later_acks: u8,
}

/// Acknowledgements of later messages after which an unacknowledged one counts as lost
/// and is sent again at once, not after its timeout (TCP's fast retransmit): on a lossy
/// link the window would otherwise stall on every hole for a whole timeout.
const LATER_ACKS_FOR_LOSS: u8 = 3;
#[derive(Debug)]
struct Peer {
    addr: SocketAddr,
    last_heard: Instant,
    agent: Option<String>,
    next_seq: u16,
    in_flight: VecDeque<InFlight>,
    backlog: VecDeque<MavMessage>,
    /// Its round-trip time, once a message sent once was acknowledged.
    round_trip: Option<RoundTrip>,
    rx_epoch: Option<u32>,
    rx_next: u16,
    rx_buffer: HashMap<u16, MavMessage>,
}

impl Peer {
    fn new(addr: SocketAddr, now: Instant) -> Self {
        Self {
            addr,
            last_heard: now,
            agent: None,
            next_seq: 0,
            in_flight: VecDeque::new(),
            backlog: VecDeque::new(),
            round_trip: None,
            rx_epoch: None,
            rx_next: 0,
            rx_buffer: HashMap::new(),
        }
    }
}

/// The coordination link of one companion. See the module documentation.
#[derive(Debug)]
pub struct PeerLink {
    config: LinkConfig,
    signing: Option<Signing>,
    peers: HashMap<PeerId, Peer>,
    /// Incarnations declared lost: (peer, epoch or None when it never sent one).
    lost: HashSet<(PeerId, Option<u32>)>,
    reassembler: Reassembler<(PeerId, payload::DocumentKind)>,
    next_transfer: u16,
    frame_sequence: u8,
    next_heartbeat: Instant,
    transmits: VecDeque<Transmit>,
    events: VecDeque<LinkEvent>,
    stats: LinkStats,
    peer_states: PeerStates,
    states_changed: bool,
    next_state_seq: u32,
}

impl PeerLink {
    /// A link that sends its first heartbeat at `now`.
    pub fn new(config: LinkConfig, now: Instant) -> Self {
        let signing = config.signing_key.map(Signing::new);
        let reassembler = Reassembler::new(config.reassembly);
        Self {
            config,
            signing,
            peers: HashMap::new(),
            lost: HashSet::new(),
            reassembler,
            next_transfer: 0,
            frame_sequence: 0,
            next_heartbeat: now,
            transmits: VecDeque::new(),
            events: VecDeque::new(),
            stats: LinkStats::default(),
            peer_states: PeerStates::new(),
            states_changed: false,
            next_state_seq: 0,
        }
    }

    /// Our identity.
    pub fn id(&self) -> PeerId {
        self.config.id
    }

    /// Our agent name.
    pub fn agent(&self) -> &str {
        &self.config.agent
    }

    /// Counters so far.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// Peers that have announced their agent name, with it.
    pub fn peers(&self) -> Vec<(PeerId, String)> {
        let mut v: Vec<_> = self.peers.iter().filter_map(|(id, p)| p.agent.clone().map(|a| (*id, a))).collect();
        v.sort();
        v
    }

    /// The connected peer running agent `agent`.
    pub fn peer_by_agent(&self, agent: &str) -> Option<PeerId> {
        self.peers.iter().find(|(_, p)| p.agent.as_deref() == Some(agent)).map(|(id, _)| *id)
    }

    /// Queues `envelope` for reliable, ordered delivery to `to`.
    pub fn send(&mut self, now: Instant, to: PeerId, envelope: &Envelope) -> Result<(), LinkError> {
        let up = self.peers.get(&to).is_some_and(|p| p.agent.is_some());
        if !up {
            return Err(LinkError::UnknownPeer(to));
        }
        let transfer = self.next_transfer;
        let messages = payload::encode(envelope, transfer)?;
        let peer = self.peers.get_mut(&to).ok_or(LinkError::UnknownPeer(to))?;
        if peer.backlog.len() + messages.len() > MAX_BACKLOG {
            return Err(LinkError::Backlog(to));
        }
        self.next_transfer = self.next_transfer.wrapping_add(1);
        peer.backlog.extend(messages);
        self.pump(now, to);
        Ok(())
    }

    /// Queues `envelope` for the peer running agent `agent` (what a taems `Transmit` names).
    pub fn send_to_agent(&mut self, now: Instant, agent: &str, envelope: &Envelope) -> Result<(), LinkError> {
        let to = self.peer_by_agent(agent).ok_or_else(|| LinkError::UnknownAgent(agent.to_string()))?;
        self.send(now, to, envelope)
    }

    /// Queues `envelope` for every connected peer; returns how many.
    pub fn broadcast(&mut self, now: Instant, envelope: &Envelope) -> Result<usize, LinkError> {
        let targets: Vec<PeerId> = self.peers().into_iter().map(|(id, _)| id).collect();
        for to in &targets {
            self.send(now, *to, envelope)?;
        }
        Ok(targets.len())
    }

    /// Sends `state` once, unacknowledged, to every connected peer (one frame per address);
    /// returns how many frames.
    pub fn publish_state(&mut self, state: &VehicleState) -> usize {
        let message = vehicle_state::encode(state, self.config.epoch, self.next_state_seq);
        self.next_state_seq = self.next_state_seq.wrapping_add(1);
        let mut destinations: Vec<SocketAddr> = self.peers.values().filter(|p| p.agent.is_some()).map(|p| p.addr).collect();
        destinations.sort();
        destinations.dedup();
        for d in &destinations {
            self.queue_frame(*d, &message);
        }
        self.stats.states_sent += destinations.len() as u64;
        destinations.len()
    }

    /// The newest state of each connected peer agent, with its arrival time.
    pub fn peer_states(&self) -> &PeerStates {
        &self.peer_states
    }

    /// Whether [`PeerLink::peer_states`] changed since this was last asked.
    pub fn take_states_changed(&mut self) -> bool {
        std::mem::take(&mut self.states_changed)
    }

    /// Messages sent to `to` and not yet acknowledged, queued or in flight.
    pub fn unacknowledged(&self, to: PeerId) -> usize {
        self.peers.get(&to).map_or(0, |p| p.in_flight.len() + p.backlog.len())
    }

    /// Takes the next datagram to send.
    pub fn poll_transmit(&mut self) -> Option<Transmit> {
        self.transmits.pop_front()
    }

    /// Takes the next event.
    pub fn poll_event(&mut self) -> Option<LinkEvent> {
        self.events.pop_front()
    }

    /// When [`PeerLink::handle_timeout`] must next be called.
    pub fn poll_timeout(&self) -> Option<Instant> {
        let mut next = self.next_heartbeat;
        for p in self.peers.values() {
            next = next.min(p.last_heard + self.config.peer_timeout);
            if let Some(f) = p.in_flight.iter().map(|f| f.last_sent + f.timeout).min() {
                next = next.min(f);
            }
        }
        Some(next)
    }

    /// Runs the timers due at `now`: heartbeats, retransmissions, peer timeouts.
    pub fn handle_timeout(&mut self, now: Instant) {
        if now >= self.next_heartbeat {
            self.send_heartbeats();
            self.next_heartbeat = now + self.config.heartbeat_interval;
        }
        let silent: Vec<PeerId> = self
            .peers
            .iter()
            .filter(|(_, p)| now.saturating_duration_since(p.last_heard) >= self.config.peer_timeout)
            .map(|(id, _)| *id)
            .collect();
        for id in silent {
            let quiet = self.peers.get(&id).map_or(Duration::ZERO, |p| now.saturating_duration_since(p.last_heard));
            self.lose(id, LossReason::Silent(quiet));
        }
        let ids: Vec<PeerId> = self.peers.keys().copied().collect();
        for id in ids {
            self.retransmit_due(now, id);
        }
        self.reassembler.expire(now);
    }

    /// Processes one received datagram from `from`.
    pub fn handle_datagram(&mut self, now: Instant, from: SocketAddr, bytes: &[u8]) {
        for outcome in wire::decode_datagram(bytes, self.signing.as_ref()) {
            match outcome {
                FrameOutcome::Accepted(decoded) => {
                    self.stats.frames_accepted += 1;
                    self.handle_message(now, from, decoded.header, decoded.message);
                }
                FrameOutcome::Unsigned { system_id, message_id } => {
                    self.stats.rejected_unsigned += 1;
                    tracing::debug!(system_id, message_id, "refused unsigned frame");
                }
                FrameOutcome::BadSignature { system_id, message_id } => {
                    self.stats.rejected_bad_signature += 1;
                    tracing::warn!(system_id, message_id, "refused frame with a bad signature");
                }
                FrameOutcome::Undecodable { message_id } => {
                    self.stats.undecodable += 1;
                    tracing::debug!(message_id, "undecodable frame");
                }
            }
        }
    }

    fn handle_message(&mut self, now: Instant, from: SocketAddr, header: MavHeader, message: MavMessage) {
        let Ok(system_id) = u8::try_from(header.system_id) else { return };
        let sender = PeerId { system_id, component_id: header.component_id };
        if sender == self.config.id {
            return; // our own frames echoed back by a router
        }
        match &message {
            MavMessage::HEARTBEAT(hb) => {
                if hb.mavtype == MavType::MAV_TYPE_ONBOARD_CONTROLLER {
                    self.heard(now, sender, from, None);
                } else if let Some(p) = self.peers.get_mut(&sender) {
                    p.last_heard = now;
                }
            }
            MavMessage::COORD_VEHICLE_STATE(state) => self.receive_state(now, sender, from, state),
            MavMessage::COORD_ACK(ack) => {
                if (ack.target_system, ack.target_component) != (self.config.id.system_id, self.config.id.component_id) {
                    self.stats.not_for_us += 1;
                    return;
                }
                if ack.epoch != self.config.epoch {
                    self.stats.dropped += 1;
                    return;
                }
                if self.peers.contains_key(&sender) {
                    self.acknowledged(now, sender, from, ack.seq);
                    self.pump(now, sender);
                }
            }
            _ => {
                let Some((target_system, target_component, epoch, seq)) = payload::reliable_fields(&message) else {
                    if let Some(p) = self.peers.get_mut(&sender) {
                        p.last_heard = now;
                    }
                    return;
                };
                if (target_system, target_component) != (self.config.id.system_id, self.config.id.component_id) {
                    self.stats.not_for_us += 1;
                    return;
                }
                self.handle_reliable(now, sender, from, epoch, seq, message);
            }
        }
    }

    /// Takes a vehicle state into the table if it comes from a peer that is up and is newer.
    fn receive_state(&mut self, now: Instant, sender: PeerId, from: SocketAddr, m: &COORD_VEHICLE_STATE_DATA) {
        let Some(peer) = self.peers.get_mut(&sender).filter(|p| p.rx_epoch.is_none_or(|e| e == m.epoch)) else {
            self.stats.states_ignored += 1;
            return;
        };
        peer.last_heard = now;
        peer.addr = from;
        let Some(agent) = peer.agent.clone() else {
            self.stats.states_ignored += 1;
            return;
        };
        if !vehicle_state::replaces(self.peer_states.get(&agent), m.epoch, m.state_seq) {
            self.stats.states_ignored += 1;
            return;
        }
        let state = PeerState { state: vehicle_state::decode(m), epoch: m.epoch, seq: m.state_seq, arrived: now };
        self.peer_states.insert(agent, state);
        self.states_changed = true;
        self.stats.states_received += 1;
    }

    /// Records that `sender` is alive at `from`, creating it (and greeting it) if new.
    fn heard(&mut self, now: Instant, sender: PeerId, from: SocketAddr, epoch: Option<u32>) -> bool {
        if let Some(p) = self.peers.get_mut(&sender) {
            p.last_heard = now;
            p.addr = from;
            return true;
        }
        let lost_before = self.lost.iter().any(|(id, e)| *id == sender && (epoch.is_none() || *e == epoch || e.is_none()));
        if lost_before {
            return false;
        }
        tracing::info!(peer = %sender, %from, "peer discovered");
        self.peers.insert(sender, Peer::new(from, now));
        match payload::hello(&self.config.agent) {
            Ok(hello) => {
                if let Some(p) = self.peers.get_mut(&sender) {
                    p.backlog.push_back(hello);
                }
                self.pump(now, sender);
            }
            Err(e) => tracing::error!(error = %e, "cannot greet peer"),
        }
        true
    }

    fn handle_reliable(&mut self, now: Instant, sender: PeerId, from: SocketAddr, epoch: u32, seq: u16, message: MavMessage) {
        if self.lost.contains(&(sender, Some(epoch))) {
            self.stats.dropped += 1;
            return;
        }
        // A different epoch means the peer restarted: its old incarnation is gone.
        if self.peers.get(&sender).and_then(|p| p.rx_epoch).is_some_and(|e| e != epoch) {
            self.lose(sender, LossReason::Restarted);
        }
        if self.lost.iter().any(|(id, e)| *id == sender && e.is_none()) {
            // It was lost before it ever sent us a message; a new epoch is a new incarnation.
            self.lost.retain(|(id, e)| !(*id == sender && e.is_none()));
        }
        if !self.heard(now, sender, from, Some(epoch)) {
            self.stats.dropped += 1;
            return;
        }
        let Some(peer) = self.peers.get_mut(&sender) else { return };
        if peer.rx_epoch.is_none() {
            peer.rx_epoch = Some(epoch);
        }
        let ahead = seq.wrapping_sub(peer.rx_next);
        if ahead >= 0x8000 {
            self.stats.duplicates += 1;
            self.queue_ack(sender, epoch, seq);
            return;
        }
        if ahead >= RECEIVE_WINDOW {
            self.stats.dropped += 1;
            return;
        }
        if peer.rx_buffer.contains_key(&seq) {
            self.stats.duplicates += 1;
        } else {
            peer.rx_buffer.insert(seq, message);
        }
        self.queue_ack(sender, epoch, seq);
        loop {
            let Some(peer) = self.peers.get_mut(&sender) else { return };
            let Some(next) = peer.rx_buffer.remove(&peer.rx_next) else { break };
            peer.rx_next = peer.rx_next.wrapping_add(1);
            self.deliver(now, sender, next);
        }
    }

    fn deliver(&mut self, now: Instant, sender: PeerId, message: MavMessage) {
        if let Some(agent) = payload::hello_agent(&message) {
            if let Some(p) = self.peers.get_mut(&sender)
                && p.agent.is_none()
            {
                tracing::info!(peer = %sender, agent = %agent, "peer up");
                p.agent = Some(agent.clone());
                self.events.push_back(LinkEvent::PeerUp { peer: sender, agent });
            }
            return;
        }
        let Some(agent) = self.peers.get(&sender).and_then(|p| p.agent.clone()) else {
            self.stats.dropped += 1;
            return;
        };
        let envelope = match payload::decode(&message) {
            Received::Whole(e) => e,
            Received::Chunk(kind, agent_seq, chunk) => match self.reassembler.insert(now, (sender, kind), chunk) {
                Ok(Some(document)) => match payload::decode_document(kind, agent_seq, &document) {
                    Ok(e) => e,
                    Err(e) => {
                        self.stats.dropped += 1;
                        tracing::warn!(peer = %sender, error = %e, "document refused");
                        return;
                    }
                },
                Ok(None) => return,
                Err(e) => {
                    self.stats.dropped += 1;
                    tracing::warn!(peer = %sender, error = %e, "chunk refused");
                    return;
                }
            },
            Received::Other => return,
        };
        self.stats.envelopes_delivered += 1;
        self.events.push_back(LinkEvent::Received { from: sender, agent, envelope });
    }

    fn lose(&mut self, id: PeerId, reason: LossReason) {
        let Some(peer) = self.peers.remove(&id) else { return };
        tracing::warn!(peer = %id, agent = ?peer.agent, %reason, "peer lost");
        if let Some(agent) = &peer.agent
            && self.peer_states.remove(agent).is_some()
        {
            self.states_changed = true;
        }
        self.lost.insert((id, peer.rx_epoch));
        self.events.push_back(LinkEvent::PeerLost { peer: id, agent: peer.agent, reason });
    }

    /// Message `seq` to `id` arrived: it leaves the window, its round trip is measured,
    /// and messages sent before it that are still unacknowledged may be lost.
    fn acknowledged(&mut self, now: Instant, id: PeerId, from: SocketAddr, seq: u16) {
        let Some(peer) = self.peers.get_mut(&id) else { return };
        peer.last_heard = now;
        peer.addr = from;
        let Some(at) = peer.in_flight.iter().position(|f| f.seq == seq) else { return };
        let Some(acked) = peer.in_flight.remove(at) else { return };
        if !acked.resent {
            let sample = now.saturating_duration_since(acked.last_sent);
            peer.round_trip = Some(peer.round_trip.map_or_else(|| RoundTrip::first(sample), |r| r.update(sample)));
        }
        let mut resend = Vec::new();
        // The window is in the order sent: those before `at` went out earlier.
        for f in peer.in_flight.iter_mut().take(at).filter(|f| f.last_sent <= acked.last_sent) {
            f.later_acks += 1;
            if f.later_acks >= LATER_ACKS_FOR_LOSS {
                f.later_acks = 0;
                f.resent = true;
                f.last_sent = now;
                resend.push(f.message.clone());
            }
        }
        let addr = peer.addr;
        for m in resend {
            self.stats.retransmissions += 1;
            self.stats.fast_retransmissions += 1;
            self.queue_frame(addr, &m);
        }
    }

    /// Moves queued messages into the send window and transmits them.
    fn pump(&mut self, now: Instant, to: PeerId) {
        let window = self.config.send_window.max(1);
        let (initial, max) = (self.config.retransmit_initial, self.config.retransmit_max);
        let epoch = self.config.epoch;
        loop {
            let Some(peer) = self.peers.get_mut(&to) else { return };
            let timeout = peer.round_trip.map_or(initial, |r| r.timeout(max));
            if peer.in_flight.len() >= window {
                return;
            }
            let Some(mut message) = peer.backlog.pop_front() else { return };
            let seq = peer.next_seq;
            peer.next_seq = peer.next_seq.wrapping_add(1);
            payload::stamp(&mut message, to.system_id, to.component_id, epoch, seq);
            let addr = peer.addr;
            peer.in_flight.push_back(InFlight { seq, message: message.clone(), last_sent: now, timeout, retries: 0, resent: false, later_acks: 0 });
            self.queue_frame(addr, &message);
        }
    }

    fn retransmit_due(&mut self, now: Instant, id: PeerId) {
        let max_retries = self.config.max_retries;
        let max_timeout = self.config.retransmit_max;
        let Some(peer) = self.peers.get_mut(&id) else { return };
        let addr = peer.addr;
        let mut resend = Vec::new();
        let mut exhausted = None;
        for f in peer.in_flight.iter_mut() {
            if now < f.last_sent + f.timeout {
                continue;
            }
            if f.retries >= max_retries {
                exhausted = Some(f.retries);
                break;
            }
            f.retries += 1;
            f.resent = true;
            f.later_acks = 0;
            f.last_sent = now;
            f.timeout = (f.timeout * 2).min(max_timeout);
            resend.push(f.message.clone());
        }
        if let Some(retries) = exhausted {
            self.lose(id, LossReason::Unacknowledged(retries));
            return;
        }
        for m in resend {
            self.stats.retransmissions += 1;
            self.queue_frame(addr, &m);
        }
    }

    fn queue_ack(&mut self, to: PeerId, epoch: u32, seq: u16) {
        let Some(addr) = self.peers.get(&to).map(|p| p.addr) else { return };
        let ack = MavMessage::COORD_ACK(COORD_ACK_DATA { target_system: to.system_id, target_component: to.component_id, epoch, seq });
        self.queue_frame(addr, &ack);
    }

    fn send_heartbeats(&mut self) {
        let heartbeat = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        let mut destinations: Vec<SocketAddr> = self.config.announce_to.clone();
        destinations.extend(self.peers.values().map(|p| p.addr));
        destinations.sort();
        destinations.dedup();
        for d in destinations {
            self.queue_frame(d, &heartbeat);
        }
    }

    fn queue_frame(&mut self, destination: SocketAddr, message: &MavMessage) {
        let header = MavHeader {
            system_id: u32::from(self.config.id.system_id),
            component_id: self.config.id.component_id,
            sequence: self.frame_sequence,
        };
        self.frame_sequence = self.frame_sequence.wrapping_add(1);
        self.stats.frames_sent += 1;
        let contents = wire::encode_frame(header, message, self.signing.as_ref());
        self.transmits.push_back(Transmit { destination, contents });
    }
}
