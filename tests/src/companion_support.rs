//! Helpers for the companion's end-to-end tests: a lossy UDP relay, and an
//! in-process companion runtime. (The SITL process is [`crate::sitl::Sitl`].)

use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use companion::link::{FrameDecoder, LinkAddress};
use companion::runtime::{Companion, CompanionConfig, SITL_BASE_PORT};
use mavlink::dialects::ardupilotmega::MavMessage;
use world::Scenario;
use tokio::net::UdpSocket;

/// A UDP relay between a companion and a SITL port that drops a share of the
/// datagrams each way (seeded, repeatable), and counts what the companion sent.
pub struct LossyRelay {
    pub port: u16,
    stop: Arc<AtomicBool>,
    /// Datagrams from the companion that carried anything but HEARTBEAT, while `counting`.
    pub commands_seen: Arc<AtomicU64>,
    pub counting: Arc<AtomicBool>,
    task: tokio::task::JoinHandle<()>,
}

impl LossyRelay {
    /// Relays 127.0.0.1:`port` <-> 127.0.0.1:`sitl_port`, dropping `drop_share` of datagrams each way.
    pub async fn start(port: u16, sitl_port: u16, drop_share: f64, seed: u64) -> LossyRelay {
        let front = UdpSocket::bind(("127.0.0.1", port)).await.expect("relay front port");
        let back = UdpSocket::bind(("127.0.0.1", 0)).await.expect("relay back socket");
        let sitl: SocketAddr = ([127, 0, 0, 1], sitl_port).into();
        let stop = Arc::new(AtomicBool::new(false));
        let commands_seen = Arc::new(AtomicU64::new(0));
        let counting = Arc::new(AtomicBool::new(false));
        let (s, c, k) = (stop.clone(), commands_seen.clone(), counting.clone());
        let task = tokio::spawn(async move {
            let mut rng = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
            let mut drop = move || {
                // xorshift64*: enough randomness for dropping packets.
                rng ^= rng >> 12;
                rng ^= rng << 25;
                rng ^= rng >> 27;
                let r = rng.wrapping_mul(0x2545_F491_4F6C_DD1D);
                ((r >> 11) as f64 / (1u64 << 53) as f64) < drop_share
            };
            let mut companion: Option<SocketAddr> = None;
            let mut a = vec![0u8; 65_536];
            let mut b = vec![0u8; 65_536];
            while !s.load(Ordering::Relaxed) {
                tokio::select! {
                    r = front.recv_from(&mut a) => if let Ok((n, from)) = r {
                        companion = Some(from);
                        if k.load(Ordering::Relaxed) && carries_non_heartbeat(&a[..n]) {
                            c.fetch_add(1, Ordering::Relaxed);
                        }
                        if !drop() { let _ = back.send_to(&a[..n], sitl).await; }
                    },
                    r = back.recv_from(&mut b) => if let Ok((n, _)) = r {
                        if let Some(to) = companion && !drop() { let _ = front.send_to(&b[..n], to).await; }
                    },
                    _ = tokio::time::sleep(Duration::from_millis(100)) => {}
                }
            }
        });
        LossyRelay { port, stop, commands_seen, counting, task }
    }
}

fn carries_non_heartbeat(datagram: &[u8]) -> bool {
    let mut d = FrameDecoder::new();
    d.push(datagram);
    let mut any = false;
    while let Some(f) = d.next_frame::<MavMessage>() {
        any |= f.message_id() != 0;
    }
    any
}

impl Drop for LossyRelay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        self.task.abort();
    }
}

/// An in-process companion runtime for vehicle `name` of the built-in yard, its
/// autopilot at `udpout:127.0.0.1:port` as system `sysid`, optionally recording a tlog.
pub fn companion(port: u16, name: &str, sysid: u8, tlog: Option<&Path>) -> Companion {
    let config = CompanionConfig {
        scenario: Scenario::builtin(),
        vehicle: name.into(),
        connect: Some(LinkAddress::UdpOut { host: "127.0.0.1".into(), port }),
        base_port: SITL_BASE_PORT,
        links: Vec::new(),
        forward: false,
        tlog: tlog.map(Path::to_path_buf),
        sysid: Some(sysid),
    };
    Companion::start(config).expect("the companion starts")
}

/// [`companion`], once its autopilot answers and its position in the world is known
/// (bounded waits; panics otherwise).
pub async fn connected(port: u16, name: &str, sysid: u8, tlog: Option<&Path>) -> Companion {
    let c = companion(port, name, sysid, tlog);
    c.vehicle.wait_connected(Duration::from_secs(30)).await.expect("the SITL's autopilot answers");
    c.vehicle.wait_for("a local position", Duration::from_secs(30), |t| t.local.is_some()).await.expect("local position");
    c
}
