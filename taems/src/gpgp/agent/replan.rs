//! Replanning: a failed method, methods that became impossible, a lost peer or changed
//! costs start a new epoch in which the team runs Evaluate, Resolve, Commit and Execute
//! again on what is left of the tree.
//!
//! Every agent holds an epoch `E` and what it knows, `K`: the excluded labels, the lost
//! peers and the methods those finished (a peer that dies right after a method may have
//! told only some of the others), and announces each (E, K) it enters with
//! `Message::Replan`. On a peer's announcement (e, J) the agent takes the peers J names
//! out of its team (the methods only lost peers could do: excluded) and adds J's
//! exclusions and finished methods, which gives what it now knows, K' ⊇ K ∪ J. Then:
//! - `e > E` and K' = J: adopt (e, J): the peer is ahead and knows all we know;
//! - `e ≤ E` and K' = K: nothing: we are ahead, and our announcement brings it along;
//! - otherwise each side knows something the other does not: go to (max(E, e) + 1, K').
//!
//! This converges: what an agent knows only grows and is bounded by the tree, and every
//! change is announced, so after the last fault every agent ends up with the same unions;
//! from then on only the first rule applies, which brings everyone to the highest epoch
//! announced with them. A peer's stage messages count only while the (epoch, knowledge)
//! it last announced equal ours, so two agents never mix the data of different plans.
//! With two agents an announcement never names a lost peer (an agent that lost its only
//! peer has nobody to tell), so the rules are the ones on exclusions alone.
//!
//! An agent that has not started yet keeps the announcements it hears and weighs them
//! when the goal arrives (with three agents or more, a peer may replan before another has
//! the goal). Once `Completed`, an agent ignores replans: everything is done. A replan
//! started by a peer racing that last Done barrier therefore ends in a stage timeout.

use super::{Agent, Event};
use crate::dtc::{Estimate, Stats};
use crate::gpgp::message::{Finished, Message, Stage};
use crate::model::NodeId;
use crate::schedule::Timed;
use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet, HashMap};

impl Agent {
    /// A method of ours failed or can no longer be done: it is excluded and the team
    /// replans.
    pub fn method_failed(&mut self, now_s: f64, label: &str, reason: &str) {
        self.exclude(now_s, &[label.to_string()], &format!("`{label}` failed: {reason}"));
    }

    /// These methods (ours or anyone's) can no longer be done, e.g. every drive method of
    /// a UGV whose drive failed: excluded, and the team replans. Methods already finished
    /// stay done and unknown labels are skipped; when nothing new is excluded, nothing
    /// happens.
    pub fn exclude(&mut self, now_s: f64, labels: &[String], reason: &str) {
        if self.stage >= Stage::Done {
            return;
        }
        let mut new = false;
        for label in labels {
            let Some(id) = self.tree.find(label).filter(|&id| self.tree.method(id).is_some()) else {
                tracing::warn!(agent = %self.name, %label, "cannot exclude: not a method of the mission");
                continue;
            };
            if !self.finished.contains_key(&id) {
                new |= self.excluded.insert(label.clone());
            }
        }
        if new {
            self.new_epoch(now_s, reason);
        }
    }

    /// A peer is gone (silent, lost, its process died): every method only it can do is
    /// excluded, it is no longer waited for (barriers, done, referee), and the survivors
    /// replan; the `Replan` names it, so the peers that did not notice learn it too. It
    /// stays out of this mission: whatever it sends later is ignored.
    pub fn peer_lost(&mut self, now_s: f64, peer: &str, reason: &str) {
        if self.stage >= Stage::Done || !self.peers.iter().any(|p| p == peer) {
            return;
        }
        self.drop_peer(peer);
        tracing::warn!(agent = %self.name, %peer, %reason, "peer lost; replanning without it");
        self.new_epoch(now_s, &format!("peer `{peer}` lost: {reason}"));
    }

    /// Takes `peer` out of the team (no new epoch): not talked to, heard or waited for any
    /// more; the methods only lost peers could do are excluded. False if it was not a peer.
    fn drop_peer(&mut self, peer: &str) -> bool {
        if !self.peers.iter().any(|p| p == peer) {
            return false;
        }
        self.peers.retain(|p| p != peer);
        self.lost.insert(peer.to_string());
        self.transport.forget(peer);
        self.peer_epoch.remove(peer);
        self.done_peers.remove(peer);
        self.referee = self.peers.iter().chain(std::iter::once(&self.name)).min().cloned().unwrap_or_else(|| self.name.clone());
        for m in self.tree.methods_in_order() {
            let orphan = self.tree.agents_of(m).iter().all(|a| self.lost.contains(a));
            if orphan && !self.finished.contains_key(&m) {
                self.excluded.insert(self.tree.label(m).to_string());
            }
        }
        true
    }

    /// Costs changed (e.g. a battery drains faster, a path got longer): replan with fresh
    /// estimates and no new exclusion.
    pub fn replan(&mut self, now_s: f64, reason: &str) {
        if self.stage >= Stage::Done {
            return;
        }
        self.new_epoch(now_s, reason);
    }

    /// The current replanning epoch (0 = the first plan).
    pub fn epoch(&self) -> u32 {
        self.epoch
    }

    /// Labels excluded so far.
    pub fn excluded(&self) -> &BTreeSet<String> {
        &self.excluded
    }

    /// Peers out of the team for the rest of the mission (seen lost here or by a peer).
    pub fn lost(&self) -> &BTreeSet<String> {
        &self.lost
    }

    /// The agent that decides redundant methods and the alternative: the name that sorts
    /// first among this agent and the peers still in the team.
    pub fn referee(&self) -> &str {
        &self.referee
    }

    fn new_epoch(&mut self, now_s: f64, reason: &str) {
        if self.stage == Stage::Idle {
            // Peers would not know of it yet: replan as soon as coordination starts.
            self.pending_replan = Some(reason.to_string());
            return;
        }
        let epoch = self.epoch + 1;
        self.begin_epoch(now_s, epoch, reason.to_string());
        self.advance(now_s);
    }

    /// A peer announced its epoch and what it knows; see the module documentation for the
    /// rule.
    pub(super) fn on_replan(&mut self, now_s: f64, from: &str, theirs: Announcement) {
        self.peer_epoch.insert(from.to_string(), theirs.clone());
        if self.stage == Stage::Idle || self.stage >= Stage::Done {
            // Weighed when the goal arrives (see `enter_init`); after the end, moot.
            return;
        }
        self.weigh(now_s, from, theirs);
    }

    /// Applies the epoch rule to a peer's announcement.
    fn weigh(&mut self, now_s: f64, from: &str, theirs: Announcement) {
        if theirs.lost.contains(&self.name) {
            // Nobody tells a peer it is lost (it is forgotten first), so this is a team that
            // no longer waits for us: going on alone would duplicate its work.
            let reason = format!("the team counts `{}` as lost", self.name);
            return self.fail(now_s, super::Failure::Aborted { by: from.to_string(), reason });
        }
        let before = self.knowledge().into_owned();
        for peer in &theirs.lost {
            if self.drop_peer(peer) {
                tracing::warn!(agent = %self.name, %peer, %from, "peer lost, as a peer says; replanning without it");
            }
        }
        self.excluded.extend(theirs.excluded.iter().cloned());
        for (label, (by, time_s)) in &theirs.finished {
            let Some(id) = self.tree.find(label).filter(|&id| self.tree.method(id).is_some()) else { continue };
            if self.lost.contains(by) && !self.finished.contains_key(&id) {
                self.finished.insert(id, *time_s);
                self.done_by.insert(id, by.clone());
            }
        }
        let now = self.knowledge();
        let why = format!("{from}: {}", theirs.reason);
        let ahead = theirs.epoch > self.epoch;
        let they_know_all = now == theirs.knowledge();
        let nothing_new = now == before;
        if ahead && they_know_all {
            self.begin_epoch(now_s, theirs.epoch, why);
        } else if ahead || !nothing_new {
            let next = self.epoch.max(theirs.epoch) + 1;
            self.begin_epoch(now_s, next, why);
        }
    }

    /// The announcements heard before the goal, weighed now that coordination started.
    pub(super) fn weigh_early_announcements(&mut self, now_s: f64) {
        let heard: Vec<(String, Announcement)> = self.peer_epoch.iter().map(|(p, a)| (p.clone(), a.clone())).collect();
        for (peer, announcement) in heard {
            if self.stage == Stage::Failed {
                return;
            }
            if self.peers.contains(&peer) {
                self.weigh(now_s, &peer, announcement);
            }
        }
    }

    /// Whether `from` last announced the epoch and knowledge we are in (a peer that never
    /// announced one is in the first plan).
    pub(super) fn in_our_epoch(&self, from: &str) -> bool {
        match self.peer_epoch.get(from) {
            Some(a) => a.epoch == self.epoch && a.knowledge() == self.knowledge(),
            None => self.epoch == 0 && self.excluded.is_empty() && self.lost.is_empty(),
        }
    }

    /// What this agent's epoch stands on: exclusions, lost peers, methods they finished.
    fn knowledge(&self) -> Knowledge<'_> {
        let finished = self
            .finished
            .keys()
            .filter(|id| self.done_by.get(id).is_some_and(|by| self.lost.contains(by)))
            .map(|&id| self.tree.label(id).to_string())
            .collect();
        Knowledge { excluded: Cow::Borrowed(&self.excluded), lost: Cow::Borrowed(&self.lost), finished }
    }

    /// The methods lost peers finished, for a `Replan`, by label.
    fn finished_by_lost(&self) -> Vec<Finished> {
        let mut v: Vec<Finished> = self
            .finished
            .iter()
            .filter_map(|(id, &time_s)| {
                let by = self.done_by.get(id).filter(|by| self.lost.contains(*by))?;
                Some(Finished { label: self.tree.label(*id).to_string(), agent: by.clone(), time_s })
            })
            .collect();
        v.sort_by(|a, b| a.label.cmp(&b.label));
        v
    }

    /// Messages that belong to one epoch's stages; the rest count whenever they come.
    pub(super) fn is_stage_message(m: &Message) -> bool {
        !matches!(
            m,
            Message::Goal { .. } | Message::TaskView { .. } | Message::Progress { .. } | Message::Abort { .. } | Message::Replan { .. } | Message::Ack { .. }
        )
    }

    /// Forgets the current plan and starts the stages again in `epoch`.
    pub(super) fn begin_epoch(&mut self, now_s: f64, epoch: u32, reason: String) {
        tracing::info!(agent = %self.name, epoch, %reason, excluded = self.excluded.len(), "replanning");
        self.epoch = epoch;
        self.epoch_start_s = now_s;
        self.requested.clear();
        // Answers about finished methods stay true: they are not asked again.
        self.nonlocal.retain(|m, _| self.finished.contains_key(m));
        self.barriers.clear();
        self.bids.clear();
        self.award = None;
        self.plan = None;
        self.alternative = None;
        self.choices.clear();
        self.round = 0;
        self.sent_offers.clear();
        self.inbound.clear();
        self.outbound.clear();
        self.times.clear();
        // The owner stops what runs; the new plan starts it again if it still wants it.
        self.started.retain(|m, _| self.finished.contains_key(m));
        self.announced = None;
        self.done_peers.clear();
        self.own_done = false;
        let excluded: Vec<String> = self.excluded.iter().cloned().collect();
        let lost: Vec<String> = self.lost.iter().cloned().collect();
        let finished = self.finished_by_lost();
        self.events.push_back(Event::Replanning { epoch, reason: reason.clone(), excluded: excluded.clone() });
        self.broadcast(now_s, Message::Replan { epoch, excluded, reason, lost, finished });
        self.evaluator.begin_epoch(epoch, &self.excluded);
        let mine: Vec<NodeId> = self.tree.methods_in_order().into_iter().filter(|&m| self.can_do(m)).collect();
        for m in mine {
            if self.finished.contains_key(&m) {
                continue;
            }
            let e = if self.excluded.contains(self.tree.label(m)) { None } else { self.evaluator.evaluate(&self.tree, m) };
            self.own.insert(m, e);
        }
        if self.peers.iter().all(|p| self.views_from.contains(p)) {
            self.enter_evaluate(now_s);
        } else if self.stage != Stage::Init {
            self.enter(now_s, Stage::Init);
        }
    }

    /// Epoch rules on top of the estimates: excluded methods cannot be done; finished
    /// ones are done (their quality, no cost, no time) by whoever did them.
    pub(super) fn settle(&self, stats: &mut Stats) {
        for label in &self.excluded {
            if let Some(id) = self.tree.find(label).filter(|id| !self.finished.contains_key(id)) {
                stats.set_estimate(id, None);
            }
        }
        for &id in self.finished.keys() {
            let Some(quality) = stats.get(id).map(|s| s.quality.expected()) else { continue };
            stats.set_estimate(id, Some(Estimate { quality, cost: 0.0, duration_s: 0.0 }));
            if let Some(by) = self.done_by.get(&id) {
                stats.assign(id, by);
            }
        }
    }

    /// Real times of every finished method (a peer's start is not known: its end).
    pub(super) fn done_times(&self) -> HashMap<NodeId, Timed> {
        self.finished
            .iter()
            .map(|(&m, &end_s)| {
                let start_s = self.started.get(&m).copied().unwrap_or(end_s).min(end_s);
                (m, Timed { method: m, start_s, end_s })
            })
            .collect()
    }

    /// Why no alternative is left, with what replanning took away.
    pub(super) fn no_alternative(&self, why: &str) -> String {
        if self.epoch == 0 && self.excluded.is_empty() {
            return why.to_string();
        }
        let lost: Vec<&str> = self.lost.iter().map(String::as_str).collect();
        let excluded: Vec<&str> = self.excluded.iter().map(String::as_str).collect();
        let lost = if lost.is_empty() { String::new() } else { format!(" without {}", lost.join(", ")) };
        format!("{why} after replanning (epoch {}{lost}; excluded: {})", self.epoch, excluded.join(", "))
    }
}

/// What a peer last said about its epoch: the epoch, what it excludes, whom it lost, what
/// those finished (label → (agent, time)), why.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Announcement {
    pub(crate) epoch: u32,
    pub(crate) excluded: BTreeSet<String>,
    pub(crate) lost: BTreeSet<String>,
    pub(crate) finished: BTreeMap<String, (String, f64)>,
    pub(crate) reason: String,
}

impl Announcement {
    pub(crate) fn new(epoch: u32, excluded: &[String], lost: &[String], finished: &[Finished], reason: &str) -> Self {
        Announcement {
            epoch,
            excluded: excluded.iter().cloned().collect(),
            lost: lost.iter().cloned().collect(),
            finished: finished.iter().map(|f| (f.label.clone(), (f.agent.clone(), f.time_s))).collect(),
            reason: reason.to_string(),
        }
    }

    fn knowledge(&self) -> Knowledge<'_> {
        Knowledge { excluded: Cow::Borrowed(&self.excluded), lost: Cow::Borrowed(&self.lost), finished: self.finished.keys().cloned().collect() }
    }
}

/// What an epoch stands on, compared between agents.
#[derive(Debug, Clone, PartialEq)]
struct Knowledge<'a> {
    excluded: Cow<'a, BTreeSet<String>>,
    lost: Cow<'a, BTreeSet<String>>,
    finished: BTreeSet<String>,
}

impl Knowledge<'_> {
    fn into_owned(self) -> Knowledge<'static> {
        Knowledge { excluded: Cow::Owned(self.excluded.into_owned()), lost: Cow::Owned(self.lost.into_owned()), finished: self.finished }
    }
}
