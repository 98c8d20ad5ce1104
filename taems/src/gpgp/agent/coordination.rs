//! Stages 1–4: views, non-local evaluation, redundancy and the alternative, commitments.

use super::{Agent, Event, Failure, Promise};
use crate::dtc::{self, Alternative, Estimate};
use crate::gpgp::message::{CommitmentKind, Message, Stage};
use crate::model::{AgentView, NodeId};
use crate::schedule::Plan;
use std::collections::{BTreeMap, HashMap};

impl Agent {
    pub(super) fn enter_init(&mut self, now_s: f64) {
        self.enter(now_s, Stage::Init);
        self.view = AgentView::of(&self.tree, &self.name);
        let mine: Vec<NodeId> = self.tree.methods_in_order().into_iter().filter(|&m| self.can_do(m)).collect();
        for m in mine {
            let e = self.evaluator.evaluate(&self.tree, m);
            self.own.insert(m, e);
        }
        let entries = self.view.entries.clone();
        self.broadcast(now_s, Message::TaskView { entries });
        if let Some(reason) = self.pending_replan.take() {
            let epoch = self.epoch + 1;
            self.begin_epoch(now_s, epoch, reason);
        }
        // With three agents or more a peer may have replanned before our goal came.
        self.weigh_early_announcements(now_s);
    }

    pub(super) fn can_do(&self, m: NodeId) -> bool {
        self.tree.agents_of(m).iter().any(|a| *a == self.name)
    }

    pub(super) fn answer_requests(&mut self, now_s: f64, from: &str, labels: &[String]) {
        for label in labels {
            let estimate = self.tree.find(label).and_then(|id| self.own.get(&id).copied().flatten());
            self.transport.send(now_s, from, Message::NonLocalReply { label: label.clone(), estimate });
        }
    }

    /// Moves through the stages as far as the information allows.
    pub(super) fn advance(&mut self, now_s: f64) {
        loop {
            let before = (self.stage, self.round);
            match self.stage {
                Stage::Init if self.peers.iter().all(|p| self.views_from.contains(p)) => self.enter_evaluate(now_s),
                Stage::Evaluate => {
                    let replied = self.requested.iter().all(|id| self.nonlocal.contains_key(id));
                    let mine_sent = self.barriers.get(&(Stage::Evaluate, 0)).is_some_and(|b| b.contains_key(&self.name));
                    if replied && !mine_sent {
                        self.broadcast(now_s, Message::Barrier { stage: Stage::Evaluate, round: 0, changed: false });
                        let me = self.name.clone();
                        self.barriers.entry((Stage::Evaluate, 0)).or_default().insert(me, false);
                    }
                    if replied && self.barrier_complete(Stage::Evaluate, 0).is_some() {
                        self.enter_resolve(now_s);
                    }
                }
                Stage::Resolve => {
                    if self.name == self.referee && self.award.is_none() && self.all_bids_in() {
                        self.referee_decides(now_s);
                    }
                    if self.award.is_some() {
                        self.adopt_award(now_s);
                    }
                }
                Stage::Commit => {
                    if let Some(changed) = self.barrier_complete(Stage::Commit, self.round) {
                        let mine = self.barriers[&(Stage::Commit, self.round)].get(&self.name).copied().unwrap_or(false);
                        if changed || mine {
                            if self.round + 1 >= self.config.max_rounds {
                                self.fail(now_s, Failure::NoConsistentSchedule);
                            } else {
                                self.round += 1;
                                self.commit_round(now_s);
                            }
                        } else {
                            self.finalise(now_s);
                        }
                    }
                }
                Stage::Execute => {
                    if self.own_done && self.peers.iter().all(|p| self.done_peers.contains(p)) {
                        self.enter(now_s, Stage::Done);
                        self.events.push_back(Event::Completed);
                    }
                }
                _ => {}
            }
            if (self.stage, self.round) == before {
                return;
            }
        }
    }

    pub(super) fn enter_evaluate(&mut self, now_s: f64) {
        self.enter(now_s, Stage::Evaluate);
        // The referee decides the alternative, so it asks about every method.
        let wanted: Vec<NodeId> = if self.name == self.referee {
            self.tree.methods_in_order().into_iter().filter(|&m| !self.can_do(m)).collect()
        } else {
            self.view.non_local_methods(&self.tree, &self.name)
        };
        let mut per_owner: BTreeMap<String, Vec<String>> = BTreeMap::new();
        for m in wanted {
            let agents = self.tree.agents_of(m);
            // Redundant methods are settled by bids to the referee instead.
            if agents.len() != 1 {
                continue;
            }
            // Nothing new to learn about what is done or excluded, or from whom is lost.
            if self.finished.contains_key(&m) || self.excluded.contains(self.tree.label(m)) || !self.peers.contains(&agents[0]) {
                continue;
            }
            self.requested.insert(m);
            per_owner.entry(agents[0].clone()).or_default().push(self.tree.label(m).to_string());
        }
        for (owner, labels) in per_owner {
            self.transport.send(now_s, &owner, Message::NonLocalRequest { labels });
        }
    }

    fn redundant_methods(&self) -> Vec<NodeId> {
        self.tree.methods_in_order().into_iter().filter(|&m| self.tree.agents_of(m).len() > 1).collect()
    }

    fn enter_resolve(&mut self, now_s: f64) {
        self.enter(now_s, Stage::Resolve);
        for m in self.redundant_methods() {
            if !self.can_do(m) {
                continue;
            }
            let estimate = self.own.get(&m).copied().flatten();
            let label = self.tree.label(m).to_string();
            if self.name == self.referee {
                let me = self.name.clone();
                self.bids.entry(m).or_default().insert(me, estimate);
            } else {
                let referee = self.referee.clone();
                self.transport.send(now_s, &referee, Message::Bid { label, estimate });
            }
        }
    }

    fn all_bids_in(&self) -> bool {
        self.redundant_methods().into_iter().all(|m| {
            let got = self.bids.get(&m);
            self.tree.agents_of(m).iter().filter(|a| !self.lost.contains(*a)).all(|a| got.is_some_and(|g| g.contains_key(a)))
        })
    }

    /// Rates each candidate of a redundant method with the criteria (over the candidate
    /// set) and keeps the best; ties go to the name that sorts first.
    fn pick_winner(&self, m: NodeId) -> (String, Option<Estimate>) {
        let bids = self.bids.get(&m).cloned().unwrap_or_default();
        let able: Vec<(&String, Estimate)> = bids.iter().filter_map(|(a, e)| e.map(|e| (a, e))).filter(|(_, e)| e.quality > 0.0).collect();
        if able.is_empty() {
            // No agent can do it: the first that owns it (validation gives every method one) keeps it.
            return (self.tree.agents_of(m).first().cloned().unwrap_or_default(), None);
        }
        let range = |f: fn(&Estimate) -> f64| {
            let v = able.iter().map(|(_, e)| f(e));
            (v.clone().fold(f64::INFINITY, f64::min), v.fold(f64::NEG_INFINITY, f64::max))
        };
        let ranges = dtc::Ranges { quality: range(|e| e.quality), cost: range(|e| e.cost), duration: range(|e| e.duration_s) };
        let mut best: Option<(f64, &String, Estimate)> = None;
        for (a, e) in &able {
            let r = self.criteria.rate(e.quality, e.cost, e.duration_s, &ranges, (1.0, 1.0, 1.0));
            if best.is_none_or(|(b, _, _)| r > b + 1e-12) {
                best = Some((r, a, *e));
            }
        }
        let (_, a, e) = best.expect("able is not empty");
        (a.clone(), Some(e))
    }

    fn referee_decides(&mut self, now_s: f64) {
        let mut stats = self.stats();
        let mut assignments = Vec::new();
        for m in self.redundant_methods() {
            // A finished redundant method stays with whoever did it.
            if let Some(by) = self.done_by.get(&m).filter(|_| self.finished.contains_key(&m)) {
                stats.assign(m, by);
                assignments.push((self.tree.label(m).to_string(), by.clone()));
                continue;
            }
            let (winner, estimate) = self.pick_winner(m);
            stats.set_estimate(m, estimate);
            stats.assign(m, &winner);
            assignments.push((self.tree.label(m).to_string(), winner));
        }
        self.settle(&mut stats);
        match dtc::best_alternative(&self.tree, &stats, &self.criteria) {
            Ok(alt) => {
                let alternative = dtc::choice_labels(&self.tree, &alt);
                let award = Message::Award { alternative: alternative.clone(), assignments: assignments.clone() };
                self.broadcast(now_s, award);
                self.award = Some((alternative, assignments));
            }
            Err(e) => {
                let why = self.no_alternative(&e.to_string());
                self.fail(now_s, Failure::NoAlternative(why));
            }
        }
    }

    fn adopt_award(&mut self, now_s: f64) {
        let Some((alternative, assignments)) = self.award.clone() else { return };
        let mut stats = self.stats();
        for (label, winner) in &assignments {
            if let Some(m) = self.tree.find(label) {
                stats.assign(m, winner);
                if *winner != self.name {
                    let e = self.bids.get(&m).and_then(|b| b.get(winner)).copied().flatten();
                    if e.is_some() {
                        stats.set_estimate(m, e);
                    }
                }
            }
        }
        self.settle(&mut stats);
        let methods = dtc::methods_of_choices(&self.tree, &alternative);
        let plan = match Plan::new(&self.tree, &stats, &methods) {
            // After a replan what is done stays done and nothing else starts before now.
            Ok(p) if self.epoch > 0 => p.resume(&self.done_times(), self.epoch_start_s),
            Ok(p) => p,
            Err(e) => {
                let why = self.no_alternative(&e.to_string());
                return self.fail(now_s, Failure::NoAlternative(why));
            }
        };
        let q = dtc::evaluate_methods(&self.tree, &stats, &methods);
        self.alternative = Some(Alternative {
            methods: methods.clone(),
            choices: Vec::new(),
            quality: q.quality,
            cost: q.cost,
            duration_s: q.duration_s,
            rating: 0.0,
        });
        self.choices = alternative;
        let initial = plan.agent_times(&self.name, &HashMap::new());
        let entries = plan.entries(&self.name, &initial);
        self.plan = Some(plan);
        self.events.push_back(Event::InitialSchedule(entries));
        self.enter(now_s, Stage::Commit);
        self.round = 0;
        self.commit_round(now_s);
    }

    /// One round: lay out with the commitments received so far, offer ours, barrier.
    pub(super) fn commit_round(&mut self, now_s: f64) {
        let Some(plan) = self.plan.as_ref() else { return };
        let commitments = self.commitment_starts();
        let times = plan.agent_times(&self.name, &commitments);
        let offers: Vec<(NodeId, NodeId, String, f64)> = plan
            .offers(&self.name, &times)
            .into_iter()
            .map(|(p, t)| (p.from, p.to, plan.agent[&p.to].clone(), t))
            .collect();
        self.times = times;
        let mut changed = false;
        for (from, to, owner, t) in offers {
            let prev = self.sent_offers.get(&(from, to)).copied();
            if prev.is_none_or(|p| (p - t).abs() > 1e-9) {
                changed = true;
                self.sent_offers.insert((from, to), t);
                self.outbound.insert((from, to), Promise { time_s: t, met_s: None, reported_missed: false });
                let m = Message::Commitment {
                    kind: CommitmentKind::Offer,
                    from: self.tree.label(from).to_string(),
                    to: self.tree.label(to).to_string(),
                    round: self.round,
                    time_s: t,
                };
                self.transport.send(now_s, &owner, m);
            }
        }
        let round = self.round;
        self.broadcast(now_s, Message::Barrier { stage: Stage::Commit, round, changed });
        let me = self.name.clone();
        self.barriers.entry((Stage::Commit, round)).or_default().insert(me, changed);
    }

    /// Earliest start of each of our methods implied by commitments to us.
    pub(super) fn commitment_starts(&self) -> HashMap<NodeId, f64> {
        let mut out: HashMap<NodeId, f64> = HashMap::new();
        for (&(_, to), p) in &self.inbound {
            let t = p.met_s.unwrap_or(p.time_s);
            let e = out.entry(to).or_insert(t);
            *e = e.max(t);
        }
        out
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn on_commitment(&mut self, now_s: f64, peer: &str, kind: CommitmentKind, src: &str, dst: &str, round: u32, time_s: f64) {
        let (Some(from), Some(to)) = (self.tree.find(src), self.tree.find(dst)) else { return };
        match kind {
            CommitmentKind::Offer => {
                let p = self.inbound.entry((from, to)).or_insert(Promise { time_s, met_s: None, reported_missed: false });
                p.time_s = time_s;
                let m = Message::Commitment { kind: CommitmentKind::Accept, from: src.to_string(), to: dst.to_string(), round, time_s };
                self.transport.send(now_s, peer, m);
            }
            CommitmentKind::Accept => {}
            CommitmentKind::Met => self.on_met(now_s, from, to, time_s),
            CommitmentKind::Missed => self.on_missed(now_s, from, to, time_s),
        }
    }

    fn finalise(&mut self, now_s: f64) {
        let Some(plan) = self.plan.as_ref() else { return };
        let entries = plan.entries(&self.name, &self.times);
        let alternative = self.choices.clone();
        let epoch = self.epoch;
        self.events.push_back(Event::FinalSchedule { entries: entries.clone(), alternative, epoch });
        self.broadcast(now_s, Message::Schedule { is_final: true, entries });
        self.enter(now_s, Stage::Execute);
        if self.plan.as_ref().is_some_and(|p| p.methods_of(&self.name).iter().all(|m| self.finished.contains_key(m))) {
            self.own_part_done(now_s);
        }
        self.try_start(now_s);
    }
}
