//! Who we talk to: every client that has sent a valid frame, forgotten after a
//! silence, plus the fixed `--out` targets. Sans-IO: wall time is passed in.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// A client of a vehicle, as the peer table numbers them; the autopilot
/// addresses its replies with it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PeerId(pub u64);

/// Where a peer is reached.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PeerAddr {
    /// A client of the UDP server port.
    Udp(SocketAddr),
    /// A TCP connection, by connection number.
    Tcp(u64),
    /// An `--out` target (never forgotten).
    Out(SocketAddr),
}

#[derive(Debug, Clone)]
struct Peer {
    addr: PeerAddr,
    last_seen: Instant,
    /// Our MAVLink sequence number towards this peer.
    sequence: u8,
}

/// The peers of one vehicle.
#[derive(Debug)]
pub struct PeerTable {
    timeout: Duration,
    by_addr: HashMap<PeerAddr, PeerId>,
    peers: HashMap<PeerId, Peer>,
    next_id: u64,
}

impl PeerTable {
    pub fn new(timeout: Duration) -> PeerTable {
        PeerTable { timeout, by_addr: HashMap::new(), peers: HashMap::new(), next_id: 1 }
    }

    /// Notes that `addr` sent a valid frame; returns its id and whether it is new.
    pub fn touch(&mut self, addr: PeerAddr, now: Instant) -> (PeerId, bool) {
        if let Some(&id) = self.by_addr.get(&addr) {
            if let Some(p) = self.peers.get_mut(&id) {
                p.last_seen = now;
            }
            return (id, false);
        }
        let id = PeerId(self.next_id);
        self.next_id += 1;
        self.by_addr.insert(addr, id);
        self.peers.insert(id, Peer { addr, last_seen: now, sequence: 0 });
        (id, true)
    }

    /// Forgets `addr` (a closed TCP connection).
    pub fn remove(&mut self, addr: PeerAddr) {
        if let Some(id) = self.by_addr.remove(&addr) {
            self.peers.remove(&id);
        }
    }

    /// Drops peers silent for longer than the timeout (`--out` targets stay).
    pub fn expire(&mut self, now: Instant) -> Vec<PeerAddr> {
        let timeout = self.timeout;
        let gone: Vec<PeerAddr> = self
            .peers
            .values()
            .filter(|p| !matches!(p.addr, PeerAddr::Out(_)) && now.duration_since(p.last_seen) > timeout)
            .map(|p| p.addr)
            .collect();
        for addr in &gone {
            self.remove(*addr);
        }
        gone
    }

    /// Counts every peer as heard from at `now` (after a link fault silenced them).
    pub fn refresh_all(&mut self, now: Instant) {
        for p in self.peers.values_mut() {
            p.last_seen = now;
        }
    }

    pub fn is_empty(&self) -> bool {
        self.peers.is_empty()
    }

    pub fn len(&self) -> usize {
        self.peers.len()
    }

    /// Every live peer, with its next sequence number (advanced).
    pub fn each_for_send(&mut self) -> impl Iterator<Item = (PeerAddr, u8)> + '_ {
        self.peers.values_mut().map(|p| {
            let s = p.sequence;
            p.sequence = p.sequence.wrapping_add(1);
            (p.addr, s)
        })
    }

    /// One peer, with its next sequence number (advanced).
    pub fn one_for_send(&mut self, id: PeerId) -> Option<(PeerAddr, u8)> {
        self.peers.get_mut(&id).map(|p| {
            let s = p.sequence;
            p.sequence = p.sequence.wrapping_add(1);
            (p.addr, s)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn silent_clients_are_forgotten_but_out_targets_stay() {
        let t0 = Instant::now();
        let mut t = PeerTable::new(Duration::from_secs(5));
        let a = PeerAddr::Udp("127.0.0.1:1000".parse().unwrap());
        let b = PeerAddr::Udp("127.0.0.1:1001".parse().unwrap());
        let out = PeerAddr::Out("127.0.0.1:14550".parse().unwrap());
        let (id_a, new) = t.touch(a, t0);
        assert!(new);
        t.touch(b, t0);
        t.touch(out, t0);
        assert_eq!(t.touch(a, t0 + Duration::from_secs(4)), (id_a, false), "same address, same id");
        let gone = t.expire(t0 + Duration::from_secs(6));
        assert_eq!(gone, vec![b]);
        assert_eq!(t.len(), 2);
        let seqs: Vec<u8> = (0..3).filter_map(|_| t.one_for_send(id_a).map(|(_, s)| s)).collect();
        assert_eq!(seqs, vec![0, 1, 2]);
    }
}
