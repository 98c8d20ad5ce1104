//! Path planning in the OMPL spirit: validity checking apart from the
//! algorithms ([`Validity`]), a termination condition the caller composes
//! ([`Termination`]), an outcome enum ([`PlannerStatus`]), seeded and
//! deterministic planners chosen by name ([`PLANNERS`]).
//!
//! [`plan_path`] is the one-call entry point: a robot of a [`World`], two
//! points and [`PlanOptions`] give a [`PlannedPath`] or a [`PlanError`].

mod box_grid;
mod bracket3d;
mod floor_index;
mod footprint;
mod free_arcs;
mod lazy2d;
mod problem;
mod rrt_star;
mod scan;
mod simplify;
mod status;
mod termination;
mod visibility2d;
#[cfg(test)]
mod visibility2d_eager;
mod visibility3d;

use std::time::{Duration, Instant};

use nalgebra::{Vector2, Vector3};

pub use problem::{path_length, Problem, Validity, WorldValidity};
pub use rrt_star::{rrt_star, RrtStarConfig};
pub use simplify::{shortcut, shorten};
pub use status::PlannerStatus;
pub use termination::{Progress, Termination};

use crate::collision::{Robot, RobotError, RobotKind, World};
use footprint::Footprint;
use visibility2d::DiscProblem;
use box_grid::Aabb3;

/// Planner names accepted by [`PlanOptions::planner`]. `visibility` is the
/// default: exact on the floor, near-exact in 3D.
pub const PLANNERS: &[&str] = &["visibility", "rrt_star", "informed_rrt_star"];

/// The exact floor planner plans this much farther from obstacles than asked,
/// so its paths (exact for a disc among polygons) pass the collision model's
/// own check whatever the rounding.
pub const PLAN_MARGIN_M: f64 = 2e-3;

/// How to plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanOptions {
    /// One of [`PLANNERS`]; `None` for the default.
    pub planner: Option<String>,
    pub seed: u64,
    /// Wall-clock budget.
    pub budget: Duration,
    /// Also stop after this many iterations (sampling planners), for runs that
    /// must repeat exactly whatever the machine's speed.
    pub max_iterations: Option<u64>,
    /// Distance to keep from obstacles beyond the body itself.
    pub clearance_m: f64,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions { planner: None, seed: 1, budget: Duration::from_millis(200), max_iterations: None, clearance_m: 0.0 }
    }
}

/// A planned, collision-free path.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedPath {
    pub waypoints: Vec<Vector3<f64>>,
    pub length_m: f64,
    /// The planner that produced it.
    pub planner: String,
    pub planning_ms: f64,
    /// Proven shortest (the straight line, or the exact floor planner's optimum).
    pub optimal: bool,
    /// A length no valid path can be shorter than (at least the straight line).
    pub lower_bound_m: f64,
}

/// Why no path came back.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("unknown planner `{0}` (known: {known})", known = PLANNERS.join(", "))]
    UnknownPlanner(String),
    #[error(transparent)]
    Robot(#[from] RobotError),
    #[error("the start ({}) is not valid for the {robot}: {why}", fmt_point(.point))]
    InvalidStart { robot: &'static str, point: Vector3<f64>, why: String },
    #[error("the goal ({}) is not valid for the {robot}: {why}", fmt_point(.point))]
    InvalidGoal { robot: &'static str, point: Vector3<f64>, why: String },
    #[error("no path for the {robot}: {reason}")]
    NoPath { robot: &'static str, reason: String },
    #[error("planner `{planner}` returned a path that fails the collision check")]
    Unchecked { planner: String },
}

fn fmt_point(p: &Vector3<f64>) -> String {
    format!("{:.3}, {:.3}, {:.3}", p.x, p.y, p.z)
}

/// The outcome of one planner run, before it is turned into a result.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    pub status: PlannerStatus,
    pub planner: String,
    pub planning_ms: f64,
    /// The path is proven shortest.
    pub optimal: bool,
    /// A length no valid path can be shorter than, better than the straight line
    /// (the UAV's floor-prism bound, `bracket3d`), when one was found.
    pub lower_bound_m: Option<f64>,
}

/// Extra clearance the 3D paths are shortened with (see `visibility3d`): half a
/// millimetre, so shortening never works at an exact touch, where a motion and
/// its pieces can be judged differently; well below anything a length or a
/// vehicle would notice.
const REFINE_MARGIN_M: f64 = 5e-4;

/// Runs the chosen planner for `robot` from `from` to `to` (a UGV's points are
/// taken down to the floor).
pub fn solve(world: &World, kind: RobotKind, from: Vector3<f64>, to: Vector3<f64>, options: &PlanOptions) -> Result<Solution, PlanError> {
    let robot = world.robot(kind)?;
    let name = options.planner.as_deref().unwrap_or("visibility");
    if !PLANNERS.contains(&name) {
        return Err(PlanError::UnknownPlanner(name.to_string()));
    }
    let started = Instant::now();
    let mut termination = Termination::Deadline(started + options.budget);
    if let Some(n) = options.max_iterations {
        termination = termination.or(Termination::Iterations(n));
    }
    let (lo, hi) = robot.reach();
    let problem = Problem { start: robot.canonical(from), goal: robot.canonical(to), lo, hi };
    let validity = WorldValidity { world, robot, clearance_m: options.clearance_m };
    let config = |informed| RrtStarConfig { seed: options.seed, informed, ..RrtStarConfig::default() };
    let mut optimal = false;
    let (status, used) = match name {
        "rrt_star" => (rrt_star(&problem, &validity, &termination, &config(false)), name.to_string()),
        "informed_rrt_star" => (rrt_star(&problem, &validity, &termination, &config(true)), name.to_string()),
        _ => {
            let exact = if robot.kind().is_ground() {
                let outcome = disc_problem(world, robot, &problem, options.clearance_m).solve_within(termination.deadline(), options.budget);
                optimal = outcome.optimal && outcome.status.exact().is_some();
                Some(outcome.status)
            } else {
                let margined = WorldValidity { clearance_m: options.clearance_m + REFINE_MARGIN_M, ..validity };
                // Half the budget for the graph; if it could not finish its
                // stages in that time (a large yard), informed RRT* has the rest
                // and the shorter path is kept.
                let halfway = termination.deadline().map(|d| started + d.saturating_duration_since(started) / 2);
                visibility3d::visibility_3d(&problem, &validity, &margined, &grown_boxes(world, robot, options.clearance_m), halfway).map(|v| {
                    optimal = v.optimal;
                    match v.status {
                        PlannerStatus::Exact(w) if !v.complete => {
                            let sampled = rrt_star(&problem, &validity, &termination, &config(true));
                            match sampled.exact() {
                                Some(s) if path_length(s) < path_length(&w) - 1e-9 && world.path_valid(robot, s, options.clearance_m) => PlannerStatus::Exact(s.to_vec()),
                                _ => PlannerStatus::Exact(w),
                            }
                        }
                        status => status,
                    }
                })
            };
            match exact {
                Some(PlannerStatus::Exact(w)) if !world.path_valid(robot, &w, options.clearance_m) => {
                    tracing::warn!("visibility path failed the collision check; falling back to informed RRT*");
                    optimal = false;
                    (rrt_star(&problem, &validity, &termination, &config(true)), "informed_rrt_star".to_string())
                }
                Some(status) => (status, name.to_string()),
                None => (rrt_star(&problem, &validity, &termination, &config(true)), "informed_rrt_star".to_string()),
            }
        }
    };
    let straight = (problem.goal - problem.start).norm();
    optimal |= status.exact().is_some_and(|w| path_length(w) <= straight + 1e-9);
    // A bracket for a path not proven shortest, in a twentieth of the budget past it.
    let lower_bound_m = match status.exact() {
        Some(_) if !optimal && kind == RobotKind::Uav => {
            let deadline = Instant::now() + options.budget / 20;
            bracket3d::floor_prism_bound(world, robot, problem.start, problem.goal, options.clearance_m, deadline)
        }
        _ => None,
    };
    let planning_ms = started.elapsed().as_secs_f64() * 1e3;
    Ok(Solution { status, planner: used, planning_ms, optimal, lower_bound_m })
}

/// Plans a collision-free path (see [`solve`] for the raw outcome).
pub fn plan_path(world: &World, kind: RobotKind, from: Vector3<f64>, to: Vector3<f64>, options: &PlanOptions) -> Result<PlannedPath, PlanError> {
    let robot = world.robot(kind)?;
    let solution = solve(world, kind, from, to, options)?;
    let why = |p: Vector3<f64>| explain_invalid(world, robot, robot.canonical(p), options.clearance_m);
    match solution.status {
        PlannerStatus::Exact(waypoints) => {
            if !world.path_valid(robot, &waypoints, options.clearance_m) {
                return Err(PlanError::Unchecked { planner: solution.planner });
            }
            let straight = (robot.canonical(to) - robot.canonical(from)).norm();
            let lower_bound_m = solution.lower_bound_m.map_or(straight, |b| b.max(straight));
            let length_m = path_length(&waypoints);
            Ok(PlannedPath { length_m, waypoints, planner: solution.planner, planning_ms: solution.planning_ms, optimal: solution.optimal, lower_bound_m: if solution.optimal { length_m } else { lower_bound_m.min(length_m) } })
        }
        PlannerStatus::Approximate { gap_m, .. } => Err(PlanError::NoPath {
            robot: kind.name(),
            reason: format!("no path found within {} ms (the closest valid path ends {gap_m:.2} m short of the goal)", options.budget.as_millis()),
        }),
        PlannerStatus::NoPath { reason } => Err(PlanError::NoPath { robot: kind.name(), reason }),
        PlannerStatus::InvalidStart => Err(PlanError::InvalidStart { robot: kind.name(), point: from, why: why(from) }),
        PlannerStatus::InvalidGoal => Err(PlanError::InvalidGoal { robot: kind.name(), point: to, why: why(to) }),
    }
}

fn explain_invalid(world: &World, robot: &Robot, p: Vector3<f64>, clearance_m: f64) -> String {
    if !robot.in_reach(p) {
        let (lo, hi) = robot.reach();
        return format!("outside the reachable box {} .. {}", fmt_point(&lo), fmt_point(&hi));
    }
    match world.collision_at(robot, p, clearance_m) {
        Some(name) if clearance_m > 0.0 => format!("closer than {clearance_m} m to obstacle `{name}`"),
        Some(name) => format!("inside obstacle `{name}`"),
        None => "too close to an obstacle".into(),
    }
}

/// The floor problem for a ground robot: footprints and a disc of its radius.
fn disc_problem(world: &World, robot: &Robot, problem: &Problem, clearance_m: f64) -> DiscProblem {
    let v2 = |v: Vector3<f64>| Vector2::new(v.x, v.y);
    DiscProblem {
        footprints: world.obstacle_shapes().map(|(_, s)| Footprint::of(s)).collect(),
        radius: robot.horizontal_radius() + clearance_m + PLAN_MARGIN_M,
        endpoint_slack: PLAN_MARGIN_M,
        lo: v2(problem.lo),
        hi: v2(problem.hi),
        start: v2(problem.start),
        goal: v2(problem.goal),
        z: problem.start.z,
    }
}

/// Obstacles' boxes grown by the robot's body box and the clearance: supersets
/// of the true configuration-space obstacles (the graph keeps its nodes a
/// millimetre outside them).
fn grown_boxes(world: &World, robot: &Robot, clearance_m: f64) -> Vec<Aabb3> {
    let (body_lo, body_hi) = robot.body_box();
    let m = Vector3::repeat(clearance_m);
    world
        .obstacle_shapes()
        .map(|(_, s)| {
            let (lo, hi) = s.aabb();
            Aabb3 { lo: lo - body_hi - m, hi: hi - body_lo + m }
        })
        .collect()
}
