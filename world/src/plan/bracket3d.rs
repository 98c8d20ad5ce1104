//! A lower bound on the UAV's shortest path better than the straight line,
//! from the obstacles it would have to climb over.
//!
//! The argument. The UAV is a ball of radius ρ kept `c` away from obstacles:
//! its centre keeps ρ + c from every solid. Take any valid path of the centre
//! from s to g and let Z be the highest it goes. Consider the obstacles that are
//! vertical prisms standing on the floor (boxes, upright cylinders; bottom at
//! or below the lowest height the centre can have) whose top is at Z or above.
//! The centre's height stays between that bottom and that top all along the
//! path, and there the distance from a point to a vertical prism is the
//! horizontal distance to its footprint. So the path's horizontal projection is
//! a path of a disc of radius ρ + c among those footprints (inside the reach
//! box, as the centre is): it is at least L2D(Z) long, the exact shortest such
//! disc path (`lazy2d`, exact). The path also climbs at least Z - s.z and comes
//! down at least Z - g.z: vertical travel V(Z) >= 2Z - s.z - g.z. With the
//! horizontal and vertical speeds h', v' along the path, its length is
//! ∫|(h', v')| >= |(∫|h'|, ∫|v'|)| (the triangle inequality for integrals), so
//! length >= sqrt(L2D(Z)² + V(Z)²). Z is unknown but lies between
//! max(s.z, g.z) and the ceiling, so the least of that bound over Z is a lower
//! bound for every path.
//!
//! Computing it: L2D(Z) changes only at prism tops, and never grows with Z
//! (fewer obstacles); V grows with Z. With the distinct tops t1 > t2 > … and
//! S_j the prisms with top >= t_j, every Z in (t_{j+1}, t_j] gives at least
//! sqrt(L2D(S_j)² + V(t_{j+1})²) (and Z above every top gives at least
//! sqrt(|s - g|_xy² + V(t1)²)). A subset of prisms has a shorter (or equal)
//! optimum, so L2D of a smaller S_i (i < j) bounds L2D(S_j) from below: only a
//! few sets, of doubling size, are solved, as long as the deadline allows; the
//! rest use the largest set solved before them. Each step only lowers the
//! bound, so it stays valid whatever the deadline cuts short. Obstacles that are
//! no such prism (lying pipes, tilted cylinders) are left out: fewer obstacles
//! give a shorter optimum, so the bound stays valid.

use std::time::Instant;

use nalgebra::{Vector2, Vector3};

use super::floor_index::FloorIndex;
use super::footprint::{Footprint, P2};
use super::lazy2d;
use crate::collision::{Robot, RobotKind, World, CONTACT_TOLERANCE_M};
use crate::scenario::Shape;

/// The 2D disc is this much smaller than ρ + c: the collision model's obstacles
/// are `CONTACT_TOLERANCE_M` smaller than the solids, and a hair more covers rounding.
const DISC_SLACK_M: f64 = CONTACT_TOLERANCE_M + 1e-6;
/// The first set solved has this many prisms; each next one twice as many.
const FIRST_SET: usize = 8;

/// A floor-standing vertical prism: its footprint and top.
struct Prism {
    footprint: Footprint,
    top: f64,
}

fn prisms(world: &World, floor: f64, above: f64) -> Vec<Prism> {
    let mut out: Vec<Prism> = world
        .obstacle_shapes()
        .filter_map(|(_, shape)| {
            let (lo, hi) = shape.aabb();
            let upright = match *shape {
                Shape::Box { .. } => true,
                Shape::Cylinder { from, to, .. } => (from.x - to.x).abs() < 1e-12 && (from.y - to.y).abs() < 1e-12,
            };
            (upright && lo.z <= floor && hi.z >= above).then(|| Prism { footprint: Footprint::of(shape), top: hi.z })
        })
        .collect();
    out.sort_by(|a, b| b.top.total_cmp(&a.top));
    out
}

/// The lower bound for the UAV (a ball) from `start` to `goal` with extra
/// clearance `clearance_m`, or None when it is no better than the straight line
/// or cannot be had (another robot, an endpoint the 2D problem refuses).
pub(crate) fn floor_prism_bound(world: &World, robot: &Robot, start: Vector3<f64>, goal: Vector3<f64>, clearance_m: f64, deadline: Instant) -> Option<f64> {
    if robot.kind() != RobotKind::Uav {
        return None;
    }
    let (reach_lo, reach_hi) = robot.reach();
    let z0 = start.z.max(goal.z);
    let ceiling = reach_hi.z;
    let all = prisms(world, reach_lo.z, z0);
    if all.is_empty() {
        return None;
    }
    let radius = robot.horizontal_radius() + clearance_m - DISC_SLACK_M;
    let xy = |v: Vector3<f64>| Vector2::new(v.x, v.y);
    let (s, g, lo, hi) = (xy(start), xy(goal), xy(reach_lo), xy(reach_hi));
    let vertical = |z: f64| 2.0 * z.max(z0) - start.z - goal.z;
    let straight = (s - g).norm();
    let term = |l2d: f64, z: f64| l2d.hypot(vertical(z));
    // Above every top (if the UAV can get there).
    let mut best = if all[0].top < ceiling { term(straight, all[0].top) } else { f64::INFINITY };
    // The 2D optimum of the largest set solved so far (a lower bound for larger ones).
    let mut known = straight;
    let mut next_solve = FIRST_SET;
    let mut j = 0;
    while j < all.len() {
        // S_j: every prism with the same top as prism j, and the taller ones.
        let mut end = j + 1;
        while end < all.len() && all[end].top == all[j].top {
            end += 1;
        }
        let lower_top = all.get(end).map_or(z0, |p| p.top.max(z0));
        if end >= next_solve || end == all.len() {
            next_solve = 2 * end;
            // Building the set's index cannot be interrupted: start only with time for it.
            if Instant::now() + std::time::Duration::from_micros(10 * end as u64) < deadline {
                let footprints: Vec<Footprint> = all[..end].iter().map(|p| p.footprint.clone()).collect();
                match solve_2d(footprints, radius, lo, hi, s, g, deadline) {
                    Solved::Length(l) => known = known.max(l),
                    Solved::None => known = f64::INFINITY,
                    Solved::Unknown => {}
                }
            }
        }
        // Z in (lower_top, top_j] ∩ [z0, ceiling]: nothing if the UAV cannot be there.
        if lower_top < ceiling {
            best = best.min(term(known, lower_top));
        }
        j = end;
    }
    let straight_3d = (goal - start).norm();
    (best.is_finite() && best > straight_3d + 1e-9).then_some(best)
}

enum Solved {
    Length(f64),
    /// Proven: no 2D path at all.
    None,
    /// Not proven either way (deadline, an endpoint too close).
    Unknown,
}

fn solve_2d(footprints: Vec<Footprint>, radius: f64, lo: P2, hi: P2, s: P2, g: P2, deadline: Instant) -> Solved {
    let index = FloorIndex::new(footprints, radius, lo, hi);
    if !index.point_free(s) || !index.point_free(g) {
        return Solved::Unknown;
    }
    let out = lazy2d::shortest(&index, s, g, Some(deadline));
    match out.found {
        Some(f) if f.optimal => Solved::Length(f.cost),
        None if !out.timed_out => Solved::None,
        _ => Solved::Unknown,
    }
}
