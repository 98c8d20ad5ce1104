//! An in-memory bus between agents with a simulated clock and seeded loss, delay and
//! reordering. Also plays each agent's owner during execution: a method announced with
//! `StartMethod` finishes after the duration the caller gives.

use crate::gpgp::{Agent, Envelope, Event};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::cmp::Reverse;
use std::collections::{BTreeMap, BTreeSet, BinaryHeap};

/// How the bus mistreats messages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusConfig {
    /// Seed of the loss/delay generator.
    pub seed: u64,
    /// Probability that a message is dropped, 0..1.
    pub loss: f64,
    /// Delivery delay range (min, max), seconds; uniform in it.
    pub delay_s: (f64, f64),
    /// Whether a later message may overtake an earlier one (else per-link FIFO).
    pub reorder: bool,
    /// Probability that a delivered message arrives twice.
    pub duplicate: f64,
}

impl Default for BusConfig {
    fn default() -> Self {
        BusConfig { seed: 0, loss: 0.0, delay_s: (0.01, 0.01), reorder: false, duplicate: 0.0 }
    }
}

#[derive(Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Item {
    Deliver { to: String, from: String, index: usize },
    Finish { agent: String, label: String },
}

/// N agents on one simulated bus.
pub struct Bus {
    agents: BTreeMap<String, Agent>,
    queue: BinaryHeap<Reverse<(u64, u64, Item)>>,
    payloads: Vec<Option<Envelope>>,
    rng: ChaCha8Rng,
    config: BusConfig,
    now_s: f64,
    counter: u64,
    last_arrival: BTreeMap<(String, String), f64>,
    held: BTreeSet<(String, String)>,
    stash: Vec<(String, String, usize)>,
    /// Every event, in order, with its agent and time.
    pub events: Vec<(f64, String, Event)>,
    /// Messages handed to the bus.
    pub sent: usize,
    /// Messages the bus dropped.
    pub dropped: usize,
    /// (agent, method, time) of every finish the owner reported.
    pub finished: Vec<(String, String, f64)>,
}

/// Fixed-point time key so the heap orders by time deterministically.
fn key(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

impl Bus {
    /// A bus over these agents.
    pub fn new(agents: Vec<Agent>, config: BusConfig) -> Self {
        Bus {
            agents: agents.into_iter().map(|a| (a.name().to_string(), a)).collect(),
            queue: BinaryHeap::new(),
            payloads: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            config,
            now_s: 0.0,
            counter: 0,
            last_arrival: BTreeMap::new(),
            held: BTreeSet::new(),
            stash: Vec::new(),
            events: Vec::new(),
            sent: 0,
            dropped: 0,
            finished: Vec::new(),
        }
    }

    /// Simulated time, seconds.
    pub fn now_s(&self) -> f64 {
        self.now_s
    }

    /// An agent by name.
    pub fn agent(&self, name: &str) -> Option<&Agent> {
        self.agents.get(name)
    }

    /// Starts coordination at agent `name`.
    pub fn start(&mut self, name: &str) {
        let now = self.now_s;
        if let Some(a) = self.agents.get_mut(name) {
            a.start(now);
        }
        self.flush(name);
    }

    /// Makes agent `name` finish method `label` after `after_s` (the owner's action).
    pub fn finish_later(&mut self, name: &str, label: &str, after_s: f64) {
        let t = self.now_s + after_s.max(0.0);
        self.push(t, Item::Finish { agent: name.to_string(), label: label.to_string() });
    }

    /// Tells agent `name` it started `label` now.
    pub fn report_start(&mut self, name: &str, label: &str) {
        let now = self.now_s;
        if let Some(a) = self.agents.get_mut(name) {
            a.method_started(now, label);
        }
        self.flush(name);
    }

    /// Runs `f` on agent `name` now (the owner's call, e.g. a fault), then moves what it
    /// sent onto the bus.
    pub fn with_agent<R>(&mut self, name: &str, f: impl FnOnce(&mut Agent, f64) -> R) -> Option<R> {
        let now = self.now_s;
        let r = self.agents.get_mut(name).map(|a| f(a, now));
        self.flush(name);
        r
    }

    /// Takes agent `name` off the bus, as if its process died: what is sent to it is
    /// lost and it sends nothing more.
    pub fn remove(&mut self, name: &str) -> Option<Agent> {
        self.agents.remove(name)
    }

    /// Agent `name`'s owner stops its running method: its pending finish is cancelled.
    pub fn stop(&mut self, name: &str) {
        self.queue.retain(|Reverse((_, _, item))| !matches!(item, Item::Finish { agent, .. } if agent == name));
    }

    /// Holds back every message from `from` to `to` from now on (those already on the way
    /// too) until [`Bus::release`].
    pub fn hold(&mut self, from: &str, to: &str) {
        self.held.insert((from.to_string(), to.to_string()));
    }

    /// Delivers what was held on the link from `from` to `to`, in order, now.
    pub fn release(&mut self, from: &str, to: &str) {
        let link = (from.to_string(), to.to_string());
        self.held.remove(&link);
        let (ready, kept): (Vec<_>, Vec<_>) = std::mem::take(&mut self.stash).into_iter().partition(|(f, t, _)| *f == link.0 && *t == link.1);
        self.stash = kept;
        let now = self.now_s;
        for (from, to, index) in ready {
            self.push(now, Item::Deliver { to, from, index });
        }
    }

    fn push(&mut self, t: f64, item: Item) {
        self.counter += 1;
        self.queue.push(Reverse((key(t), self.counter, item)));
    }

    /// Moves an agent's outgoing messages onto the bus and its events into the log.
    fn flush(&mut self, name: &str) {
        let Some(agent) = self.agents.get_mut(name) else { return };
        let mut out = Vec::new();
        while let Some(t) = agent.poll_transmit() {
            out.push(t);
        }
        while let Some(e) = agent.poll_event() {
            self.events.push((self.now_s, name.to_string(), e));
        }
        for t in out {
            self.sent += 1;
            if self.rng.random_bool(self.config.loss.clamp(0.0, 1.0)) {
                self.dropped += 1;
                continue;
            }
            let copies = if self.rng.random_bool(self.config.duplicate.clamp(0.0, 1.0)) { 2 } else { 1 };
            for _ in 0..copies {
                let (lo, hi) = self.config.delay_s;
                let d = if hi > lo { self.rng.random_range(lo..hi) } else { lo };
                let mut at = self.now_s + d.max(0.0);
                let link = (name.to_string(), t.to.clone());
                if !self.config.reorder {
                    at = at.max(self.last_arrival.get(&link).copied().unwrap_or(0.0));
                    self.last_arrival.insert(link, at);
                }
                let index = self.payloads.len();
                self.payloads.push(Some(t.envelope.clone()));
                self.push(at, Item::Deliver { to: t.to.clone(), from: name.to_string(), index });
            }
        }
    }

    /// Next time something happens: a delivery, a finish or an agent timeout.
    fn next_time(&self) -> Option<f64> {
        let q = self.queue.peek().map(|Reverse((k, _, _))| *k as f64 / 1e9);
        let t = self.agents.values().filter_map(|a| a.poll_timeout()).reduce(f64::min);
        match (q, t) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Processes everything due at the next time; false when nothing is left or the
    /// next thing is after `until_s`.
    pub fn step(&mut self, until_s: f64) -> bool {
        let Some(t) = self.next_time() else { return false };
        if t > until_s {
            return false;
        }
        self.now_s = self.now_s.max(t);
        let now = self.now_s;
        while let Some(Reverse((k, _, _))) = self.queue.peek() {
            if (*k as f64 / 1e9) > now + 1e-12 {
                break;
            }
            let Some(Reverse((_, _, item))) = self.queue.pop() else { break };
            match item {
                Item::Deliver { to, from, index } => {
                    if self.held.contains(&(from.clone(), to.clone())) {
                        self.stash.push((from, to, index));
                        continue;
                    }
                    if let (Some(env), Some(a)) = (self.payloads[index].take(), self.agents.get_mut(&to)) {
                        a.handle_message(now, &from, env);
                    }
                    self.flush(&to);
                }
                Item::Finish { agent, label } => {
                    let Some(a) = self.agents.get_mut(&agent) else { continue };
                    a.method_finished(now, &label);
                    self.finished.push((agent.clone(), label.clone(), now));
                    self.flush(&agent);
                }
            }
        }
        let due: Vec<String> =
            self.agents.iter().filter(|(_, a)| a.poll_timeout().is_some_and(|x| x <= now + 1e-12)).map(|(n, _)| n.clone()).collect();
        for name in due {
            if let Some(a) = self.agents.get_mut(&name) {
                a.handle_timeout(now);
            }
            self.flush(&name);
        }
        true
    }
}
