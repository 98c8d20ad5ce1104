//! Helpers for the companion's end-to-end tests: the SITL as a child process that
//! dies with the test, a lossy UDP relay, and an in-process companion.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use companion::link::{FrameDecoder, HubBuilder, LinkAddress};
use companion::primitives::{Executor, SafetyPolicy};
use companion::vehicle::{CoreConfig, Vehicle};
use mavlink::dialects::ardupilotmega::MavMessage;
use tokio::net::UdpSocket;

/// The SITL binary, killed when dropped (also when the test panics).
pub struct Sitl {
    child: Child,
    pub base_port: u16,
    pub summary: PathBuf,
}

impl Sitl {
    /// Starts `sitl --base-port base_port --speedup speedup` on the built-in yard (plus `extra` args).
    pub fn start(base_port: u16, speedup: f64, extra: &[&str]) -> Sitl {
        let dir = std::env::temp_dir().join(format!("companion-e2e-{}-{base_port}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let summary = dir.join("summary.json");
        let _ = std::fs::remove_file(&summary);
        let child = Command::new(crate::binary("sitl"))
            .args(["--base-port", &base_port.to_string(), "--speedup", &speedup.to_string(), "--summary"])
            .arg(&summary)
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("the sitl binary starts");
        Sitl { child, base_port, summary }
    }

    /// The UDP port of vehicle `index` (file order).
    pub fn port(&self, index: usize) -> u16 {
        self.base_port + 10 * index as u16
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Freezes (SIGSTOP) or thaws (SIGCONT) the SITL: the autopilots go silent.
    pub fn pause(&self, paused: bool) {
        let sig = if paused { "-STOP" } else { "-CONT" };
        let ok = Command::new("kill").args([sig, &self.child.id().to_string()]).status().map(|s| s.success());
        assert!(matches!(ok, Ok(true)), "kill {sig} failed");
    }

    /// Stops the SITL with SIGTERM and reads its summary JSON (bounded wait).
    pub fn stop_and_summarise(mut self) -> serde_json::Value {
        let _ = Command::new("kill").args(["-CONT", &self.child.id().to_string()]).status();
        let _ = Command::new("kill").args(["-TERM", &self.child.id().to_string()]).status();
        for _ in 0..100 {
            if let Ok(Some(_)) = self.child.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let text = std::fs::read_to_string(&self.summary).unwrap_or_else(|e| panic!("no SITL summary at {}: {e}", self.summary.display()));
        serde_json::from_str(&text).expect("the summary is JSON")
    }
}

impl Drop for Sitl {
    fn drop(&mut self) {
        let _ = Command::new("kill").args(["-CONT", &self.child.id().to_string()]).status();
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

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

/// An in-process companion for one vehicle: its vehicle handle and executor.
pub struct TestCompanion {
    pub vehicle: Vehicle,
    pub executor: Executor,
    pub hub: companion::link::Hub,
}

/// Connects a companion to `udpout:127.0.0.1:port` as system `sysid`, optionally recording a tlog.
pub fn companion(port: u16, sysid: u8, holonomic: bool, tlog: Option<&Path>) -> TestCompanion {
    let mut hub = HubBuilder::new();
    let link = hub.link(LinkAddress::UdpOut { host: "127.0.0.1".into(), port });
    hub.tlog(tlog.map(Path::to_path_buf));
    let hub = hub.start::<MavMessage>().expect("hub starts");
    let vehicle =
        Vehicle::spawn(&hub, link, CoreConfig { system_id: Some(sysid), holonomic_ugv: holonomic, ..CoreConfig::default() });
    let executor = Executor::new(vehicle.clone(), SafetyPolicy::default());
    TestCompanion { vehicle, executor, hub }
}
