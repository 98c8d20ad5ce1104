//! Action: arm, disarm, mode, take-off, land, hold.

use std::time::Duration;

use mavlink::dialects::ardupilotmega::MavCmd;

use super::command::{Command, CommandOutcome, Refusal};
use super::vehicle_core::Setpoint;
use super::error::VehicleError;
use super::telemetry::LandedState;
use super::handle::Vehicle;
use super::stack::FlightStack;

/// Arming retries: ArduPilot refuses until its EKF is ready (tens of seconds after boot).
#[derive(Debug, Clone, Copy)]
pub struct ArmPolicy {
    pub attempts: u32,
    pub first_backoff: Duration,
    pub max_backoff: Duration,
}

impl Default for ArmPolicy {
    fn default() -> Self {
        ArmPolicy { attempts: 12, first_backoff: Duration::from_millis(500), max_backoff: Duration::from_secs(5) }
    }
}

/// How long the heartbeat may take to show a change we asked for.
const CONFIRM_TIMEOUT: Duration = Duration::from_secs(3);
const MODE_ATTEMPTS: u32 = 3;

/// Arming, modes, take-off and landing.
pub struct Action<'a> {
    vehicle: &'a Vehicle,
}

impl Vehicle {
    pub fn action(&self) -> Action<'_> {
        Action { vehicle: self }
    }
}

impl<'a> Action<'a> {
    fn stack(&self) -> Result<std::sync::Arc<dyn FlightStack>, VehicleError> {
        self.vehicle.stack().ok_or(VehicleError::NotReady(super::vehicle_core::NotReady::NoAutopilot))
    }

    /// Arms, retrying with back-off while the vehicle refuses; the last refusal
    /// (in the vehicle's words) is the error.
    pub async fn arm(&self) -> Result<(), VehicleError> {
        self.arm_with(ArmPolicy::default()).await
    }

    pub async fn arm_with(&self, policy: ArmPolicy) -> Result<(), VehicleError> {
        let mut backoff = policy.first_backoff;
        let mut last = None;
        for attempt in 1..=policy.attempts.max(1) {
            if self.vehicle.snapshot().armed {
                return Ok(());
            }
            let cmd = Command::long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
            match self.vehicle.command(cmd).await? {
                CommandOutcome::Accepted { .. } => {
                    return self.vehicle.wait_for("armed in the heartbeat", CONFIRM_TIMEOUT, |t| t.armed).await.map(|_| ());
                }
                CommandOutcome::LinkLost => return Err(VehicleError::LinkLost),
                outcome => {
                    tracing::warn!(attempt, %outcome, "arming refused; retrying");
                    last = Some(outcome);
                }
            }
            if attempt < policy.attempts {
                tokio::time::sleep(backoff).await;
                backoff = (backoff * 2).min(policy.max_backoff);
            }
        }
        Err(VehicleError::Refused { what: "arming".into(), outcome: last.unwrap_or(CommandOutcome::TimedOut { attempts: 0 }) })
    }

    /// Disarms (`force` also in flight: ArduPilot's magic 21196).
    pub async fn disarm(&self, force: bool) -> Result<(), VehicleError> {
        let p2 = if force { 21196.0 } else { 0.0 };
        self.vehicle
            .command_accepted("disarming", Command::long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0, p2, 0.0, 0.0, 0.0, 0.0, 0.0]))
            .await?;
        self.vehicle.wait_for("disarmed in the heartbeat", CONFIRM_TIMEOUT, |t| !t.armed).await.map(|_| ())
    }

    /// Switches mode by name and waits until the heartbeat shows it (a mode
    /// accepted too early in boot may not stick; we ask again then).
    pub async fn set_mode(&self, name: &str) -> Result<(), VehicleError> {
        let stack = self.stack()?;
        let cmd = stack.set_mode_command(name).ok_or_else(|| VehicleError::UnknownMode(name.to_string()))?;
        let want = stack.mode_number(name);
        for attempt in 1..=MODE_ATTEMPTS {
            if self.vehicle.snapshot().custom_mode == want {
                return Ok(());
            }
            self.vehicle.command_accepted(&format!("mode {name}"), cmd.clone()).await?;
            match self.vehicle.wait_for(&format!("mode {name} in the heartbeat"), CONFIRM_TIMEOUT, |t| t.custom_mode == want).await {
                Ok(_) => return Ok(()),
                Err(VehicleError::Timeout { .. }) if attempt < MODE_ATTEMPTS => {
                    tracing::warn!(mode = name, attempt, "mode accepted but not shown by the heartbeat; asking again");
                }
                Err(e) => return Err(e),
            }
        }
        Err(VehicleError::Timeout { what: format!("mode {name} in the heartbeat"), after_s: CONFIRM_TIMEOUT.as_secs_f64() })
    }

    /// Switches to the mode that follows companion setpoints (GUIDED on ArduPilot).
    pub async fn set_offboard_mode(&self) -> Result<(), VehicleError> {
        let stack = self.stack()?;
        self.set_mode(stack.offboard_mode()).await
    }

    /// MAV_CMD_NAV_TAKEOFF to `altitude_m` above home. Needs the offboard mode and arming first.
    pub async fn takeoff(&self, altitude_m: f64) -> Result<(), VehicleError> {
        let stack = self.stack()?;
        if !stack.can_take_off() {
            return Err(VehicleError::Unsupported(format!("{} does not take off", stack.name())));
        }
        let cmd = Command::long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, altitude_m as f32]);
        match self.vehicle.command(cmd).await? {
            CommandOutcome::Accepted { .. } => Ok(()),
            CommandOutcome::LinkLost => Err(VehicleError::LinkLost),
            // A retransmitted take-off reaches a vehicle already climbing, which refuses it.
            outcome @ CommandOutcome::Rejected { refusal: Refusal::Failed | Refusal::Denied, .. }
                if matches!(self.vehicle.snapshot().landed, LandedState::TakingOff | LandedState::InAir) =>
            {
                tracing::debug!(%outcome, "take-off refused but the vehicle is already in the air");
                Ok(())
            }
            outcome => Err(VehicleError::Refused { what: "take-off".into(), outcome }),
        }
    }

    /// Lands where it is (MAV_CMD_NAV_LAND, or the land mode if the command is unsupported).
    pub async fn land(&self) -> Result<(), VehicleError> {
        let stack = self.stack()?;
        let land_mode = stack.land_mode().ok_or_else(|| VehicleError::Unsupported(format!("{} does not land", stack.name())))?;
        let _ = self.vehicle.set_setpoint(None).await;
        match self.vehicle.command(Command::long(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7])).await? {
            CommandOutcome::Accepted { .. } => Ok(()),
            CommandOutcome::LinkLost => Err(VehicleError::LinkLost),
            outcome @ CommandOutcome::Rejected { .. } if self.vehicle.snapshot().mode == Some(land_mode) => {
                tracing::debug!(%outcome, "land refused but the vehicle is already landing");
                Ok(())
            }
            outcome => {
                tracing::warn!(%outcome, "NAV_LAND not accepted; switching to {land_mode}");
                self.set_mode(land_mode).await
            }
        }
    }

    /// Holds the current position: offboard mode with a position target where the vehicle is
    /// (works for copters and rovers; a rover's HOLD mode would coast).
    pub async fn hold(&self) -> Result<(), VehicleError> {
        let here = self
            .vehicle
            .snapshot()
            .position_m()
            .ok_or_else(|| VehicleError::Unsupported("hold needs a local position".into()))?;
        self.set_offboard_mode().await?;
        self.vehicle.set_setpoint(Some(Setpoint::Position { position_m: here })).await
    }
}
