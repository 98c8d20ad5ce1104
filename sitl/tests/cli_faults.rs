//! The `sitl` binary's fault options: bad `--fault` / `--param` values exit 2
//! with one line saying what is accepted, and a link fault silences the
//! vehicle's UDP endpoint both ways for its duration (then the summary lists it).
//! Loopback only; every loop ends by a wall-clock deadline.

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::*;
use mavlink::{MAVLinkV2MessageRaw, MavHeader, MavlinkReader};

fn sitl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sitl"))
}

/// A child process killed when the test ends, however it ends.
struct Running(Child);

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn refused(args: &[&str]) -> String {
    let out = sitl().args(args).stdin(Stdio::null()).output().expect("sitl runs");
    assert_eq!(out.status.code(), Some(2), "{args:?}: {out:?}");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn bad_faults_and_params_exit_2_naming_the_accepted_forms() {
    let e = refused(&["--fault", "motor:ugv@1"]);
    assert!(e.contains("KIND:VEHICLE@START[+DURATION][=VALUE]") && e.contains("drive:ugv@60"), "{e}");
    assert_eq!(e.lines().filter(|l| l.contains("--fault")).count(), 1, "one line: {e}");
    let e = refused(&["--fault", "drive:uav@5"]);
    assert!(e.starts_with("sitl: --fault drive:uav@5: a drive fault is for a ugv") && e.lines().count() == 1, "{e}");
    let e = refused(&["--fault", "gps:boat@5"]);
    assert!(e.contains("no vehicle `boat`"), "{e}");
    let e = refused(&["--param", "NO_SUCH_PARAM=1"]);
    assert!(e.contains("unknown parameter `NO_SUCH_PARAM`") && e.lines().count() == 1, "{e}");
    let e = refused(&["--param", "BATT_FS_LOW_ACT"]);
    assert!(e.contains("[VEHICLE.]NAME=VALUE"), "{e}");
}

fn frame(seq: u8, msg: &MavMessage) -> Vec<u8> {
    let mut raw = MAVLinkV2MessageRaw::new();
    raw.serialize_message(MavHeader { system_id: 255, component_id: 190, sequence: seq }, msg);
    raw.raw_bytes().to_vec()
}

fn gcs_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn command(cmd: MavCmd, param1: f32) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA { param1, command: cmd, target_system: 1, target_component: 1, ..Default::default() })
}

fn time_of(msg: &MavMessage) -> Option<u32> {
    match msg {
        MavMessage::ATTITUDE(m) => Some(m.time_boot_ms),
        MavMessage::SYSTEM_TIME(m) => Some(m.time_boot_ms),
        MavMessage::GLOBAL_POSITION_INT(m) => Some(m.time_boot_ms),
        MavMessage::LOCAL_POSITION_NED(m) => Some(m.time_boot_ms),
        MavMessage::NAMED_VALUE_FLOAT(m) => Some(m.time_boot_ms),
        _ => None,
    }
}

/// One UGV alone, so its endpoint can take any free port (`--base-port 0`).
const ONE_UGV: &str = r#"
name = "one_ugv"
[bounds]
min = [0.0, 0.0, 0.0]
max = [20.0, 20.0, 5.0]
[valve]
handle = [10.0, 10.0, 1.0]
grip_point = [9.0, 10.0, 1.0]
ugv_goal = [8.0, 10.0, 0.0]
[[vehicle]]
name = "ugv"
kind = "ugv"
start = [3.0, 3.0, 0.0]
radius = 0.4
deck_height = 0.35
max_speed = 1.0
energy_per_m = 1.0
"#;

#[test]
fn a_link_fault_silences_the_endpoint_both_ways_for_its_duration() {
    let dir = std::env::temp_dir();
    let scenario = dir.join(format!("sitl_link_fault_{}.toml", std::process::id()));
    let summary = dir.join(format!("sitl_link_fault_{}.json", std::process::id()));
    std::fs::write(&scenario, ONE_UGV).expect("a temporary file");
    let scenario_arg = scenario.display().to_string();
    let summary_arg = summary.display().to_string();
    let args = [
        "--scenario", &scenario_arg, "--base-port", "0", "--speedup", "4", "--stream-rate", "4", "--peer-timeout", "0.5",
        "--fault", "link:ugv@2+6", "--duration", "11", "--summary", &summary_arg,
    ];
    let mut child = sitl().args(args).stdout(Stdio::piped()).stderr(Stdio::null()).spawn().expect("sitl starts");
    let stdout = child.stdout.take().expect("piped stdout");
    let child = Running(child);
    let mut port = None;
    for line in BufReader::new(stdout).lines().map_while(Result::ok).take(50) {
        if let Some(rest) = line.split(" udp 127.0.0.1:").nth(1) {
            port = rest.split_whitespace().next().and_then(|p| p.parse::<u16>().ok());
        }
        if line.contains("sitl: ready") {
            break;
        }
    }
    let port = port.expect("the UDP endpoint is printed");
    let sock = UdpSocket::bind("127.0.0.1:0").expect("a client socket");
    sock.connect(("127.0.0.1", port)).expect("connect");
    sock.set_read_timeout(Some(Duration::from_millis(20))).expect("a timeout");

    let deadline = Instant::now() + Duration::from_secs(30);
    let (mut seq, mut last_beat) = (0u8, Instant::now() - Duration::from_secs(1));
    let mut times = Vec::new();
    let (mut last_rx, mut sent_during, mut sent_after) = (Instant::now(), false, false);
    let (mut acked_during, mut acked_after, mut banners) = (false, false, 0);
    let mut buf = [0u8; 65536];
    while Instant::now() < deadline && !acked_after {
        if last_beat.elapsed() >= Duration::from_millis(50) {
            last_beat = Instant::now();
            seq = seq.wrapping_add(1);
            let _ = sock.send(&frame(seq, &gcs_heartbeat()));
        }
        let newest = times.last().copied().unwrap_or(0);
        // Silence after 1.5 s: the link is down; a command now is never answered.
        if !sent_during && newest >= 1500 && last_rx.elapsed() >= Duration::from_millis(250) {
            sent_during = true;
            let _ = sock.send(&frame(seq, &command(MavCmd::MAV_CMD_DO_DIGICAM_CONTROL, 0.0)));
        }
        if sent_during && !sent_after && newest >= 8500 {
            sent_after = true;
            let _ = sock.send(&frame(seq, &command(MavCmd::MAV_CMD_REQUEST_MESSAGE, 1.0)));
        }
        let Ok(n) = sock.recv(&mut buf) else { continue };
        last_rx = Instant::now();
        let mut reader = MavlinkReader::new(&buf[..n]);
        while let Ok((_, msg)) = reader.read_any_message::<MavMessage>() {
            times.extend(time_of(&msg));
            match msg {
                MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_DO_DIGICAM_CONTROL => acked_during = true,
                MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_REQUEST_MESSAGE => acked_after = true,
                MavMessage::STATUSTEXT(t) if t.text.to_str().unwrap_or("").starts_with("ArduRover") => banners += 1,
                _ => {}
            }
        }
    }
    assert!(sent_during && sent_after && acked_after, "the link came back: {sent_during} {sent_after} {acked_after}, {:?}", times.last());
    assert!(!acked_during, "a command sent while the link was down was never received");
    let inside: Vec<u32> = times.iter().copied().filter(|t| (2010..7990).contains(t)).collect();
    assert!(inside.is_empty(), "nothing sent between 2 s and 8 s: {inside:?}");
    assert!(times.iter().any(|t| *t < 2000) && times.iter().any(|t| *t >= 8000));
    assert_eq!(banners, 1, "the client was kept through the silence, not greeted again");
    let mut child = child;
    let exit_deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < exit_deadline && child.0.try_wait().ok().flatten().is_none() {
        std::thread::sleep(Duration::from_millis(50));
    }
    let text = std::fs::read_to_string(&summary).expect("the summary is written on exit");
    let json: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let f = &json["faults"][0];
    assert_eq!((f["kind"].as_str(), f["vehicle"].as_str(), f["value"].as_f64()), (Some("link"), Some("ugv"), Some(6.0)), "{json}");
    assert!((f["start_s"].as_f64().unwrap_or(0.0) - 2.0).abs() < 0.01 && (f["end_s"].as_f64().unwrap_or(0.0) - 8.0).abs() < 0.01, "{json}");
    let _ = std::fs::remove_file(&scenario);
    let _ = std::fs::remove_file(&summary);
}
