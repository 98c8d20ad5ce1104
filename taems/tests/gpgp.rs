//! The coordination protocol end to end over the simulated bus.

use std::collections::BTreeMap;
use taems::dtc::{Criteria, Stats};
use taems::format::parse_toml;
use taems::gpgp::{Agent, AgentConfig, Estimate, Evaluator, Event, Failure, FileEvaluator};
use taems::schedule::Plan;
use taems::sim::{coordinate, coordinate_and_execute, Bus, BusConfig};
use taems::{NodeId, Tree};

const PAPER: &str = include_str!("../examples/paper_section4.toml");

fn paper() -> Tree {
    parse_toml("paper_section4.toml", PAPER).unwrap()
}

/// A chain over `n` agents: agent i's second method enables agent i+1's first.
fn chain(n: usize) -> Tree {
    let mut src = String::from("root = \"root\"\n");
    let parts: Vec<String> = (0..n).map(|i| format!("\"p{i}\"")).collect();
    src += &format!("[[task]]\nlabel = \"root\"\nqaf = \"q_sum_all\"\nsubtasks = [{}]\n", parts.join(", "));
    for i in 0..n {
        src += &format!("[[task]]\nlabel = \"p{i}\"\nqaf = \"q_seq_sum\"\nsubtasks = [\"x{i}\", \"y{i}\"]\n");
        src += &format!("[[method]]\nlabel = \"x{i}\"\nagent = \"g{i:02}\"\nduration_s = 3\n");
        src += &format!("[[method]]\nlabel = \"y{i}\"\nagent = \"g{i:02}\"\nduration_s = 2\n");
        if i + 1 < n {
            src += &format!("[[nle]]\nlabel = \"e{i}\"\nkind = \"enables\"\nfrom = \"y{i}\"\nto = \"x{}\"\ndelay_s = 1\n", i + 1);
        }
    }
    parse_toml("chain.toml", &src).unwrap()
}

#[test]
fn many_agents_agree_with_the_central_layout() {
    for n in [2, 3, 5, 8] {
        let tree = chain(n);
        let bus = BusConfig { seed: n as u64, loss: 0.2, delay_s: (0.001, 0.1), reorder: true, duplicate: 0.2 };
        let report = coordinate(&tree, &Criteria::default(), BTreeMap::new(), bus).unwrap();
        assert_eq!(report.final_.len(), n);
        // Agent i starts x_i after y_{i-1} ends plus the 1 s delay: 6 s per hop.
        let last = &report.final_[&format!("g{:02}", n - 1)];
        let x = last.iter().find(|e| e.label.starts_with('x')).unwrap();
        assert_eq!(x.start_s, 6.0 * (n as f64 - 1.0));
        assert_eq!(report.duration, 6.0 * (n as f64 - 1.0) + 5.0);
        let stats = Stats::from_tree(&tree);
        let plan = Plan::new(&tree, &stats, &tree.methods_in_order()).unwrap();
        let central = plan.all_entries(&plan.all_times());
        assert_eq!(central, report.final_);
    }
}

#[test]
fn a_missing_peer_is_a_clear_failure() {
    let tree = paper();
    let cfg = AgentConfig { retransmit_s: 0.1, max_sends: 5, ..AgentConfig::default() };
    let uav = Agent::new("uav", tree, Criteria::default(), Box::new(FileEvaluator), cfg).unwrap();
    let mut bus = Bus::new(vec![uav], BusConfig::default());
    bus.start("uav");
    let mut steps = 0;
    while bus.step(100.0) && steps < 10_000 {
        steps += 1;
    }
    let failure = bus.events.iter().find_map(|(_, _, e)| match e {
        Event::Failed(f) => Some(f.clone()),
        _ => None,
    });
    assert_eq!(failure, Some(Failure::PeerUnreachable("ugv".into())));
    assert!(bus.now_s() < 2.0, "gave up at {}", bus.now_s());
}

#[test]
fn unknown_agent_is_rejected() {
    assert!(Agent::new("boat", paper(), Criteria::default(), Box::new(FileEvaluator), AgentConfig::default()).is_err());
}

#[test]
fn execution_follows_the_final_schedule() {
    let tree = paper();
    let durations: BTreeMap<String, f64> = tree
        .methods_in_order()
        .into_iter()
        .map(|m| (tree.label(m).to_string(), tree.method(m).unwrap().global_outcome().1.expected()))
        .collect();
    let ex = coordinate_and_execute(&tree, &Criteria::default(), BTreeMap::new(), BusConfig::default(), AgentConfig::default(), &|l| durations[l])
        .unwrap();
    for entries in ex.report.final_.values() {
        for e in entries.iter().filter(|e| e.label != "slack") {
            let t = ex.trace.iter().find(|t| t.0 == e.label).unwrap_or_else(|| panic!("{} never ran", e.label));
            // Messages take 10 ms per hop, so cross-agent starts may lag a little.
            assert!((t.2 - e.start_s).abs() < 0.25, "{} started {} planned {}", e.label, t.2, e.start_s);
        }
    }
}

#[test]
fn a_late_enabler_is_waited_for_and_rescheduled() {
    let tree = paper();
    let actual = |l: &str| match l {
        "ugv_drive_to_position" => 25.0,
        l => {
            let m = tree.find(l).unwrap();
            tree.method(m).unwrap().global_outcome().1.expected()
        }
    };
    let ex = coordinate_and_execute(&tree, &Criteria::default(), BTreeMap::new(), BusConfig::default(), AgentConfig::default(), &actual)
        .unwrap();
    let find = |l: &str| ex.trace.iter().find(|t| t.0 == l).cloned().unwrap();
    let drive = find("ugv_drive_to_position");
    let perch = find("uav_perch");
    assert!(perch.2 >= drive.3, "perch {} before drive end {}", perch.2, drive.3);
    assert!((drive.3 - 27.0).abs() < 0.1, "drive ended {}", drive.3);
    let missed = ex.events.iter().any(|(_, a, e)| a == "uav" && matches!(e, Event::CommitmentMissed { to, .. } if to == "uav_perch"));
    let rescheduled = ex.events.iter().any(|(_, a, e)| a == "uav" && matches!(e, Event::Rescheduled(_)));
    assert!(missed && rescheduled);
    // Release enables the UGV's last drive: it must wait for it too.
    assert!(find("ugv_drive_to_location").2 >= find("uav_release").3);
}

struct Slow;
impl Evaluator for Slow {
    fn evaluate(&mut self, tree: &Tree, method: NodeId) -> Option<Estimate> {
        let (q, d, c) = tree.method(method)?.global_outcome();
        Some(Estimate { quality: q.expected(), cost: c.expected(), duration_s: d.expected() * 2.0 })
    }
}

#[test]
fn owners_estimates_drive_the_schedule() {
    let tree = paper();
    let mut evs: BTreeMap<String, Box<dyn Evaluator>> = BTreeMap::new();
    evs.insert("ugv".into(), Box::new(Slow));
    let report = coordinate(&tree, &Criteria::default(), evs, BusConfig::default()).unwrap();
    let drive = report.final_["ugv"].iter().find(|e| e.label == "ugv_drive_to_position").unwrap();
    assert_eq!((drive.start_s, drive.end_s), (2.0, 32.0));
    let perch = report.final_["uav"].iter().find(|e| e.label == "uav_perch").unwrap();
    assert_eq!(perch.start_s, 32.0);
}

#[test]
fn redundant_methods_go_to_the_better_bidder() {
    let src = "root = \"r\"\nagents = [\"a\", \"b\"]\n[[task]]\nlabel = \"r\"\nqaf = \"q_min\"\nsubtasks = [\"m\", \"n\"]\n\
[[method]]\nlabel = \"m\"\nagent = [\"a\", \"b\"]\nduration_s = 4\n[[method]]\nlabel = \"n\"\nagent = \"a\"\nduration_s = 1\n";
    let tree = parse_toml("r.toml", src).unwrap();
    let mut evs: BTreeMap<String, Box<dyn Evaluator>> = BTreeMap::new();
    evs.insert("a".into(), Box::new(Slow));
    let report = coordinate(&tree, &Criteria::default(), evs, BusConfig { loss: 0.3, reorder: true, delay_s: (0.0, 0.05), seed: 3, duplicate: 0.1 }).unwrap();
    assert!(report.final_["b"].iter().any(|e| e.label == "m"), "{:?}", report.final_);
    assert!(!report.final_["a"].iter().any(|e| e.label == "m"));
}

#[test]
fn messages_serialise() {
    use taems::gpgp::{CommitmentKind, Envelope, Message};
    let m = Envelope { seq: 3, message: Message::Commitment { kind: CommitmentKind::Offer, from: "a".into(), to: "b".into(), round: 2, time_s: 1.5 } };
    let s = serde_json::to_string(&m).unwrap();
    assert_eq!(serde_json::from_str::<Envelope>(&s).unwrap(), m);
}
