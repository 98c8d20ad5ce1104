//! Guided setpoints: position and velocity targets in ENU, streamed at 10 Hz by the core.

use nalgebra::Vector3;

use super::handle::Vehicle;
use super::vehicle_core::Setpoint;
use super::error::VehicleError;

/// The setpoint stream of one vehicle. A new target replaces the old one at once.
pub struct Setpoints<'a> {
    vehicle: &'a Vehicle,
}

impl Vehicle {
    pub fn setpoints(&self) -> Setpoints<'_> {
        Setpoints { vehicle: self }
    }
}

impl<'a> Setpoints<'a> {
    /// Go to and hold `position_m` (ENU; ground vehicles ignore z).
    pub async fn position(&self, position_m: Vector3<f64>) -> Result<(), VehicleError> {
        self.vehicle.set_setpoint(Some(Setpoint::Position { position_m })).await
    }

    /// Move at `velocity_m_s` (ENU) until told otherwise.
    pub async fn velocity(&self, velocity_m_s: Vector3<f64>) -> Result<(), VehicleError> {
        self.vehicle.set_setpoint(Some(Setpoint::Velocity { velocity_m_s })).await
    }

    /// Stay wherever the vehicle is, also when something else moves it.
    pub async fn hold_here(&self) -> Result<(), VehicleError> {
        self.vehicle.set_setpoint(Some(Setpoint::HoldHere)).await
    }

    /// Stops streaming (the autopilot keeps the last position target, and stops after a velocity one).
    pub async fn stop(&self) -> Result<(), VehicleError> {
        self.vehicle.set_setpoint(None).await
    }
}
