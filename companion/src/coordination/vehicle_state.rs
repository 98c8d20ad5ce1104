//! The vehicles' states over the coordination link (COORD_VEHICLE_STATE): the message, the
//! table of each peer agent's newest state with its arrival time, and fresh-or-stale views.
//!
//! States are a stream: [`PeerLink`](super::PeerLink) sends each one once, unacknowledged,
//! to every connected peer, and keeps the newest state of each peer agent. A state that has
//! not been replaced for [`STALE_AFTER`] is stale: [`fresh`] and [`watch_peer`] give `None`
//! for it, so whoever steers by a peer's position stops when the stream stops.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use tokio::sync::watch;

use super::dialect::{COORD_VEHICLE_STATE_DATA, CoordVehicleStateFlags as Flags, MavMessage};

/// A peer's state is stale once no newer one has arrived for this long.
pub const STALE_AFTER: Duration = Duration::from_secs(1);

/// What one vehicle says about itself. Positions are ENU metres in the scenario's world
/// frame, as the companion's telemetry gives them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VehicleState {
    /// The sender's vehicle time (its autopilot's time since boot), if known.
    pub time_boot_ms: Option<u32>,
    /// Where the vehicle is (the point it stands on), if known.
    pub position_m: Option<Vector3<f64>>,
    /// Its velocity, if known.
    pub velocity_m_s: Option<Vector3<f64>>,
    /// Its heading, counter-clockwise from east, if known.
    pub yaw_rad: Option<f64>,
    /// On the ground (or on a deck).
    pub landed: bool,
    /// Armed.
    pub armed: bool,
    /// Carrying another vehicle below it.
    pub carrying: bool,
    /// Being carried by another vehicle.
    pub carried: bool,
}

/// The newest state received from one peer agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeerState {
    /// What it said.
    pub state: VehicleState,
    /// The sender's link epoch.
    pub epoch: u32,
    /// The state's number in the sender's stream.
    pub seq: u32,
    /// When it arrived (our clock).
    pub arrived: Instant,
}

impl PeerState {
    /// Whether it arrived less than `max_age` before `now`.
    pub fn is_fresh(&self, now: Instant, max_age: Duration) -> bool {
        now.saturating_duration_since(self.arrived) < max_age
    }

    /// When it turns stale.
    pub fn stale_at(&self, max_age: Duration) -> Instant {
        self.arrived + max_age
    }
}

/// The newest state of each peer, by agent name.
pub type PeerStates = BTreeMap<String, PeerState>;

/// The state of `agent` at `now`, unless there is none or it is older than `max_age`.
pub fn fresh(states: &PeerStates, agent: &str, now: Instant, max_age: Duration) -> Option<VehicleState> {
    states.get(agent).filter(|s| s.is_fresh(now, max_age)).map(|s| s.state)
}

/// Whether a state numbered `seq` of epoch `epoch` replaces `old` (UDP may reorder or
/// duplicate frames; a restarted sender numbers from 0 again under a new epoch).
pub(crate) fn replaces(old: Option<&PeerState>, epoch: u32, seq: u32) -> bool {
    match old {
        None => true,
        Some(o) if o.epoch != epoch => true,
        Some(o) => seq != o.seq && seq.wrapping_sub(o.seq) < 0x8000_0000,
    }
}

fn finite(v: Vector3<f64>) -> Option<Vector3<f64>> {
    v.iter().all(|c| c.is_finite()).then_some(v)
}

fn single(v: Option<Vector3<f64>>) -> [f32; 3] {
    v.map_or([0.0; 3], |v| [v.x as f32, v.y as f32, v.z as f32])
}

/// The COORD_VEHICLE_STATE message for `state`, numbered `seq` in the stream of epoch `epoch`.
pub(crate) fn encode(state: &VehicleState, epoch: u32, seq: u32) -> MavMessage {
    let position = state.position_m.and_then(finite);
    let velocity = state.velocity_m_s.and_then(finite);
    let yaw = state.yaw_rad.filter(|y| y.is_finite());
    let mut flags = Flags::empty();
    for (on, flag) in [
        (position.is_some(), Flags::COORD_VEHICLE_STATE_FLAGS_POSITION_VALID),
        (velocity.is_some(), Flags::COORD_VEHICLE_STATE_FLAGS_VELOCITY_VALID),
        (yaw.is_some(), Flags::COORD_VEHICLE_STATE_FLAGS_YAW_VALID),
        (state.landed, Flags::COORD_VEHICLE_STATE_FLAGS_LANDED),
        (state.armed, Flags::COORD_VEHICLE_STATE_FLAGS_ARMED),
        (state.carrying, Flags::COORD_VEHICLE_STATE_FLAGS_CARRYING),
        (state.carried, Flags::COORD_VEHICLE_STATE_FLAGS_CARRIED),
    ] {
        flags.set(flag, on);
    }
    let ([x, y, z], [vx, vy, vz]) = (single(position), single(velocity));
    MavMessage::COORD_VEHICLE_STATE(COORD_VEHICLE_STATE_DATA {
        epoch,
        state_seq: seq,
        time_boot_ms: state.time_boot_ms.unwrap_or(0),
        x,
        y,
        z,
        vx,
        vy,
        vz,
        yaw: yaw.map_or(0.0, |y| y as f32),
        flags,
    })
}

/// The state a COORD_VEHICLE_STATE carries (non-finite figures count as unknown).
pub(crate) fn decode(m: &COORD_VEHICLE_STATE_DATA) -> VehicleState {
    let vector = |flag: Flags, v: [f32; 3]| {
        m.flags.contains(flag).then(|| Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))).and_then(finite)
    };
    VehicleState {
        time_boot_ms: (m.time_boot_ms != 0).then_some(m.time_boot_ms),
        position_m: vector(Flags::COORD_VEHICLE_STATE_FLAGS_POSITION_VALID, [m.x, m.y, m.z]),
        velocity_m_s: vector(Flags::COORD_VEHICLE_STATE_FLAGS_VELOCITY_VALID, [m.vx, m.vy, m.vz]),
        yaw_rad: (m.flags.contains(Flags::COORD_VEHICLE_STATE_FLAGS_YAW_VALID) && m.yaw.is_finite()).then(|| f64::from(m.yaw)),
        landed: m.flags.contains(Flags::COORD_VEHICLE_STATE_FLAGS_LANDED),
        armed: m.flags.contains(Flags::COORD_VEHICLE_STATE_FLAGS_ARMED),
        carrying: m.flags.contains(Flags::COORD_VEHICLE_STATE_FLAGS_CARRYING),
        carried: m.flags.contains(Flags::COORD_VEHICLE_STATE_FLAGS_CARRIED),
    }
}

/// A watch of `map` applied to the fresh state of `agent`: `None` while there is no state,
/// while it is stale (older than `max_age`) or `map` gives none. It ends (with `None`) when
/// `states` does, i.e. when the coordination link stops. Must be called inside tokio.
pub fn watch_peer<T, F>(mut states: watch::Receiver<PeerStates>, agent: &str, max_age: Duration, map: F) -> watch::Receiver<Option<T>>
where
    T: Clone + PartialEq + Send + Sync + 'static,
    F: Fn(&VehicleState) -> Option<T> + Send + 'static,
{
    let agent = agent.to_string();
    // The value now, and when it must be looked at again without news (a fresh state turning stale).
    let look = move |states: &mut watch::Receiver<PeerStates>, agent: &str| {
        let now = Instant::now();
        let table = states.borrow_and_update();
        let value = fresh(&table, agent, now, max_age).and_then(|s| map(&s));
        let recheck = table.get(agent).map(|s| s.stale_at(max_age)).filter(|at| *at > now);
        (value, recheck)
    };
    let (first, mut recheck) = look(&mut states, &agent);
    let (tx, rx) = watch::channel(first);
    tokio::spawn(async move {
        loop {
            let wake = recheck.map(tokio::time::Instant::from_std);
            tokio::select! {
                changed = states.changed() => if changed.is_err() {
                    tx.send_replace(None);
                    return;
                },
                () = async { tokio::time::sleep_until(wake.unwrap_or_else(tokio::time::Instant::now)).await }, if wake.is_some() => {}
                () = tx.closed() => return,
            }
            let (value, next) = look(&mut states, &agent);
            recheck = next;
            tx.send_if_modified(|old| {
                let changed = *old != value;
                if changed {
                    *old = value;
                }
                changed
            });
        }
    });
    rx
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state_at(x: f64) -> VehicleState {
        VehicleState { position_m: Some(Vector3::new(x, 2.0, 0.5)), armed: true, ..VehicleState::default() }
    }

    fn table(agent: &str, state: VehicleState, seq: u32, arrived: Instant) -> PeerStates {
        PeerStates::from([(agent.to_string(), PeerState { state, epoch: 7, seq, arrived })])
    }

    #[test]
    fn a_state_is_fresh_for_one_second_after_it_arrived() {
        let t0 = Instant::now();
        let states = table("ugv", state_at(1.0), 0, t0);
        let at = |ms: u64| fresh(&states, "ugv", t0 + Duration::from_millis(ms), STALE_AFTER);
        assert_eq!(at(0), Some(state_at(1.0)));
        assert_eq!(at(999), Some(state_at(1.0)));
        assert_eq!(at(1000), None, "stale after 1 s without news");
        assert_eq!(at(5000), None);
        assert_eq!(fresh(&states, "uav", t0, STALE_AFTER), None, "no state of another agent");
        // A clock reading before the arrival (another thread's `now`) is not "stale".
        assert!(states["ugv"].is_fresh(t0.checked_sub(Duration::from_millis(5)).unwrap_or(t0), STALE_AFTER));
    }

    #[test]
    fn only_newer_states_replace_older_ones() {
        let old = PeerState { state: state_at(1.0), epoch: 7, seq: 10, arrived: Instant::now() };
        assert!(replaces(None, 7, 0));
        assert!(replaces(Some(&old), 7, 11));
        assert!(!replaces(Some(&old), 7, 10), "duplicate");
        assert!(!replaces(Some(&old), 7, 9), "reordered");
        assert!(replaces(Some(&old), 8, 0), "a restarted sender");
        let wrapping = PeerState { seq: u32::MAX, ..old };
        assert!(replaces(Some(&wrapping), 7, 0));
    }

    #[test]
    fn encode_and_decode_keep_the_figures_and_the_unknowns() {
        let full = VehicleState {
            time_boot_ms: Some(123_456),
            position_m: Some(Vector3::new(12.5, -3.25, 0.75)),
            velocity_m_s: Some(Vector3::new(0.5, 0.0, -0.25)),
            yaw_rad: Some(1.5),
            landed: false,
            armed: true,
            carrying: true,
            carried: false,
        };
        let unknown = VehicleState { landed: true, carried: true, position_m: Some(Vector3::new(f64::NAN, 0.0, 0.0)), ..VehicleState::default() };
        for (state, expected) in [(full, full), (unknown, VehicleState { position_m: None, ..unknown })] {
            let MavMessage::COORD_VEHICLE_STATE(m) = encode(&state, 3, 4) else { panic!("not a state") };
            assert_eq!((m.epoch, m.state_seq), (3, 4));
            assert_eq!(decode(&m), expected);
        }
    }

    #[tokio::test]
    async fn the_watch_goes_none_when_the_state_is_stale_and_back_when_it_is_fresh() {
        let max_age = Duration::from_millis(150);
        let (tx, rx) = watch::channel(PeerStates::new());
        let mut deck = watch_peer(rx, "ugv", max_age, |s| s.position_m.map(|p| p.x));
        assert_eq!(*deck.borrow_and_update(), None);
        tx.send_replace(table("ugv", state_at(4.0), 0, Instant::now()));
        let bounded = Duration::from_secs(5);
        tokio::time::timeout(bounded, deck.wait_for(|d| *d == Some(4.0))).await.expect("fresh in time").expect("open");
        // No news: stale after max_age, without any change of the table.
        let stale = tokio::time::timeout(bounded, deck.wait_for(Option::is_none)).await.expect("stale in time").expect("open");
        drop(stale);
        tx.send_replace(table("ugv", state_at(5.0), 1, Instant::now()));
        tokio::time::timeout(bounded, deck.wait_for(|d| *d == Some(5.0))).await.expect("fresh again").expect("open");
        // The link stops: the source ends, with no position left in it.
        drop(tx);
        tokio::time::timeout(bounded, async { while deck.changed().await.is_ok() {} }).await.expect("ends");
        assert_eq!(*deck.borrow(), None);
    }
}
