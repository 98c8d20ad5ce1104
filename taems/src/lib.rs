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
//!
//! ```
//! use std::collections::BTreeMap;
//! let src = include_str!("../examples/paper_section4.toml");
//! let tree = taems::format::parse_toml("paper_section4.toml", src).unwrap();
//! let report = taems::sim::coordinate(
//!     &tree,
//!     &taems::dtc::Criteria::default(),
//!     BTreeMap::new(),
//!     taems::sim::BusConfig::default(),
//! )
//! .unwrap();
//! assert_eq!(report.duration, 48.0);
//! ```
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
