//! Near-exact shortest paths in 3D: a visibility graph over the corners and
//! edges of the obstacles' boxes grown by the robot's body box (a superset of
//! the true obstacles in configuration space, so every graph edge is free),
//! searched with A*, then shortened against the exact collision model
//! (shortcuts and bend pulls), which lets the path hug the real, rounded
//! obstacles. Shortest paths among boxes bend only on their edges, which is
//! why those are the graph's nodes.
//!
//! At the scale of a plant (hundreds or thousands of boxes) the graph is never
//! built whole: a path no longer than `L` lies in the ellipsoid of points whose
//! distances to the start and the goal sum to at most `L`, so the search keeps
//! only the nodes inside the ellipsoid of a bound and prunes every partial path
//! that cannot end within it; the bound starts a fraction of a percent above
//! the straight line and grows until the graph has a path (which is then the
//! graph's shortest). Segment and point tests go through a grid over the boxes
//! (`box_grid`). A first search over the corners alone gives a path quickly;
//! a second one, with points along the edges too and the first path's length as
//! its bound, improves it while the deadline allows.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::time::Instant;

use nalgebra::Vector3;

use super::box_grid::{Aabb3, BoxGrid};
use super::problem::{path_length, Problem, Validity};
use super::simplify::shorten_until;
use super::status::PlannerStatus;

const EPS: f64 = 1e-9;
/// Shortening rounds (see `simplify::shorten`).
const SHORTEN_ROUNDS: usize = 3;
/// Graph nodes sit this far outside the grown boxes, so the graph's edges keep
/// clear by more than the shape casts' few-tenths-of-a-millimetre error.
const NODE_MARGIN_M: f64 = 5e-3;
/// Longest gap between graph nodes along a box edge (second search).
const EDGE_STEP_M: f64 = 1.0;
/// Most nodes placed along one edge.
const MAX_NODES_PER_EDGE: usize = 24;
/// The search ellipsoid's bounds in turn, as detours relative to the straight line.
const DETOURS: [f64; 7] = [0.003, 0.01, 0.03, 0.1, 0.3, 1.0, f64::INFINITY];
/// The same for the quick first search (weighted A*).
const QUICK_DETOURS: [f64; 3] = [0.05, 0.5, f64::INFINITY];
/// The quick first search's heuristic weight.
const QUICK_WEIGHT: f64 = 1.1;
/// Cell size of the grid over the boxes.
const GRID_CELL_M: f64 = 4.0;
/// The search looks at the clock every this many expansions.
const CLOCK_EVERY: usize = 16;

/// The search ran out of time.
struct TimedOut;

/// Node placement on the grown boxes.
struct Nodes;

impl Nodes {
    /// Corners, points along the edges (every `step` metres, or none), and on each
    /// edge the points level with each of `anchors` along it (where a path between
    /// anchors would cross it straight).
    fn corners_and_edges(b: &Aabb3, anchors: &[Vector3<f64>], step: Option<f64>) -> Vec<Vector3<f64>> {
        let (lo, hi) = (b.lo - Vector3::repeat(NODE_MARGIN_M), b.hi + Vector3::repeat(NODE_MARGIN_M));
        let mut out = Vec::new();
        for axis in 0..3 {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let len = hi[axis] - lo[axis];
            let pieces = step.map_or(1, |s| ((len / s).ceil() as usize).clamp(1, MAX_NODES_PER_EDGE));
            for (cu, cv) in [(lo[u], lo[v]), (lo[u], hi[v]), (hi[u], lo[v]), (hi[u], hi[v])] {
                // Corners come with axis 0's pieces; other axes add interior points only.
                let range = if axis == 0 { 0..=pieces } else { 1..=pieces.saturating_sub(1) };
                let levels = range.map(|k| lo[axis] + len * k as f64 / pieces as f64);
                let anchored = anchors.iter().map(|a| a[axis]).filter(|&c| c > lo[axis] && c < hi[axis]);
                for level in levels.chain(anchored) {
                    let mut p = Vector3::zeros();
                    p[axis] = level;
                    p[u] = cu;
                    p[v] = cv;
                    out.push(p);
                }
            }
        }
        out
    }
}

#[derive(PartialEq)]
struct Queued(f64, usize);
impl Eq for Queued {}
impl PartialOrd for Queued {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Queued {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}


/// One search's graph: the start (node 0), the goal (node 1) and the nodes of
/// the boxes that reach into the ellipsoid of `bound`.
struct Graph<'a> {
    problem: &'a Problem,
    grid: &'a BoxGrid<'a>,
    validity: &'a dyn Validity,
    /// Whether the start / goal lies inside a grown box (the boxes
    /// over-approximate): edges from it then ask `validity`.
    buried: [bool; 2],
    checks: std::cell::Cell<usize>,
}

impl Graph<'_> {
    fn nodes(&self, boxes: &[Aabb3], bound: f64, step: Option<f64>) -> Vec<Vector3<f64>> {
        let (s, g, p) = (self.problem.start, self.problem.goal, self.problem);
        let inside = |q: &Vector3<f64>| (0..3).all(|i| q[i] >= p.lo[i] - EPS && q[i] <= p.hi[i] + EPS);
        let in_ellipsoid = |q: &Vector3<f64>| (q - s).norm() + (g - q).norm() <= bound + EPS;
        let mut nodes = vec![s, g];
        for b in boxes {
            if b.distance(&s) + b.distance(&g) > bound + EPS {
                continue;
            }
            nodes.extend(Nodes::corners_and_edges(b, &[s, g], step).into_iter().filter(|q| inside(q) && in_ellipsoid(q) && !self.grid.contains_strictly(q)));
        }
        nodes
    }

    fn free_between(&self, u: usize, v: usize, a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        self.checks.set(self.checks.get() + 1);
        if (u < 2 && self.buried[u]) || (v < 2 && self.buried[v]) {
            self.validity.motion_valid(*a, *b)
        } else {
            !self.grid.blocked(a, b)
        }
    }

    /// A* over the complete graph of `nodes`, pruning every path that cannot end
    /// within `bound`: the graph's shortest path if it is no longer than that.
    ///
    /// Lazy in its edge checks: a node is queued with the cost through its best
    /// expanded parent as if the edge were free, and the edge is checked only when
    /// the node comes out of the queue. If it is blocked the node goes back in
    /// through its next best expanded parent (from a list of them, sorted, made at
    /// its first blocked edge and kept up as nodes are expanded), again unchecked.
    /// So every expanded node's cost is exact (the least over the expanded
    /// parents it sees; the straight-line heuristic is consistent) and the path
    /// is the graph's shortest, with one check per queue entry taken out instead
    /// of one per relaxation.
    ///
    /// With `weight` above 1 the heuristic is inflated (weighted A*): a path comes
    /// much sooner, at most `weight` times the shortest, in practice close to it.
    fn search(&self, nodes: &[Vector3<f64>], bound: f64, weight: f64, deadline: Option<Instant>) -> Result<Option<Vec<Vector3<f64>>>, TimedOut> {
        let n = nodes.len();
        let goal = nodes[1];
        let h: Vec<f64> = nodes.iter().map(|p| (goal - p).norm() * weight).collect();
        let mut g = vec![f64::INFINITY; n];
        let mut prev = vec![usize::MAX; n];
        let mut verified = vec![false; n];
        // Per node, once its first tentative parent was blocked: the other
        // expanded parents, longest first (so `pop` gives the best).
        let mut spare: Vec<Option<Vec<(f64, usize)>>> = vec![None; n];
        let mut closed_list: Vec<usize> = Vec::new();
        let mut closed = vec![false; n];
        let mut heap = BinaryHeap::new();
        g[0] = 0.0;
        verified[0] = true;
        heap.push(Queued(h[0], 0));
        let mut popped = 0usize;
        let insert = |list: &mut Vec<(f64, usize)>, entry: (f64, usize)| {
            let at = list.partition_point(|e| e.0 > entry.0);
            list.insert(at, entry);
        };
        while let Some(Queued(f, u)) = heap.pop() {
            if closed[u] || !g[u].is_finite() || (f - (g[u] + h[u])).abs() > EPS {
                continue;
            }
            popped += 1;
            if popped % CLOCK_EVERY == 0 && deadline.is_some_and(|d| Instant::now() >= d) {
                return Err(TimedOut);
            }
            let pu = nodes[u];
            if !verified[u] {
                if !self.free_between(prev[u], u, &nodes[prev[u]], &pu) {
                    let blocked = prev[u];
                    let list = spare[u].get_or_insert_with(|| {
                        let mut l: Vec<(f64, usize)> = closed_list.iter().filter(|&&c| c != blocked).map(|&c| (g[c] + (pu - nodes[c]).norm(), c)).filter(|&(ng, _)| ng + h[u] / weight <= bound + EPS).collect();
                        l.sort_by(|x, y| y.0.total_cmp(&x.0));
                        l
                    });
                    match list.pop() {
                        Some((ng, c)) => {
                            g[u] = ng;
                            prev[u] = c;
                            heap.push(Queued(ng + h[u], u));
                        }
                        None => {
                            g[u] = f64::INFINITY;
                            prev[u] = usize::MAX;
                        }
                    }
                    continue;
                }
                verified[u] = true;
            }
            closed[u] = true;
            closed_list.push(u);
            if u == 1 {
                let mut out = vec![nodes[1]];
                let mut at = 1;
                while at != 0 {
                    at = prev[at];
                    out.push(nodes[at]);
                }
                out.reverse();
                tracing::trace!(nodes = n, popped, expanded = closed_list.len(), checks = self.checks.get(), "A*");
                return Ok(Some(out));
            }
            for v in 0..n {
                if closed[v] {
                    continue;
                }
                let ng = g[u] + (nodes[v] - pu).norm();
                if ng + h[v] / weight > bound + EPS {
                    continue;
                }
                if ng < g[v] - EPS {
                    if let Some(list) = spare[v].as_mut() {
                        if prev[v] != usize::MAX {
                            insert(list, (g[v], prev[v]));
                        }
                    }
                    g[v] = ng;
                    prev[v] = u;
                    verified[v] = false;
                    heap.push(Queued(ng + h[v], v));
                } else if let Some(list) = spare[v].as_mut() {
                    insert(list, (ng, u));
                }
            }
        }
        Ok(None)
    }

    /// The graph's shortest path among all nodes (`step` apart along edges),
    /// searching ellipsoids of growing bounds up to `limit`.
    fn shortest(&self, boxes: &[Aabb3], step: Option<f64>, limit: f64, weight: f64, deadline: Option<Instant>) -> Result<Option<Vec<Vector3<f64>>>, TimedOut> {
        let straight = (self.problem.goal - self.problem.start).norm();
        let detours: &[f64] = if weight > 1.0 { &QUICK_DETOURS } else { &DETOURS };
        for &detour in detours {
            let bound = (straight * (1.0 + detour)).min(limit);
            let nodes = self.nodes(boxes, bound, step);
            if let Some(path) = self.search(&nodes, bound, weight, deadline)? {
                return Ok(Some(path));
            }
            if bound >= limit {
                break;
            }
        }
        Ok(None)
    }
}

/// What the 3D planner found.
pub(crate) struct Visibility3d {
    pub(crate) status: PlannerStatus,
    /// The path is the straight line: no path is shorter.
    pub(crate) optimal: bool,
    /// Every stage ran to its end (none was cut short by the deadline).
    pub(crate) complete: bool,
}

/// Plans among `boxes` (supersets of the obstacles), refined against `validity`,
/// or against `margined` (the same with a little extra clearance) when the graph's
/// path allows: shortening then never works at an exact touch, where a motion and
/// its pieces can be judged differently, so it can still move the path along an
/// obstacle instead of stalling at the first touch.
/// `None` when the graph has no path, or none was found before `deadline` (the
/// caller may then try a sampling planner). Past the first path, everything
/// stops at `deadline` and the best path so far is returned.
pub(crate) fn visibility_3d(problem: &Problem, validity: &dyn Validity, margined: &dyn Validity, boxes: &[Aabb3], deadline: Option<Instant>) -> Option<Visibility3d> {
    let done = |status| Some(Visibility3d { status, optimal: false, complete: true });
    if !validity.point_valid(problem.start) {
        return done(PlannerStatus::InvalidStart);
    }
    if !validity.point_valid(problem.goal) {
        return done(PlannerStatus::InvalidGoal);
    }
    if validity.motion_valid(problem.start, problem.goal) {
        return Some(Visibility3d { status: PlannerStatus::Exact(vec![problem.start, problem.goal]), optimal: true, complete: true });
    }
    let grid = BoxGrid::new(boxes, problem.lo, problem.hi, GRID_CELL_M);
    let buried = [problem.start, problem.goal].map(|p| grid.contains_strictly(&p));
    let graph = Graph { problem, grid: &grid, validity, buried, checks: Default::default() };
    let late = || deadline.is_some_and(|d| Instant::now() >= d);
    // Valid unless rounding bit (the boxes are supersets): then the caller falls back.
    let checked = |path: &[Vector3<f64>]| path.windows(2).all(|w| validity.motion_valid(w[0], w[1]));
    let t0 = Instant::now();
    let refine = |path: &[Vector3<f64>], until: Option<Instant>| {
        let against = if path.windows(2).all(|w| margined.motion_valid(w[0], w[1])) { margined } else { validity };
        shorten_until(path, against, SHORTEN_ROUNDS, until)
    };
    // Anytime: a quick path (weighted A* over the corners), shortened; then the
    // corners' shortest path, and the shortest with points along the edges, each
    // bounded by the last graph path's length and shortened, while time is left.
    let quick = graph.shortest(boxes, None, f64::INFINITY, QUICK_WEIGHT, deadline).ok().flatten()?;
    if !checked(&quick) {
        return None;
    }
    let mut graph_length = path_length(&quick);
    tracing::debug!(ms = t0.elapsed().as_secs_f64() * 1e3, length = graph_length, "3D graph, quick");
    let mut best = refine(&quick, deadline);
    tracing::debug!(ms = t0.elapsed().as_secs_f64() * 1e3, length = path_length(&best), "shortened");
    let mut complete = true;
    for step in [None, Some(EDGE_STEP_M)] {
        if late() {
            complete = false;
            break;
        }
        let path = match graph.shortest(boxes, step, graph_length, 1.0, deadline) {
            Ok(Some(path)) => path,
            Ok(None) => break,
            Err(TimedOut) => {
                complete = false;
                break;
            }
        };
        let length = path_length(&path);
        tracing::debug!(ms = t0.elapsed().as_secs_f64() * 1e3, length, edge_points = step.is_some(), "3D graph, shortest");
        if length < graph_length - 1e-9 && checked(&path) {
            graph_length = length;
            let shortened = refine(&path, deadline);
            tracing::debug!(ms = t0.elapsed().as_secs_f64() * 1e3, length = path_length(&shortened), "shortened");
            if path_length(&shortened) < path_length(&best) {
                best = shortened;
            }
        }
    }
    tracing::debug!(graph_length, length = path_length(&best), "3D visibility done");
    Some(Visibility3d { status: PlannerStatus::Exact(best), optimal: false, complete: complete && !late() })
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use nalgebra::Vector3;

    use crate::collision::{RobotKind, World};
    use crate::plan::{plan_path, PlanError, PlanOptions};

    #[test]
    fn a_plant_sized_yard_is_planned_clear_and_no_time_is_one_clear_line() {
        let yard = crate::generate::random_yard(2, 600);
        let world = World::new(&yard);
        let uav = yard.vehicles.iter().find(|v| v.kind == crate::scenario::VehicleKind::Multicopter).unwrap();
        let (from, to) = (Vector3::new(uav.start.x, uav.start.y, 1.0), yard.valve().grip_point);
        let options = PlanOptions { budget: Duration::from_secs(30), ..PlanOptions::default() };
        let p = plan_path(&world, RobotKind::Uav, from, to, &options).unwrap();
        assert!(world.path_valid(world.robot(RobotKind::Uav).unwrap(), &p.waypoints, 0.0));
        assert!(p.lower_bound_m <= p.length_m && p.length_m < 1.05 * (to - from).norm(), "{p:?}");
        let none = PlanOptions { budget: Duration::ZERO, ..PlanOptions::default() };
        match plan_path(&world, RobotKind::Uav, from, to, &none) {
            Err(e @ PlanError::NoPath { .. }) => assert!(e.to_string().contains("no path found within 0 ms"), "{e}"),
            other => panic!("{other:?}"),
        }
    }
}
