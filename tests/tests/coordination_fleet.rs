//! GPGP among many agents over MAVLink: eight `AgentSession`s, each on its own UDP
//! coordination link of 127.0.0.1, all their traffic through a mesh relay dropping 20 % of
//! the datagrams, reach the same alternative and final schedules as the same eight agents
//! on the in-memory bus, on a fixture tree and on the mission generated for a random fleet
//! yard; and four sessions that reach each other only through MAVProxy (one router per
//! vehicle, forwarding to the other three) do the same.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use companion::coordination::{AgentSession, CoordinationLink};
use companion::fleet::plan::fleet_mission;
use companion::mission::geometry::default_plan_options;
use nalgebra::Vector3;
use world::generate::{YardOptions, random_fleet_yard};
use mission_tests::coordination::link;
use mission_tests::fleet::{FLEET4, FLEET8, LossyMesh, TeamRun, free_udp_port, mavproxy_router, run_team};
use mission_tests::sitl::scratch_dir;
use taems::dtc::Criteria;
use taems::gpgp::{Agent, AgentConfig, FileEvaluator};
use taems::sim::{BusConfig, Report, coordinate_with};
use taems::Tree;

/// The link below delivers reliably; the agents' own retransmission is a slow backstop.
fn config() -> AgentConfig {
    AgentConfig { retransmit_s: 1.0, ..AgentConfig::default() }
}

fn tree(src: &str) -> Tree {
    taems::format::parse_toml("fleet.toml", src).expect("fleet tree parses")
}

/// The same agents on the in-memory bus (no loss).
fn in_memory(tree: &Tree, criteria: &Criteria) -> Report {
    let started = Instant::now();
    let report = coordinate_with(tree, criteria, BTreeMap::new(), BusConfig::default(), config()).expect("in memory");
    eprintln!("in memory: {} agents agreed in {:.1} ms wall", tree.agents.len(), started.elapsed().as_secs_f64() * 1000.0);
    report
}

fn sessions(tree: &Tree, criteria: &Criteria, links: Vec<CoordinationLink>) -> Vec<AgentSession> {
    tree.agents
        .iter()
        .zip(links)
        .map(|(name, link)| {
            let agent = Agent::new(name, tree.clone(), criteria.clone(), Box::new(FileEvaluator), config()).expect("agent");
            AgentSession::new(agent, link)
        })
        .collect()
}

/// Waits (bounded) until every link sees every other agent.
async fn all_up(tree: &Tree, links: &mut [CoordinationLink], timeout: Duration) {
    for (name, link) in tree.agents.iter().zip(links.iter_mut()) {
        let others: Vec<&str> = tree.agents.iter().filter(|a| *a != name).map(String::as_str).collect();
        let early = link.wait_for_agents(&others, timeout).await.unwrap_or_else(|e| panic!("{name} does not see the team: {e}"));
        assert!(early.is_empty(), "{name}: envelopes before any agent ran: {early:?}");
    }
}

/// Same alternative and, for every agent, the same schedule as in memory (to 1 µs).
fn assert_same_as_in_memory(run: &TeamRun, want: &Report, what: &str) {
    assert_eq!(run.finals.len(), want.final_.len(), "{what}");
    for (agent, f) in &run.finals {
        assert_eq!(f.epoch, 0, "{what}: {agent} replanned");
        let alternative: BTreeMap<String, String> = f.alternative.iter().cloned().collect();
        assert_eq!(alternative, want.alternative, "{what}: {agent}'s alternative");
        let expected = &want.final_[agent];
        let labels = |v: &[taems::gpgp::ScheduleEntry]| v.iter().map(|e| e.label.clone()).collect::<Vec<_>>();
        assert_eq!(labels(&f.entries), labels(expected), "{what}: {agent}'s schedule");
        for (g, w) in f.entries.iter().zip(expected) {
            assert!((g.start_s - w.start_s).abs() < 1e-6 && (g.end_s - w.end_s).abs() < 1e-6, "{what}: {agent}: {g:?} vs {w:?}");
        }
    }
}

fn report(run: &TeamRun, what: &str) {
    let (l, a) = (run.link_totals(), run.agent_totals());
    eprintln!(
        "{what}: agreed {:.2} s after the start; agents sent {} messages ({} retransmitted) and {} acks; links sent {} frames ({} retransmitted), delivered {} envelopes, {} duplicates",
        run.agreed_after_s(),
        a.messages,
        a.retransmissions,
        a.acks,
        l.frames_sent,
        l.retransmissions,
        l.envelopes_delivered,
        l.duplicates
    );
}

/// The agents of `tree`, each on its own UDP link, through a mesh dropping 20 % of the
/// datagrams, agree as the same agents do in memory.
async fn over_udp_with_20_percent_loss(tree: &Tree, criteria: &Criteria, what: &str) -> Report {
    let want = in_memory(tree, criteria);
    let mesh = LossyMesh::start(tree.agents.len(), 0.2, 17).await;
    let mut links = Vec::new();
    for (i, name) in tree.agents.iter().enumerate() {
        let l = link(name, i as u8 + 1, mesh.fronts_except(i), None).await;
        mesh.join(i, l.local_addr());
        links.push(l);
    }
    let discovery = Instant::now();
    all_up(tree, &mut links, Duration::from_secs(30)).await;
    eprintln!("{} links up in {:.2} s", links.len(), discovery.elapsed().as_secs_f64());
    let run = run_team(sessions(tree, criteria, links), &tree.agents[0], Duration::from_secs(120)).await.unwrap_or_else(|e| panic!("{e}"));
    let (forwarded, dropped) = mesh.counts();
    report(&run, what);
    eprintln!("mesh forwarded {forwarded} datagrams, dropped {dropped} ({:.1} %)", 100.0 * dropped as f64 / (forwarded + dropped).max(1) as f64);
    assert!(dropped > 0 && run.link_totals().retransmissions > 0);
    assert_same_as_in_memory(&run, &want, what);
    assert!(run.agreed_after_s() < 60.0);
    want
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn eight_sessions_over_udp_with_20_percent_loss_agree_with_memory() {
    let tree = tree(FLEET8);
    assert_eq!(tree.agents.len(), 8);
    over_udp_with_20_percent_loss(&tree, &Criteria::default(), "8 agents over UDP, 20 % loss").await;
}

/// The mission `companion plan --emit-mission` generates for a random yard of 4 UAVs,
/// 4 UGVs and 3 valves, and the energy of the plan behind it.
fn generated_fleet_mission() -> (Tree, f64) {
    let options = YardOptions { size: Vector3::new(100.0, 100.0, 20.0), ..YardOptions::default() };
    let scenario = random_fleet_yard(1, 60, 4, 4, 3, &options);
    let started = Instant::now();
    let m = fleet_mission(&scenario, &default_plan_options(), Duration::from_secs(60)).expect("the fleet is planned");
    eprintln!("generated the mission in {:.2} s: energy {:.1}, proven {}", started.elapsed().as_secs_f64(), m.energy, m.proven);
    assert!(m.proven, "the plan is not proven, so the tree is not the least one's");
    (tree(&m.toml), m.energy)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn eight_sessions_agree_on_a_generated_fleet_mission_over_udp_with_20_percent_loss() {
    let (tree, energy) = generated_fleet_mission();
    assert_eq!(tree.agents.len(), 8, "{:?}", tree.agents);
    let methods = tree.methods_in_order().len();
    // The companions' default criteria: every valve, the least energy, then the shortest.
    let criteria = companion::mission::load_criteria(None).expect("the built-in criteria");
    let want = over_udp_with_20_percent_loss(&tree, &criteria, &format!("8 agents on a generated mission of {methods} methods, over UDP with 20 % loss")).await;
    // What they agree on is the plan the search found, every valve turned.
    assert!((want.cost - energy).abs() < 1e-6 * energy, "agreed {} against the plan's {energy}", want.cost);
    assert_eq!(want.alternative.len(), 3, "{:?}", want.alternative);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn four_sessions_through_mavproxy_routers_agree_with_memory() {
    let tree = tree(FLEET4);
    assert_eq!(tree.agents.len(), 4);
    let want = in_memory(&tree, &Criteria::default());
    let dir = scratch_dir("coord_fleet_mavproxy");
    // Each vehicle's companion talks to its own MAVProxy only; each MAVProxy forwards to
    // the other companions, and what they answer goes back through it.
    let masters: Vec<u16> = tree.agents.iter().map(|_| free_udp_port()).collect();
    let mut links = Vec::new();
    for (i, name) in tree.agents.iter().enumerate() {
        let router = format!("127.0.0.1:{}", masters[i]).parse().expect("address");
        links.push(link(name, i as u8 + 1, vec![router], None).await);
    }
    let addrs: Vec<_> = links.iter().map(CoordinationLink::local_addr).collect();
    let _routers: Vec<_> = (0..links.len())
        .map(|i| {
            let outs: Vec<_> = addrs.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, a)| *a).collect();
            let d = dir.join(&tree.agents[i]);
            std::fs::create_dir_all(&d).expect("router dir");
            mavproxy_router(masters[i], &outs, &d)
        })
        .collect();
    let discovery = Instant::now();
    // MAVProxy takes a while to start on a busy machine.
    all_up(&tree, &mut links, Duration::from_secs(90)).await;
    eprintln!("4 links up through 4 MAVProxy routers in {:.2} s", discovery.elapsed().as_secs_f64());
    let run = run_team(sessions(&tree, &Criteria::default(), links), "uav1", Duration::from_secs(60)).await.unwrap_or_else(|e| panic!("{e}"));
    report(&run, "4 agents through MAVProxy");
    // Every router sends each frame to all its outs: the others see the copies not for them.
    assert!(run.link_totals().not_for_us > 0);
    assert_same_as_in_memory(&run, &want, "4 agents through MAVProxy");
    let _ = std::fs::remove_dir_all(&dir);
}
