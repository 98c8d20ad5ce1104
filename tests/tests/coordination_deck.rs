//! The UAV lands on the UGV's deck by the state the UGV's companion streams over the
//! coordination link (no link to the UGV's autopilot), against the real SITL at real
//! speed. While that state is stale the UAV holds above the deck, before and during the
//! descent, instead of landing; once it is fresh again the UAV lines up and lands.

use std::time::Duration;

use companion::coordination::CoordinationLink;
use companion::mission::team_state::{Carriage, deck_source, spawn_publisher};
use companion::primitives::{DeckSource, Primitive, Progress};
use companion::runtime::Companion;
use companion::vehicle::{LandedState, Vehicle};
use mission_tests::companion_support::connected;
use mission_tests::coordination::link;
use mission_tests::sitl::Sitl;
use tokio::sync::watch;
use tokio::task::JoinHandle;
use world::Scenario;

/// The whole test is bounded in wall time.
const TEST_BUDGET: Duration = Duration::from_secs(180);
/// How long the UAV must be seen holding while the state is stale.
const HOLD_CHECK: Duration = Duration::from_secs(3);

fn start_publishing(ugv: &Companion, link: &CoordinationLink) -> JoinHandle<()> {
    spawn_publisher(ugv.vehicle.telemetry(), watch::channel(Carriage::default()).1, link.state_publisher())
}

/// Waits (bounded) until the deck source is known (`true`) or unknown (`false`).
async fn deck_known(deck: &mut DeckSource, known: bool) {
    let waited = tokio::time::timeout(Duration::from_secs(5), deck.wait_for(|d| d.is_some() == known)).await;
    assert!(waited.is_ok_and(|r| r.is_ok()), "the deck source did not become {}", if known { "known" } else { "unknown" });
}

/// Waits (bounded) for the primitive to report `phase`.
async fn phase(progress: &mut watch::Receiver<Progress>, phase: &str, within: Duration) {
    let waited = tokio::time::timeout(within, progress.wait_for(|p| p.phase == phase)).await;
    assert!(waited.is_ok_and(|r| r.is_ok()), "no {phase:?} within {within:?}; last {:?}", *progress.borrow());
}

/// Samples the UAV for `period`: it never lands and stays at least `min_z` high; returns its lowest height.
async fn holds_above(uav: &Vehicle, min_z: f64, period: Duration) -> f64 {
    let end = tokio::time::Instant::now() + period;
    let mut lowest = f64::INFINITY;
    while tokio::time::Instant::now() < end {
        let t = uav.snapshot();
        let z = t.position_m().expect("position").z;
        assert_ne!(t.landed, LandedState::OnGround, "the UAV landed while the deck's state was stale (z {z:.2})");
        assert!(z >= min_z, "the UAV went down to {z:.2} m (deck top + margin {min_z:.2} m) while the deck's state was stale");
        lowest = lowest.min(z);
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    lowest
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stale_ugv_state_holds_the_uav_above_the_deck_until_it_is_fresh_again() {
    tokio::time::timeout(TEST_BUDGET, async {
        let scenario = Scenario::builtin();
        let ugv_spec = scenario.vehicle("ugv").expect("ugv").clone();
        let deck_top = ugv_spec.start.z + ugv_spec.deck_height_m;
        let sitl = Sitl::start(33760, 1.0, &[]);
        let uav = connected(sitl.port(0), "uav", 1, None).await;
        let ugv = connected(sitl.port(1), "ugv", 2, None).await;
        let mut ugv_link = link("ugv", 2, vec![], None).await;
        let mut uav_link = link("uav", 1, vec![ugv_link.local_addr()], None).await;
        uav_link.wait_for_agents(&["ugv"], Duration::from_secs(10)).await.expect("ugv up");
        ugv_link.wait_for_agents(&["uav"], Duration::from_secs(10)).await.expect("uav up");
        let mut publisher = start_publishing(&ugv, &ugv_link);
        let mut deck = deck_source(uav_link.peer_states(), "ugv", ugv_spec.deck_height_m);
        deck_known(&mut deck, true).await;
        let top = deck.borrow().expect("deck");
        assert!((top.xy() - ugv_spec.start.xy()).norm() < 0.3 && (top.z - deck_top).abs() < 0.1, "deck top {top:?}");

        uav.executor.run(Primitive::TakeOff { altitude_m: 2.0 }).await.expect("take-off");
        // Stale before the landing starts: the UAV holds where it is.
        publisher.abort();
        deck_known(&mut deck, false).await;
        let landing = uav.executor.start(Primitive::LandOnDeck { deck: deck.clone(), ugv_radius_m: ugv_spec.radius });
        let mut progress = landing.progress();
        phase(&mut progress, "holding: the deck's position is stale", Duration::from_secs(5)).await;
        holds_above(&uav.vehicle, 1.5, HOLD_CHECK).await;

        // Fresh again: it lines up and descends; stale during the descent: it stops and holds.
        publisher = start_publishing(&ugv, &ugv_link);
        phase(&mut progress, "descending onto the deck", Duration::from_secs(60)).await;
        publisher.abort();
        phase(&mut progress, "holding: the deck's position is stale", Duration::from_secs(5)).await;
        let stopped_at = uav.vehicle.snapshot().position_m().expect("position").z;
        let lowest = holds_above(&uav.vehicle, deck_top + 0.1, HOLD_CHECK).await;
        assert!(lowest > stopped_at - 0.2, "the UAV kept descending: from {stopped_at:.2} m to {lowest:.2} m");

        // Fresh again: it lands on the deck.
        let _publisher = start_publishing(&ugv, &ugv_link);
        landing.finish().await.expect("landed on the deck");
        let (a, g) = (uav.vehicle.snapshot().position_m().expect("uav"), ugv.vehicle.snapshot().position_m().expect("ugv"));
        assert!((a.xy() - g.xy()).norm() < ugv_spec.radius && (a.z - deck_top).abs() < 0.2, "on the deck: uav {a:?} ugv {g:?}");
        let stats = uav_link.stats();
        assert!(stats.states_received > 20, "{stats:?}");
        drop((uav, ugv));
        let summary = sitl.stop_and_summarise();
        assert_eq!(summary["collisions"], 0, "{summary}");
    })
    .await
    .expect("bounded");
}
