//! The UAV and the UGV's deck: landing on it (also after it moved), perching
//! (gripping the UGV), taking off from it, and setting the UGV down again.

use nalgebra::Vector3;
use tokio::sync::watch;

use super::flight::{arm_and_take_off, climb, first_position, wait_landed};
use super::{Ctx, DeckSource, PrimitiveError, limits};
use crate::vehicle::{LandedState, Telemetry, VehicleError};

/// Height of the UAV's reported position above the deck's when it lines up
/// before descending (the mission plans its hover there, so the flight is what
/// was priced).
pub const LINE_UP_ABOVE_DECK_M: f64 = 1.0;
/// Horizontal error allowed before descending onto the deck.
const LINE_UP_TOLERANCE_M: f64 = 0.2;
/// How close over its set-down point the carried UGV must hang before it is lowered.
const SET_DOWN_TOLERANCE_M: f64 = 0.1;
/// The line-up must hold this long (vehicle time), so a moving deck is followed first.
const LINE_UP_HOLD_S: f64 = 1.0;
/// Vehicle seconds the UAV holds for an unknown (stale) deck position before giving up.
const DECK_UNKNOWN_PATIENCE_S: f64 = 60.0;

fn now_s(t: &Telemetry) -> f64 {
    t.vehicle_time_s().unwrap_or(0.0)
}

fn horizontal(v: Vector3<f64>) -> f64 {
    (v.x * v.x + v.y * v.y).sqrt()
}

/// Keeps the vehicle armed while it sits on the deck (ArduPilot's DISARM_DELAY = 0).
async fn keep_armed_on_ground(ctx: &Ctx) {
    let Some((name, value)) = ctx.vehicle.stack().and_then(|s| s.keep_armed_param()) else { return };
    match ctx.vehicle.set_param(name, value).await {
        Ok(v) if v == value => tracing::info!(param = name, value, "auto-disarm on the ground disabled"),
        Ok(v) => tracing::warn!(param = name, echoed = v, "vehicle kept another value; it may disarm on the deck (we re-arm)"),
        Err(e) => tracing::warn!(param = name, error = %e, "could not set; the vehicle may disarm on the deck (we re-arm)"),
    }
}

/// Tracks the deck from above, then lands on it. While the deck's position is unknown
/// (a stale source) the UAV holds where it is, above the deck, and goes on once it is
/// known again; a descent interrupted so lines up again first.
pub(super) async fn land_on_deck(ctx: &Ctx, mut deck: DeckSource, ugv_radius_m: f64) -> Result<(), PrimitiveError> {
    first_position(ctx).await?;
    keep_armed_on_ground(ctx).await;
    let mut deck_open = true;
    loop {
        line_up(ctx, &mut deck, &mut deck_open).await?;
        // Phase 2: land; the autopilot reports ON_GROUND when it touches the deck.
        let from_z = ctx.vehicle.snapshot().position_m().map(|p| p.z).unwrap_or(LINE_UP_ABOVE_DECK_M);
        ctx.vehicle.action().land().await?;
        let landed = tokio::select! {
            t = wait_landed(ctx, from_z, "descending onto the deck") => t?,
            () = deck_unknown(&mut deck) => {
                tracing::warn!("the deck's position went stale during the descent: holding above the deck");
                continue;
            }
        };
        let here = landed.position_m().unwrap_or_default();
        let top = deck.borrow().unwrap_or(here);
        let off = horizontal(here - top);
        if off > ugv_radius_m || here.z < top.z - 0.2 {
            return Err(PrimitiveError::Failed(format!(
                "landed {off:.2} m from the deck's centre at height {:.2} m (deck top {:.2} m): not on the deck",
                here.z, top.z
            )));
        }
        return Ok(());
    }
}

/// Resolves once the deck source holds no position (never if it closed holding one).
async fn deck_unknown(deck: &mut DeckSource) {
    if deck.wait_for(Option::is_none).await.is_err() {
        std::future::pending::<()>().await;
    }
}

/// Phase 1: follows the deck from above until lined up and steady. While the source holds
/// no position the UAV holds where it is (for at most [`DECK_UNKNOWN_PATIENCE_S`]). A source
/// that closed holding a position is a deck that does not move; one that closed empty ended.
async fn line_up(ctx: &Ctx, deck: &mut DeckSource, deck_open: &mut bool) -> Result<(), PrimitiveError> {
    let setpoints = ctx.vehicle.setpoints();
    let mut rx = ctx.vehicle.telemetry();
    let t = rx.borrow().clone();
    let start = t.position_m().ok_or_else(|| PrimitiveError::Precondition("no position".into()))?;
    // Stop where it is first (e.g. descending in the autopilot's land mode), then follow.
    setpoints.position(start).await?;
    ctx.vehicle.action().set_offboard_mode().await?;
    let start_dist = deck.borrow().map(|d| (d - start).norm()).unwrap_or(1.0).max(0.5);
    let mut lined_up_since: Option<f64> = None;
    let mut unknown_since: Option<f64> = None;
    let mut best = f64::INFINITY;
    let mut best_at = now_s(&t);
    loop {
        let t = rx.borrow_and_update().clone();
        let here = t.position_m().ok_or_else(|| PrimitiveError::Precondition("no position".into()))?;
        let Some(top) = *deck.borrow_and_update() else {
            if !*deck_open {
                return Err(PrimitiveError::Failed("the deck position source ended".into()));
            }
            let since = *unknown_since.get_or_insert_with(|| {
                tracing::warn!("the deck's position is unknown (stale): holding");
                now_s(&t)
            });
            ctx.report(0.0, "holding: the deck's position is stale");
            lined_up_since = None;
            if now_s(&t) - since > DECK_UNKNOWN_PATIENCE_S {
                return Err(PrimitiveError::Stalled { phase: "waiting for the deck's position", after_s: DECK_UNKNOWN_PATIENCE_S });
            }
            wait_either(&mut rx, deck, deck_open).await?;
            continue;
        };
        if unknown_since.take().is_some() {
            tracing::info!("the deck's position is known again: lining up");
            (best, best_at) = (f64::INFINITY, now_s(&t));
        }
        let above = top + Vector3::new(0.0, 0.0, LINE_UP_ABOVE_DECK_M);
        setpoints.position(above).await?;
        let err = above - here;
        ctx.report(60.0 * (1.0 - err.norm() / start_dist), "lining up above the deck");
        if horizontal(err) <= LINE_UP_TOLERANCE_M && err.z.abs() <= 0.4 {
            let since = *lined_up_since.get_or_insert(now_s(&t));
            if now_s(&t) - since >= LINE_UP_HOLD_S {
                return Ok(());
            }
        } else {
            lined_up_since = None;
        }
        if err.norm() < best - 0.05 {
            best = err.norm();
            best_at = now_s(&t);
        } else if now_s(&t) - best_at > limits::STALL_S {
            return Err(PrimitiveError::Stalled { phase: "lining up above the deck", after_s: limits::STALL_S });
        }
        wait_either(&mut rx, deck, deck_open).await?;
    }
}

/// Waits for new telemetry or a new deck position (noting when the deck source closes).
async fn wait_either(rx: &mut watch::Receiver<Telemetry>, deck: &mut DeckSource, deck_open: &mut bool) -> Result<(), PrimitiveError> {
    tokio::select! {
        r = rx.changed() => r.map_err(|_| VehicleError::Closed)?,
        r = deck.changed(), if *deck_open => *deck_open = r.is_ok(),
    }
    if rx.borrow().link == crate::vehicle::LinkState::Lost {
        return Err(VehicleError::LinkLost.into());
    }
    Ok(())
}

/// Grips the UGV while landed on its deck.
pub(super) async fn perch(ctx: &Ctx, settle_s: f64) -> Result<(), PrimitiveError> {
    let t = first_position(ctx).await?;
    if t.landed != LandedState::OnGround {
        return Err(PrimitiveError::Precondition("perching needs the UAV landed on the deck".into()));
    }
    ctx.report(10.0, "gripping the UGV");
    ctx.vehicle.gripper().grab().await?;
    settle(ctx, settle_s, 50.0, "closing the grip on the UGV").await
}

/// Waits `settle_s` of vehicle time (a manipulation completing), reporting from `from_pct` to 100.
pub(super) async fn settle(ctx: &Ctx, settle_s: f64, from_pct: f64, phase: &'static str) -> Result<(), PrimitiveError> {
    let mut rx = ctx.vehicle.telemetry();
    let start = now_s(&rx.borrow());
    loop {
        let done = now_s(&rx.borrow_and_update()) - start;
        ctx.report(from_pct + (100.0 - from_pct) * done / settle_s.max(1e-6), phase);
        if done >= settle_s {
            return Ok(());
        }
        super::next_telemetry(&mut rx).await?;
    }
}

/// Takes off from the deck (re-arming first if the vehicle disarmed there).
pub(super) async fn take_off_from_deck(ctx: &Ctx, altitude_m: f64) -> Result<(), PrimitiveError> {
    let t = first_position(ctx).await?;
    let from_z = t.position_m().map(|p| p.z).unwrap_or(0.0);
    let action = ctx.vehicle.action();
    ctx.report(0.0, "switching to the offboard mode");
    action.set_offboard_mode().await?;
    arm_and_take_off(ctx, altitude_m).await?;
    climb(ctx, from_z, altitude_m).await
}

/// Lifts the gripped UGV (a take-off from where it stands, as an autopilot will
/// not leave the ground on position targets alone) and flies it along `path`.
pub(super) async fn carry(ctx: &Ctx, path: Vec<Vector3<f64>>) -> Result<(), PrimitiveError> {
    let t = first_position(ctx).await?;
    if t.landed != LandedState::InAir {
        let here_z = t.position_m().map(|p| p.z).unwrap_or(0.0);
        let altitude_m = path.get(1).map_or(here_z, |p| p.z).max(here_z + 0.5);
        take_off_from_deck(ctx, altitude_m).await?;
    }
    let end = path.last().copied();
    super::flight::follow(ctx, path, false, "carrying").await?;
    // The set-down point was planned clear of the obstacle; arriving roughly is not enough.
    match end {
        Some(end) => super::flight::hold_at(ctx, end, SET_DOWN_TOLERANCE_M, 0.5, (99.0, 100.0), "steadying over the set-down point").await,
        None => Ok(()),
    }
}

/// Descends until the carried UGV stands on the ground, then lets go of it.
pub(super) async fn set_down_and_release(ctx: &Ctx, settle_s: f64) -> Result<(), PrimitiveError> {
    let t = first_position(ctx).await?;
    let from_z = t.position_m().map(|p| p.z).unwrap_or(1.0);
    if t.landed != LandedState::OnGround {
        ctx.vehicle.action().land().await?;
        wait_landed(ctx, from_z, "setting the UGV down").await?;
    }
    keep_armed_on_ground(ctx).await;
    ctx.report(90.0, "releasing the UGV");
    ctx.vehicle.gripper().release().await?;
    settle(ctx, settle_s, 92.0, "opening the grip").await
}
