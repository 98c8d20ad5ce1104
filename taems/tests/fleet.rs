//! GPGP among eight agents (four UAVs, four UGVs, four valves: tests/fixtures/fleet8.toml)
//! over the simulated bus: the same alternative and schedules as one scheduler that sees
//! the whole tree, with and without message loss; redundant methods to the better bidder;
//! a peer lost mid-coordination, noticed by one agent and learnt by the rest through
//! `Replan`; a replan announced to an agent that has not had the goal yet.

use std::collections::BTreeMap;
use std::time::Instant;
use taems::dtc::{self, Criteria, Estimate, Stats};
use taems::format::parse_toml;
use taems::gpgp::{Agent, AgentConfig, Evaluator, Event, FileEvaluator, ScheduleEntry, Stage};
use taems::schedule::Plan;
use taems::sim::{Bus, BusConfig};
use taems::{NodeId, Tree};

const FLEET: &str = include_str!("../../tests/fixtures/fleet8.toml");

fn fleet() -> Tree {
    parse_toml("fleet8.toml", FLEET).unwrap()
}

type Schedules = BTreeMap<String, Vec<ScheduleEntry>>;

/// The best alternative and every agent's schedule as one scheduler sees them with
/// `stats` (agents without methods have none).
fn central(tree: &Tree, stats: &Stats) -> (Vec<(String, String)>, Schedules) {
    let alt = dtc::best_alternative(tree, stats, &Criteria::default()).unwrap();
    let choices = dtc::choice_labels(tree, &alt);
    let methods = dtc::methods_of_choices(tree, &choices);
    let plan = Plan::new(tree, stats, &methods).unwrap();
    let mut schedules = plan.all_entries(&plan.all_times());
    for a in &tree.agents {
        schedules.entry(a.clone()).or_default();
    }
    (choices, schedules)
}

fn reach(choices: &[(String, String)]) -> Vec<String> {
    let mut v: Vec<String> = choices.iter().filter(|(t, _)| t.starts_with("valve")).map(|(t, c)| format!("{t}={c}")).collect();
    v.sort();
    v
}

/// (time, epoch, alternative, entries) of an agent's last final schedule.
type Final = (f64, u32, Vec<(String, String)>, Vec<ScheduleEntry>);

fn last_finals(bus: &Bus) -> BTreeMap<String, Final> {
    let mut out = BTreeMap::new();
    for (t, agent, e) in &bus.events {
        if let Event::FinalSchedule { entries, alternative, epoch } = e {
            out.insert(agent.clone(), (*t, *epoch, alternative.clone(), entries.clone()));
        }
    }
    out
}

fn failures(bus: &Bus) -> Vec<String> {
    bus.events.iter().filter_map(|(_, a, e)| matches!(e, Event::Failed(_)).then(|| format!("{a}: {e:?}"))).collect()
}

fn agents(tree: &Tree, config: AgentConfig, mut evaluator: impl FnMut(&str) -> Box<dyn Evaluator>) -> Vec<Agent> {
    tree.agents.iter().map(|n| Agent::new(n, tree.clone(), Criteria::default(), evaluator(n), config).unwrap()).collect()
}

/// Steps `bus` until `done` holds (true) or simulated time `limit_s` or the step budget
/// runs out (false).
fn run_until(bus: &mut Bus, limit_s: f64, mut done: impl FnMut(&Bus) -> bool) -> bool {
    for _ in 0..2_000_000 {
        if done(bus) {
            return true;
        }
        if !bus.step(limit_s) {
            return done(bus);
        }
    }
    false
}

fn all_in(names: &[String], stage: Stage) -> impl Fn(&Bus) -> bool + '_ {
    move |b: &Bus| names.iter().all(|n| b.agent(n).is_some_and(|a| a.stage() >= stage))
}

struct Agreement {
    finals: BTreeMap<String, Final>,
    /// Simulated time of the last final schedule.
    agreed_s: f64,
    wall_ms: f64,
    sent: usize,
    dropped: usize,
    retransmissions: u64,
}

/// Coordinates the fleet on `bus` to everyone's final schedule.
fn agree(bus_config: BusConfig, mut evaluator: impl FnMut(&str) -> Box<dyn Evaluator>) -> Agreement {
    let tree = fleet();
    let wall = Instant::now();
    let mut bus = Bus::new(agents(&tree, AgentConfig::default(), &mut evaluator), bus_config);
    bus.start("uav1");
    assert!(run_until(&mut bus, 1000.0, all_in(&tree.agents, Stage::Execute)), "{bus_config:?}: stuck; {:?}", failures(&bus));
    let wall_ms = wall.elapsed().as_secs_f64() * 1000.0;
    assert_eq!(failures(&bus), Vec::<String>::new(), "{bus_config:?}");
    let finals = last_finals(&bus);
    let agreed_s = finals.values().map(|f| f.0).fold(0.0, f64::max);
    let retransmissions = tree.agents.iter().map(|a| bus.agent(a).unwrap().traffic().retransmissions).sum();
    Agreement { finals, agreed_s, wall_ms, sent: bus.sent, dropped: bus.dropped, retransmissions }
}

fn assert_agrees(got: &Agreement, want: &(Vec<(String, String)>, Schedules), what: &str) {
    assert_eq!(got.finals.len(), 8, "{what}");
    for (agent, (_, epoch, alternative, entries)) in &got.finals {
        assert_eq!(*epoch, 0, "{what}: {agent}");
        assert_eq!(alternative, &want.0, "{what}: {agent}'s alternative");
        assert_eq!(entries, &want.1[agent], "{what}: {agent}'s final schedule");
    }
}

#[test]
fn the_best_alternative_is_unique_and_spread_over_the_fleet() {
    let tree = fleet();
    assert_eq!(tree.agents.len(), 8);
    let stats = Stats::from_tree(&tree);
    let all = dtc::all_alternatives(&tree, &stats, &Criteria::default(), 100).unwrap();
    assert_eq!(all.len(), 81, "three ways to each of four valves");
    assert!(all[0].rating > all[1].rating + 1e-3, "a tie at the top: {} vs {}", all[0].rating, all[1].rating);
    let (choices, schedules) = central(&tree, &stats);
    assert_eq!(reach(&choices), ["valve1=v1_ride", "valve2=v2_fly", "valve3=v3_lift", "valve4=v4_ride"]);
    let busy: Vec<&String> = schedules.iter().filter(|(_, e)| !e.is_empty()).map(|(a, _)| a).collect();
    assert_eq!(busy, ["uav1", "uav2", "uav3", "uav4", "ugv1", "ugv3"]);
    // Someone waits for someone else: the commitments matter.
    assert!(schedules.values().flatten().any(|e| e.label == "slack"));
    // Redundant methods in it (the referee has to pick): v1's and v4's drives, v2's flight,
    // v3's carry.
    let redundant = dtc::methods_of_choices(&tree, &choices).into_iter().filter(|&m| tree.agents_of(m).len() > 1).count();
    assert_eq!(redundant, 4);
}

#[test]
fn eight_agents_agree_with_the_central_schedule() {
    let tree = fleet();
    let want = central(&tree, &Stats::from_tree(&tree));
    let got = agree(BusConfig::default(), |_| Box::new(FileEvaluator));
    assert_agrees(&got, &want, "no loss");
    assert_eq!(got.retransmissions, 0);
    println!(
        "8 agents, no loss, 10 ms links: agreed at {:.0} ms simulated ({:.1} ms wall), {} messages with acks, {} retransmitted",
        got.agreed_s * 1000.0,
        got.wall_ms,
        got.sent,
        got.retransmissions
    );
}

#[test]
fn eight_agents_agree_under_loss_reordering_and_duplicates() {
    let tree = fleet();
    let want = central(&tree, &Stats::from_tree(&tree));
    let mut times = Vec::new();
    let (mut sent, mut dropped, mut retransmissions) = (0, 0, 0);
    let seeds = 0..10u64;
    for seed in seeds.clone() {
        let bus = BusConfig { seed, loss: 0.2, delay_s: (0.002, 0.03), reorder: true, duplicate: 0.05 };
        let got = agree(bus, |_| Box::new(FileEvaluator));
        assert_agrees(&got, &want, &format!("seed {seed}"));
        assert!(got.dropped > 0 && got.retransmissions > 0, "seed {seed}");
        times.push(got.agreed_s);
        (sent, dropped, retransmissions) = (sent + got.sent, dropped + got.dropped, retransmissions + got.retransmissions);
    }
    let n = seeds.count();
    times.sort_by(f64::total_cmp);
    println!(
        "8 agents, 20 % loss, 2-30 ms reordering links, {n} seeds: agreed after {:.2} s simulated (median; fastest {:.2} s, slowest {:.2} s); per run {} messages with acks, {} dropped, {} retransmitted",
        times[n / 2],
        times[0],
        times[n - 1],
        sent / n,
        dropped / n,
        retransmissions / n as u64
    );
}

/// The file's values, except that `dear` agents bid double cost and time for redundant methods.
struct Dear(bool);

impl Evaluator for Dear {
    fn evaluate(&mut self, tree: &Tree, method: NodeId) -> Option<Estimate> {
        let e = FileEvaluator.evaluate(tree, method)?;
        let k = if self.0 && tree.agents_of(method).len() > 1 { 2.0 } else { 1.0 };
        Some(Estimate { quality: e.quality, cost: e.cost * k, duration_s: e.duration_s * k })
    }
}

#[test]
fn redundant_methods_go_to_the_better_bidders() {
    let tree = fleet();
    let dear = |a: &str| a == "uav1" || a == "ugv1";
    // One scheduler that knows every bid gives each redundant method to its cheaper owner.
    let mut stats = Stats::from_tree(&tree);
    for m in tree.methods_in_order() {
        let owners = tree.agents_of(m);
        let best = owners.iter().find(|a| !dear(a)).unwrap_or(&owners[0]).clone();
        stats.set_estimate(m, Dear(dear(&best)).evaluate(&tree, m));
        stats.assign(m, &best);
    }
    let want = central(&tree, &stats);
    let got = agree(BusConfig { seed: 4, loss: 0.1, delay_s: (0.002, 0.02), reorder: true, duplicate: 0.0 }, |a| Box::new(Dear(dear(a))));
    assert_agrees(&got, &want, "dear bids");
    // Nothing redundant went to the dear bidders.
    for (agent, (_, _, _, entries)) in &got.finals {
        for e in entries.iter().filter(|e| e.label != "slack") {
            let m = tree.find(&e.label).unwrap();
            assert!(tree.agents_of(m).len() == 1 || !dear(agent), "{agent} won {}", e.label);
        }
    }
    let carry = want.1.iter().find(|(_, e)| e.iter().any(|x| x.label == "v3_lift_uav_carry_ugv")).map(|(a, _)| a.as_str());
    assert!(carry.is_none_or(|a| a == "uav4"), "{carry:?}");
}

/// Stats without the methods only `lost` agents could do, redundant ones given to the
/// first listed owner still there.
fn without(tree: &Tree, lost: &[&str]) -> Stats {
    let mut stats = Stats::from_tree(tree);
    for m in tree.methods_in_order() {
        match tree.agents_of(m).iter().find(|a| !lost.contains(&a.as_str())) {
            Some(a) => stats.assign(m, a),
            None => stats.set_estimate(m, None),
        }
    }
    stats
}

#[test]
fn a_peer_lost_mid_coordination_is_learnt_by_all_through_replan() {
    let tree = fleet();
    // Retransmitting for ever: only `Replan` can tell the others that the peer is gone
    // (without it they would wait for its barriers until the stage timeout).
    let config = AgentConfig { retransmit_s: 0.2, max_sends: 100_000, stage_timeout_s: 30.0, ..AgentConfig::default() };
    // (who is lost, in which stage of the team, who notices)
    let cases = [("uav4", Stage::Commit, "ugv2"), ("uav1", Stage::Evaluate, "ugv4"), ("ugv3", Stage::Resolve, "uav2")];
    for (seed, (victim, stage, noticer)) in cases.into_iter().enumerate() {
        let what = format!("{victim} lost in {stage:?}, noticed by {noticer}");
        let bus = BusConfig { seed: seed as u64, loss: 0.05, delay_s: (0.005, 0.015), reorder: true, duplicate: 0.0 };
        let mut bus = Bus::new(agents(&tree, config, |_| Box::new(FileEvaluator)), bus);
        bus.start("uav1");
        let reached = |b: &Bus| tree.agents.iter().any(|n| b.agent(n).is_some_and(|a| a.stage() >= stage));
        assert!(run_until(&mut bus, 100.0, reached), "{what}");
        assert!(tree.agents.iter().all(|n| bus.agent(n).unwrap().stage() < Stage::Execute), "{what}: already agreed");
        let gone = bus.now_s();
        assert!(bus.remove(victim).is_some());
        bus.with_agent(noticer, |a, now| a.peer_lost(now, victim, "no heartbeat for 3 s"));
        let survivors: Vec<String> = tree.agents.iter().filter(|a| *a != victim).cloned().collect();
        let agreed = |b: &Bus| {
            survivors.iter().all(|n| b.agent(n).is_some_and(|a| a.stage() >= Stage::Execute && a.lost().contains(victim)))
        };
        assert!(run_until(&mut bus, gone + 25.0, agreed), "{what}: {:?}", failures(&bus));
        assert_eq!(failures(&bus), Vec::<String>::new(), "{what}");
        let (choices, schedules) = central(&tree, &without(&tree, &[victim]));
        let finals = last_finals(&bus);
        let mut learnt: f64 = 0.0;
        for a in &survivors {
            let agent = bus.agent(a).unwrap();
            assert_eq!(agent.referee(), if victim == "uav1" { "uav2" } else { "uav1" }, "{what}: {a}");
            let (_, epoch, alternative, entries) = &finals[a];
            assert!(*epoch >= 1, "{what}: {a}");
            assert_eq!(alternative, &choices, "{what}: {a}");
            let labels = |v: &[ScheduleEntry]| v.iter().filter(|e| e.label != "slack").map(|e| e.label.clone()).collect::<Vec<_>>();
            assert_eq!(labels(entries), labels(&schedules[a]), "{what}: {a}");
            // Nothing planned before the replan (the central plan starts at 0, so times may
            // be later by as much as the replan came).
            for (g, w) in entries.iter().filter(|e| e.label != "slack").zip(schedules[a].iter().filter(|e| e.label != "slack")) {
                assert!(g.start_s >= gone && g.start_s - w.start_s <= gone + 0.5, "{what}: {a} {g:?} vs {w:?}");
            }
            // Told, not found out: the first replan came through a peer's announcement.
            let first = bus.events.iter().find_map(|(t, n, e)| match e {
                Event::Replanning { reason, .. } if n == a => Some((*t, reason.clone())),
                _ => None,
            });
            let (t, reason) = first.unwrap_or_else(|| panic!("{what}: {a} never replanned"));
            assert!(reason.contains(&format!("peer `{victim}` lost")), "{what}: {a}: {reason}");
            learnt = learnt.max(t - gone);
        }
        let agreed_s = survivors.iter().map(|a| finals[a].0).fold(0.0, f64::max) - gone;
        assert!(learnt < 0.5, "{what}: the last survivor learnt it after {learnt} s");
        println!("{what}: every survivor knew within {:.0} ms and agreed {:.0} ms after the loss", learnt * 1000.0, agreed_s * 1000.0);
        let v3: Vec<String> = reach(&choices);
        println!("  new alternative: {v3:?}");
    }
}

#[test]
fn a_replan_before_the_goal_reaches_an_agent_still_idle() {
    let tree = fleet();
    let mut bus = Bus::new(agents(&tree, AgentConfig::default(), |_| Box::new(FileEvaluator)), BusConfig::default());
    // ugv4 knows before the start that its drives are broken; ugv3 gets the goal late, so
    // ugv4's replan reaches it while it is still idle.
    let drives: Vec<String> = ["v3_ride_ugv_drive", "v4_lift_ugv_drive_to_obstacle", "v4_lift_ugv_drive_to_valve"].map(String::from).to_vec();
    bus.with_agent("ugv4", |a, now| a.exclude(now, &drives, "drive fault"));
    bus.hold("uav1", "ugv3");
    bus.start("uav1");
    assert!(run_until(&mut bus, 1.0, |b| b.agent("uav2").unwrap().epoch() == 1));
    let t = bus.now_s();
    assert!(!run_until(&mut bus, t + 0.2, |_| false));
    assert_eq!(bus.agent("ugv3").unwrap().stage(), Stage::Idle);
    bus.release("uav1", "ugv3");
    assert!(run_until(&mut bus, 100.0, all_in(&tree.agents, Stage::Execute)), "{:?}", failures(&bus));
    assert_eq!(failures(&bus), Vec::<String>::new());
    let mut stats = Stats::from_tree(&tree);
    for d in &drives {
        stats.set_estimate(tree.find(d).unwrap(), None);
    }
    let (choices, schedules) = central(&tree, &stats);
    for (agent, (_, epoch, alternative, entries)) in last_finals(&bus) {
        assert_eq!((epoch, alternative), (1, choices.clone()), "{agent}");
        let labels = |v: &[ScheduleEntry]| v.iter().filter(|e| e.label != "slack").map(|e| e.label.clone()).collect::<Vec<_>>();
        assert_eq!(labels(&entries), labels(&schedules[&agent]), "{agent}");
    }
}

/// Plays every owner on `bus`: starts what is announced, finishes it after its duration in
/// the file, stops it on a replan; `on_start` sees each start first.
fn play(bus: &mut Bus, seen: &mut usize, tree: &Tree, mut on_start: impl FnMut(&mut Bus, &str, &str)) {
    while *seen < bus.events.len() {
        let (_, agent, e) = bus.events[*seen].clone();
        *seen += 1;
        match e {
            Event::StartMethod { label, .. } => {
                on_start(bus, &agent, &label);
                bus.report_start(&agent, &label);
                let duration = tree.method(tree.find(&label).unwrap()).unwrap().global_outcome().1.expected();
                bus.finish_later(&agent, &label, duration);
            }
            Event::Replanning { .. } => bus.stop(&agent),
            _ => {}
        }
    }
}

#[test]
fn what_a_lost_peer_finished_reaches_the_survivors_that_missed_it() {
    let tree = fleet();
    let config = AgentConfig { retransmit_s: 0.2, max_sends: 100_000, ..AgentConfig::default() };
    let mut bus = Bus::new(agents(&tree, config, |_| Box::new(FileEvaluator)), BusConfig::default());
    bus.start("uav1");
    // uav1, the referee, carries ugv3 over valve 3's obstacle; what it says from then on
    // never reaches ugv3 (the finish of the carry, and that ugv3 may drive on).
    let carry = "v3_lift_uav_carry_ugv";
    let mut seen = 0;
    let carrying = |b: &Bus| b.events.iter().any(|(_, a, e)| a == "uav1" && matches!(e, Event::StartMethod { label, .. } if label == carry));
    for _ in 0..100_000 {
        play(&mut bus, &mut seen, &tree, |b, agent, label| if agent == "uav1" && label == carry { b.hold("uav1", "ugv3") });
        if carrying(&bus) || !bus.step(1000.0) {
            break;
        }
    }
    assert!(carrying(&bus), "{:?}", failures(&bus));
    // The others hear that the carry is done; then uav1 dies, and only ugv2 notices.
    let told = |b: &Bus| b.events.iter().any(|(_, a, e)| a == "uav2" && matches!(e, Event::PeerProgress { label, finished: true, .. } if label == carry));
    for _ in 0..100_000 {
        play(&mut bus, &mut seen, &tree, |_, _, _| {});
        if told(&bus) || !bus.step(1000.0) {
            break;
        }
    }
    assert!(told(&bus));
    let carried = bus.finished.iter().find(|(_, l, _)| l == carry).map(|x| x.2).unwrap();
    let gone = bus.now_s();
    assert!(bus.remove("uav1").is_some());
    bus.with_agent("ugv2", |a, now| a.peer_lost(now, "uav1", "no heartbeat for 3 s"));
    let survivors: Vec<String> = tree.agents.iter().filter(|a| *a != "uav1").cloned().collect();
    let completed = |b: &Bus| survivors.iter().all(|n| b.agent(n).is_some_and(|a| a.stage() == Stage::Done));
    for _ in 0..1_000_000 {
        play(&mut bus, &mut seen, &tree, |_, _, _| {});
        if completed(&bus) || !bus.step(gone + 500.0) {
            break;
        }
    }
    assert_eq!(failures(&bus), Vec::<String>::new());
    let stages: Vec<(String, Stage)> = survivors.iter().map(|n| (n.clone(), bus.agent(n).unwrap().stage())).collect();
    assert!(completed(&bus), "the survivors did not finish: {stages:?}");
    // Nothing uav1 did was done again (its carry included: valve 3 went on from it, ugv3
    // driving on after it), and the plan stayed the one it was.
    let runs = |label: &str| bus.events.iter().filter(|(_, _, e)| matches!(e, Event::StartMethod { label: l, .. } if l == label)).count();
    let by_uav1: Vec<&String> = bus.finished.iter().filter(|(a, _, _)| a == "uav1").map(|(_, l, _)| l).collect();
    assert!(by_uav1.contains(&&carry.to_string()) && by_uav1.len() > 1, "{by_uav1:?}");
    for l in &by_uav1 {
        assert_eq!(runs(l), 1, "{l} ran again");
    }
    let drive_on = bus.events.iter().find_map(|(t, a, e)| match e {
        Event::StartMethod { label, .. } if a == "ugv3" && label == "v3_lift_ugv_drive_to_valve" => Some(*t),
        _ => None,
    });
    assert!(drive_on.is_some_and(|t| t >= carried + 1.0 - 1e-9), "drove on at {drive_on:?}, carried at {carried}");
    for a in &survivors {
        let (_, epoch, alternative, _) = &last_finals(&bus)[a];
        assert!(*epoch >= 1, "{a}");
        assert_eq!(reach(alternative), ["valve1=v1_ride", "valve2=v2_fly", "valve3=v3_lift", "valve4=v4_ride"], "{a}");
    }
}
