//! The team's positions over the coordination link: this vehicle's state, published from
//! its telemetry, and the UGV's deck top, from the state the UGV's companion publishes.

use std::time::Duration;

use nalgebra::Vector3;
use tokio::sync::watch;
use tokio::task::JoinHandle;
use tokio::time::Instant;

use crate::coordination::{PeerStates, STALE_AFTER, StatePublisher, VehicleState, watch_peer};
use crate::primitives::DeckSource;
use crate::vehicle::{LandedState, LinkState, Telemetry};

/// States are sent at most this often (new telemetry is waited for in between)...
const MIN_INTERVAL: Duration = Duration::from_millis(20);
/// ...and at least this often (20 Hz), also when the telemetry does not change.
const MAX_INTERVAL: Duration = Duration::from_millis(50);
/// A local position older than this (vehicle time) is not published as the position.
const LOCAL_MAX_AGE_MS: u32 = 1000;

/// What the mission knows about carrying, beyond the telemetry.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Carriage {
    /// This vehicle carries another one.
    pub carrying: bool,
    /// This vehicle is carried.
    pub carried: bool,
}

/// The state to publish for telemetry `t`: positions only while the autopilot's link is up
/// and its local position is recent.
pub fn vehicle_state(t: &Telemetry, carriage: Carriage) -> VehicleState {
    let up = t.link == LinkState::Up;
    let local = t.local.filter(|l| up && t.time_boot_ms.is_none_or(|now| now.saturating_sub(l.time_boot_ms) <= LOCAL_MAX_AGE_MS));
    VehicleState {
        time_boot_ms: t.time_boot_ms,
        position_m: local.and_then(|_| t.position_m()),
        velocity_m_s: local.map(|l| l.velocity_m_s),
        yaw_rad: t.attitude.filter(|_| up).map(|a| a.yaw_enu_rad),
        landed: t.landed == LandedState::OnGround,
        armed: t.armed,
        carrying: carriage.carrying,
        carried: carriage.carried,
    }
}

/// Publishes the vehicle's state from `telemetry` on every change, 20 to 50 times a second,
/// until the telemetry or the link stops (or the task is aborted).
pub fn spawn_publisher(mut telemetry: watch::Receiver<Telemetry>, carriage: watch::Receiver<Carriage>, publisher: StatePublisher) -> JoinHandle<()> {
    tokio::spawn(async move {
        loop {
            let state = vehicle_state(&telemetry.borrow_and_update(), *carriage.borrow());
            if publisher.publish(state).is_err() {
                return;
            }
            let sent = Instant::now();
            tokio::time::sleep_until(sent + MIN_INTERVAL).await;
            tokio::select! {
                changed = telemetry.changed() => if changed.is_err() { return },
                () = tokio::time::sleep_until(sent + MAX_INTERVAL) => {}
            }
        }
    })
}

/// The top of the deck of the UGV run by agent `ugv_agent`, from its published state:
/// its position raised by `deck_height_m`; `None` while that state is missing, stale
/// (older than [`STALE_AFTER`]) or without a position. Must be called inside tokio.
pub fn deck_source(states: watch::Receiver<PeerStates>, ugv_agent: &str, deck_height_m: f64) -> DeckSource {
    watch_peer(states, ugv_agent, STALE_AFTER, move |s| s.position_m.map(|p| p + Vector3::new(0.0, 0.0, deck_height_m)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::LocalPosition;

    #[test]
    fn positions_are_published_only_while_known_and_recent() {
        let local = LocalPosition { position_m: Vector3::new(1.0, 2.0, 0.0), velocity_m_s: Vector3::new(0.5, 0.0, 0.0), time_boot_ms: 10_000 };
        let t = Telemetry { link: LinkState::Up, armed: true, local: Some(local), time_boot_ms: Some(10_500), ..Telemetry::default() };
        let s = vehicle_state(&t, Carriage { carrying: false, carried: true });
        assert_eq!(s.position_m, t.position_m());
        assert_eq!(s.velocity_m_s, Some(local.velocity_m_s));
        assert!(s.armed && s.carried && !s.carrying && !s.landed);
        let old = Telemetry { time_boot_ms: Some(11_001), ..t.clone() };
        assert_eq!(vehicle_state(&old, Carriage::default()).position_m, None, "a local position 1 s old");
        let lost = Telemetry { link: LinkState::Lost, ..t };
        assert_eq!(vehicle_state(&lost, Carriage::default()).position_m, None, "the autopilot's link is lost");
    }
}
