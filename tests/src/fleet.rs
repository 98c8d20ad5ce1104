//! Helpers for coordination among many agents: the fleet trees, a lossy UDP mesh between
//! any number of links, MAVProxy routers, and a whole team of `AgentSession`s run to their
//! final schedules.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::rc::Rc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, RwLock};
use std::time::{Duration, Instant};

use companion::coordination::{AgentSession, LinkStats};
use taems::gpgp::{Event, ScheduleEntry, TrafficStats};
use tokio::net::UdpSocket;
use tokio::task::JoinHandle;

use crate::coordination::LossDice;
use crate::workspace_root;

/// Eight agents (uav1..uav4, ugv1..ugv4), four valves: see the file.
pub const FLEET8: &str = include_str!("../fixtures/fleet8.toml");
/// Four agents (uav1, uav2, ugv1, ugv2), two valves: see the file.
pub const FLEET4: &str = include_str!("../fixtures/fleet4.toml");

/// A UDP relay among `n` members that drops a share of the datagrams (seeded). Member `i`
/// is reached by the others at [`LossyMesh::front`]`(i)`; what member `j` sends there
/// arrives at member `i` from `front(j)`, so every member sees each other one at its own
/// address. Stops when dropped.
pub struct LossyMesh {
    fronts: Vec<SocketAddr>,
    members: Arc<RwLock<Vec<Option<SocketAddr>>>>,
    forwarded: Arc<AtomicU64>,
    dropped: Arc<AtomicU64>,
    tasks: Vec<JoinHandle<()>>,
}

impl LossyMesh {
    /// A mesh for `n` members dropping `loss` of the datagrams.
    pub async fn start(n: usize, loss: f64, seed: u64) -> Self {
        let mut sockets = Vec::with_capacity(n);
        for _ in 0..n {
            sockets.push(UdpSocket::bind("127.0.0.1:0").await.expect("bind mesh socket"));
        }
        let fronts: Vec<SocketAddr> = sockets.iter().map(|s| s.local_addr().expect("mesh address")).collect();
        let sockets = Arc::new(sockets);
        let members: Arc<RwLock<Vec<Option<SocketAddr>>>> = Arc::new(RwLock::new(vec![None; n]));
        let forwarded = Arc::new(AtomicU64::new(0));
        let dropped = Arc::new(AtomicU64::new(0));
        let tasks = (0..n)
            .map(|i| {
                let (sockets, members, fw, dr) = (sockets.clone(), members.clone(), forwarded.clone(), dropped.clone());
                tokio::spawn(async move {
                    // xorshift64, one stream per member: enough randomness for a loss pattern.
                    let mut dice = LossDice::new((seed ^ (0x9E37_79B9_7F4A_7C15u64.wrapping_mul(i as u64 + 1))) | 1);
                    let mut buf = vec![0u8; 65_536];
                    loop {
                        let Ok((len, from)) = sockets[i].recv_from(&mut buf).await else { continue };
                        let route = {
                            let m = members.read().unwrap_or_else(|e| e.into_inner());
                            let sender = m.iter().position(|a| *a == Some(from));
                            sender.filter(|&j| j != i).and_then(|j| m[i].map(|to| (j, to)))
                        };
                        let Some((j, to)) = route else { continue };
                        if dice.drops(loss) {
                            dr.fetch_add(1, Ordering::Relaxed);
                            continue;
                        }
                        fw.fetch_add(1, Ordering::Relaxed);
                        let _ = sockets[j].send_to(&buf[..len], to).await;
                    }
                })
            })
            .collect();
        Self { fronts, members, forwarded, dropped, tasks }
    }

    /// Where the other members reach member `i`.
    pub fn front(&self, i: usize) -> SocketAddr {
        self.fronts[i]
    }

    /// Where member `i` reaches every other member.
    pub fn fronts_except(&self, i: usize) -> Vec<SocketAddr> {
        self.fronts.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, a)| *a).collect()
    }

    /// Member `i` sends from and receives at `addr`.
    pub fn join(&self, i: usize, addr: SocketAddr) {
        self.members.write().unwrap_or_else(|e| e.into_inner())[i] = Some(addr);
    }

    /// (forwarded, dropped) datagrams so far.
    pub fn counts(&self) -> (u64, u64) {
        (self.forwarded.load(Ordering::Relaxed), self.dropped.load(Ordering::Relaxed))
    }
}

impl Drop for LossyMesh {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

/// A free UDP port of 127.0.0.1 (for programs that must be told one, like MAVProxy).
pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").and_then(|s| s.local_addr()).expect("free port").port()
}

/// A child process killed on drop, so a failing test leaves nothing running.
pub struct Router(Child);

impl Drop for Router {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// MAVProxy (from the venv scripts/test makes) listening at 127.0.0.1:`master_port` and
/// forwarding what arrives there to every `out`, and what comes back from an out to the
/// master's senders; run in `dir` (it writes its state there).
pub fn mavproxy_router(master_port: u16, outs: &[SocketAddr], dir: &Path) -> Router {
    let mavproxy = workspace_root().join(".venv/bin/mavproxy.py");
    assert!(mavproxy.exists(), "{} missing: scripts/test creates the venv", mavproxy.display());
    let mut command = Command::new(mavproxy);
    command.arg(format!("--master=udpin:127.0.0.1:{master_port}"));
    for out in outs {
        command.arg(format!("--out=udpout:{out}"));
    }
    command
        .args(["--daemon", "--no-state", "--nowait", "--streamrate=-1"])
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    Router(command.spawn().expect("start mavproxy"))
}

/// One agent's final schedule in a team run.
#[derive(Debug, Clone)]
pub struct TeamFinal {
    /// Seconds from the start of the run to this final schedule.
    pub after_s: f64,
    /// Replanning epoch.
    pub epoch: u32,
    /// (task, chosen child) pairs.
    pub alternative: Vec<(String, String)>,
    /// The schedule.
    pub entries: Vec<ScheduleEntry>,
}

/// What a team run did.
pub struct TeamRun {
    /// Every agent's final schedule.
    pub finals: BTreeMap<String, TeamFinal>,
    /// Each agent's link counters when everyone had agreed.
    pub links: BTreeMap<String, LinkStats>,
    /// Each agent's own traffic (messages, retransmissions, acknowledgements).
    pub agents: BTreeMap<String, TrafficStats>,
    /// The sessions, still up (dropping them ends their links).
    pub sessions: Vec<AgentSession>,
}

impl TeamRun {
    /// Seconds from the start to the last final schedule.
    pub fn agreed_after_s(&self) -> f64 {
        self.finals.values().map(|f| f.after_s).fold(0.0, f64::max)
    }

    /// Link counters added up over the team.
    pub fn link_totals(&self) -> LinkStats {
        let mut t = LinkStats::default();
        for s in self.links.values() {
            t.frames_sent += s.frames_sent;
            t.frames_accepted += s.frames_accepted;
            t.retransmissions += s.retransmissions;
            t.duplicates += s.duplicates;
            t.not_for_us += s.not_for_us;
            t.envelopes_delivered += s.envelopes_delivered;
            t.dropped += s.dropped;
        }
        t
    }

    /// Agent traffic added up over the team.
    pub fn agent_totals(&self) -> TrafficStats {
        let mut t = TrafficStats::default();
        for s in self.agents.values() {
            t.messages += s.messages;
            t.retransmissions += s.retransmissions;
            t.acks += s.acks;
        }
        t
    }
}

type Finals = Rc<RefCell<BTreeMap<String, TeamFinal>>>;

/// Runs every session (on this thread: agents need not be `Send`) until each has its final
/// schedule; `initiator` starts. Every session keeps being served until all have agreed,
/// so nobody waits for an acknowledgement that a finished peer would never send. Fails
/// with what happened if an agent fails or `timeout` passes.
pub async fn run_team(sessions: Vec<AgentSession>, initiator: &str, timeout: Duration) -> Result<TeamRun, String> {
    let local = tokio::task::LocalSet::new();
    let n = sessions.len();
    let finals: Finals = Rc::new(RefCell::new(BTreeMap::new()));
    let started = Instant::now();
    let deadline = started + timeout;
    let sessions = local
        .run_until(async {
            let handles: Vec<_> = sessions
                .into_iter()
                .map(|s| {
                    let start = s.agent().name() == initiator;
                    tokio::task::spawn_local(serve(s, start, finals.clone(), n, started, deadline))
                })
                .collect();
            let mut out = Vec::with_capacity(n);
            for h in handles {
                out.push(h.await.map_err(|e| format!("session task: {e}"))??);
            }
            Ok::<_, String>(out)
        })
        .await?;
    let links = sessions.iter().map(|s| (s.agent().name().to_string(), s.link().stats())).collect();
    let agents = sessions.iter().map(|s| (s.agent().name().to_string(), s.agent().traffic())).collect();
    let finals = finals.borrow().clone();
    Ok(TeamRun { finals, links, agents, sessions })
}

async fn serve(mut session: AgentSession, start: bool, finals: Finals, n: usize, started: Instant, deadline: Instant) -> Result<AgentSession, String> {
    let name = session.agent().name().to_string();
    if start {
        session.start();
    }
    while finals.borrow().len() < n {
        if Instant::now() > deadline {
            let have: Vec<String> = finals.borrow().keys().cloned().collect();
            return Err(format!("no agreement in time: final schedules of {have:?} only; {name} in {:?}", session.agent().stage()));
        }
        // Woken at least every 100 ms to see whether the others are done.
        match tokio::time::timeout(Duration::from_millis(100), session.next_event()).await {
            Ok(Ok(Event::FinalSchedule { entries, alternative, epoch })) => {
                let f = TeamFinal { after_s: started.elapsed().as_secs_f64(), epoch, alternative, entries };
                finals.borrow_mut().insert(name.clone(), f);
            }
            Ok(Ok(Event::Failed(f))) => return Err(format!("{name} failed: {f}")),
            Ok(Ok(_)) | Err(_) => {}
            Ok(Err(e)) => return Err(format!("{name}: session error: {e}")),
        }
    }
    Ok(session)
}
