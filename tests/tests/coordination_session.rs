//! Two GPGP agents, each in its own `AgentSession` over a real UDP coordination link with
//! 20 % of the datagrams dropped, reach the same schedules as the same agents exchanging
//! their envelopes directly in memory; and a peer that vanishes mid-negotiation makes the
//! other fail cleanly within 5 s.

use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

use companion::coordination::AgentSession;
use mission_tests::coordination::*;
use taems::dtc::Criteria;
use taems::gpgp::{Agent, AgentConfig, Event, FileEvaluator, ScheduleEntry};

/// The paper's worked example (section 4): methods, durations, cross-agent enables.
const TREE: &str = r#"
mission = "valve"
agents = ["uav", "ugv"]

[[task]]
label = "valve"
qaf = "q_sum_all"
subtasks = ["a1", "a2", "a3", "a4", "a5", "a6", "a7", "a8", "a9", "a10", "a11", "g1", "g2", "g3", "g4"]

[[method]]
label = "a1"
name = "Position above UGV"
agent = "uav"
quality = 1
duration_s = 0
cost = 0

[[method]]
label = "a2"
name = "Land on UGV"
agent = "uav"
quality = 1
duration_s = 2
cost = 1

[[method]]
label = "a3"
name = "UAV stand still"
agent = "uav"
quality = 1
duration_s = 0
cost = 0

[[method]]
label = "a4"
name = "Perch"
agent = "uav"
quality = 1
duration_s = 1
cost = 1

[[method]]
label = "a5"
name = "Position above UGV"
agent = "uav"
quality = 1
duration_s = 1
cost = 1

[[method]]
label = "a6"
name = "Land on UGV"
agent = "uav"
quality = 1
duration_s = 2
cost = 1

[[method]]
label = "a7"
name = "Release"
agent = "uav"
quality = 1
duration_s = 1
cost = 1

[[method]]
label = "a8"
name = "UAV stand still"
agent = "uav"
quality = 1
duration_s = 0
cost = 0

[[method]]
label = "a9"
name = "Position above UGV"
agent = "uav"
quality = 1
duration_s = 1
cost = 1

[[method]]
label = "a10"
name = "Grip valve"
agent = "uav"
quality = 1
duration_s = 10
cost = 1

[[method]]
label = "a11"
name = "Turn left"
agent = "uav"
quality = 1
duration_s = 15
cost = 1

[[method]]
label = "g1"
name = "UGV stand still"
agent = "ugv"
quality = 1
duration_s = 0
cost = 0

[[method]]
label = "g2"
name = "UGV drive to position"
agent = "ugv"
quality = 1
duration_s = 15
cost = 5

[[method]]
label = "g3"
name = "UGV stand still"
agent = "ugv"
quality = 1
duration_s = 0
cost = 0

[[method]]
label = "g4"
name = "UGV drive to location"
agent = "ugv"
quality = 1
duration_s = 1
cost = 1

[[nle]]
label = "landed_enables_drive"
kind = "enables"
from = "a2"
to = "g2"

[[nle]]
label = "arrived_enables_perch"
kind = "enables"
from = "g2"
to = "a4"

[[nle]]
label = "released_enables_drive"
kind = "enables"
from = "a7"
to = "g4"
"#;

fn agent(name: &str) -> Agent {
    let tree = taems::format::parse_toml("paper.toml", TREE).expect("tree parses");
    let config = AgentConfig { retransmit_s: 1.0, ..AgentConfig::default() };
    Agent::new(name, tree, Criteria::default(), Box::new(FileEvaluator), config).expect("agent")
}

/// Final schedules of both agents, exchanging envelopes directly (no loss, no delay).
fn in_memory() -> BTreeMap<String, Vec<ScheduleEntry>> {
    let mut agents: BTreeMap<String, Agent> = ["uav", "ugv"].iter().map(|n| (n.to_string(), agent(n))).collect();
    let mut finals = BTreeMap::new();
    let mut now = 0.0;
    agents.get_mut("uav").expect("uav").start(now);
    let mut queue = VecDeque::new();
    for _ in 0..100_000 {
        for (name, a) in agents.iter_mut() {
            while let Some(t) = a.poll_transmit() {
                queue.push_back((name.clone(), t));
            }
            while let Some(e) = a.poll_event() {
                if let Event::FinalSchedule { entries, .. } = e {
                    finals.insert(name.clone(), entries);
                }
            }
        }
        if finals.len() == 2 {
            return finals;
        }
        match queue.pop_front() {
            Some((from, t)) => agents.get_mut(&t.to).expect("peer").handle_message(now, &from, t.envelope),
            None => {
                now += 0.05;
                for a in agents.values_mut() {
                    a.handle_timeout(now);
                }
            }
        }
    }
    panic!("in-memory coordination did not finish: {finals:?}");
}

/// Runs `session` to its final schedule and hands the session back: dropping it
/// at once would silence its link while the other side may still be waiting for
/// an acknowledgement (a vehicle goes on to execute; a test must linger too).
async fn final_schedule(mut session: AgentSession, initiator: bool) -> (Vec<ScheduleEntry>, AgentSession) {
    if initiator {
        session.start();
    }
    let deadline = tokio::time::Instant::now() + Duration::from_secs(120);
    loop {
        match tokio::time::timeout_at(deadline, session.next_event()).await {
            Ok(Ok(Event::FinalSchedule { entries, .. })) => return (entries, session),
            Ok(Ok(Event::Failed(f))) => panic!("{} failed: {f}", session.agent().name()),
            Ok(Ok(_)) => {}
            Ok(Err(e)) => panic!("session error: {e}"),
            Err(_) => panic!("{} reached no final schedule in 120 s", session.agent().name()),
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn same_schedules_over_udp_with_20_percent_loss_as_in_memory() {
    let expected = in_memory();
    let ugv_link = link("ugv", 2, vec![], None).await;
    let relay = LossyRelay::start(0.2, 11, ugv_link.local_addr()).await;
    let uav_link = link("uav", 1, vec![relay.a_side()], None).await;
    // Agents are not Send (their evaluators need not be): drive both from this task.
    let ((uav_final, _uav), (ugv_final, _ugv)) = tokio::join!(
        final_schedule(AgentSession::new(agent("uav"), uav_link), true),
        final_schedule(AgentSession::new(agent("ugv"), ugv_link), false)
    );
    let (forwarded, dropped) = relay.counts();
    eprintln!("relay forwarded {forwarded}, dropped {dropped}");
    assert!(dropped > 0);
    assert_eq!(uav_final, expected["uav"], "uav final schedule");
    assert_eq!(ugv_final, expected["ugv"], "ugv final schedule");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_signing_a_third_party_forging_commitments_and_awards_changes_nothing() {
    let expected = in_memory();
    let key = [0x6b; 32];
    let ugv_link = link("ugv", 2, vec![], Some(key)).await;
    let uav_link = link("uav", 1, vec![ugv_link.local_addr()], Some(key)).await;
    let (uav_addr, ugv_addr) = (uav_link.local_addr(), ugv_link.local_addr());
    // All through the negotiation, a third party tells each side, posing as the
    // other, that the UGV's arrival commitment was met and that it won the perch:
    // unsigned, and signed with a key of its own.
    let forging = tokio::spawn(async move {
        let (as_ugv, as_uav) = (Forger::new(PEER_EPOCH_BASE + 2).await, Forger::new(PEER_EPOCH_BASE + 1).await);
        for round in 0..150u32 {
            let key = if round % 2 == 0 { None } else { Some([0x11; 32]) };
            as_ugv.inject_about(uav_addr, 2, 1, key, ("g2", "a4"), 1).await;
            as_uav.inject_about(ugv_addr, 1, 2, key, ("a2", "g2"), 1).await;
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    });
    let ((uav_final, uav), (ugv_final, ugv)) = tokio::join!(
        final_schedule(AgentSession::new(agent("uav"), uav_link), true),
        final_schedule(AgentSession::new(agent("ugv"), ugv_link), false)
    );
    forging.abort();
    assert_eq!(uav_final, expected["uav"], "uav final schedule");
    assert_eq!(ugv_final, expected["ugv"], "ugv final schedule");
    let (us, gs) = (uav.link().stats(), ugv.link().stats());
    eprintln!("uav {us:?}; ugv {gs:?}");
    assert!(us.rejected_unsigned + us.rejected_bad_signature > 0, "the forgeries reached the uav and were counted: {us:?}");
    assert!(gs.rejected_unsigned + gs.rejected_bad_signature > 0, "the forgeries reached the ugv and were counted: {gs:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_peer_killed_mid_negotiation_fails_the_other_within_5_s() {
    let ugv_link = link("ugv", 2, vec![], None).await;
    let uav_link = link("uav", 1, vec![ugv_link.local_addr()], None).await;
    let mut uav = AgentSession::new(agent("uav"), uav_link);
    // The UGV's agent never answers the goal (it is killed before it can), but its link
    // announced the peer; then the whole UGV side disappears.
    let ugv_session = AgentSession::new(agent("ugv"), ugv_link);
    let up = tokio::time::Instant::now() + Duration::from_secs(10);
    while uav.link().peers().await.expect("peers").is_empty() {
        assert!(tokio::time::Instant::now() < up, "ugv never came up");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    uav.start();
    drop(ugv_session);
    let killed = Instant::now();
    loop {
        match tokio::time::timeout(Duration::from_secs(10), uav.next_event()).await {
            Ok(Ok(Event::Failed(f))) => {
                let after = killed.elapsed();
                eprintln!("uav failed after {:.2} s: {f}", after.as_secs_f64());
                assert!(after < Duration::from_secs(5), "failure reported after {after:?}");
                return;
            }
            Ok(Ok(_)) => {}
            Ok(Err(e)) => panic!("session error: {e}"),
            Err(_) => panic!("no failure within 10 s of the peer vanishing"),
        }
    }
}
