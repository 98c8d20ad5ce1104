//! The agents' envelopes ([`taems::gpgp::Envelope`]) as dialect messages, and back.
//!
//! Every agent message kind has its own COORD_* message. Fixed-size ones (goal, non-local
//! reply, bid, commitment, progress, abort, barrier, agent ack) are typed fields; the ones
//! carrying lists (task view, non-local request, award, schedule, replan) are the message's JSON
//! split into chunks. A typed message whose text would not fit its field is sent as
//! COORD_AGENT_JSON chunks instead, so every envelope can be carried unchanged.
//! The reliable-delivery fields (target, epoch, seq) are filled in by the link ([`stamp`]).

use taems::gpgp::{CommitmentKind, Envelope, Estimate, Message, Stage};

use super::chunk::{self, CHUNK_DATA_LEN, Chunk, ChunkError};
use super::dialect::{
    COORD_ABORT_DATA, COORD_AGENT_ACK_DATA, COORD_AGENT_JSON_DATA, COORD_AWARD_DATA, COORD_BARRIER_DATA, COORD_BID_DATA,
    COORD_COMMITMENT_DATA, COORD_GOAL_DATA, COORD_HELLO_DATA, COORD_NONLOCAL_REPLY_DATA, COORD_NONLOCAL_REQUEST_DATA,
    COORD_PROGRESS_DATA, COORD_REPLAN_DATA, COORD_SCHEDULE_DATA, COORD_TASK_VIEW_DATA, CoordCommitmentKind, CoordEstimateStatus, CoordProgressState,
    CoordStage, MavMessage,
};
use mavlink::types::CharArray;

/// Size of the label fields.
pub const LABEL_LEN: usize = 64;
/// Size of the agent name field of COORD_HELLO.
pub const AGENT_NAME_LEN: usize = 16;
/// Size of the abort reason field.
pub const REASON_LEN: usize = 200;

/// An envelope that cannot be put on the wire or read back.
#[derive(Debug, thiserror::Error)]
pub enum CodecError {
    /// The agent name does not fit COORD_HELLO.
    #[error("agent name {0:?} is longer than {AGENT_NAME_LEN} bytes")]
    AgentNameTooLong(String),
    /// The document is too large for one transfer, or a chunk is malformed.
    #[error(transparent)]
    Chunk(#[from] ChunkError),
    /// A reassembled document is not the JSON of an agent message of its kind.
    #[error("document of kind {kind:?} is not a valid agent message")]
    Document {
        /// Which kind of chunked message carried it.
        kind: DocumentKind,
        /// The JSON error, if it did not parse.
        #[source]
        source: Option<serde_json::Error>,
    },
}

/// Which chunked message kind a chunk belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DocumentKind {
    /// COORD_TASK_VIEW.
    TaskView,
    /// COORD_SCHEDULE.
    Schedule,
    /// COORD_NONLOCAL_REQUEST.
    NonLocalRequest,
    /// COORD_AWARD.
    Award,
    /// COORD_REPLAN.
    Replan,
    /// COORD_AGENT_JSON (any message).
    AgentJson,
}

/// A received dialect message as the link sees it.
#[derive(Debug, Clone, PartialEq)]
pub enum Received {
    /// A whole envelope.
    Whole(Envelope),
    /// One chunk of an envelope's JSON (with the envelope's agent sequence number).
    Chunk(DocumentKind, u32, Chunk),
    /// Not an agent message (HEARTBEAT, COORD_ACK, COORD_HELLO, other common messages).
    Other,
}

fn fits<const N: usize>(s: &str) -> Option<CharArray<N>> {
    (s.len() <= N).then(|| CharArray::from(s))
}

fn string<const N: usize>(c: &CharArray<N>) -> String {
    match c.to_str() {
        Ok(s) => s.to_string(),
        Err(_) => String::from_utf8_lossy(&c[..]).trim_end_matches('\0').to_string(),
    }
}

/// The HELLO message announcing our agent name (sent by the link itself).
pub(crate) fn hello(agent: &str) -> Result<MavMessage, CodecError> {
    let agent = fits::<AGENT_NAME_LEN>(agent).ok_or_else(|| CodecError::AgentNameTooLong(agent.to_string()))?;
    Ok(MavMessage::COORD_HELLO(COORD_HELLO_DATA { agent, ..Default::default() }))
}

/// The agent name a HELLO carries.
pub(crate) fn hello_agent(message: &MavMessage) -> Option<String> {
    match message {
        MavMessage::COORD_HELLO(m) => Some(string(&m.agent)),
        _ => None,
    }
}

fn coord_stage(stage: Stage) -> CoordStage {
    match stage {
        Stage::Idle => CoordStage::COORD_STAGE_IDLE,
        Stage::Init => CoordStage::COORD_STAGE_INIT,
        Stage::Evaluate => CoordStage::COORD_STAGE_EVALUATE,
        Stage::Resolve => CoordStage::COORD_STAGE_RESOLVE,
        Stage::Commit => CoordStage::COORD_STAGE_COMMIT,
        Stage::Execute => CoordStage::COORD_STAGE_EXECUTE,
        Stage::Done => CoordStage::COORD_STAGE_DONE,
        Stage::Failed => CoordStage::COORD_STAGE_FAILED,
    }
}

fn agent_stage(stage: CoordStage) -> Stage {
    match stage {
        CoordStage::COORD_STAGE_IDLE => Stage::Idle,
        CoordStage::COORD_STAGE_INIT => Stage::Init,
        CoordStage::COORD_STAGE_EVALUATE => Stage::Evaluate,
        CoordStage::COORD_STAGE_RESOLVE => Stage::Resolve,
        CoordStage::COORD_STAGE_COMMIT => Stage::Commit,
        CoordStage::COORD_STAGE_EXECUTE => Stage::Execute,
        CoordStage::COORD_STAGE_DONE => Stage::Done,
        CoordStage::COORD_STAGE_FAILED => Stage::Failed,
    }
}

fn coord_kind(kind: CommitmentKind) -> CoordCommitmentKind {
    match kind {
        CommitmentKind::Offer => CoordCommitmentKind::COORD_COMMITMENT_KIND_OFFER,
        CommitmentKind::Accept => CoordCommitmentKind::COORD_COMMITMENT_KIND_ACCEPT,
        CommitmentKind::Met => CoordCommitmentKind::COORD_COMMITMENT_KIND_MET,
        CommitmentKind::Missed => CoordCommitmentKind::COORD_COMMITMENT_KIND_MISSED,
    }
}

fn agent_kind(kind: CoordCommitmentKind) -> CommitmentKind {
    match kind {
        CoordCommitmentKind::COORD_COMMITMENT_KIND_OFFER => CommitmentKind::Offer,
        CoordCommitmentKind::COORD_COMMITMENT_KIND_ACCEPT => CommitmentKind::Accept,
        CoordCommitmentKind::COORD_COMMITMENT_KIND_MET => CommitmentKind::Met,
        CoordCommitmentKind::COORD_COMMITMENT_KIND_MISSED => CommitmentKind::Missed,
    }
}

fn estimate_fields(estimate: &Option<Estimate>) -> (CoordEstimateStatus, f64, f64, f64) {
    match estimate {
        Some(e) => (CoordEstimateStatus::COORD_ESTIMATE_STATUS_VALID, e.quality, e.cost, e.duration_s),
        None => (CoordEstimateStatus::COORD_ESTIMATE_STATUS_CANNOT, 0.0, 0.0, 0.0),
    }
}

fn estimate(status: CoordEstimateStatus, quality: f64, cost: f64, duration_s: f64) -> Option<Estimate> {
    (status == CoordEstimateStatus::COORD_ESTIMATE_STATUS_VALID).then_some(Estimate { quality, cost, duration_s })
}

/// The typed message for `envelope`, or `None` if it carries a list or text too long for its fields.
fn typed(envelope: &Envelope) -> Option<MavMessage> {
    let agent_seq = envelope.seq;
    Some(match &envelope.message {
        Message::Goal { mission, digest } => {
            MavMessage::COORD_GOAL(COORD_GOAL_DATA { agent_seq, digest: *digest, mission: fits(mission)?, ..Default::default() })
        }
        Message::NonLocalReply { label, estimate } => {
            let (status, quality, cost, duration_s) = estimate_fields(estimate);
            MavMessage::COORD_NONLOCAL_REPLY(COORD_NONLOCAL_REPLY_DATA {
                agent_seq,
                label: fits(label)?,
                status,
                quality,
                cost,
                duration_s,
                ..Default::default()
            })
        }
        Message::Bid { label, estimate } => {
            let (status, quality, cost, duration_s) = estimate_fields(estimate);
            MavMessage::COORD_BID(COORD_BID_DATA { agent_seq, label: fits(label)?, status, quality, cost, duration_s, ..Default::default() })
        }
        Message::Commitment { kind, from, to, round, time_s } => MavMessage::COORD_COMMITMENT(COORD_COMMITMENT_DATA {
            agent_seq,
            kind: coord_kind(*kind),
            from_label: fits(from)?,
            to_label: fits(to)?,
            round: *round,
            time_s: *time_s,
            ..Default::default()
        }),
        Message::Progress { label, finished, time_s } => MavMessage::COORD_PROGRESS(COORD_PROGRESS_DATA {
            agent_seq,
            label: fits(label)?,
            state: if *finished { CoordProgressState::COORD_PROGRESS_STATE_FINISHED } else { CoordProgressState::COORD_PROGRESS_STATE_STARTED },
            time_s: *time_s,
            ..Default::default()
        }),
        Message::Abort { reason } => MavMessage::COORD_ABORT(COORD_ABORT_DATA { agent_seq, reason: fits(reason)?, ..Default::default() }),
        Message::Barrier { stage, round, changed } => MavMessage::COORD_BARRIER(COORD_BARRIER_DATA {
            agent_seq,
            stage: coord_stage(*stage),
            round: *round,
            changed: u8::from(*changed),
            ..Default::default()
        }),
        Message::Ack { seq } => MavMessage::COORD_AGENT_ACK(COORD_AGENT_ACK_DATA { agent_seq, acked: *seq, ..Default::default() }),
        Message::TaskView { .. } | Message::NonLocalRequest { .. } | Message::Award { .. } | Message::Schedule { .. } | Message::Replan { .. } => return None,
    })
}

fn document_kind(message: &Message) -> DocumentKind {
    match message {
        Message::TaskView { .. } => DocumentKind::TaskView,
        Message::Schedule { .. } => DocumentKind::Schedule,
        Message::NonLocalRequest { .. } => DocumentKind::NonLocalRequest,
        Message::Award { .. } => DocumentKind::Award,
        Message::Replan { .. } => DocumentKind::Replan,
        _ => DocumentKind::AgentJson,
    }
}

/// The dialect messages carrying `envelope`; `transfer` numbers its chunks if it is chunked.
pub fn encode(envelope: &Envelope, transfer: u16) -> Result<Vec<MavMessage>, CodecError> {
    if let Some(m) = typed(envelope) {
        return Ok(vec![m]);
    }
    let kind = document_kind(&envelope.message);
    let document = serde_json::to_vec(&envelope.message).map_err(|e| CodecError::Document { kind, source: Some(e) })?;
    let is_final = matches!(envelope.message, Message::Schedule { is_final: true, .. });
    let agent_seq = envelope.seq;
    Ok(chunk::split(transfer, &document)?.into_iter().map(|c| chunk_message(kind, agent_seq, is_final, &c)).collect())
}

fn chunk_message(kind: DocumentKind, agent_seq: u32, is_final: bool, c: &Chunk) -> MavMessage {
    let mut data = [0u8; CHUNK_DATA_LEN];
    data[..c.data.len()].copy_from_slice(&c.data);
    let (transfer, chunk, chunk_count, total_len, chunk_len) = (c.transfer, c.index, c.count, c.total_len, c.data.len() as u8);
    macro_rules! build {
        ($variant:ident, $data:ident { $($extra:tt)* }) => {
            MavMessage::$variant($data { agent_seq, transfer, chunk, chunk_count, total_len, chunk_len, data, $($extra)* ..Default::default() })
        };
    }
    match kind {
        DocumentKind::TaskView => build!(COORD_TASK_VIEW, COORD_TASK_VIEW_DATA {}),
        DocumentKind::Schedule => build!(COORD_SCHEDULE, COORD_SCHEDULE_DATA { is_final: u8::from(is_final), }),
        DocumentKind::NonLocalRequest => build!(COORD_NONLOCAL_REQUEST, COORD_NONLOCAL_REQUEST_DATA {}),
        DocumentKind::Award => build!(COORD_AWARD, COORD_AWARD_DATA {}),
        DocumentKind::Replan => build!(COORD_REPLAN, COORD_REPLAN_DATA {}),
        DocumentKind::AgentJson => build!(COORD_AGENT_JSON, COORD_AGENT_JSON_DATA {}),
    }
}

/// Reads an envelope (or a chunk of one) back from a dialect message.
pub fn decode(message: &MavMessage) -> Received {
    use MavMessage as M;
    macro_rules! chunk {
        ($kind:expr, $m:expr) => {
            Received::Chunk(
                $kind,
                $m.agent_seq,
                Chunk {
                    transfer: $m.transfer,
                    index: $m.chunk,
                    count: $m.chunk_count,
                    total_len: $m.total_len,
                    data: $m.data[..($m.chunk_len as usize).min(CHUNK_DATA_LEN)].to_vec(),
                },
            )
        };
    }
    let (seq, message) = match message {
        M::COORD_TASK_VIEW(m) => return chunk!(DocumentKind::TaskView, m),
        M::COORD_SCHEDULE(m) => return chunk!(DocumentKind::Schedule, m),
        M::COORD_NONLOCAL_REQUEST(m) => return chunk!(DocumentKind::NonLocalRequest, m),
        M::COORD_AWARD(m) => return chunk!(DocumentKind::Award, m),
        M::COORD_REPLAN(m) => return chunk!(DocumentKind::Replan, m),
        M::COORD_AGENT_JSON(m) => return chunk!(DocumentKind::AgentJson, m),
        M::COORD_GOAL(m) => (m.agent_seq, Message::Goal { mission: string(&m.mission), digest: m.digest }),
        M::COORD_NONLOCAL_REPLY(m) => {
            (m.agent_seq, Message::NonLocalReply { label: string(&m.label), estimate: estimate(m.status, m.quality, m.cost, m.duration_s) })
        }
        M::COORD_BID(m) => (m.agent_seq, Message::Bid { label: string(&m.label), estimate: estimate(m.status, m.quality, m.cost, m.duration_s) }),
        M::COORD_COMMITMENT(m) => (
            m.agent_seq,
            Message::Commitment {
                kind: agent_kind(m.kind),
                from: string(&m.from_label),
                to: string(&m.to_label),
                round: m.round,
                time_s: m.time_s,
            },
        ),
        M::COORD_PROGRESS(m) => (
            m.agent_seq,
            Message::Progress {
                label: string(&m.label),
                finished: m.state == CoordProgressState::COORD_PROGRESS_STATE_FINISHED,
                time_s: m.time_s,
            },
        ),
        M::COORD_ABORT(m) => (m.agent_seq, Message::Abort { reason: string(&m.reason) }),
        M::COORD_BARRIER(m) => (m.agent_seq, Message::Barrier { stage: agent_stage(m.stage), round: m.round, changed: m.changed != 0 }),
        M::COORD_AGENT_ACK(m) => (m.agent_seq, Message::Ack { seq: m.acked }),
        _ => return Received::Other,
    };
    Received::Whole(Envelope { seq, message })
}

/// The envelope a reassembled document of `kind` stands for.
pub fn decode_document(kind: DocumentKind, agent_seq: u32, document: &[u8]) -> Result<Envelope, CodecError> {
    let message: Message = serde_json::from_slice(document).map_err(|e| CodecError::Document { kind, source: Some(e) })?;
    if kind != DocumentKind::AgentJson && document_kind(&message) != kind {
        return Err(CodecError::Document { kind, source: None });
    }
    Ok(Envelope { seq: agent_seq, message })
}

/// Reliable-delivery fields of a coordination message: (target system, target component, epoch, seq).
pub(crate) fn reliable_fields(message: &MavMessage) -> Option<(u8, u8, u32, u16)> {
    macro_rules! fields {
        ($($v:ident),*) => {
            match message {
                $(MavMessage::$v(m) => Some((m.target_system, m.target_component, m.epoch, m.seq)),)*
                _ => None,
            }
        };
    }
    fields!(
        COORD_HELLO, COORD_GOAL, COORD_TASK_VIEW, COORD_SCHEDULE, COORD_NONLOCAL_REQUEST, COORD_NONLOCAL_REPLY, COORD_BID, COORD_AWARD,
        COORD_COMMITMENT, COORD_PROGRESS, COORD_ABORT, COORD_BARRIER, COORD_AGENT_ACK, COORD_AGENT_JSON, COORD_REPLAN
    )
}

/// Fills in the reliable-delivery fields of a coordination message (no-op for others).
pub fn stamp(message: &mut MavMessage, target_system: u8, target_component: u8, epoch: u32, seq: u16) {
    macro_rules! set {
        ($($v:ident),*) => {
            match message {
                $(MavMessage::$v(m) => {
                    m.target_system = target_system;
                    m.target_component = target_component;
                    m.epoch = epoch;
                    m.seq = seq;
                })*
                _ => {}
            }
        };
    }
    set!(
        COORD_HELLO, COORD_GOAL, COORD_TASK_VIEW, COORD_SCHEDULE, COORD_NONLOCAL_REQUEST, COORD_NONLOCAL_REPLY, COORD_BID, COORD_AWARD,
        COORD_COMMITMENT, COORD_PROGRESS, COORD_ABORT, COORD_BARRIER, COORD_AGENT_ACK, COORD_AGENT_JSON, COORD_REPLAN
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use taems::gpgp::{Finished, ScheduleEntry};

    /// Sends `envelope` through encode, reversed chunk order, reassembly and decode.
    fn round_trip(envelope: &Envelope) -> (usize, Envelope) {
        let messages = encode(envelope, 3).unwrap();
        let mut r = chunk::Reassembler::new(chunk::ReassemblyLimits::default());
        let now = std::time::Instant::now();
        let mut out = None;
        for m in messages.iter().rev() {
            match decode(m) {
                Received::Whole(e) => out = Some(e),
                Received::Chunk(kind, seq, c) => {
                    if let Some(doc) = r.insert(now, kind, c).unwrap() {
                        out = Some(decode_document(kind, seq, &doc).unwrap());
                    }
                }
                Received::Other => panic!("not an agent message"),
            }
        }
        (messages.len(), out.expect("decoded"))
    }

    fn every_message() -> Vec<Message> {
        let e = Some(Estimate { quality: 1.0, cost: 12.345678901234, duration_s: 15.000000001 });
        vec![
            Message::Goal { mission: "valve".into(), digest: 0xDEAD_BEEF_0123_4567 },
            Message::TaskView { entries: vec![] },
            Message::NonLocalRequest { labels: (0..40).map(|i| format!("ugv_drive_to_position_{i}")).collect() },
            Message::NonLocalReply { label: "ugv_drive".into(), estimate: e },
            Message::NonLocalReply { label: "ugv_drive".into(), estimate: None },
            Message::Bid { label: "turn".into(), estimate: e },
            Message::Award { alternative: vec![("a".into(), "b".into())], assignments: vec![("turn".into(), "uav".into())] },
            Message::Commitment { kind: CommitmentKind::Met, from: "land".into(), to: "drive".into(), round: 2, time_s: 2.5 },
            Message::Schedule {
                is_final: true,
                entries: (0..30)
                    .map(|i| ScheduleEntry { label: format!("m{i}"), name: format!("Method {i}"), start_s: i as f64 / 3.0, end_s: i as f64 })
                    .collect(),
            },
            Message::Progress { label: "perch".into(), finished: true, time_s: 18.0 },
            Message::Replan { epoch: 2, excluded: vec!["ride_ugv_drive_to_location".into()], reason: "ugv: the drive failed".into(), lost: vec![], finished: vec![] },
            Message::Replan {
                epoch: 3,
                excluded: (1..=4).map(|k| format!("v{k}_lift_uav_carry_ugv")).collect(),
                reason: "ugv2: peer `uav4` lost: it stopped acknowledging messages".into(),
                lost: vec!["uav4".into(), "ugv3".into()],
                finished: vec![Finished { label: "v3_lift_ugv_drive_to_obstacle".into(), agent: "ugv3".into(), time_s: 18.25 }],
            },
            Message::Abort { reason: "peer ugv lost".into() },
            Message::Barrier { stage: Stage::Commit, round: 3, changed: true },
            Message::Ack { seq: 41 },
            // Too long for the typed fields: goes as COORD_AGENT_JSON.
            Message::Progress { label: "x".repeat(100), finished: false, time_s: 1.0 },
            Message::Abort { reason: "é".repeat(150) },
        ]
    }

    #[test]
    fn every_message_round_trips_exactly() {
        for (i, message) in every_message().into_iter().enumerate() {
            let envelope = Envelope { seq: i as u32 + 1, message };
            let (n, back) = round_trip(&envelope);
            assert_eq!(back, envelope, "message {i} ({n} frames)");
        }
    }

    #[test]
    fn lists_are_chunked() {
        let envelope = Envelope { seq: 1, message: every_message().swap_remove(8) };
        assert!(encode(&envelope, 0).unwrap().len() > 1);
    }

    #[test]
    fn a_replan_without_lost_peers_reads_as_none_lost() {
        // The JSON of a sender that predates the lost peers in COORD_REPLAN.
        let doc = br#"{"Replan":{"epoch":1,"excluded":["a"],"reason":"why"}}"#;
        let e = decode_document(DocumentKind::Replan, 7, doc).unwrap();
        assert_eq!(e.message, Message::Replan { epoch: 1, excluded: vec!["a".into()], reason: "why".into(), lost: vec![], finished: vec![] });
    }

    #[test]
    fn wrong_kind_document_is_refused() {
        let doc = serde_json::to_vec(&Message::Ack { seq: 1 }).unwrap();
        assert!(decode_document(DocumentKind::TaskView, 1, &doc).is_err());
        assert!(decode_document(DocumentKind::AgentJson, 1, &doc).is_ok());
        assert!(decode_document(DocumentKind::Award, 1, b"{not json").is_err());
    }
}
