//! The SITL: per vehicle an ArduPilot-like autopilot emulator over a physics model.
//!
//! Three layers, kept apart: [`physics`] (bodies, controllers, couplings,
//! energy; stepped in simulated time), [`autopilot`] (one sans-IO MAVLink state
//! machine per vehicle), and [`serve`] (frame codec and peer table; sockets
//! live in the binary). [`sim::Simulation`] ties a world to its autopilots.

pub mod physics;
pub mod autopilot;
pub mod boot;
pub mod faults;
pub mod serve;
pub mod sim;

pub use boot::{BootOffset, BootTimes};
pub use sim::{SimOptions, Simulation, Summary, ValveSummary};
