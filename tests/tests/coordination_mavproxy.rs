//! Coordination traffic relayed by MAVProxy (`--master udpin:... --out udpout:...`) still
//! gets through, in both directions.

use std::process::{Child, Command, Stdio};
use std::time::Duration;

use mission_tests::coordination::*;
use mission_tests::workspace_root;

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
