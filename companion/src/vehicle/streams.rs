//! Stream-rate requests.

use super::handle::Vehicle;
use super::command::CommandOutcome;
use super::error::VehicleError;

pub struct Streams<'a> {
    vehicle: &'a Vehicle,
}

impl Vehicle {
    pub fn streams(&self) -> Streams<'_> {
        Streams { vehicle: self }
    }
}

impl<'a> Streams<'a> {
    /// MAV_CMD_SET_MESSAGE_INTERVAL: `message_id` at `hz` (0 or less stops it).
    pub async fn set_rate(&self, message_id: u32, hz: f32) -> Result<(), VehicleError> {
        match self.vehicle.message_rate(message_id, hz).await? {
            CommandOutcome::Accepted { .. } => Ok(()),
            outcome => Err(VehicleError::Refused { what: format!("rate of message {message_id}"), outcome }),
        }
    }

    /// Asks again for every telemetry stream (REQUEST_DATA_STREAM and the per-message rates).
    pub async fn request_all(&self) -> Result<(), VehicleError> {
        self.vehicle.request_streams().await
    }
}
