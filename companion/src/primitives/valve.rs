//! The valve: hover at the grip point and grip it; turn it and watch the angle.

use std::time::Duration;

use nalgebra::Vector3;

use super::flight::{first_position, hold_at};
use super::{Ctx, PrimitiveError, limits, next_telemetry};
use crate::vehicle::{Command, Telemetry};
use mavlink::dialects::ardupilotmega::MavCmd;

/// The SITL grips only within 0.3 m of the grip point; aim well inside that.
const GRIP_TOLERANCE_M: f64 = 0.15;
const GRIP_HOLD_S: f64 = 1.0;
/// The valve has turned when within this of the target angle (tight: releasing early stops the turn).
const ANGLE_TOLERANCE_DEG: f64 = 0.5;

fn now_s(t: &Telemetry) -> f64 {
    t.vehicle_time_s().unwrap_or(0.0)
}

/// Holds at `grip_point` until steady, then grips.
pub(super) async fn grip(ctx: &Ctx, grip_point: Vector3<f64>, settle_s: f64) -> Result<(), PrimitiveError> {
    first_position(ctx).await?;
    ctx.vehicle.action().set_offboard_mode().await?;
    hold_at(ctx, grip_point, GRIP_TOLERANCE_M, GRIP_HOLD_S, (0.0, 80.0), "holding at the grip point").await?;
    ctx.report(85.0, "gripping the valve");
    ctx.vehicle.gripper().grab().await?;
    super::deck::settle(ctx, settle_s, 85.0, "closing the grip on the valve").await
}

/// MAV_CMD_USER_1 turns the gripped valve; done when `valve_deg` reaches the target.
pub(super) async fn turn(ctx: &Ctx, degrees: f64, duration_s: f64) -> Result<(), PrimitiveError> {
    // The angle streams at 2 Hz; wait for a first value so the target is absolute.
    let t = ctx.vehicle.wait_for("the valve angle", Duration::from_secs(10), |t| t.valve_deg.is_some()).await?;
    let from_deg = t.valve_deg.unwrap_or(0.0);
    let target_deg = from_deg + degrees;
    ctx.vehicle
        .command_accepted("turning the valve", Command::long(MavCmd::MAV_CMD_USER_1, [degrees as f32, duration_s as f32, 0.0, 0.0, 0.0, 0.0, 0.0]))
        .await?;
    let mut rx = ctx.vehicle.telemetry();
    let mut last = from_deg;
    let mut last_at = now_s(&t);
    loop {
        let t = rx.borrow_and_update().clone();
        let angle = t.valve_deg.unwrap_or(last);
        ctx.report(100.0 * (angle - from_deg) / degrees.abs().max(1e-6) * degrees.signum(), "turning the valve");
        if (angle - target_deg).abs() <= ANGLE_TOLERANCE_DEG {
            return Ok(());
        }
        if (angle - last).abs() > 0.1 {
            last = angle;
            last_at = now_s(&t);
        } else if now_s(&t) - last_at > limits::STALL_S {
            return Err(PrimitiveError::Stalled { phase: "turning the valve", after_s: limits::STALL_S });
        }
        next_telemetry(&mut rx).await?;
    }
}
