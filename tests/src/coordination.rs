//! Helpers for the coordination tests: links on loopback, a lossy UDP relay, a forger.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use companion::coordination::dialect::{COORD_COMMITMENT_DATA, COORD_HELLO_DATA, CoordCommitmentKind, MavMessage};
use companion::coordination::wire::{Signing, encode_frame};
use companion::coordination::{CoordinationLink, DEFAULT_COMPONENT_ID, LinkConfig, LinkEvent, PeerId, payload};
use mavlink::MavHeader;
use taems::gpgp::{CommitmentKind, Envelope, Estimate, Message, ScheduleEntry, Stage};
use taems::model::ViewEntry;
use tokio::net::UdpSocket;
use tokio::task::JoinHandle;

/// Epoch of the link of system `s` in these tests: `PEER_EPOCH_BASE + s` (so a forger can know it).
pub const PEER_EPOCH_BASE: u32 = 0x0C00_0000;

/// A link for `agent` as system `system_id`, on a free loopback port.
pub async fn link(agent: &str, system_id: u8, announce_to: Vec<SocketAddr>, key: Option<[u8; 32]>) -> CoordinationLink {
    link_at(agent, system_id, "127.0.0.1:0".parse().expect("address"), announce_to, key).await
}

/// A link bound to `bind`.
pub async fn link_at(agent: &str, system_id: u8, bind: SocketAddr, announce_to: Vec<SocketAddr>, key: Option<[u8; 32]>) -> CoordinationLink {
    let id = PeerId { system_id, component_id: DEFAULT_COMPONENT_ID };
    let mut config = LinkConfig::new(id, agent, PEER_EPOCH_BASE + u32::from(system_id));
    config.announce_to = announce_to;
    config.signing_key = key;
    CoordinationLink::bind(bind, config).await.expect("bind coordination link")
}

/// Collects `n` received envelopes; panics with what arrived if that takes longer than `timeout`.
pub async fn receive(link: &mut CoordinationLink, n: usize, timeout: Duration) -> Vec<Envelope> {
    let deadline = tokio::time::Instant::now() + timeout;
    let mut got = Vec::new();
    while got.len() < n {
        match tokio::time::timeout_at(deadline, link.next_event()).await {
            Ok(Some(LinkEvent::Received { envelope, .. })) => got.push(envelope),
            Ok(Some(LinkEvent::PeerLost { agent, reason, .. })) => panic!("peer {agent:?} lost ({reason}) after {} of {n}", got.len()),
            Ok(Some(_)) => {}
            Ok(None) => panic!("link stopped after {} of {n}", got.len()),
            Err(_) => panic!("only {} of {n} envelopes within {timeout:?}; stats {:?}", got.len(), link.stats()),
        }
    }
    got
}

/// Envelopes received within `period`.
pub async fn receive_for(link: &mut CoordinationLink, period: Duration) -> Vec<Envelope> {
    let deadline = tokio::time::Instant::now() + period;
    let mut got = Vec::new();
    while let Ok(Some(event)) = tokio::time::timeout_at(deadline, link.next_event()).await {
        if let LinkEvent::Received { envelope, .. } = event {
            got.push(envelope);
        }
    }
    got
}

/// `n` envelopes of every kind, some of them large enough to be chunked.
pub fn sample_envelopes(n: usize) -> Vec<Envelope> {
    (0..n)
        .map(|i| {
            let label = format!("method_{i}");
            let message = match i % 8 {
                0 => Message::TaskView { entries: (0..25).map(|k| ViewEntry { label: format!("node_{i}_{k}"), local: k % 2 == 0 }).collect() },
                1 => Message::NonLocalReply { label, estimate: Some(Estimate { quality: 1.0, cost: i as f64 * 1.25, duration_s: 15.0 + i as f64 / 7.0 }) },
                2 => Message::Commitment { kind: CommitmentKind::Offer, from: label, to: "ugv_drive".into(), round: i as u32, time_s: 2.0 },
                3 => Message::Schedule {
                    is_final: i % 2 == 1,
                    entries: (0..12)
                        .map(|k| ScheduleEntry { label: format!("m{k}"), name: format!("Method {k}"), start_s: k as f64, end_s: k as f64 + 0.5 })
                        .collect(),
                },
                4 => Message::Barrier { stage: Stage::Commit, round: i as u32, changed: i % 3 == 0 },
                5 => Message::NonLocalRequest { labels: vec![label, "other".into()] },
                6 => Message::Progress { label, finished: true, time_s: i as f64 },
                _ => Message::Ack { seq: i as u32 },
            };
            Envelope { seq: i as u32 + 1, message }
        })
        .collect()
}

/// A seeded loss pattern for the relays: xorshift64, enough randomness to decide
/// which datagrams to drop, the same on every run.
pub struct LossDice(u64);

impl LossDice {
    pub fn new(seed: u64) -> Self {
        LossDice(seed.max(1))
    }

    /// Whether to drop the next datagram, with probability `loss`.
    pub fn drops(&mut self, loss: f64) -> bool {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 % 1_000_000) as f64 / 1_000_000.0 < loss
    }
}

/// A UDP relay between one "A" peer and one "B" address that drops a fraction of the
/// datagrams in each direction (seeded, so runs are repeatable). Stops when dropped.
pub struct LossyRelay {
    a_side: SocketAddr,
    forwarded: Arc<AtomicU64>,
    dropped: Arc<AtomicU64>,
    task: JoinHandle<()>,
}

impl LossyRelay {
    /// Starts relaying between whoever sends to [`LossyRelay::a_side`] and `b`.
    pub async fn start(loss: f64, seed: u64, b: SocketAddr) -> Self {
        let a_sock = Arc::new(UdpSocket::bind("127.0.0.1:0").await.expect("bind relay"));
        let b_sock = Arc::new(UdpSocket::bind("127.0.0.1:0").await.expect("bind relay"));
        let a_side = a_sock.local_addr().expect("relay address");
        let forwarded = Arc::new(AtomicU64::new(0));
        let dropped = Arc::new(AtomicU64::new(0));
        let (fw, dr) = (forwarded.clone(), dropped.clone());
        let task = tokio::spawn(async move {
            let mut dice = LossDice::new(seed);
            let mut a_peer: Option<SocketAddr> = None;
            let (mut buf_a, mut buf_b) = (vec![0u8; 65536], vec![0u8; 65536]);
            loop {
                let (bytes, to, out) = tokio::select! {
                    r = a_sock.recv_from(&mut buf_a) => match r {
                        Ok((n, from)) => { a_peer = Some(from); (buf_a[..n].to_vec(), Some(b), &b_sock) }
                        Err(_) => continue,
                    },
                    r = b_sock.recv_from(&mut buf_b) => match r {
                        Ok((n, _)) => (buf_b[..n].to_vec(), a_peer, &a_sock),
                        Err(_) => continue,
                    },
                };
                if dice.drops(loss) {
                    dr.fetch_add(1, Ordering::Relaxed);
                    continue;
                }
                if let Some(to) = to {
                    fw.fetch_add(1, Ordering::Relaxed);
                    let _ = out.send_to(&bytes, to).await;
                }
            }
        });
        Self { a_side, forwarded, dropped, task }
    }

    /// Where the A peer sends.
    pub fn a_side(&self) -> SocketAddr {
        self.a_side
    }

    /// (forwarded, dropped) datagrams so far.
    pub fn counts(&self) -> (u64, u64) {
        (self.forwarded.load(Ordering::Relaxed), self.dropped.load(Ordering::Relaxed))
    }
}

impl Drop for LossyRelay {
    fn drop(&mut self) {
        self.task.abort();
    }
}

/// A third party that injects coordination messages posing as another system.
pub struct Forger {
    socket: UdpSocket,
    epoch: u32,
}

impl Forger {
    /// A forger using link epoch `epoch` (e.g. the impersonated peer's).
    pub async fn new(epoch: u32) -> Self {
        Self { socket: UdpSocket::bind("127.0.0.1:0").await.expect("bind forger"), epoch }
    }

    /// Sends, `repeat` times, a HELLO, a commitment "met" and an award addressed to system
    /// `target_system` (component 191) as system `as_system`, signed with `key` if given.
    pub async fn inject(&self, to: SocketAddr, as_system: u8, target_system: u8, key: Option<[u8; 32]>, repeat: usize) {
        self.inject_about(to, as_system, target_system, key, ("ugv_drive_to_position", "uav_perch"), repeat).await;
    }

    /// As [`Forger::inject`], the commitment naming the methods `enables` (from, to)
    /// and the award giving `enables.1` to the impersonated agent.
    pub async fn inject_about(&self, to: SocketAddr, as_system: u8, target_system: u8, key: Option<[u8; 32]>, enables: (&str, &str), repeat: usize) {
        let signing = key.map(Signing::new);
        let mut messages = vec![MavMessage::COORD_HELLO(COORD_HELLO_DATA { agent: "ugv".into(), ..Default::default() })];
        messages.push(MavMessage::COORD_COMMITMENT(COORD_COMMITMENT_DATA {
            agent_seq: 900,
            kind: CoordCommitmentKind::COORD_COMMITMENT_KIND_MET,
            from_label: enables.0.into(),
            to_label: enables.1.into(),
            round: 0,
            time_s: 0.5,
            ..Default::default()
        }));
        let award = Envelope {
            seq: 901,
            message: Message::Award { alternative: vec![], assignments: vec![(enables.1.into(), "ugv".into())] },
        };
        messages.extend(payload::encode(&award, 4000).expect("encode award"));
        let header = MavHeader { system_id: u32::from(as_system), component_id: DEFAULT_COMPONENT_ID, sequence: 0 };
        for _ in 0..repeat {
            for (seq, m) in messages.iter().enumerate() {
                let mut m = m.clone();
                payload::stamp(&mut m, target_system, DEFAULT_COMPONENT_ID, self.epoch, seq as u16);
                let frame = encode_frame(header, &m, signing.as_ref());
                let _ = self.socket.send_to(&frame, to).await;
            }
        }
    }
}
