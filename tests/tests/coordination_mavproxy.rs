//! Coordination traffic relayed by MAVProxy (`--master udpin:... --out udpout:...`) still
//! gets through, in both directions; and two `companion run` processes that see each
//! other only through MAVProxy and a lossy relay agree on `companion plan`'s schedules
//! and carry out the mission on the SITL (the UAV following the deck by the state the
//! UGV's companion streams through the same relay).

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use mission_tests::coordination::*;
use mission_tests::sitl::{Sitl, scratch_dir};
use mission_tests::{assert_same_schedule, binary, workspace_root};

/// Kills the child on drop, so a failing test leaves nothing running.
struct KillOnDrop(Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").and_then(|s| s.local_addr()).expect("free port").port()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn envelopes_get_through_mavproxy_as_a_router() {
    let mut ugv = link("ugv", 2, vec![], None).await;
    let master_port = free_udp_port();
    let state_dir = std::env::temp_dir().join(format!("coord-mavproxy-{}", std::process::id()));
    std::fs::create_dir_all(&state_dir).expect("temp dir");
    let mavproxy = workspace_root().join(".venv/bin/mavproxy.py");
    assert!(mavproxy.exists(), "{} missing: scripts/test creates the venv", mavproxy.display());
    let _router = KillOnDrop(
        Command::new(mavproxy)
            .arg(format!("--master=udpin:127.0.0.1:{master_port}"))
            .arg(format!("--out=udpout:{}", ugv.local_addr()))
            .args(["--daemon", "--no-state", "--nowait", "--streamrate=-1"])
            .current_dir(&state_dir)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start mavproxy"),
    );
    let mut uav = link("uav", 1, vec![format!("127.0.0.1:{master_port}").parse().expect("addr")], None).await;

    // MAVProxy takes a while to start on a busy machine.
    uav.wait_for_agents(&["ugv"], Duration::from_secs(90)).await.expect("ugv seen through mavproxy");
    ugv.wait_for_agents(&["uav"], Duration::from_secs(30)).await.expect("uav seen through mavproxy");
    let to_ugv = sample_envelopes(40);
    let to_uav = sample_envelopes(20);
    for e in &to_ugv {
        uav.send_to_agent("ugv", e.clone()).await.expect("send");
    }
    for e in &to_uav {
        ugv.send_to_agent("uav", e.clone()).await.expect("send");
    }
    assert_eq!(receive(&mut ugv, to_ugv.len(), Duration::from_secs(60)).await, to_ugv);
    assert_eq!(receive(&mut uav, to_uav.len(), Duration::from_secs(60)).await, to_uav);
    eprintln!("through mavproxy: uav {:?}; ugv {:?}", uav.stats(), ugv.stats());
    let _ = std::fs::remove_dir_all(&state_dir);
}

/// MAVProxy routing between `master_port` and `out`, started from `dir`.
fn mavproxy_router(master_port: u16, out: std::net::SocketAddr, dir: &std::path::Path) -> KillOnDrop {
    let mavproxy = workspace_root().join(".venv/bin/mavproxy.py");
    assert!(mavproxy.exists(), "{} missing: scripts/test creates the venv", mavproxy.display());
    KillOnDrop(
        Command::new(mavproxy)
            .arg(format!("--master=udpin:127.0.0.1:{master_port}"))
            .arg(format!("--out=udpout:{out}"))
            .args(["--daemon", "--no-state", "--nowait", "--streamrate=-1"])
            .current_dir(dir)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start mavproxy"),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_companion_processes_through_mavproxy_and_20_percent_loss_agree_and_fly_ride_and_lift() {
    let set = "uav.energy_per_m_carrying=20";
    let dir = scratch_dir("coord_mavproxy_mission");
    let plan = Command::new(binary("companion")).args(["plan", "--set", set, "--format", "json"]).output().unwrap();
    assert!(plan.status.success(), "{}", String::from_utf8_lossy(&plan.stderr));
    let plan: serde_json::Value = serde_json::from_slice(&plan.stdout).unwrap();
    assert_eq!(plan["alternative"]["reach_valve"], "ride_and_lift");

    let sitl = Sitl::start(32760, 10.0, &["--set", set]);
    // uav --peers-> MAVProxy (master) --out-> lossy relay -> ugv's fixed coordination port.
    let ugv_port = free_udp_port();
    let ugv_addr: std::net::SocketAddr = format!("127.0.0.1:{ugv_port}").parse().unwrap();
    let relay = LossyRelay::start(0.2, 21, ugv_addr).await;
    let master_port = free_udp_port();
    let _router = mavproxy_router(master_port, relay.a_side(), &dir);
    let companion = |vehicle: &str, extra: &[String]| {
        KillOnDrop(
            Command::new(binary("companion"))
                .args(["run", "--vehicle", vehicle, "--set", set, "--base-port", "32760", "--status-every", "0"])
                .args(["--mission-timeout", "150"])
                .arg("--report")
                .arg(dir.join(format!("{vehicle}.json")))
                .arg("--tlog")
                .arg(dir.join(format!("{vehicle}.tlog")))
                .args(extra)
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(std::fs::File::create(dir.join(format!("{vehicle}.log"))).unwrap())
                .spawn()
                .expect("start companion"),
        )
    };
    let mut ugv = companion("ugv", &["--coord-bind".into(), ugv_addr.to_string()]);
    let mut uav = companion(
        "uav",
        &[
            "--peers".into(),
            format!("127.0.0.1:{master_port}"),
            "--goal".into(),
            "valve".into(),
        ],
    );
    let deadline = Instant::now() + Duration::from_secs(170);
    let (mut uav_done, mut ugv_done) = (None, None);
    while uav_done.is_none() || ugv_done.is_none() {
        assert!(Instant::now() < deadline, "the companions did not finish; logs in {}", dir.display());
        uav_done = uav_done.or(uav.0.try_wait().unwrap());
        ugv_done = ugv_done.or(ugv.0.try_wait().unwrap());
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert!(uav_done.unwrap().success() && ugv_done.unwrap().success(), "a companion failed; logs in {}", dir.display());
    let summary = sitl.stop_and_summarise();
    assert_eq!(summary["valve_turned"], true, "{summary}");
    assert_eq!(summary["collisions"], 0, "{summary}");
    for vehicle in ["uav", "ugv"] {
        let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join(format!("{vehicle}.json"))).unwrap()).unwrap();
        assert_same_schedule(&report, &plan["final"][vehicle]);
    }
    let (forwarded, dropped) = relay.counts();
    eprintln!("relay forwarded {forwarded}, dropped {dropped}");
    assert!(dropped > 0);
}
