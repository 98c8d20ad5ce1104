//! Near-exact shortest paths in 3D: a visibility graph over the corners and
//! edges of the obstacles' boxes grown by the robot's body box (a superset of
//! the true obstacles in configuration space, so every graph edge is free),
//! searched with A*, then shortened against the exact collision model
//! (shortcuts and bend pulls), which lets the path hug the real, rounded
//! obstacles. Shortest paths among boxes bend only on their edges, which is
//! why those are the graph's nodes.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::time::Instant;

use nalgebra::Vector3;

use super::problem::{Problem, Validity};
use super::simplify::shorten_until;
use super::status::PlannerStatus;

const EPS: f64 = 1e-9;
/// Shortening rounds (see `simplify::shorten`).
const SHORTEN_ROUNDS: usize = 3;
/// Graph nodes sit this far outside the grown boxes, so the graph's edges keep
/// clear by more than the shape casts' few-tenths-of-a-millimetre error.
const NODE_MARGIN_M: f64 = 5e-3;
/// Longest gap between graph nodes along a box edge.
const EDGE_STEP_M: f64 = 1.0;
/// Most nodes placed along one edge.
const MAX_NODES_PER_EDGE: usize = 24;

/// An axis-aligned box (the grown obstacle's configuration-space superset).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Aabb3 {
    pub(crate) lo: Vector3<f64>,
    pub(crate) hi: Vector3<f64>,
}

impl Aabb3 {
    fn strictly_contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|i| p[i] > self.lo[i] + EPS && p[i] < self.hi[i] - EPS)
    }

    /// Whether the segment enters the box's open interior (slab test).
    fn blocks(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        let d = b - a;
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for i in 0..3 {
            let (l, h) = (self.lo[i] + EPS, self.hi[i] - EPS);
            if d[i].abs() < 1e-15 {
                if !(a[i] > l && a[i] < h) {
                    return false;
                }
            } else {
                let (mut ta, mut tb) = ((l - a[i]) / d[i], (h - a[i]) / d[i]);
                if ta > tb {
                    std::mem::swap(&mut ta, &mut tb);
                }
                t0 = t0.max(ta);
                t1 = t1.min(tb);
                if t0 >= t1 {
                    return false;
                }
            }
        }
        true
    }

    /// Corners, points along the edges, and on each edge the points level with each of
    /// `anchors` along it (where a path between anchors would cross it straight).
    fn corners_and_edges(&self, anchors: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        let (lo, hi) = (self.lo - Vector3::repeat(NODE_MARGIN_M), self.hi + Vector3::repeat(NODE_MARGIN_M));
        let mut out = Vec::new();
        for axis in 0..3 {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let len = hi[axis] - lo[axis];
            let pieces = ((len / EDGE_STEP_M).ceil() as usize).clamp(1, MAX_NODES_PER_EDGE);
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

/// The graph's shortest path between `problem.start` and `problem.goal` among `boxes`.
/// Edges are checked against the boxes, except those from a start or goal that lies
/// inside a box (the boxes over-approximate): those ask `validity`.
fn graph_path(problem: &Problem, boxes: &[Aabb3], validity: &dyn Validity) -> Option<Vec<Vector3<f64>>> {
    let inside = |p: &Vector3<f64>| (0..3).all(|i| p[i] >= problem.lo[i] - EPS && p[i] <= problem.hi[i] + EPS);
    let mut nodes = vec![problem.start, problem.goal];
    for b in boxes {
        nodes.extend(b.corners_and_edges(&[problem.start, problem.goal]).into_iter().filter(|p| inside(p) && !boxes.iter().any(|o| o.strictly_contains(p))));
    }
    let buried = [problem.start, problem.goal].map(|p| boxes.iter().any(|o| o.strictly_contains(&p)));
    let free_between = |u: usize, v: usize, a: &Vector3<f64>, b: &Vector3<f64>| {
        if (u < 2 && buried[u]) || (v < 2 && buried[v]) {
            validity.motion_valid(*a, *b)
        } else {
            !boxes.iter().any(|o| o.blocks(a, b))
        }
    };
    let n = nodes.len();
    let goal = nodes[1];
    let mut g = vec![f64::INFINITY; n];
    let mut prev = vec![usize::MAX; n];
    let mut closed = vec![false; n];
    let mut heap = BinaryHeap::new();
    g[0] = 0.0;
    heap.push(Queued((goal - nodes[0]).norm(), 0));
    while let Some(Queued(_, u)) = heap.pop() {
        if closed[u] {
            continue;
        }
        closed[u] = true;
        if u == 1 {
            let mut out = vec![nodes[1]];
            let mut at = 1;
            while at != 0 {
                at = prev[at];
                out.push(nodes[at]);
            }
            out.reverse();
            return Some(out);
        }
        for v in 0..n {
            if closed[v] {
                continue;
            }
            let ng = g[u] + (nodes[v] - nodes[u]).norm();
            if ng < g[v] && free_between(u, v, &nodes[u], &nodes[v]) {
                g[v] = ng;
                prev[v] = u;
                heap.push(Queued(ng + (goal - nodes[v]).norm(), v));
            }
        }
    }
    None
}

/// Plans among `boxes` (supersets of the obstacles), refined against `validity`,
/// or against `margined` (the same with a little extra clearance) when the graph's
/// path allows: shortening then never works at an exact touch, where a motion and
/// its pieces can be judged differently, so it can still move the path along an
/// obstacle instead of stalling at the first touch.
/// `None` when the graph has no path (the caller may then try a sampling planner).
/// The shortening stops at `deadline` (the graph's path is valid from the start).
pub(crate) fn visibility_3d(problem: &Problem, validity: &dyn Validity, margined: &dyn Validity, boxes: &[Aabb3], deadline: Option<Instant>) -> Option<PlannerStatus> {
    if !validity.point_valid(problem.start) {
        return Some(PlannerStatus::InvalidStart);
    }
    if !validity.point_valid(problem.goal) {
        return Some(PlannerStatus::InvalidGoal);
    }
    if validity.motion_valid(problem.start, problem.goal) {
        return Some(PlannerStatus::Exact(vec![problem.start, problem.goal]));
    }
    let path = graph_path(problem, boxes, validity)?;
    // The boxes are supersets, so this holds unless rounding bit: then let the caller fall back.
    if !path.windows(2).all(|w| validity.motion_valid(w[0], w[1])) {
        return None;
    }
    let refine = if path.windows(2).all(|w| margined.motion_valid(w[0], w[1])) { margined } else { validity };
    Some(PlannerStatus::Exact(shorten_until(&path, refine, SHORTEN_ROUNDS, deadline)))
}
