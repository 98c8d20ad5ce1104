//! One vehicle's autopilot, emulating ArduPilot Copter or Rover on the wire.
//!
//! A sans-IO state machine: frames come in through [`Autopilot::handle_inbound`],
//! physics events through [`Autopilot::handle_event`], time through
//! [`Autopilot::tick`] (which also sets the physics demand and schedules the
//! streams); everything to send comes out of [`Autopilot::poll_transmit`].
//! It never reads a clock and never touches a socket.
//!
//! This file only declares the parts and re-exports; the [`Autopilot`] itself
//! is in `machine`, what it sends in `transmit`.

mod auto;
mod auto_state;
pub mod battery;
mod commands;
pub mod ekf;
mod failsafe;
mod fault_state;
pub mod guided;
mod inbound;
mod machine;
mod navigation;
pub mod mission;
pub mod modes;
pub mod params;
pub mod streams;
pub mod telemetry;
mod transmit;

pub use crate::serve::PeerId;
pub use machine::Autopilot;
pub use transmit::{Destination, Outgoing, Transmit};
