//! Replanning mid-mission over the simulated bus, on the real valve mission: a failed
//! method, lost peers, concurrent faults, stale messages, loss, and how long it takes.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::rc::Rc;
use taems::dtc::{Criteria, Sliders};
use taems::format::parse_toml;
use taems::gpgp::{Agent, AgentConfig, Estimate, Evaluator, Event, Failure, ScheduleEntry};
use taems::sim::{Bus, BusConfig};
use taems::{NodeId, Tree};

const VALVE: &str = include_str!("../../companion/missions/valve.toml");

fn valve() -> Tree {
    parse_toml("valve.toml", VALVE).unwrap()
}

/// (cost, duration) by label: riding is cheap, lifting dear, flying alone in between.
fn costing(label: &str) -> (f64, f64) {
    match label {
        "uav_fly_to_valve" => (30.0, 60.0),
        "ride_ugv_drive_to_location" => (2.0, 20.0),
        l if l.starts_with("ride_") => (1.0, 5.0),
        l if l.starts_with("lift_") => (50.0, 10.0),
        _ => (1.0, 3.0),
    }
}

/// The owner's estimates; logs the epochs it was told about.
struct Fake {
    epochs: Rc<RefCell<Vec<u32>>>,
}

impl Evaluator for Fake {
    fn evaluate(&mut self, tree: &Tree, method: NodeId) -> Option<Estimate> {
        let (cost, duration_s) = costing(tree.label(method));
        Some(Estimate { quality: 1.0, cost, duration_s })
    }
    fn begin_epoch(&mut self, epoch: u32, _excluded: &std::collections::BTreeSet<String>) {
        self.epochs.borrow_mut().push(epoch);
    }
}

/// Quality only has to be positive: alternatives are chosen on cost and time.
fn criteria() -> Criteria {
    Criteria { goodness: Sliders { quality: 0.0, cost: 1.0, duration: 1.0 }, ..Criteria::default() }
}

struct Mission {
    bus: Bus,
    seen: usize,
    epochs: BTreeMap<String, Rc<RefCell<Vec<u32>>>>,
}

impl Mission {
    fn new(bus: BusConfig, config: AgentConfig) -> Mission {
        let tree = valve();
        let mut agents = Vec::new();
        let mut epochs = BTreeMap::new();
        for name in ["uav", "ugv"] {
            let log = Rc::new(RefCell::new(Vec::new()));
            epochs.insert(name.to_string(), log.clone());
            agents.push(Agent::new(name, tree.clone(), criteria(), Box::new(Fake { epochs: log }), config).unwrap());
        }
        let mut bus = Bus::new(agents, bus);
        bus.start("uav");
        Mission { bus, seen: 0, epochs }
    }

    /// Plays both owners (start what is announced, finish it after its estimated
    /// duration, stop it on a replan) until `done` holds; false if time `limit_s` came.
    fn run_until(&mut self, limit_s: f64, mut done: impl FnMut(&Bus) -> bool) -> bool {
        for _ in 0..1_000_000 {
            self.play();
            if done(&self.bus) {
                return true;
            }
            if !self.bus.step(limit_s) {
                return false;
            }
        }
        false
    }

    fn play(&mut self) {
        while self.seen < self.bus.events.len() {
            let (_, agent, e) = self.bus.events[self.seen].clone();
            self.seen += 1;
            match e {
                Event::StartMethod { label, .. } => {
                    self.bus.report_start(&agent, &label);
                    self.bus.finish_later(&agent, &label, costing(&label).1);
                }
                Event::Replanning { .. } => self.bus.stop(&agent),
                _ => {}
            }
        }
    }

    /// Both vehicles in ride_all_the_way: the UAV has landed on the UGV, which drives.
    fn ride_under_way(bus: BusConfig, config: AgentConfig) -> Mission {
        let mut m = Mission::new(bus, config);
        assert!(m.run_until(1000.0, |b| started(b, "ugv").iter().any(|(_, l)| l == "ride_ugv_drive_to_location")));
        assert!(m.bus.finished.iter().any(|(_, l, _)| l == "ride_uav_land_on_ugv"));
        assert_eq!(reach(&finals(&m.bus, "uav")[0].2), "ride_all_the_way");
        m
    }

    fn epochs(&self, agent: &str) -> Vec<u32> {
        self.epochs[agent].borrow().clone()
    }
}

fn events<'a>(bus: &'a Bus, agent: &'a str) -> impl Iterator<Item = (f64, &'a Event)> + 'a {
    bus.events.iter().filter(move |(_, a, _)| a == agent).map(|(t, _, e)| (*t, e))
}

fn started(bus: &Bus, agent: &str) -> Vec<(f64, String)> {
    events(bus, agent)
        .filter_map(|(t, e)| match e {
            Event::StartMethod { label, .. } => Some((t, label.clone())),
            _ => None,
        })
        .collect()
}

fn started_after(bus: &Bus, agent: &str, after_s: f64) -> Vec<String> {
    started(bus, agent).into_iter().filter(|(t, _)| *t > after_s).map(|(_, l)| l).collect()
}

/// (time, epoch, alternative, entries) of a final schedule.
type Final = (f64, u32, Vec<(String, String)>, Vec<ScheduleEntry>);

fn finals(bus: &Bus, agent: &str) -> Vec<Final> {
    events(bus, agent)
        .filter_map(|(t, e)| match e {
            Event::FinalSchedule { entries, alternative, epoch } => Some((t, *epoch, alternative.clone(), entries.clone())),
            _ => None,
        })
        .collect()
}

fn reach(alternative: &[(String, String)]) -> &str {
    alternative.iter().find(|(t, _)| t == "reach_valve").map_or("", |(_, c)| c.as_str())
}

fn completed(bus: &Bus, agent: &str) -> bool {
    events(bus, agent).any(|(_, e)| matches!(e, Event::Completed))
}

fn failure(bus: &Bus, agent: &str) -> Option<Failure> {
    events(bus, agent).find_map(|(_, e)| match e {
        Event::Failed(f) => Some(f.clone()),
        _ => None,
    })
}

fn replannings(bus: &Bus, agent: &str) -> Vec<(f64, u32, String, Vec<String>)> {
    events(bus, agent)
        .filter_map(|(t, e)| match e {
            Event::Replanning { epoch, reason, excluded } => Some((t, *epoch, reason.clone(), excluded.clone())),
            _ => None,
        })
        .collect()
}

fn both_completed(bus: &Bus) -> bool {
    completed(bus, "uav") && completed(bus, "ugv")
}

fn no_failure(m: &Mission) {
    for a in ["uav", "ugv"] {
        assert_eq!(failure(&m.bus, a), None, "{a}");
    }
}

#[test]
fn a_failed_drive_makes_the_uav_fly_alone() {
    let mut m = Mission::ride_under_way(BusConfig::default(), AgentConfig::default());
    let fault = m.bus.now_s();
    m.bus.with_agent("ugv", |a, now| a.method_failed(now, "ride_ugv_drive_to_location", "drive motor fault"));
    assert!(m.run_until(1000.0, both_completed));
    no_failure(&m);
    for a in ["uav", "ugv"] {
        let r = replannings(&m.bus, a);
        assert_eq!(r.len(), 1, "{a}: {r:?}");
        assert_eq!(r[0].1, 1);
        assert!(r[0].2.contains("drive motor fault"), "{}", r[0].2);
        assert_eq!(r[0].3, vec!["ride_ugv_drive_to_location".to_string()]);
        let f = finals(&m.bus, a);
        assert_eq!(f.iter().map(|x| x.1).collect::<Vec<_>>(), vec![0, 1], "{a}");
        assert_eq!(reach(&f[1].2), "fly_alone", "{a}");
        assert_eq!(m.epochs(a), vec![1], "{a}: begin_epoch");
    }
    assert_eq!(started_after(&m.bus, "uav", fault), ["uav_fly_to_valve", "uav_grip_valve", "uav_turn_valve"]);
    assert!(started_after(&m.bus, "ugv", fault).is_empty());
    let fly = finals(&m.bus, "uav")[1].3.iter().find(|e| e.label == "uav_fly_to_valve").cloned().unwrap();
    assert!(fly.start_s >= fault, "planned before the replan: {fly:?}");
    // The stopped drive never passes for done.
    assert!(!m.bus.finished.iter().any(|(_, l, _)| l == "ride_ugv_drive_to_location"));
}

#[test]
fn a_cost_replan_keeps_what_is_done() {
    let mut m = Mission::ride_under_way(BusConfig::default(), AgentConfig::default());
    let fault = m.bus.now_s();
    let landed = m.bus.finished.iter().find(|(_, l, _)| l == "ride_uav_land_on_ugv").map(|x| x.2).unwrap();
    m.bus.with_agent("ugv", |a, now| a.replan(now, "the path got longer"));
    assert!(m.run_until(1000.0, both_completed));
    no_failure(&m);
    for a in ["uav", "ugv"] {
        let f = finals(&m.bus, a);
        assert_eq!((f.len(), f[1].1, reach(&f[1].2)), (2, 1, "ride_all_the_way"), "{a}");
        for e in f[1].3.iter().filter(|e| e.label != "slack") {
            let done_before = m.bus.finished.iter().any(|(_, l, t)| *l == e.label && *t < fault);
            assert!(done_before || e.start_s >= fault, "{a}: {e:?} planned before the replan");
        }
        assert!(m.bus.agent(a).unwrap().excluded().is_empty());
    }
    // Done methods keep their real times and are not run again.
    let land = finals(&m.bus, "uav")[1].3.iter().find(|e| e.label == "ride_uav_land_on_ugv").cloned().unwrap();
    assert_eq!(land.end_s, landed);
    let again = started_after(&m.bus, "uav", fault);
    assert!(!again.iter().any(|l| l == "ride_uav_position_above_ugv" || l == "ride_uav_land_on_ugv"), "{again:?}");
    // The stopped drive starts again, gated only by the landing already done.
    assert_eq!(started_after(&m.bus, "ugv", fault), ["ride_ugv_drive_to_location"]);
}

#[test]
fn a_lost_ugv_leaves_the_uav_to_fly_alone() {
    let config = AgentConfig { retransmit_s: 0.1, max_sends: 5, ..AgentConfig::default() };
    let mut m = Mission::ride_under_way(BusConfig::default(), config);
    let gone = m.bus.now_s();
    assert!(m.bus.remove("ugv").is_some());
    assert!(m.run_until(1000.0, |b| completed(b, "uav")));
    assert_eq!(failure(&m.bus, "uav"), None);
    let r = replannings(&m.bus, "uav");
    assert_eq!(r.len(), 1, "{r:?}");
    assert!(r[0].2.contains("peer `ugv` lost"), "{}", r[0].2);
    assert!(r[0].3.contains(&"ride_ugv_drive_to_location".to_string()));
    // Noticed at the first unacknowledged message (the UAV's next finish) plus 5 sends.
    assert!(r[0].0 - gone < 6.0, "noticed after {} s", r[0].0 - gone);
    let f = finals(&m.bus, "uav");
    assert_eq!((f[1].1, reach(&f[1].2)), (1, "fly_alone"));
    assert_eq!(started_after(&m.bus, "uav", r[0].0 - 1e-9), ["uav_fly_to_valve", "uav_grip_valve", "uav_turn_valve"]);
}

#[test]
fn a_lost_uav_leaves_the_ugv_without_an_alternative() {
    let mut m = Mission::ride_under_way(BusConfig::default(), AgentConfig::default());
    assert!(m.bus.remove("uav").is_some());
    let lost = m.bus.now_s();
    m.bus.with_agent("ugv", |a, now| a.peer_lost(now, "uav", "no heartbeat for 3 s"));
    assert!(m.run_until(1000.0, |b| failure(b, "ugv").is_some()));
    let Some(Failure::NoAlternative(why)) = failure(&m.bus, "ugv") else { panic!("{:?}", failure(&m.bus, "ugv")) };
    println!("UGV alone: {why}");
    assert!(why.contains("without uav") && why.contains("uav_grip_valve"), "{why}");
    assert_eq!(replannings(&m.bus, "ugv").len(), 1);
    assert!(started_after(&m.bus, "ugv", lost).is_empty());
}

#[test]
fn simultaneous_faults_converge_on_the_union() {
    for seed in 0..8 {
        let bus = BusConfig { seed, loss: 0.1, delay_s: (0.005, 0.03), reorder: true, duplicate: 0.1 };
        let mut m = Mission::ride_under_way(bus, AgentConfig::default());
        let fault = m.bus.now_s();
        // Alone, the UAV would keep riding and the UGV would send it flying; together
        // only the lift is left.
        m.bus.with_agent("uav", |a, now| a.method_failed(now, "uav_fly_to_valve", "battery too low for the long flight"));
        m.bus.with_agent("ugv", |a, now| a.method_failed(now, "ride_ugv_drive_to_location", "road blocked"));
        assert!(m.run_until(5000.0, both_completed), "seed {seed}");
        no_failure(&m);
        let union = vec!["ride_ugv_drive_to_location".to_string(), "uav_fly_to_valve".to_string()];
        for a in ["uav", "ugv"] {
            let agent = m.bus.agent(a).unwrap();
            assert_eq!(agent.excluded().iter().cloned().collect::<Vec<_>>(), union, "seed {seed} {a}");
            assert_eq!(agent.epoch(), 2, "seed {seed} {a}");
            let f = finals(&m.bus, a);
            // No plan of the two conflicting epoch-1 views was ever agreed.
            assert_eq!(f.iter().map(|x| x.1).collect::<Vec<_>>(), vec![0, 2], "seed {seed} {a}");
            assert_eq!(reach(&f[1].2), "ride_and_lift", "seed {seed} {a}");
        }
        let lifted = started_after(&m.bus, "uav", fault);
        assert!(lifted.iter().any(|l| l == "lift_uav_carry_ugv"), "seed {seed}: {lifted:?}");
        assert!(started_after(&m.bus, "ugv", fault).iter().any(|l| l == "lift_ugv_drive_to_location"), "seed {seed}");
    }
}

#[test]
fn stale_messages_of_an_old_epoch_are_ignored() {
    let configs = [
        BusConfig::default(),
        BusConfig { seed: 5, loss: 0.0, delay_s: (0.001, 0.05), reorder: true, duplicate: 0.2 },
    ];
    for bus in configs {
        let mut m = Mission::new(bus, AgentConfig::default());
        // The referee (the UAV) awarded ride_all_the_way and offers commitments: hold
        // all that on its way to the UGV, which meanwhile finds its drive broken.
        assert!(m.run_until(100.0, |b| events(b, "uav").any(|(_, e)| matches!(e, Event::InitialSchedule(_)))));
        m.bus.hold("uav", "ugv");
        let t = m.bus.now_s();
        assert!(!m.run_until(t + 0.1, |_| false));
        let drives: Vec<String> = ["ride_ugv_drive_to_location", "lift_ugv_drive_to_position", "lift_ugv_drive_to_location"].map(String::from).to_vec();
        m.bus.with_agent("ugv", |a, now| a.exclude(now, &drives, "drive fault"));
        let t = m.bus.now_s();
        assert!(!m.run_until(t + 0.1, |_| false));
        assert_eq!(m.bus.agent("uav").unwrap().epoch(), 1);
        // Now the old award, offers and barriers arrive, followed by the new epoch's.
        m.bus.release("uav", "ugv");
        assert!(m.run_until(1000.0, both_completed), "{bus:?}");
        no_failure(&m);
        let ugv: Vec<&Event> = events(&m.bus, "ugv").map(|(_, e)| e).collect();
        let initial = ugv.iter().filter(|e| matches!(e, Event::InitialSchedule(_))).count();
        assert_eq!(initial, 1, "the UGV adopted the stale award: {ugv:?}");
        let f = finals(&m.bus, "ugv");
        assert_eq!(f.len(), 1, "{bus:?}");
        assert_eq!((f[0].1, reach(&f[0].2)), (1, "fly_alone"));
        assert!(f[0].3.iter().all(|e| !e.label.starts_with("ride_")), "{:?}", f[0].3);
        assert_eq!(reach(&finals(&m.bus, "uav").last().unwrap().2), "fly_alone");
    }
}

#[test]
fn a_replan_agrees_under_loss() {
    for seed in 0..10 {
        let bus = BusConfig { seed, loss: 0.2, delay_s: (0.005, 0.02), reorder: true, duplicate: 0.05 };
        let mut m = Mission::ride_under_way(bus, AgentConfig::default());
        m.bus.with_agent("ugv", |a, now| a.method_failed(now, "ride_ugv_drive_to_location", "drive motor fault"));
        assert!(m.run_until(5000.0, both_completed), "seed {seed}");
        no_failure(&m);
        for a in ["uav", "ugv"] {
            let f = finals(&m.bus, a);
            assert_eq!((f.len(), f[1].1, reach(&f[1].2)), (2, 1, "fly_alone"), "seed {seed} {a}");
        }
    }
}

#[test]
fn a_replan_takes_a_few_round_trips() {
    let mut m = Mission::ride_under_way(BusConfig::default(), AgentConfig::default());
    let fault = m.bus.now_s();
    let sent = m.bus.sent;
    m.bus.with_agent("ugv", |a, now| a.method_failed(now, "ride_ugv_drive_to_location", "drive motor fault"));
    let agreed = |b: &Bus| ["uav", "ugv"].iter().all(|a| finals(b, a).iter().any(|f| f.1 == 1));
    assert!(m.run_until(1000.0, agreed));
    let at = ["uav", "ugv"].iter().map(|a| finals(&m.bus, a).iter().find(|f| f.1 == 1).map_or(f64::NAN, |f| f.0)).fold(0.0, f64::max);
    let latency = at - fault;
    let messages = m.bus.sent - sent;
    println!(
        "replan: fault to both final schedules of epoch 1 in {:.0} ms simulated ({:.1} round trips of 10 ms links), {messages} messages with acks",
        latency * 1000.0,
        latency / 0.02
    );
    assert!(latency < 0.2, "replan took {latency} s");
    assert!(messages < 60, "{messages} messages");
}

#[test]
fn an_exclusion_before_the_start_reaches_the_team() {
    let tree = valve();
    let agents: Vec<Agent> = ["uav", "ugv"]
        .iter()
        .map(|n| Agent::new(n, tree.clone(), criteria(), Box::new(Fake { epochs: Rc::default() }), AgentConfig::default()).unwrap())
        .collect();
    let mut m = Mission { bus: Bus::new(agents, BusConfig::default()), seen: 0, epochs: BTreeMap::new() };
    m.bus.with_agent("ugv", |a, now| a.method_failed(now, "ride_ugv_drive_to_location", "known broken"));
    assert_eq!(m.bus.agent("ugv").unwrap().epoch(), 0, "nothing to tell before coordination");
    m.bus.start("uav");
    assert!(m.run_until(1000.0, both_completed));
    no_failure(&m);
    for a in ["uav", "ugv"] {
        let f = finals(&m.bus, a);
        assert_eq!(f.iter().map(|x| (x.1, reach(&x.2))).collect::<Vec<_>>(), vec![(1, "fly_alone")], "{a}");
    }
}
