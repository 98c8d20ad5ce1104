//! Reliable, ordered delivery per peer over a lossy, reordering medium: sequence
//! numbers, acknowledgements, bounded retransmission.

use super::message::{Envelope, Message, Transmit};
use std::collections::{BTreeMap, VecDeque};

#[derive(Debug, Clone)]
struct Pending {
    message: Message,
    due_s: f64,
    sent: u32,
}

#[derive(Debug, Clone, Default)]
struct Link {
    next_seq: u32,
    unacked: BTreeMap<u32, Pending>,
    next_expected: u32,
    early: BTreeMap<u32, Message>,
}

/// What an agent's reliability layer sent so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TrafficStats {
    /// Messages sent the first time (one per receiver; acknowledgements not counted).
    pub messages: u64,
    /// Messages sent again because no acknowledgement came in time.
    pub retransmissions: u64,
    /// Acknowledgements sent.
    pub acks: u64,
}

/// The reliability layer of an agent.
#[derive(Debug, Clone)]
pub(crate) struct Transport {
    links: BTreeMap<String, Link>,
    out: VecDeque<Transmit>,
    retransmit_s: f64,
    max_sends: u32,
    stats: TrafficStats,
}

impl Transport {
    pub(crate) fn new(peers: &[String], retransmit_s: f64, max_sends: u32) -> Self {
        let links = peers
            .iter()
            .map(|p| (p.clone(), Link { next_seq: 1, next_expected: 1, ..Link::default() }))
            .collect();
        Self { links, out: VecDeque::new(), retransmit_s, max_sends: max_sends.max(1), stats: TrafficStats::default() }
    }

    /// Queues `message` for `to`, retransmitted until acknowledged.
    pub(crate) fn send(&mut self, now_s: f64, to: &str, message: Message) {
        let Some(link) = self.links.get_mut(to) else { return };
        let seq = link.next_seq;
        link.next_seq += 1;
        link.unacked.insert(seq, Pending { message: message.clone(), due_s: now_s + self.retransmit_s, sent: 1 });
        self.stats.messages += 1;
        self.out.push_back(Transmit { to: to.to_string(), envelope: Envelope { seq, message } });
    }

    /// Takes an incoming envelope; returns the messages now deliverable in order.
    pub(crate) fn receive(&mut self, from: &str, envelope: Envelope) -> Vec<Message> {
        let Some(link) = self.links.get_mut(from) else { return Vec::new() };
        if let Message::Ack { seq } = envelope.message {
            link.unacked.remove(&seq);
            return Vec::new();
        }
        let seq = envelope.seq;
        if seq == 0 {
            return Vec::new();
        }
        // Acknowledge every copy: an earlier acknowledgement may have been lost.
        self.stats.acks += 1;
        self.out.push_back(Transmit { to: from.to_string(), envelope: Envelope { seq: 0, message: Message::Ack { seq } } });
        if seq < link.next_expected {
            return Vec::new();
        }
        link.early.insert(seq, envelope.message);
        let mut ready = Vec::new();
        while let Some(m) = link.early.remove(&link.next_expected) {
            ready.push(m);
            link.next_expected += 1;
        }
        ready
    }

    /// Retransmits what is due; returns a peer that never acknowledged, if any.
    pub(crate) fn handle_timeout(&mut self, now_s: f64) -> Option<String> {
        let mut dead = None;
        for (peer, link) in &mut self.links {
            for (seq, p) in &mut link.unacked {
                if p.due_s > now_s + 1e-12 {
                    continue;
                }
                if p.sent >= self.max_sends {
                    dead.get_or_insert_with(|| peer.clone());
                    continue;
                }
                p.sent += 1;
                p.due_s = now_s + self.retransmit_s;
                self.stats.retransmissions += 1;
                self.out.push_back(Transmit { to: peer.clone(), envelope: Envelope { seq: *seq, message: p.message.clone() } });
            }
        }
        if let Some(peer) = &dead {
            // Stop retrying a dead peer so the failure is reported once.
            if let Some(link) = self.links.get_mut(peer) {
                link.unacked.clear();
            }
        }
        dead
    }

    /// Stops talking to `peer`: nothing more is sent to it, retried or taken from it.
    pub(crate) fn forget(&mut self, peer: &str) {
        self.links.remove(peer);
        self.out.retain(|t| t.to != peer);
    }

    /// When retransmission is next due.
    pub(crate) fn poll_timeout(&self) -> Option<f64> {
        self.links.values().flat_map(|l| l.unacked.values().map(|p| p.due_s)).reduce(f64::min)
    }

    /// What was sent so far.
    pub(crate) fn stats(&self) -> TrafficStats {
        self.stats
    }

    pub(crate) fn poll_transmit(&mut self) -> Option<Transmit> {
        self.out.pop_front()
    }

    /// Nothing unacknowledged and nothing queued.
    pub(crate) fn idle(&self) -> bool {
        self.out.is_empty() && self.links.values().all(|l| l.unacked.is_empty())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn peers(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }
    fn abort(s: &str) -> Message {
        Message::Abort { reason: s.into() }
    }

    #[test]
    fn reorders_and_drops_duplicates() {
        let mut a = Transport::new(&peers(&["b"]), 0.1, 5);
        let mut b = Transport::new(&peers(&["a"]), 0.1, 5);
        a.send(0.0, "b", abort("1"));
        a.send(0.0, "b", abort("2"));
        let t1 = a.poll_transmit().unwrap();
        let t2 = a.poll_transmit().unwrap();
        assert!(b.receive("a", t2.envelope.clone()).is_empty());
        assert_eq!(b.receive("a", t1.envelope.clone()), vec![abort("1"), abort("2")]);
        assert!(b.receive("a", t1.envelope).is_empty());
        // Acks clear the sender's queue.
        while let Some(ack) = b.poll_transmit() {
            a.receive("b", ack.envelope);
        }
        assert!(a.idle());
    }

    #[test]
    fn retransmits_then_gives_up() {
        let mut a = Transport::new(&peers(&["b"]), 0.1, 3);
        a.send(0.0, "b", abort("x"));
        let mut sends = 0;
        let mut dead = None;
        let mut now = 0.0;
        while a.poll_transmit().is_some() {
            sends += 1;
        }
        while dead.is_none() && now < 10.0 {
            now = a.poll_timeout().unwrap();
            dead = a.handle_timeout(now);
            while a.poll_transmit().is_some() {
                sends += 1;
            }
        }
        assert_eq!(sends, 3);
        assert_eq!(dead.as_deref(), Some("b"));
        assert!(a.poll_timeout().is_none());
    }

    #[test]
    fn a_forgotten_peer_is_neither_sent_to_nor_heard() {
        let mut a = Transport::new(&peers(&["b", "c"]), 0.1, 3);
        let mut b = Transport::new(&peers(&["a"]), 0.1, 3);
        a.send(0.0, "b", abort("x"));
        b.send(0.0, "a", abort("y"));
        a.forget("b");
        assert!(a.idle());
        a.send(0.0, "b", abort("z"));
        assert!(a.poll_transmit().is_none());
        let t = b.poll_transmit().unwrap();
        assert!(a.receive("b", t.envelope).is_empty());
        assert!(a.poll_transmit().is_none(), "no acknowledgement to a forgotten peer");
    }
}
