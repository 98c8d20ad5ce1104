//! The runtime's start check against a fake autopilot over loopback UDP: no
//! position until the EKF origin comes (a clear error), a vehicle far from its
//! scenario start refused with both positions named, one near it accepted.

use std::time::Duration;

use companion::link::{LinkAddress, RawFrame};
use companion::runtime::{Companion, CompanionConfig, RuntimeError};
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega as apm;
use nalgebra::Vector3;
use tokio::net::UdpSocket;
use tokio::sync::watch;
use world::Scenario;

/// A copter that streams a heartbeat and LOCAL_POSITION_NED (0, 0, 0) at 10 Hz to
/// whoever talked to it, and GPS_GLOBAL_ORIGIN at the scenario point in `origin`, if any.
async fn fake_autopilot(sock: UdpSocket, origin: watch::Receiver<Option<Vector3<f64>>>) {
    let world = Scenario::builtin().origin;
    let header = MavHeader { system_id: 1, component_id: 1, sequence: 0 };
    let mut peer = None;
    let mut buf = [0u8; 512];
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    let mut time_boot_ms = 0;
    loop {
        tokio::select! {
            r = sock.recv_from(&mut buf) => if let Ok((_, from)) = r { peer = Some(from) },
            _ = tick.tick() => {
                let Some(to) = peer else { continue };
                time_boot_ms += 100;
                let mut out = vec![
                    apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
                        custom_mode: 0,
                        mavtype: apm::MavType::MAV_TYPE_QUADROTOR,
                        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                        base_mode: apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                        system_status: apm::MavState::MAV_STATE_STANDBY,
                        mavlink_version: 3,
                    }),
                    apm::MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA { time_boot_ms, ..Default::default() }),
                ];
                if let Some(at) = *origin.borrow() {
                    let g = world.enu_to_geodetic(at);
                    out.push(apm::MavMessage::GPS_GLOBAL_ORIGIN(apm::GPS_GLOBAL_ORIGIN_DATA {
                        latitude: (g.lat_deg * 1e7).round() as i32,
                        longitude: (g.lon_deg * 1e7).round() as i32,
                        altitude: (g.alt_m * 1000.0).round() as i32,
                        time_usec: 0,
                    }));
                }
                for m in out {
                    let _ = sock.send_to(RawFrame::encode_v2(header, &m).bytes(), to).await;
                }
            }
        }
    }
}

#[tokio::test]
async fn the_start_check_waits_for_the_ekf_origin_and_refuses_a_vehicle_far_from_its_start() {
    let sock = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let port = sock.local_addr().unwrap().port();
    let (set_origin, origin) = watch::channel(None);
    let autopilot = tokio::spawn(fake_autopilot(sock, origin));
    let companion = Companion::start(CompanionConfig {
        scenario: Scenario::builtin(),
        vehicle: "uav".into(),
        connect: Some(LinkAddress::UdpOut { host: "127.0.0.1".into(), port }),
        base_port: 0,
        links: Vec::new(),
        forward: false,
        tlog: None,
        sysid: None,
    })
    .expect("the companion starts");
    companion.wait_connected(5.0).await.expect("the fake autopilot answers");

    let err = companion.check_start_position(1.0, 5.0).await.expect_err("no origin: no position");
    assert!(matches!(err, RuntimeError::NoPosition { .. }), "{err}");
    assert!(err.to_string().contains("GPS_GLOBAL_ORIGIN"), "{err}");

    let frame_at = |at: Vector3<f64>| {
        let v = companion.vehicle.clone();
        async move {
            v.wait_for("the frame", Duration::from_secs(5), |t| t.frame.is_some_and(|f| (f.origin_enu - at).norm() < 0.05))
                .await
                .expect("the origin arrives")
        }
    };
    let far = Vector3::new(23.0, 5.5, 0.0);
    set_origin.send_replace(Some(far));
    frame_at(far).await;
    let err = companion.check_start_position(1.0, 5.0).await.expect_err("20 m from its start");
    let text = err.to_string();
    assert!(matches!(err, RuntimeError::FarFromStart { .. }) && !text.contains('\n'), "{text}");
    assert!(text.contains("(23.00, 5.50, 0.00)") && text.contains("(3.00, 5.50, 0.00)"), "{text}");
    assert!(companion.check_start_position(1.0, 25.0).await.is_ok(), "a larger --max-start-error accepts it");

    let near = Vector3::new(4.0, 5.5, 0.0);
    set_origin.send_replace(Some(near));
    frame_at(near).await;
    let at = companion.check_start_position(1.0, 5.0).await.expect("1 m from its start");
    assert!((at - near).norm() < 0.05, "{at:?}");
    autopilot.abort();
}
