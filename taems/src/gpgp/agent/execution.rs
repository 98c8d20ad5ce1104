//! Stage 5: execution monitoring. The owner reports starts and finishes; the agent says
//! which method to start next, keeps commitments' met/missed state and reschedules.

use super::{Agent, Event, Promise};
use crate::gpgp::message::{CommitmentKind, Message, Stage};
use crate::model::NodeId;
use crate::schedule::{ScheduleEntry, Timed, SLACK};

impl Agent {
    /// The owner started `label` at `now_s`.
    pub fn method_started(&mut self, now_s: f64, label: &str) {
        let Some(m) = self.tree.find(label) else { return };
        if self.stage != Stage::Execute || self.started.contains_key(&m) {
            return;
        }
        self.started.insert(m, now_s);
        self.broadcast(now_s, Message::Progress { label: label.to_string(), finished: false, time_s: now_s });
        self.check_commitments(now_s);
    }

    /// The owner finished `label` at `now_s`. Only a method of ours in the current plan
    /// that was announced or started counts: a method stopped by a replan may still
    /// report its end, and it must not pass for done.
    pub fn method_finished(&mut self, now_s: f64, label: &str) {
        let Some(m) = self.tree.find(label) else { return };
        if self.stage != Stage::Execute || self.finished.contains_key(&m) {
            return;
        }
        let ours = self.plan.as_ref().is_some_and(|p| p.agent.get(&m).is_some_and(|a| *a == self.name));
        if !ours || (self.announced != Some(m) && !self.started.contains_key(&m)) {
            tracing::debug!(agent = %self.name, %label, "ignored the finish of a method not running in this plan");
            return;
        }
        self.started.entry(m).or_insert(now_s);
        self.finished.insert(m, now_s);
        self.done_by.insert(m, self.name.clone());
        if self.announced == Some(m) {
            self.announced = None;
        }
        self.broadcast(now_s, Message::Progress { label: label.to_string(), finished: true, time_s: now_s });
        let outgoing: Vec<(NodeId, NodeId, f64, String)> = self
            .plan
            .as_ref()
            .map(|plan| {
                plan.precedences
                    .iter()
                    .filter(|p| p.from == m && plan.agent[&p.to] != self.name)
                    .map(|p| (p.from, p.to, p.lag_s, plan.agent[&p.to].clone()))
                    .collect()
            })
            .unwrap_or_default();
        for (from, to, lag, owner) in outgoing {
            let t = now_s + lag;
            if let Some(p) = self.outbound.get_mut(&(from, to)) {
                p.met_s = Some(t);
            }
            let msg = Message::Commitment {
                kind: CommitmentKind::Met,
                from: self.tree.label(from).to_string(),
                to: self.tree.label(to).to_string(),
                round: 0,
                time_s: t,
            };
            self.transport.send(now_s, &owner, msg);
        }
        let all_done = self.plan.as_ref().is_some_and(|p| p.methods_of(&self.name).iter().all(|m| self.finished.contains_key(m)));
        if all_done {
            self.own_part_done(now_s);
        }
        self.try_start(now_s);
        self.advance(now_s);
    }

    pub(super) fn own_part_done(&mut self, now_s: f64) {
        if self.own_done {
            return;
        }
        self.own_done = true;
        self.events.push_back(Event::OwnPartDone);
        self.broadcast(now_s, Message::Barrier { stage: Stage::Done, round: 0, changed: false });
        self.advance(now_s);
    }

    pub(super) fn on_met(&mut self, now_s: f64, from: NodeId, to: NodeId, time_s: f64) {
        let tol = self.config.tolerance_s;
        let p = self.inbound.entry((from, to)).or_insert(Promise { time_s, met_s: None, reported_missed: false });
        if p.met_s.is_some() {
            return;
        }
        let early = time_s < p.time_s - tol;
        let late = time_s > p.time_s + tol;
        p.met_s = Some(time_s);
        if self.stage == Stage::Execute {
            if early || late {
                self.reschedule(now_s);
            }
            self.try_start(now_s);
        }
    }

    pub(super) fn on_missed(&mut self, now_s: f64, from: NodeId, to: NodeId, time_s: f64) {
        let p = self.inbound.entry((from, to)).or_insert(Promise { time_s, met_s: None, reported_missed: false });
        if p.met_s.is_some() {
            return;
        }
        let promised_s = p.time_s;
        p.time_s = time_s;
        p.reported_missed = true;
        self.events.push_back(Event::CommitmentMissed {
            from: self.tree.label(from).to_string(),
            to: self.tree.label(to).to_string(),
            promised_s,
        });
        if self.stage == Stage::Execute {
            self.reschedule(now_s);
        }
    }

    /// Inbound promises overdue beyond the tolerance count as missed; outbound promises
    /// our running method can no longer keep are reported to the target's agent.
    pub(super) fn check_commitments(&mut self, now_s: f64) {
        if self.stage != Stage::Execute {
            return;
        }
        let tol = self.config.tolerance_s;
        let mut resched = false;
        let overdue: Vec<(NodeId, NodeId, f64)> = self
            .inbound
            .iter()
            .filter(|(_, p)| p.met_s.is_none() && !p.reported_missed && now_s > p.time_s + tol)
            .map(|(&(f, t), p)| (f, t, p.time_s))
            .collect();
        for (f, t, promised_s) in overdue {
            if let Some(p) = self.inbound.get_mut(&(f, t)) {
                p.reported_missed = true;
                p.time_s = now_s;
            }
            self.events.push_back(Event::CommitmentMissed { from: self.tree.label(f).to_string(), to: self.tree.label(t).to_string(), promised_s });
            resched = true;
        }
        let projected = self.projected_ends(now_s);
        let Some(plan) = self.plan.as_ref() else { return };
        let mut notices = Vec::new();
        for (&(f, t), p) in self.outbound.iter_mut() {
            if p.met_s.is_some() {
                continue;
            }
            let Some(&end) = projected.get(&f) else { continue };
            let lag = plan.precedences.iter().find(|x| x.from == f && x.to == t).map_or(0.0, |x| x.lag_s);
            let expected = end + lag;
            if expected > p.time_s + tol {
                p.time_s = expected;
                notices.push((f, t, expected, plan.agent[&t].clone()));
            }
        }
        for (f, t, expected, owner) in notices {
            let msg = Message::Commitment {
                kind: CommitmentKind::Missed,
                from: self.tree.label(f).to_string(),
                to: self.tree.label(t).to_string(),
                round: 0,
                time_s: expected,
            };
            self.transport.send(now_s, &owner, msg);
            resched = true;
        }
        if resched {
            self.reschedule(now_s);
        }
    }

    /// Expected end of each of our unfinished methods from now on.
    fn projected_ends(&self, now_s: f64) -> std::collections::HashMap<NodeId, f64> {
        self.execution_times(now_s).into_iter().filter(|t| !self.finished.contains_key(&t.method)).map(|t| (t.method, t.end_s)).collect()
    }

    /// Our methods laid out from the actual past: finished ones at their times, the
    /// running one from its start, the rest as early as gates and `now_s` allow.
    fn execution_times(&self, now_s: f64) -> Vec<Timed> {
        let Some(plan) = self.plan.as_ref() else { return Vec::new() };
        let gates = self.commitment_starts();
        let mut free = 0.0f64;
        let mut out: Vec<Timed> = Vec::new();
        for m in plan.methods_of(&self.name) {
            let dur = plan.duration_s[&m];
            let t = if let (Some(&s), Some(&e)) = (self.started.get(&m), self.finished.get(&m)) {
                Timed { method: m, start_s: s, end_s: e }
            } else if let Some(&s) = self.started.get(&m) {
                Timed { method: m, start_s: s, end_s: (s + dur).max(now_s) }
            } else {
                let mut s = free.max(now_s).max(plan.earliest_start_s[&m]);
                if let Some(&g) = gates.get(&m) {
                    s = s.max(g);
                }
                for p in plan.precedences.iter().filter(|p| p.to == m && plan.agent[&p.from] == self.name) {
                    if let Some(e) = out.iter().find(|t| t.method == p.from) {
                        s = s.max(e.end_s + p.lag_s);
                    }
                }
                Timed { method: m, start_s: s, end_s: s + dur }
            };
            free = t.end_s;
            out.push(t);
        }
        out
    }

    fn reschedule(&mut self, now_s: f64) {
        let times = self.execution_times(now_s);
        let Some(plan) = self.plan.as_ref() else { return };
        let entries: Vec<ScheduleEntry> = plan.entries(&self.name, &times);
        self.times = times;
        self.events.push_back(Event::Rescheduled(entries));
    }

    /// Announces the next method when its predecessors finished, its enablers'
    /// commitments are met and its earliest start has come.
    pub(super) fn try_start(&mut self, now_s: f64) {
        if self.stage != Stage::Execute || self.announced.is_some() {
            return;
        }
        let Some((m, gate)) = self.next_gate() else { return };
        if gate > now_s + 1e-9 {
            return;
        }
        let Some(plan) = self.plan.as_ref() else { return };
        let planned = self.times.iter().find(|t| t.method == m).copied();
        let name = self.tree.node(m).name.clone();
        let label = self.tree.label(m).to_string();
        let (ps, pe) = planned.map_or((now_s, now_s + plan.duration_s[&m]), |t| (t.start_s, t.end_s));
        self.announced = Some(m);
        if label != SLACK {
            self.events.push_back(Event::StartMethod { label, name, planned_start_s: ps, planned_end_s: pe });
        }
    }

    /// Our next unfinished method and the time it may start, if every gate is known.
    fn next_gate(&self) -> Option<(NodeId, f64)> {
        let plan = self.plan.as_ref()?;
        let m = plan.methods_of(&self.name).into_iter().find(|m| !self.finished.contains_key(m))?;
        if self.started.contains_key(&m) {
            return None;
        }
        let mut gate = plan.earliest_start_s[&m];
        for p in plan.precedences.iter().filter(|p| p.to == m) {
            if plan.agent[&p.from] == self.name {
                gate = gate.max(self.finished.get(&p.from)? + p.lag_s);
            } else {
                gate = gate.max(self.inbound.get(&(p.from, p.to))?.met_s?);
            }
        }
        Some((m, gate))
    }

    /// Next time execution needs a look: a start gate or a promise's tolerance.
    pub(super) fn execution_deadline(&self) -> Option<f64> {
        let tol = self.config.tolerance_s;
        let mut t: Option<f64> = None;
        let mut merge = |v: f64| t = Some(t.map_or(v, |x: f64| x.min(v)));
        if self.announced.is_none() {
            if let Some((_, g)) = self.next_gate() {
                merge(g);
            }
        }
        for p in self.inbound.values().filter(|p| p.met_s.is_none() && !p.reported_missed) {
            merge(p.time_s + tol + 1e-6);
        }
        t
    }
}
