//! The companion computer, in layers that import only downwards:
//!
//! - [`cli`]: the subcommands; they parse arguments and call down.
//! - [`mission`]: the valve mission: its tree, costs, coordination, execution, demo.
//! - [`runtime`]: one vehicle's companion: scenario, links, vehicle, executor.
//! - [`primitives`] (behaviours with progress) over [`vehicle`] (the autopilot API),
//!   and [`coordination`] (the peer dialect and link), all over [`link`] (MAVLink
//!   framing, transports, routing, tlogs).
pub mod cli;
pub mod coordination;
pub mod fleet;
pub mod link;
pub mod mission;
pub mod primitives;
pub mod runtime;
pub mod vehicle;
