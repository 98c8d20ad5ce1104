//! The coordination peer link over real loopback UDP: reliable delivery through a lossy
//! relay, signing against forged traffic, and a vanished peer reported in time.

use std::time::{Duration, Instant};

use companion::coordination::{LinkEvent, LossReason};
use mission_tests::coordination::*;
use taems::gpgp::{CommitmentKind, Envelope, Message};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_envelope_arrives_once_in_order_through_20_percent_loss() {
    // The UGV announces to nobody: it learns the UAV (through the relay) from its heartbeats.
    let mut ugv = link("ugv", 2, vec![], None).await;
    let relay = LossyRelay::start(0.2, 7, ugv.local_addr()).await;
    let mut uav = link("uav", 1, vec![relay.a_side()], None).await;
    let early = uav.wait_for_agents(&["ugv"], Duration::from_secs(20)).await.expect("ugv up at the uav");
    assert!(early.is_empty());
    ugv.wait_for_agents(&["uav"], Duration::from_secs(20)).await.expect("uav up at the ugv");

    let to_ugv = sample_envelopes(120);
    let to_uav = sample_envelopes(60);
    for e in &to_ugv {
        uav.send_to_agent("ugv", e.clone()).await.expect("send to ugv");
    }
    for e in &to_uav {
        ugv.send_to_agent("uav", e.clone()).await.expect("send to uav");
    }
    let got_ugv = receive(&mut ugv, to_ugv.len(), Duration::from_secs(60)).await;
    let got_uav = receive(&mut uav, to_uav.len(), Duration::from_secs(60)).await;
    assert_eq!(got_ugv, to_ugv, "uav -> ugv");
    assert_eq!(got_uav, to_uav, "ugv -> uav");
    uav.flush(Duration::from_secs(20)).await.expect("everything acknowledged");

    let (forwarded, dropped) = relay.counts();
    let loss = dropped as f64 / (forwarded + dropped) as f64;
    eprintln!("relay forwarded {forwarded}, dropped {dropped} ({:.1} %); uav {:?}; ugv {:?}", loss * 100.0, uav.stats(), ugv.stats());
    assert!((0.15..0.25).contains(&loss), "the relay should drop about 20 %, dropped {loss}");
    assert!(uav.stats().retransmissions > 0 && ugv.stats().retransmissions > 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_signing_forged_and_unsigned_messages_are_rejected_and_counted() {
    let key = [0x5a; 32];
    let mut uav = link("uav", 1, vec![], Some(key)).await;
    let mut ugv = link("ugv", 2, vec![uav.local_addr()], Some(key)).await;
    uav.wait_for_agents(&["ugv"], Duration::from_secs(10)).await.expect("ugv up");
    ugv.wait_for_agents(&["uav"], Duration::from_secs(10)).await.expect("uav up");

    // A third process pretends to be the UGV's companion and tells the UAV that a
    // commitment was met and who won an award, unsigned and signed with the wrong key.
    let forger = Forger::new(PEER_EPOCH_BASE + 2).await;
    forger.inject(uav.local_addr(), 2, 1, None, 40).await;
    forger.inject(uav.local_addr(), 2, 1, Some([0x11; 32]), 40).await;

    let real = Envelope { seq: 1, message: Message::Progress { label: "drive".into(), finished: true, time_s: 3.0 } };
    ugv.send_to_agent("uav", real.clone()).await.expect("send");
    let got = receive(&mut uav, 1, Duration::from_secs(10)).await;
    assert_eq!(got, vec![real], "only the genuine message is delivered");
    let extra = receive_for(&mut uav, Duration::from_millis(500)).await;
    assert!(extra.is_empty(), "forged messages delivered: {extra:?}");
    let stats = uav.stats();
    assert!(stats.rejected_unsigned >= 80, "unsigned forgeries counted: {stats:?}");
    assert!(stats.rejected_bad_signature >= 80, "wrongly signed forgeries counted: {stats:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_signing_the_same_forgery_gets_through() {
    // The control for the test above: it shows the forgery is well formed.
    let mut uav = link("uav", 1, vec![], None).await;
    let forger = Forger::new(PEER_EPOCH_BASE + 2).await;
    forger.inject(uav.local_addr(), 2, 1, None, 1).await;
    let got = receive(&mut uav, 2, Duration::from_secs(10)).await;
    assert!(matches!(&got[0].message, Message::Commitment { kind: CommitmentKind::Met, .. }), "{got:?}");
    assert!(matches!(&got[1].message, Message::Award { .. }), "{got:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_peer_that_vanishes_is_reported_within_5_s() {
    let mut uav = link("uav", 1, vec![], None).await;
    let ugv = link("ugv", 2, vec![uav.local_addr()], None).await;
    uav.wait_for_agents(&["ugv"], Duration::from_secs(10)).await.expect("ugv up");
    let killed = Instant::now();
    ugv.shutdown().await;
    let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
    loop {
        match tokio::time::timeout_at(deadline, uav.next_event()).await {
            Ok(Some(LinkEvent::PeerLost { agent, reason, .. })) => {
                let after = killed.elapsed();
                eprintln!("peer lost after {:.2} s: {reason}", after.as_secs_f64());
                assert_eq!(agent.as_deref(), Some("ugv"));
                assert!(matches!(reason, LossReason::Silent(_)));
                assert!(after < Duration::from_secs(5), "reported after {after:?}");
                break;
            }
            Ok(Some(_)) => {}
            Ok(None) | Err(_) => panic!("peer loss not reported within 10 s"),
        }
    }
    let err = uav.send_to_agent("ugv", Envelope { seq: 1, message: Message::Ack { seq: 1 } }).await;
    assert!(err.is_err(), "sending to a lost peer must fail");
}
