//! Two `PeerLink`s over a simulated network with fake time: loss, duplication, reordering.

use std::collections::BinaryHeap;
use std::cmp::Reverse;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

use taems::gpgp::{Envelope, Message, ScheduleEntry};

use super::dialect::MavMessage;
use super::link::{LinkConfig, LinkEvent, LossReason, PeerId, PeerLink};
use super::vehicle_state::{self, STALE_AFTER, VehicleState};
use super::wire::{self, FrameOutcome, Signing};

const A: usize = 0;
const B: usize = 1;

/// A seeded network between two links; `step` advances fake time by 10 ms.
struct Pair {
    links: [PeerLink; 2],
    addrs: [SocketAddr; 2],
    now: Instant,
    start: Instant,
    rng: u64,
    loss: f64,
    duplicate: f64,
    max_delay_ms: u64,
    /// (arrival, tie-break, destination index, source address, bytes)
    in_flight: BinaryHeap<Reverse<(Instant, u64, usize, SocketAddr, Vec<u8>)>>,
    counter: u64,
    events: [Vec<LinkEvent>; 2],
    alive: [bool; 2],
}

impl Pair {
    fn new(loss: f64, duplicate: f64, max_delay_ms: u64, key: Option<[u8; 32]>) -> Self {
        let start = Instant::now();
        let addrs: [SocketAddr; 2] = ["127.0.0.1:1001".parse().unwrap(), "127.0.0.1:1002".parse().unwrap()];
        let mk = |i: usize, agent: &str| {
            let mut c = LinkConfig::new(PeerId { system_id: i as u8 + 1, component_id: 191 }, agent, 100 + i as u32);
            c.announce_to = vec![addrs[1 - i]];
            c.signing_key = key;
            PeerLink::new(c, start)
        };
        Self {
            links: [mk(A, "uav"), mk(B, "ugv")],
            addrs,
            now: start,
            start,
            rng: 0x9E37_79B9_7F4A_7C15,
            loss,
            duplicate,
            max_delay_ms,
            in_flight: BinaryHeap::new(),
            counter: 0,
            events: [Vec::new(), Vec::new()],
            alive: [true, true],
        }
    }

    fn random(&mut self) -> f64 {
        self.rng ^= self.rng << 13;
        self.rng ^= self.rng >> 7;
        self.rng ^= self.rng << 17;
        (self.rng % 1_000_000) as f64 / 1_000_000.0
    }

    fn step(&mut self) {
        self.now += Duration::from_millis(10);
        for i in [A, B] {
            if !self.alive[i] {
                while self.links[i].poll_transmit().is_some() {}
                continue;
            }
            if self.links[i].poll_timeout().is_some_and(|t| t <= self.now) {
                self.links[i].handle_timeout(self.now);
            }
            while let Some(t) = self.links[i].poll_transmit() {
                let to = if t.destination == self.addrs[A] { A } else { B };
                let copies = if self.random() < self.duplicate { 2 } else { 1 };
                for _ in 0..copies {
                    if self.random() < self.loss {
                        continue;
                    }
                    let delay = Duration::from_millis((self.random() * self.max_delay_ms as f64) as u64);
                    self.counter += 1;
                    self.in_flight.push(Reverse((self.now + delay, self.counter, to, self.addrs[i], t.contents.clone())));
                }
            }
        }
        while self.in_flight.peek().is_some_and(|Reverse(d)| d.0 <= self.now) {
            let Some(Reverse((_, _, to, from, bytes))) = self.in_flight.pop() else { break };
            if self.alive[to] {
                self.links[to].handle_datagram(self.now, from, &bytes);
            }
        }
        for i in [A, B] {
            while let Some(e) = self.links[i].poll_event() {
                self.events[i].push(e);
            }
        }
    }

    fn run_until(&mut self, limit: Duration, mut done: impl FnMut(&Pair) -> bool) -> bool {
        while self.now - self.start < limit {
            if done(self) {
                return true;
            }
            self.step();
        }
        false
    }

    fn up(&self, i: usize) -> bool {
        self.events[i].iter().any(|e| matches!(e, LinkEvent::PeerUp { .. }))
    }

    fn received(&self, i: usize) -> Vec<Envelope> {
        self.events[i]
            .iter()
            .filter_map(|e| match e {
                LinkEvent::Received { envelope, .. } => Some(envelope.clone()),
                _ => None,
            })
            .collect()
    }
}

fn envelopes(n: usize) -> Vec<Envelope> {
    (0..n)
        .map(|i| {
            let message = if i % 5 == 0 {
                Message::Schedule {
                    is_final: false,
                    entries: (0..15).map(|k| ScheduleEntry { label: format!("m{k}"), name: format!("n{k}"), start_s: k as f64, end_s: 1.0 }).collect(),
                }
            } else {
                Message::Progress { label: format!("m{i}"), finished: i % 2 == 0, time_s: i as f64 }
            };
            Envelope { seq: i as u32 + 1, message }
        })
        .collect()
}

#[test]
fn exactly_once_in_order_under_loss_duplication_and_reordering() {
    let mut p = Pair::new(0.3, 0.2, 150, None);
    assert!(p.run_until(Duration::from_secs(30), |p| p.up(A) && p.up(B)), "peers never came up");
    let (to_b, to_a) = (envelopes(150), envelopes(80));
    let ugv = p.links[A].peer_by_agent("ugv").expect("ugv known");
    let uav = p.links[B].peer_by_agent("uav").expect("uav known");
    for e in &to_b {
        p.links[A].send(p.now, ugv, e).expect("send");
    }
    for e in &to_a {
        p.links[B].send(p.now, uav, e).expect("send");
    }
    let ok = p.run_until(Duration::from_secs(300), |p| p.received(B).len() >= to_b.len() && p.received(A).len() >= to_a.len());
    assert!(ok, "only {} and {} delivered", p.received(B).len(), p.received(A).len());
    p.run_until(Duration::from_secs(320), |_| false);
    assert_eq!(p.received(B), to_b);
    assert_eq!(p.received(A), to_a);
    assert!(p.links[A].stats().retransmissions > 0);
    assert!(p.links[B].stats().duplicates > 0);
    assert!(!p.events[A].iter().any(|e| matches!(e, LinkEvent::PeerLost { .. })), "no false peer loss");
}

/// Two links that are up, after a few messages each way (so each knows the round trip).
fn warmed_up() -> (Pair, PeerId) {
    let mut p = Pair::new(0.0, 0.0, 1, None);
    assert!(p.run_until(Duration::from_secs(5), |p| p.up(A) && p.up(B)), "peers never came up");
    let ugv = p.links[A].peer_by_agent("ugv").expect("ugv known");
    for e in envelopes(4) {
        p.links[A].send(p.now, ugv, &e).expect("send");
    }
    let n = p.received(B).len();
    assert!(p.run_until(Duration::from_secs(6), |p| p.received(B).len() >= n + 4), "the first messages did not arrive");
    (p, ugv)
}

#[test]
fn a_hole_in_the_window_is_resent_as_soon_as_later_messages_are_acknowledged() {
    let (mut p, ugv) = warmed_up();
    let before = p.received(B).len();
    let sent = envelopes(6);
    // The first is lost; the five after it arrive.
    p.loss = 1.0;
    p.links[A].send(p.now, ugv, &sent[0]).expect("send");
    p.step();
    p.loss = 0.0;
    for e in &sent[1..] {
        p.links[A].send(p.now, ugv, e).expect("send");
    }
    let t0 = p.now;
    assert!(p.run_until(Duration::from_secs(10), |p| p.received(B).len() >= before + sent.len()), "not all delivered");
    assert_eq!(p.received(B)[before..], sent[..], "in order, each once");
    let stats = p.links[A].stats();
    assert!(stats.fast_retransmissions >= 1, "{stats:?}");
    // Well before even the shortest timeout.
    assert!(p.now - t0 < Duration::from_millis(50), "delivered {:?} after the later ones were sent", p.now - t0);
}

#[test]
fn the_retransmission_timeout_follows_the_measured_round_trip() {
    let (mut p, ugv) = warmed_up();
    let before = p.received(B).len();
    // A lone message lost: nothing comes after it, so only its timeout resends it. The
    // round trip here is about one step, so that is the shortest timeout, not the 200 ms
    // a link starts with.
    p.loss = 1.0;
    p.links[A].send(p.now, ugv, &envelopes(1)[0]).expect("send");
    p.step();
    p.loss = 0.0;
    let t0 = p.now;
    assert!(p.run_until(Duration::from_secs(5), |p| p.received(B).len() > before), "never delivered");
    let took = p.now - t0;
    assert!(took < Duration::from_millis(100), "resent after {took:?}");
    assert_eq!(p.links[A].stats().fast_retransmissions, 0);
}

#[test]
fn a_silent_peer_is_lost_within_the_timeout_and_stays_lost() {
    let mut p = Pair::new(0.0, 0.0, 5, None);
    assert!(p.run_until(Duration::from_secs(5), |p| p.up(A) && p.up(B)));
    p.alive[B] = false;
    let killed = p.now;
    assert!(p.run_until(Duration::from_secs(60), |p| p.events[A].iter().any(|e| matches!(e, LinkEvent::PeerLost { .. }))));
    let after = p.now - killed;
    assert!(after <= Duration::from_millis(4_100), "lost after {after:?}");
    let lost = p.events[A].iter().find(|e| matches!(e, LinkEvent::PeerLost { .. })).cloned();
    assert!(matches!(lost, Some(LinkEvent::PeerLost { reason: LossReason::Silent(_), agent: Some(_), .. })), "{lost:?}");
    // Its heartbeats coming back do not resurrect it (same incarnation).
    p.alive[B] = true;
    p.run_until(Duration::from_secs(70), |_| false);
    assert!(p.links[A].peers().is_empty());
}

#[test]
fn a_restarted_peer_is_reported_and_greeted_again() {
    let mut p = Pair::new(0.0, 0.0, 5, None);
    assert!(p.run_until(Duration::from_secs(5), |p| p.up(A) && p.up(B)));
    let mut c = LinkConfig::new(PeerId { system_id: 2, component_id: 191 }, "ugv", 999);
    c.announce_to = vec![p.addrs[A]];
    p.links[B] = PeerLink::new(c, p.now);
    p.events[A].clear();
    assert!(p.run_until(Duration::from_secs(10), |p| p.up(A)));
    assert!(p.events[A].iter().any(|e| matches!(e, LinkEvent::PeerLost { reason: LossReason::Restarted, .. })), "{:?}", p.events[A]);
    assert_eq!(p.links[A].peers().len(), 1);
}

#[test]
fn signed_links_talk_and_refuse_an_unsigned_peer() {
    let mut p = Pair::new(0.1, 0.0, 20, Some([3; 32]));
    assert!(p.run_until(Duration::from_secs(20), |p| p.up(A) && p.up(B)), "signed peers came up");
    let ugv = p.links[A].peer_by_agent("ugv").expect("ugv");
    p.links[A].send(p.now, ugv, &envelopes(1)[0]).expect("send");
    assert!(p.run_until(Duration::from_secs(30), |p| p.received(B).len() == 1));

    let mut q = Pair::new(0.0, 0.0, 5, Some([3; 32]));
    // B without the key: A refuses all of B's frames, so B never comes up at A.
    let mut c = LinkConfig::new(PeerId { system_id: 2, component_id: 191 }, "ugv", 7);
    c.announce_to = vec![q.addrs[A]];
    q.links[B] = PeerLink::new(c, q.now);
    q.run_until(Duration::from_secs(5), |_| false);
    assert!(!q.up(A));
    assert!(q.links[A].stats().rejected_unsigned > 0);
}

fn state(x: f64) -> VehicleState {
    VehicleState { position_m: Some(nalgebra::Vector3::new(x, 1.0, 0.0)), armed: true, ..VehicleState::default() }
}

#[test]
fn vehicle_states_stream_unacknowledged_and_go_stale_on_the_fake_clock() {
    let mut p = Pair::new(0.3, 0.1, 30, None);
    assert!(p.run_until(Duration::from_secs(20), |p| p.up(A) && p.up(B)), "peers came up");
    let ugv = p.links[A].peer_by_agent("ugv").expect("ugv");
    assert!(p.run_until(Duration::from_secs(40), |p| p.links[A].unacknowledged(ugv) == 0), "the greeting acknowledged");
    let retransmissions = p.links[A].stats().retransmissions;
    // 20 Hz for 2 s over a link losing 30 %.
    for k in 0..40 {
        assert_eq!(p.links[A].publish_state(&state(f64::from(k))), 1, "one frame for the one peer");
        assert_eq!(p.links[A].unacknowledged(ugv), 0, "states are not acknowledged");
        for _ in 0..5 {
            p.step();
        }
    }
    p.run_until(p.now - p.start + Duration::from_millis(200), |_| false);
    let stats = p.links[A].stats();
    assert_eq!(stats.states_sent, 40);
    assert_eq!(stats.retransmissions, retransmissions, "states are never retransmitted");
    let got = p.links[B].stats().states_received;
    assert!((15..40).contains(&got), "{got} of 40 states through 30 % loss");
    let newest = p.links[B].peer_states()["uav"];
    assert!(newest.state.position_m.is_some_and(|q| q.x >= 30.0), "{newest:?}");
    assert!(p.links[B].peer_states().get("ugv").is_none(), "only peers' states");
    // Stale exactly 1 s after it arrived, on the fake clock.
    let at = |after_ms: u64| vehicle_state::fresh(p.links[B].peer_states(), "uav", newest.arrived + Duration::from_millis(after_ms), STALE_AFTER);
    assert!(at(999).is_some());
    assert!(at(1000).is_none());
    // A lost peer's state is dropped with it.
    p.alive[A] = false;
    assert!(p.run_until(p.now - p.start + Duration::from_secs(10), |p| p.links[B].peers().is_empty()));
    assert!(p.links[B].peer_states().is_empty());
}

#[test]
fn vehicle_states_are_signed_with_the_link_and_refused_unsigned() {
    let key = [5; 32];
    let mut p = Pair::new(0.0, 0.0, 5, Some(key));
    assert!(p.run_until(Duration::from_secs(5), |p| p.up(A) && p.up(B)));
    while p.links[A].poll_transmit().is_some() {}
    p.links[A].publish_state(&state(2.0));
    let frame = p.links[A].poll_transmit().expect("a state frame");
    let decoded = wire::decode_datagram(&frame.contents, Some(&Signing::new(key)));
    assert!(
        matches!(&decoded[..], [FrameOutcome::Accepted(d)] if d.signed && matches!(d.message, MavMessage::COORD_VEHICLE_STATE(_))),
        "{decoded:?}"
    );
    let wrong = wire::decode_datagram(&frame.contents, Some(&Signing::new([6; 32])));
    assert!(matches!(&wrong[..], [FrameOutcome::BadSignature { message_id: 61215, .. }]), "{wrong:?}");
    // The same state unsigned, as the UAV: refused by B.
    let unsigned = MavMessage::COORD_VEHICLE_STATE(match vehicle_state::encode(&state(3.0), 100, 99) {
        MavMessage::COORD_VEHICLE_STATE(m) => m,
        _ => unreachable!("a state"),
    });
    let header = mavlink::MavHeader { system_id: 1, component_id: 191, sequence: 0 };
    let now = p.now;
    p.links[B].handle_datagram(now, p.addrs[A], &wire::encode_frame(header, &unsigned, None));
    assert!(p.links[B].peer_states().is_empty());
    assert!(p.links[B].stats().rejected_unsigned > 0);
    p.links[B].handle_datagram(now, p.addrs[A], &frame.contents);
    assert_eq!(p.links[B].peer_states()["uav"].state, state(2.0));
}
