//! Exact shortest paths for a disc robot on the floor among convex footprints.
//!
//! The obstacles grown by the robot's radius are rounded polygons (and larger
//! discs). A shortest path is made of straight segments tangent to the circles
//! at their corners and arcs along those circles: a shortest path in the
//! tangent graph. [`DiscProblem::solve_within`] searches that graph lazily
//! (`lazy2d`: A* that generates tangents from the state it expands and checks
//! them only when they come off the queue) over a shared grid index of the
//! footprints (`floor_index`), within a deadline. Arcs are output as short
//! straight pieces circumscribed about the circle, so the polyline keeps its
//! clearance; with `footprint::ARC_PIECE_RAD` they add less than 0.05 % to an arc's length.

use std::time::{Duration, Instant};

use nalgebra::Vector3;

use super::floor_index::{FloorIndex, EPS};
use super::footprint::{Footprint, P2};
use super::lazy2d;
use super::status::PlannerStatus;


/// A planar disc-robot problem among footprints.
#[derive(Debug, Clone)]
pub(crate) struct DiscProblem {
    pub(crate) footprints: Vec<Footprint>,
    /// Distance the robot's centre keeps from every footprint.
    pub(crate) radius: f64,
    /// The start and goal may be this much closer than `radius` (the caller's
    /// margin over the true clearance), so a point the world accepts is accepted.
    pub(crate) endpoint_slack: f64,
    /// The box the centre must stay in.
    pub(crate) lo: P2,
    pub(crate) hi: P2,
    pub(crate) start: P2,
    pub(crate) goal: P2,
    /// The `z` of the output waypoints.
    pub(crate) z: f64,
}

/// What the floor planner found.
#[derive(Debug, Clone)]
pub(crate) struct DiscOutcome {
    pub(crate) status: PlannerStatus,
    /// The path is proven shortest.
    pub(crate) optimal: bool,
    /// Its exact length, arcs as arcs (infinite without a path); for the tests.
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) cost: f64,
}

impl DiscProblem {
    pub(crate) fn in_box(&self, p: P2) -> bool {
        p.x >= self.lo.x - EPS && p.x <= self.hi.x + EPS && p.y >= self.lo.y - EPS && p.y <= self.hi.y + EPS
    }

    pub(crate) fn endpoint_free(&self, p: P2) -> bool {
        self.in_box(p) && self.footprints.iter().all(|f| f.point_distance(p) >= self.radius - self.endpoint_slack - EPS)
    }

    /// Solves the problem exactly (up to the arcs' output pieces), or returns the
    /// best path found when `deadline` comes first (not proven optimal), or
    /// "no path found within B ms" (`budget`, the caller's) if there is none yet.
    pub(crate) fn solve_within(self, deadline: Option<Instant>, budget: Duration) -> DiscOutcome {
        let fail = |status| DiscOutcome { status, optimal: false, cost: f64::INFINITY };
        if !self.endpoint_free(self.start) {
            return fail(PlannerStatus::InvalidStart);
        }
        if !self.endpoint_free(self.goal) {
            return fail(PlannerStatus::InvalidGoal);
        }
        let (start, goal, z) = (self.start, self.goal, self.z);
        let index = FloorIndex::shared(self.footprints, self.radius, self.lo, self.hi);
        let outcome = lazy2d::shortest(&index, start, goal, deadline);
        let to3 = |p: P2| Vector3::new(p.x, p.y, z);
        let length = outcome.found.as_ref().map_or(f64::INFINITY, |f| f.cost);
        tracing::debug!(expansions = outcome.expansions, length_m = length, "floor planner done");
        match outcome.found {
            Some(f) => {
                if !f.optimal {
                    tracing::info!(length_m = f.cost, "floor planner: deadline reached; returning the best path so far (not proven shortest)");
                }
                DiscOutcome { status: PlannerStatus::Exact(f.points.into_iter().map(to3).collect()), optimal: f.optimal, cost: f.cost }
            }
            None if outcome.timed_out => {
                let reason = format!("no path found within {} ms", budget.as_millis());
                DiscOutcome { status: PlannerStatus::NoPath { reason }, optimal: false, cost: f64::INFINITY }
            }
            None => DiscOutcome {
                status: PlannerStatus::NoPath { reason: "the goal cannot be reached without crossing an obstacle's footprint".into() },
                optimal: true,
                cost: f64::INFINITY,
            },
        }
    }
}

