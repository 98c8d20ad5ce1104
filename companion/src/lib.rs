//! The companion computer: links, vehicle API, planner glue, coordination and the mission.
