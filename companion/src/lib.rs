//! The companion computer: links, vehicle API, planner glue, coordination and the mission.
pub mod coordination;
pub mod link;
pub mod mission;
pub mod primitives;
pub mod tlog;
pub mod vehicle;
pub mod cli;
