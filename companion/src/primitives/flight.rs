//! Take-off, landing, path following (flying and driving) and idling.

use nalgebra::Vector3;

use super::follow::PathTracker;
use super::{Ctx, PrimitiveError, limits, next_telemetry};
use crate::vehicle::{LandedState, Telemetry, VehicleClass, VehicleError};

/// How far ahead of the vehicle the path target sits.
const CARROT_AHEAD_M: f64 = 1.5;
/// Within this of the path's end the vehicle has arrived (3D for flying).
const ARRIVED_FLYING_M: f64 = 0.35;
/// Ground vehicles: ArduPilot Rover's own WP_RADIUS is much larger; ours is a holonomic SITL.
const ARRIVED_DRIVING_M: f64 = 0.4;
/// Altitude reached when within this of the target.
const ALTITUDE_TOLERANCE_M: f64 = 0.3;
/// A new carrot is sent only when it moved at least this much.
const CARROT_RESEND_M: f64 = 0.05;

fn position(t: &Telemetry) -> Result<Vector3<f64>, PrimitiveError> {
    t.position_m().ok_or_else(|| PrimitiveError::Precondition("no local position from the vehicle yet".into()))
}

/// Vehicle seconds since the autopilot booted; primitives measure durations with it.
fn now_s(t: &Telemetry) -> f64 {
    t.vehicle_time_s().unwrap_or(0.0)
}

/// Waits for a local position (telemetry streams may still be starting).
pub(super) async fn first_position(ctx: &Ctx) -> Result<Telemetry, PrimitiveError> {
    Ok(ctx
        .vehicle
        .wait_for("a local position", std::time::Duration::from_secs(30), |t| t.local.is_some())
        .await?)
}

/// Arm and climb to `altitude_m`.
pub(super) async fn take_off(ctx: &Ctx, altitude_m: f64) -> Result<(), PrimitiveError> {
    let t = first_position(ctx).await?;
    let action = ctx.vehicle.action();
    ctx.report(0.0, "switching to the offboard mode");
    action.set_offboard_mode().await?;
    arm_and_take_off(ctx, altitude_m).await?;
    climb(ctx, position(&t)?.z, altitude_m).await
}

/// Take-offs tried before giving up on an autopilot that keeps disarming.
const TAKE_OFF_ATTEMPTS: u32 = 3;

/// Arms (unless armed) and sends the take-off. An autopilot disarms a vehicle
/// left landed and armed (ArduPilot after DISARM_DELAY), and a lossy link can
/// hold the take-off back that long: then the take-off is refused, and we arm
/// and try again.
pub(super) async fn arm_and_take_off(ctx: &Ctx, altitude_m: f64) -> Result<(), PrimitiveError> {
    let action = ctx.vehicle.action();
    let mut attempt = 1;
    loop {
        if !ctx.vehicle.snapshot().armed {
            ctx.report(0.0, "arming");
            action.arm().await?;
        }
        ctx.report(0.0, "taking off");
        let refused = match action.takeoff(altitude_m).await {
            Err(e @ VehicleError::Refused { .. }) => e,
            other => return Ok(other?),
        };
        // The heartbeat that shows the disarm may trail the refusal.
        let disarmed = ctx.vehicle.wait_for("disarmed in the heartbeat", DISARM_SEEN_WITHIN, |t| !t.armed).await.is_ok();
        if !disarmed || attempt == TAKE_OFF_ATTEMPTS {
            return Err(refused.into());
        }
        tracing::warn!(attempt, %refused, "the autopilot disarmed before the take-off got through; arming again");
        attempt += 1;
    }
}

/// How long a refused take-off waits to see whether the vehicle disarmed.
const DISARM_SEEN_WITHIN: std::time::Duration = std::time::Duration::from_secs(2);

/// Waits until the vehicle is within tolerance of `altitude_m`, reporting progress.
pub(super) async fn climb(ctx: &Ctx, from_z_m: f64, altitude_m: f64) -> Result<(), PrimitiveError> {
    let mut rx = ctx.vehicle.telemetry();
    let mut best_z = f64::NEG_INFINITY;
    let mut best_at_s = now_s(&rx.borrow());
    loop {
        let t = rx.borrow_and_update().clone();
        let z = position(&t)?.z;
        let span = (altitude_m - from_z_m).max(0.1);
        ctx.report(100.0 * (z - from_z_m) / span, "climbing");
        if (z - altitude_m).abs() <= ALTITUDE_TOLERANCE_M {
            return Ok(());
        }
        if z > best_z + 0.05 {
            best_z = z;
            best_at_s = now_s(&t);
        } else if now_s(&t) - best_at_s > limits::STALL_S {
            return Err(PrimitiveError::Stalled { phase: "climbing", after_s: limits::STALL_S });
        }
        next_telemetry(&mut rx).await?;
    }
}

/// Drives a path: the offboard mode, armed, then the same follower as flying,
/// planar; then holds where it is.
pub(super) async fn drive(ctx: &Ctx, path: Vec<Vector3<f64>>) -> Result<(), PrimitiveError> {
    first_position(ctx).await?;
    let action = ctx.vehicle.action();
    action.set_offboard_mode().await?;
    action.arm().await?;
    let end = path.last().map(|p| Vector3::new(p.x, p.y, 0.0));
    follow(ctx, path, true, "driving").await?;
    if let Some(end) = end {
        park(ctx, end).await?;
    }
    // Arrived: hold wherever it stands from now on, so a UGV that the UAV lifts
    // and sets down elsewhere stays there instead of driving back to this point.
    ctx.vehicle.setpoints().hold_here().await?;
    Ok(())
}

/// A ground vehicle parks this close to its path's end when it can: the next
/// motion (a lift, a flight to the valve) was planned from there.
const PARKED_M: f64 = 0.05;
/// Parking ends, where the vehicle stands, after this long (vehicle time)
/// without getting a centimetre closer: an autopilot with a large waypoint
/// radius stops short of the point by design.
const PARK_PATIENCE_S: f64 = 2.0;

/// Sends the path's end as the target until the vehicle is within [`PARKED_M`]
/// of it or stops getting closer.
async fn park(ctx: &Ctx, end: Vector3<f64>) -> Result<(), PrimitiveError> {
    ctx.vehicle.setpoints().position(end).await?;
    let mut rx = ctx.vehicle.telemetry();
    let mut best = f64::INFINITY;
    let mut best_at = now_s(&rx.borrow());
    loop {
        let t = rx.borrow_and_update().clone();
        let off = (position(&t)? - end).xy().norm();
        if off <= PARKED_M {
            return Ok(());
        }
        if off < best - 0.01 {
            best = off;
            best_at = now_s(&t);
        } else if now_s(&t) - best_at > PARK_PATIENCE_S {
            tracing::debug!(off_m = off, "parked short of the path's end");
            return Ok(());
        }
        next_telemetry(&mut rx).await?;
    }
}

/// Follows `path` with position targets a little ahead of the vehicle.
pub(super) async fn follow(ctx: &Ctx, path: Vec<Vector3<f64>>, planar: bool, phase: &'static str) -> Result<(), PrimitiveError> {
    let t = first_position(ctx).await?;
    if !planar {
        let in_air = matches!(t.landed, LandedState::InAir) || position(&t)?.z > 0.3;
        if !in_air {
            return Err(PrimitiveError::Precondition("the vehicle must be flying before it follows a path".into()));
        }
    }
    if !planar && ctx.vehicle.stack().is_some_and(|s| s.class() == VehicleClass::GroundRover) {
        return Err(PrimitiveError::Precondition("a ground vehicle cannot fly a path".into()));
    }
    let mut tracker =
        PathTracker::new(path, planar).ok_or_else(|| PrimitiveError::Precondition("the path is empty".into()))?;
    ctx.vehicle.action().set_offboard_mode().await?;
    let arrived_m = if planar { ARRIVED_DRIVING_M } else { ARRIVED_FLYING_M };
    let setpoints = ctx.vehicle.setpoints();
    let mut rx = ctx.vehicle.telemetry();
    let mut sent: Option<Vector3<f64>> = None;
    // The first score always counts as progress (scores start negative on long detours).
    let mut best_m = f64::NEG_INFINITY;
    let mut best_at_s = now_s(&t);
    loop {
        let t = rx.borrow_and_update().clone();
        let here = position(&t)?;
        tracker.update(here);
        ctx.report(tracker.percent(), phase);
        let near_end = tracker.length_m() - tracker.progress_m() < 0.5;
        let to_end_m = if planar { tracker.distance_to_end(here) } else { (tracker.end() - here).norm() };
        if near_end && to_end_m <= arrived_m {
            return Ok(());
        }
        let mut carrot = tracker.aim(here, CARROT_AHEAD_M);
        if planar {
            carrot.z = 0.0;
        }
        if sent.is_none_or(|s| (s - carrot).norm() >= CARROT_RESEND_M) {
            setpoints.position(carrot).await?;
            sent = Some(carrot);
        }
        // Stalled: neither progress along the path nor getting closer to its end.
        let score = tracker.progress_m() - to_end_m;
        if score > best_m + 0.1 {
            best_m = score;
            best_at_s = now_s(&t);
        } else if now_s(&t) - best_at_s > limits::STALL_S {
            return Err(PrimitiveError::Stalled { phase, after_s: limits::STALL_S });
        }
        next_telemetry(&mut rx).await?;
    }
}

/// Holds a position target at `point` until the vehicle has stayed within
/// `tolerance_m` of it for `hold_s` of vehicle time, reporting percent within `pct`.
pub(super) async fn hold_at(
    ctx: &Ctx,
    point: Vector3<f64>,
    tolerance_m: f64,
    hold_s: f64,
    pct: (f64, f64),
    phase: &'static str,
) -> Result<(), PrimitiveError> {
    let t = first_position(ctx).await?;
    ctx.vehicle.setpoints().position(point).await?;
    let start = (point - position(&t)?).norm().max(0.3);
    let mut rx = ctx.vehicle.telemetry();
    let mut steady_since: Option<f64> = None;
    let mut best = f64::INFINITY;
    let mut best_at = now_s(&t);
    loop {
        let t = rx.borrow_and_update().clone();
        let err = (point - position(&t)?).norm();
        ctx.report(pct.0 + (pct.1 - pct.0) * (1.0 - err / start).clamp(0.0, 1.0), phase);
        if err <= tolerance_m {
            let since = *steady_since.get_or_insert(now_s(&t));
            if now_s(&t) - since >= hold_s {
                return Ok(());
            }
        } else {
            steady_since = None;
        }
        if err < best - 0.05 {
            best = err;
            best_at = now_s(&t);
        } else if now_s(&t) - best_at > limits::STALL_S {
            return Err(PrimitiveError::Stalled { phase, after_s: limits::STALL_S });
        }
        next_telemetry(&mut rx).await?;
    }
}

/// Lands and waits until the vehicle reports it is on the ground.
pub(super) async fn land(ctx: &Ctx) -> Result<(), PrimitiveError> {
    let t = first_position(ctx).await?;
    let from_z = position(&t)?.z;
    ctx.vehicle.action().land().await?;
    wait_landed(ctx, from_z, "landing").await.map(|_| ())
}

/// Waits for landed state ON_GROUND (progress from the height lost).
pub(super) async fn wait_landed(ctx: &Ctx, from_z_m: f64, phase: &'static str) -> Result<Telemetry, PrimitiveError> {
    let mut rx = ctx.vehicle.telemetry();
    let mut lowest = f64::INFINITY;
    let mut lowest_at_s = now_s(&rx.borrow());
    loop {
        let t = rx.borrow_and_update().clone();
        let z = position(&t)?.z;
        ctx.report(100.0 * (from_z_m - z) / from_z_m.max(0.1), phase);
        if t.landed == LandedState::OnGround {
            return Ok(t);
        }
        if z < lowest - 0.05 {
            lowest = z;
            lowest_at_s = now_s(&t);
        } else if now_s(&t) - lowest_at_s > limits::STALL_S {
            return Err(PrimitiveError::Stalled { phase, after_s: limits::STALL_S });
        }
        next_telemetry(&mut rx).await?;
    }
}

/// Waits `duration_s` of vehicle time.
pub(super) async fn idle(ctx: &Ctx, duration_s: f64) -> Result<(), PrimitiveError> {
    let mut rx = ctx.vehicle.telemetry();
    let start = loop {
        if let Some(s) = rx.borrow_and_update().vehicle_time_s() {
            break s;
        }
        next_telemetry(&mut rx).await?;
    };
    loop {
        let now = now_s(&rx.borrow_and_update());
        let done = now - start;
        ctx.report(100.0 * done / duration_s.max(1e-6), "idling");
        if done >= duration_s {
            return Ok(());
        }
        next_telemetry(&mut rx).await?;
    }
}
