//! TÆMS task trees, Design-to-Criteria scheduling and GPGP coordination.
//!
//! Pure: no sockets, no threads, no clock reads. Time is always an argument.
//!
//! - [`format`]: the native TOML and classic textual formats, parsed into one [`Tree`].
//! - [`qaf`] and [`nle`]: the semantics of quality accumulation and interrelationships.
//! - [`dtc`]: Design-to-Criteria: alternatives, criteria, the best (or top-k) alternative.
//! - [`schedule`]: timed per-agent schedules with slack, delays and commitments.
//! - [`gpgp`]: the coordination [`gpgp::Agent`], a sans-IO state machine.
//! - [`sim`]: an in-memory bus with a simulated clock and [`sim::coordinate`].
#![warn(missing_docs)]

pub mod distribution;
pub mod command;
pub mod dtc;
pub mod format;
pub mod gpgp;
pub mod model;
pub mod nle;
pub mod qaf;
pub mod schedule;
pub mod sim;

pub use distribution::Distribution;
pub use model::{NodeId, Tree};
