//! Captured coordination traffic decodes with pymavlink using the project's dialect XML.

use std::process::Command;
use std::time::Duration;

use companion::coordination::{CoordinationLink, DEFAULT_COMPONENT_ID, LinkConfig, PeerId, VehicleState};
use nalgebra::Vector3;
use mission_tests::coordination::*;
use mission_tests::{python, workspace_root};
use taems::gpgp::{Envelope, Estimate, Message, ScheduleEntry};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn captured_tlog_decodes_with_pymavlink() {
    let dir = std::env::temp_dir().join(format!("coord-pymavlink-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let tlog = dir.join("coordination.tlog");

    let mut ugv = link("ugv", 2, vec![], None).await;
    let mut config = LinkConfig::new(PeerId { system_id: 1, component_id: DEFAULT_COMPONENT_ID }, "uav", PEER_EPOCH_BASE + 1);
    config.announce_to = vec![ugv.local_addr()];
    let mut uav = CoordinationLink::bind_with_capture("127.0.0.1:0".parse().expect("addr"), config, Some(tlog.clone()))
        .await
        .expect("bind uav");
    uav.wait_for_agents(&["ugv"], Duration::from_secs(10)).await.expect("ugv up");

    let schedule = Message::Schedule {
        is_final: true,
        entries: (0..20)
            .map(|k| ScheduleEntry { label: format!("uav_m{k}"), name: format!("Method number {k}"), start_s: k as f64, end_s: k as f64 + 1.5 })
            .collect(),
    };
    let sent = vec![
        Envelope { seq: 1, message: Message::Goal { mission: "valve".into(), digest: 0x0123_4567_89AB_CDEF } },
        Envelope {
            seq: 2,
            message: Message::NonLocalReply {
                label: "ugv_drive_to_position".into(),
                estimate: Some(Estimate { quality: 1.0, cost: 42.125, duration_s: 15.0625 }),
            },
        },
        Envelope { seq: 3, message: schedule.clone() },
    ];
    for e in &sent {
        uav.send_to_agent("ugv", e.clone()).await.expect("send");
    }
    assert_eq!(receive(&mut ugv, sent.len(), Duration::from_secs(10)).await, sent);
    // The vehicle-state stream: a few states, the last one with everything known.
    let state = VehicleState {
        time_boot_ms: Some(81_250),
        position_m: Some(Vector3::new(4.5, -2.25, 0.5)),
        velocity_m_s: Some(Vector3::new(0.25, 0.5, -0.125)),
        yaw_rad: Some(-1.5),
        landed: false,
        armed: true,
        carrying: true,
        carried: false,
    };
    let publisher = uav.state_publisher();
    let mut ugv_states = ugv.peer_states();
    for k in 0..5 {
        publisher.publish(VehicleState { position_m: None, landed: true, ..state }).expect("publish");
        tokio::time::sleep(Duration::from_millis(10 * k)).await;
    }
    publisher.publish(state).expect("publish");
    let arrived = tokio::time::timeout(Duration::from_secs(10), ugv_states.wait_for(|t| t.get("uav").is_some_and(|s| s.state == state))).await;
    assert!(arrived.is_ok_and(|r| r.is_ok()), "the last state reaches the ugv's table: {:?}", *ugv_states.borrow());
    uav.flush(Duration::from_secs(10)).await.expect("acknowledged");
    uav.shutdown().await; // closes (and flushes) the capture

    let xml = workspace_root().join("companion/mavlink/coordination.xml");
    let script = workspace_root().join("tests/python/coord_decode.py");
    let out = Command::new(python()).arg(&script).arg(&xml).arg(&tlog).arg(&dir).output().expect("run python");
    assert!(out.status.success(), "decoder failed: {}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("decoder prints JSON");
    let _ = std::fs::remove_dir_all(&dir);

    let counts = &report["counts"];
    assert!(counts["HEARTBEAT"].as_u64().unwrap_or(0) >= 1, "{counts}");
    assert!(counts["COORD_ACK"].as_u64().unwrap_or(0) >= 3, "{counts}");
    let typed = report["typed"].as_array().expect("typed list");
    let goal = typed.iter().find(|m| m["mavpackettype"] == "COORD_GOAL").expect("goal decoded");
    assert_eq!(goal["mission"], "valve");
    assert_eq!(goal["digest"].as_u64(), Some(0x0123_4567_89AB_CDEF));
    assert_eq!(goal["target_system"], 2);
    let reply = typed.iter().find(|m| m["mavpackettype"] == "COORD_NONLOCAL_REPLY").expect("reply decoded");
    assert_eq!(reply["label"], "ugv_drive_to_position");
    assert_eq!(reply["duration_s"].as_f64(), Some(15.0625));
    assert_eq!(reply["cost"].as_f64(), Some(42.125));
    let states: Vec<_> = typed.iter().filter(|m| m["mavpackettype"] == "COORD_VEHICLE_STATE").collect();
    assert_eq!(states.len(), 6, "every state sent once, none retransmitted: {states:?}");
    let last = states.iter().max_by_key(|m| m["state_seq"].as_u64()).expect("a state");
    for (field, value) in [("x", 4.5), ("y", -2.25), ("z", 0.5), ("vx", 0.25), ("vy", 0.5), ("vz", -0.125), ("yaw", -1.5)] {
        assert_eq!(last[field].as_f64(), Some(value), "{field} of {last}");
    }
    assert_eq!(last["time_boot_ms"], 81_250);
    // POSITION_VALID | VELOCITY_VALID | YAW_VALID | ARMED | CARRYING.
    assert_eq!(last["flags"], 1 | 2 | 4 | 16 | 32, "{last}");
    let first = states.iter().min_by_key(|m| m["state_seq"].as_u64()).expect("a state");
    assert_eq!(first["flags"], 2 | 4 | 8 | 16 | 32, "no position, landed: {first}");
    assert_eq!(first["x"].as_f64(), Some(0.0));
    let documents = report["documents"].as_array().expect("documents");
    let doc = documents.iter().find(|d| d["type"] == "COORD_SCHEDULE").expect("schedule reassembled by pymavlink");
    assert_eq!(doc["message"], serde_json::to_value(&schedule).expect("json"));
}
