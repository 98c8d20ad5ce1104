//! The companion computer: links, vehicle API, planner glue, coordination and the mission.
pub mod cli;
pub mod link;
pub mod primitives;
pub mod tlog;
pub mod vehicle;
pub mod coordination;
