//! Garbage on a link (random bytes, truncated frames, bad CRCs) is counted and
//! skipped; the good frame after it still gets through. Real UDP on loopback.

use std::time::Duration;

use companion::link::{HubBuilder, LinkAddress, RawFrame};
use companion::vehicle::{CoreConfig, LinkState, Vehicle};
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega as apm;
use tokio::net::UdpSocket;

fn heartbeat_frame() -> Vec<u8> {
    let hb = apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        custom_mode: 4,
        mavtype: apm::MavType::MAV_TYPE_QUADROTOR,
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        system_status: apm::MavState::MAV_STATE_STANDBY,
        mavlink_version: 3,
    });
    RawFrame::encode_v2(MavHeader { system_id: 1, component_id: 1, sequence: 0 }, &hb).bytes().to_vec()
}

#[tokio::test]
async fn garbage_is_counted_and_skipped_and_the_next_good_frame_arrives() {
    let port = 17_301;
    let mut hub = HubBuilder::new();
    let link = hub.link(LinkAddress::UdpIn { host: "127.0.0.1".into(), port });
    let hub = hub.start::<apm::MavMessage>().unwrap();
    let vehicle = Vehicle::spawn(&hub, link, CoreConfig { system_id: Some(1), ..CoreConfig::default() });
    let mut status = hub.status(link).unwrap();
    tokio::time::timeout(Duration::from_secs(5), status.wait_for(|s| matches!(s, companion::link::LinkStatus::Up(_))))
        .await
        .expect("link binds")
        .unwrap();
    let sock = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let good = heartbeat_frame();
    let mut bad_crc = good.clone();
    let n = bad_crc.len();
    bad_crc[n - 2] ^= 0x5A;
    let mut rng = 0x2545_F491_4F6C_DD1D_u64;
    for i in 0..200 {
        let mut junk = vec![0u8; 1 + i % 300];
        for b in &mut junk {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            *b = rng as u8;
        }
        sock.send_to(&junk, ("127.0.0.1", port)).await.unwrap();
    }
    sock.send_to(&good[..good.len() / 2], ("127.0.0.1", port)).await.unwrap(); // truncated
    sock.send_to(&bad_crc, ("127.0.0.1", port)).await.unwrap();
    // Garbage in front of a good frame in the same datagram.
    let mut mixed = vec![0xFD, 0x09, 0x00, 0xFE, 0x42];
    mixed.extend(&good);
    sock.send_to(&mixed, ("127.0.0.1", port)).await.unwrap();
    let t = vehicle.wait_for("the autopilot", Duration::from_secs(5), |t| t.link == LinkState::Up).await.unwrap();
    assert_eq!(t.autopilot.unwrap().system_id, 1);
    tokio::time::sleep(Duration::from_millis(100)).await;
    let s = hub.stats(link).unwrap();
    assert!(s.bad_crc >= 1, "{s:?}");
    assert!(s.garbage_bytes > 1000, "{s:?}");
    assert!(s.frames_in >= 1, "{s:?}");
    assert_eq!(s.io_errors, 0, "{s:?}");
}
