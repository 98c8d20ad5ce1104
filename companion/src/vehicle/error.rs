//! The vehicle API's one error type.

use super::command::CommandOutcome;
use super::vehicle_core::NotReady;

/// Why a vehicle operation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VehicleError {
    #[error("not connected to the autopilot: {0}")]
    NotReady(#[from] NotReady),
    #[error("the link to the autopilot was lost")]
    LinkLost,
    /// The vehicle said no; the outcome carries its own words when it gave any.
    #[error("{what} refused: {outcome}")]
    Refused { what: String, outcome: CommandOutcome },
    #[error("timed out after {after_s:.1} s waiting for {what}")]
    Timeout { what: String, after_s: f64 },
    #[error("unknown mode {0:?} for this vehicle")]
    UnknownMode(String),
    #[error("not supported: {0}")]
    Unsupported(String),
    #[error("the vehicle driver has stopped")]
    Closed,
}

impl VehicleError {
    /// The vehicle's own explanation, if this is a refusal that came with one.
    pub fn vehicle_reason(&self) -> Option<&str> {
        match self {
            VehicleError::Refused { outcome: CommandOutcome::Rejected { reason: Some(r), .. }, .. } => Some(r),
            _ => None,
        }
    }
}
