//! Behaviour primitives (the mission's action server): fly a path, drive a path,
//! land on the UGV's deck, perch, carry, set down and release, take off from the
//! deck, grip and turn the valve, idle.
//!
//! Each runs as a task against the [`Vehicle`] API: [`Executor::start`] returns a
//! [`PrimitiveHandle`] with live progress (percent), a cancel switch, and the
//! result. On failure or cancellation the vehicle is left safe: it holds its
//! position, or lands if the link to the companion's peer has been gone longer
//! than the policy allows. Durations inside primitives are vehicle time (the
//! autopilot's time_boot_ms), so the same code runs at any SITL speed-up.

mod deck;
mod flight;
mod follow;
mod valve;

use std::time::Duration;

use nalgebra::Vector3;
use tokio::sync::{broadcast, watch};
use tracing::Instrument;

use crate::vehicle::{LandedState, LinkState, Telemetry, Vehicle, VehicleError};

pub use deck::LINE_UP_ABOVE_DECK_M;
pub use follow::PathTracker;

/// A deck position source: the top of the UGV's deck in ENU (from the UGV's telemetry
/// or from the state the UGV's companion publishes). `None` while the position is unknown
/// or stale: the deck landing then holds above the deck. A source that closed holding a
/// position is a deck that stays there; one that closed holding none has ended.
pub type DeckSource = watch::Receiver<Option<Vector3<f64>>>;

/// What to do. Paths are ENU waypoints from the planner, starting near the vehicle.
#[derive(Debug, Clone)]
pub enum Primitive {
    /// Arm (retrying while refused) and climb to `altitude_m` above home.
    TakeOff { altitude_m: f64 },
    /// Fly a 3D path (UAV).
    FlyPath { path: Vec<Vector3<f64>> },
    /// Drive a 2D path (UGV; z ignored; holonomic or not, the follower uses position targets).
    DrivePath { path: Vec<Vector3<f64>> },
    /// Land where the vehicle is.
    Land,
    /// Land on the UGV's deck, following it if it has moved.
    LandOnDeck { deck: DeckSource, ugv_radius_m: f64 },
    /// Grip the UGV while landed on its deck; `settle_s` (vehicle time, e.g. the scenario's
    /// perch_duration) lets the grip close before anything else happens.
    Perch { settle_s: f64 },
    /// Lift the gripped UGV (taking off if it stands) and fly a path with it hanging below.
    Carry { path: Vec<Vector3<f64>> },
    /// Descend until the carried UGV stands on the ground, then let go of it (waiting
    /// `settle_s`, e.g. release_duration).
    SetDownAndRelease { settle_s: f64 },
    /// Take off from the UGV's deck (re-arming if the vehicle disarmed there).
    TakeOffFromDeck { altitude_m: f64 },
    /// Hover at the valve's grip point and grip the handle (waiting `settle_s`, e.g. grip_duration).
    GripValve { grip_point: Vector3<f64>, settle_s: f64 },
    /// Turn the gripped valve by `degrees` (positive = left) over `duration_s` (0 = the scenario's).
    TurnValve { degrees: f64, duration_s: f64 },
    /// Let go of whatever the gripper holds.
    Release,
    /// Wait `duration_s` of vehicle time, holding.
    Idle { duration_s: f64 },
}

impl Primitive {
    pub fn name(&self) -> &'static str {
        match self {
            Primitive::TakeOff { .. } => "take off",
            Primitive::FlyPath { .. } => "fly path",
            Primitive::DrivePath { .. } => "drive path",
            Primitive::Land => "land",
            Primitive::LandOnDeck { .. } => "land on deck",
            Primitive::Perch { .. } => "perch",
            Primitive::Carry { .. } => "carry",
            Primitive::SetDownAndRelease { .. } => "set down and release",
            Primitive::TakeOffFromDeck { .. } => "take off from deck",
            Primitive::GripValve { .. } => "grip valve",
            Primitive::TurnValve { .. } => "turn valve",
            Primitive::Release => "release",
            Primitive::Idle { .. } => "idle",
        }
    }
}

/// Live progress of a running primitive.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// 0..=100.
    pub percent: f64,
    /// What it is doing now ("climbing", "tracking the deck", ...).
    pub phase: &'static str,
}

/// Why a primitive did not complete.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PrimitiveError {
    #[error("cancelled")]
    Cancelled,
    #[error(transparent)]
    Vehicle(#[from] VehicleError),
    /// The vehicle reported a crash (its own words).
    #[error("crashed: {0}")]
    Crashed(String),
    #[error("no progress for {after_s:.0} s of vehicle time while {phase}")]
    Stalled { phase: &'static str, after_s: f64 },
    #[error("cannot start: {0}")]
    Precondition(String),
    #[error("the link to the peer companion has been lost for more than {0:.0} s")]
    PeerLost(f64),
    #[error("{0}")]
    Failed(String),
}

/// What a completed primitive reports.
#[derive(Debug, Clone, PartialEq)]
pub struct PrimitiveReport {
    pub primitive: &'static str,
    /// Vehicle time it took.
    pub duration_s: f64,
    /// Where the vehicle ended (ENU), if known.
    pub final_position_m: Option<Vector3<f64>>,
}

/// What to do when a primitive fails.
#[derive(Debug, Clone)]
pub struct SafetyPolicy {
    /// `true` while the peer companion is heard (None: no peer to watch).
    pub peer_alive: Option<watch::Receiver<bool>>,
    /// Land (a flying vehicle) once the peer has been silent this long.
    pub peer_loss_timeout: Duration,
}

impl Default for SafetyPolicy {
    fn default() -> Self {
        SafetyPolicy { peer_alive: None, peer_loss_timeout: Duration::from_secs(10) }
    }
}

/// Runs primitives on one vehicle.
#[derive(Clone)]
pub struct Executor {
    vehicle: Vehicle,
    safety: SafetyPolicy,
}

/// Cancels a running primitive (see [`PrimitiveHandle::canceller`]).
#[derive(Clone)]
pub struct Canceller(watch::Sender<bool>);

impl Canceller {
    pub fn cancel(&self) {
        let _ = self.0.send(true);
    }
}

/// A running primitive.
pub struct PrimitiveHandle {
    progress: watch::Receiver<Progress>,
    cancel: watch::Sender<bool>,
    task: tokio::task::JoinHandle<Result<PrimitiveReport, PrimitiveError>>,
}

impl PrimitiveHandle {
    /// Progress updates.
    pub fn progress(&self) -> watch::Receiver<Progress> {
        self.progress.clone()
    }
    /// Asks the primitive to stop; it then makes the vehicle safe and ends `Cancelled`.
    pub fn cancel(&self) {
        let _ = self.cancel.send(true);
    }
    /// A switch that cancels the primitive, kept while [`PrimitiveHandle::finish`] is awaited.
    pub fn canceller(&self) -> Canceller {
        Canceller(self.cancel.clone())
    }
    /// Waits for the result.
    pub async fn finish(self) -> Result<PrimitiveReport, PrimitiveError> {
        match self.task.await {
            Ok(r) => r,
            Err(e) => Err(PrimitiveError::Failed(format!("primitive task ended abnormally: {e}"))),
        }
    }
}

/// What a primitive body gets.
pub(crate) struct Ctx {
    pub(crate) vehicle: Vehicle,
    progress: watch::Sender<Progress>,
}

impl Ctx {
    pub(crate) fn report(&self, percent: f64, phase: &'static str) {
        let p = Progress { percent: percent.clamp(0.0, 100.0), phase };
        self.progress.send_if_modified(|old| {
            let changed = (old.percent - p.percent).abs() >= 0.5 || old.phase != p.phase;
            if changed {
                *old = p;
            }
            changed
        });
    }
}

impl Executor {
    pub fn new(vehicle: Vehicle, safety: SafetyPolicy) -> Executor {
        Executor { vehicle, safety }
    }

    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// Starts `primitive`; it runs until done, failed or cancelled.
    pub fn start(&self, primitive: Primitive) -> PrimitiveHandle {
        let (progress_tx, progress_rx) = watch::channel(Progress { percent: 0.0, phase: "starting" });
        let (cancel_tx, cancel_rx) = watch::channel(false);
        let vehicle = self.vehicle.clone();
        let safety = self.safety.clone();
        let task = tokio::spawn(run(vehicle, safety, primitive, progress_tx, cancel_rx));
        PrimitiveHandle { progress: progress_rx, cancel: cancel_tx, task }
    }

    /// Runs `primitive` to the end.
    pub async fn run(&self, primitive: Primitive) -> Result<PrimitiveReport, PrimitiveError> {
        self.start(primitive).finish().await
    }
}

async fn run(
    vehicle: Vehicle,
    safety: SafetyPolicy,
    primitive: Primitive,
    progress: watch::Sender<Progress>,
    cancel: watch::Receiver<bool>,
) -> Result<PrimitiveReport, PrimitiveError> {
    let span = tracing::info_span!("primitive", name = primitive.name());
    run_in_span(vehicle, safety, primitive, progress, cancel).instrument(span).await
}

async fn run_in_span(
    vehicle: Vehicle,
    safety: SafetyPolicy,
    primitive: Primitive,
    progress: watch::Sender<Progress>,
    mut cancel: watch::Receiver<bool>,
) -> Result<PrimitiveReport, PrimitiveError> {
    let name = primitive.name();
    let start_s = vehicle.snapshot().vehicle_time_s();
    let ctx = Ctx { vehicle: vehicle.clone(), progress };
    let mut texts = vehicle.status_texts();
    tracing::info!("started");
    let result = tokio::select! {
        r = body(&ctx, primitive) => r,
        _ = cancelled(&mut cancel) => Err(PrimitiveError::Cancelled),
        text = crash_report(&mut texts) => Err(PrimitiveError::Crashed(text)),
        waited = peer_lost(&safety) => Err(PrimitiveError::PeerLost(waited)),
    };
    match &result {
        Ok(()) => {
            ctx.report(100.0, "done");
            tracing::info!("completed");
        }
        Err(e) => {
            tracing::warn!(error = %e, "failed; making the vehicle safe");
            make_safe(&vehicle, matches!(e, PrimitiveError::PeerLost(_))).await;
        }
    }
    result?;
    let t = vehicle.snapshot();
    Ok(PrimitiveReport {
        primitive: name,
        duration_s: match (start_s, t.vehicle_time_s()) {
            (Some(a), Some(b)) => (b - a).max(0.0),
            _ => 0.0,
        },
        final_position_m: t.position_m(),
    })
}

async fn body(ctx: &Ctx, primitive: Primitive) -> Result<(), PrimitiveError> {
    match primitive {
        Primitive::TakeOff { altitude_m } => flight::take_off(ctx, altitude_m).await,
        Primitive::FlyPath { path } => flight::follow(ctx, path, false, "flying").await,
        Primitive::DrivePath { path } => flight::drive(ctx, path).await,
        Primitive::Land => flight::land(ctx).await,
        Primitive::LandOnDeck { deck, ugv_radius_m } => deck::land_on_deck(ctx, deck, ugv_radius_m).await,
        Primitive::Perch { settle_s } => deck::perch(ctx, settle_s).await,
        Primitive::Carry { path } => deck::carry(ctx, path).await,
        Primitive::SetDownAndRelease { settle_s } => deck::set_down_and_release(ctx, settle_s).await,
        Primitive::TakeOffFromDeck { altitude_m } => deck::take_off_from_deck(ctx, altitude_m).await,
        Primitive::GripValve { grip_point, settle_s } => valve::grip(ctx, grip_point, settle_s).await,
        Primitive::TurnValve { degrees, duration_s } => valve::turn(ctx, degrees, duration_s).await,
        Primitive::Release => Ok(ctx.vehicle.gripper().release().await?),
        Primitive::Idle { duration_s } => flight::idle(ctx, duration_s).await,
    }
}

/// Resolves when cancel is asked for (never if the handle was dropped without asking).
async fn cancelled(cancel: &mut watch::Receiver<bool>) {
    if cancel.wait_for(|c| *c).await.is_err() {
        std::future::pending::<()>().await;
    }
}

/// Resolves with the text of a crash report from the vehicle.
async fn crash_report(texts: &mut broadcast::Receiver<crate::vehicle::StatusText>) -> String {
    loop {
        match texts.recv().await {
            Ok(t) if t.text.starts_with("Crash") => return t.text,
            Ok(_) | Err(broadcast::error::RecvError::Lagged(_)) => {}
            Err(broadcast::error::RecvError::Closed) => std::future::pending::<()>().await,
        }
    }
}

/// Resolves (with the seconds waited) once the peer has been silent longer than the policy allows.
async fn peer_lost(safety: &SafetyPolicy) -> f64 {
    let Some(mut alive) = safety.peer_alive.clone() else { return std::future::pending().await };
    loop {
        if alive.wait_for(|a| !*a).await.is_err() {
            return std::future::pending().await;
        }
        let came_back = tokio::time::timeout(safety.peer_loss_timeout, alive.wait_for(|a| *a)).await;
        if came_back.is_err() {
            return safety.peer_loss_timeout.as_secs_f64();
        }
    }
}

/// Leaves the vehicle safe: hold position (flying or driving), or land if asked; nothing
/// while its link is down or its autopilot's failsafe acts.
pub(crate) async fn make_safe(vehicle: &Vehicle, land: bool) {
    let t = vehicle.snapshot();
    if t.link != LinkState::Up {
        tracing::warn!("link to the autopilot is down: nothing can be commanded; the autopilot's failsafe applies");
        return;
    }
    if t.in_failsafe() {
        // Commanding a hold now would cancel the autopilot's own failsafe action.
        tracing::warn!(mode = ?t.mode, "the autopilot's failsafe acts: leaving the vehicle to it");
        return;
    }
    let flying = matches!(t.landed, LandedState::InAir | LandedState::TakingOff | LandedState::Landing);
    let can_land = vehicle.stack().is_some_and(|s| s.land_mode().is_some());
    let r = if land && flying && can_land { vehicle.action().land().await } else { vehicle.action().hold().await };
    if let Err(e) = r {
        tracing::error!(error = %e, "could not make the vehicle safe");
    }
}

/// Bounds for the waits inside primitives.
pub(crate) mod limits {
    /// Vehicle seconds without progress before a primitive gives up.
    pub const STALL_S: f64 = 30.0;
}

/// Waits for the next telemetry change (fails on link loss or shutdown).
pub(crate) async fn next_telemetry(rx: &mut watch::Receiver<Telemetry>) -> Result<Telemetry, PrimitiveError> {
    // The link-loss detector (3 s) bounds this wait: a silent autopilot turns the link Lost.
    rx.changed().await.map_err(|_| PrimitiveError::Vehicle(VehicleError::Closed))?;
    let t = rx.borrow_and_update().clone();
    if t.link == LinkState::Lost {
        return Err(PrimitiveError::Vehicle(VehicleError::LinkLost));
    }
    Ok(t)
}
