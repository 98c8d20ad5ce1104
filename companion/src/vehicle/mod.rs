//! The vehicle API: one module per capability over one shared core (the MAVSDK shape).
//!
//! [`Vehicle`] is a cheap, cloneable handle on a driver task that owns the
//! sans-IO [`VehicleCore`]. Capabilities hang off it: [`Vehicle::telemetry`],
//! [`Vehicle::action`], [`Vehicle::setpoints`], [`Vehicle::gripper`],
//! [`Vehicle::streams`]. Every operation is one `async fn`; dropping its future
//! cancels it.

mod action;
mod command;
mod vehicle_core;
mod driver;
mod error;
mod gripper;
mod handle;
mod placement;
mod setpoints;
mod stack;
mod streams;
mod telemetry;

pub use action::{Action, ArmPolicy};
pub use command::{
    Command, CommandConfig, CommandEngine, CommandEvent, CommandOutcome, CommandTarget, CommandToken, Refusal,
};
pub use vehicle_core::{CoreConfig, CoreEvent, NotReady, ONBOARD_COMPUTER_COMPONENT, ParamToken, Setpoint, VehicleCore};
pub use error::VehicleError;
pub use gripper::Gripper;
pub use handle::Vehicle;
pub use setpoints::Setpoints;
pub use stack::{ArduCopter, ArduRover, FlightStack, VehicleClass, mask, stack_for};
pub use streams::Streams;
pub use telemetry::{
    AutopilotInfo, Attitude, Battery, GlobalPosition, LandedState, LinkState, LocalNed, LocalPosition, StatusText, Telemetry,
};
