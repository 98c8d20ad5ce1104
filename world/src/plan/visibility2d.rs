//! Exact shortest paths for a disc robot on the floor among convex footprints.
//!
//! The obstacles grown by the robot's radius are rounded polygons (and larger
//! discs). A shortest path is made of straight segments tangent to the circles
//! at their corners and arcs along those circles, so the planner builds the
//! tangent graph (every bitangent between two circles, or from the start/goal
//! to a circle, that stays clear; every free arc between two tangent points on
//! one circle) and runs Dijkstra. Arcs are output as short straight pieces
//! circumscribed about the circle, so the polyline keeps its clearance; with
//! [`ARC_PIECE_RAD`] they add less than 0.05 % to an arc's length.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::f64::consts::{PI, TAU};

use nalgebra::Vector3;

use super::footprint::{Footprint, P2};
use super::status::PlannerStatus;

/// Largest angle one output piece of an arc spans.
pub const ARC_PIECE_RAD: f64 = PI / 32.0;
const EPS: f64 = 1e-9;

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

#[derive(Debug, Clone, Copy)]
struct Circle {
    centre: P2,
    radius: f64,
    /// Footprint this circle rounds (none for the start and goal).
    owner: Option<usize>,
}

#[derive(Debug, Clone, Copy)]
enum Edge {
    Straight,
    /// Along `circle`, from angle `from` turning by `sweep` (signed, ccw positive).
    Arc { circle: usize, from: f64, sweep: f64 },
}

struct Node {
    point: P2,
    angle: f64,
}

impl DiscProblem {
    fn in_box(&self, p: P2) -> bool {
        p.x >= self.lo.x - EPS && p.x <= self.hi.x + EPS && p.y >= self.lo.y - EPS && p.y <= self.hi.y + EPS
    }

    fn point_free(&self, p: P2) -> bool {
        self.in_box(p) && self.footprints.iter().all(|f| f.point_distance(p) >= self.radius - EPS)
    }

    fn endpoint_free(&self, p: P2) -> bool {
        self.in_box(p) && self.footprints.iter().all(|f| f.point_distance(p) >= self.radius - self.endpoint_slack - EPS)
    }

    fn segment_free(&self, a: P2, b: P2, skip: Option<usize>) -> bool {
        self.in_box(a)
            && self.in_box(b)
            && self.footprints.iter().enumerate().all(|(i, f)| Some(i) == skip || f.segment_distance(a, b) >= self.radius - EPS)
    }

    fn circles(&self) -> Vec<Circle> {
        let mut out = vec![
            Circle { centre: self.start, radius: 0.0, owner: None },
            Circle { centre: self.goal, radius: 0.0, owner: None },
        ];
        for (i, f) in self.footprints.iter().enumerate() {
            match f {
                Footprint::Polygon(v) => out.extend(v.iter().map(|&c| Circle { centre: c, radius: self.radius, owner: Some(i) })),
                Footprint::Disc { centre, radius } => out.push(Circle { centre: *centre, radius: radius + self.radius, owner: Some(i) }),
            }
        }
        out
    }

    /// The arc's output pieces (interior vertices only), circumscribed about the circle.
    fn arc_vertices(c: &Circle, from: f64, sweep: f64) -> Vec<P2> {
        let pieces = (sweep.abs() / ARC_PIECE_RAD).ceil().max(1.0) as usize;
        let step = sweep / pieces as f64;
        let r_out = c.radius / (step / 2.0).cos();
        (0..pieces)
            .map(|k| {
                let a = from + step * (k as f64 + 0.5);
                c.centre + P2::new(a.cos(), a.sin()) * r_out
            })
            .collect()
    }

    fn arc_free(&self, c: &Circle, from: f64, sweep: f64) -> bool {
        let mid = from + sweep / 2.0;
        let mid_point = c.centre + P2::new(mid.cos(), mid.sin()) * c.radius;
        if let Some(o) = c.owner {
            if self.footprints[o].point_distance(mid_point) < self.radius - EPS {
                return false;
            }
        }
        let mut pts = vec![c.centre + P2::new(from.cos(), from.sin()) * c.radius];
        pts.extend(Self::arc_vertices(c, from, sweep));
        let end = from + sweep;
        pts.push(c.centre + P2::new(end.cos(), end.sin()) * c.radius);
        pts.windows(2).all(|w| self.segment_free(w[0], w[1], c.owner))
    }

    /// Solves the problem exactly (up to the arcs' output pieces).
    pub(crate) fn solve(&self) -> PlannerStatus {
        if !self.endpoint_free(self.start) {
            return PlannerStatus::InvalidStart;
        }
        if !self.endpoint_free(self.goal) {
            return PlannerStatus::InvalidGoal;
        }
        let to3 = |p: P2| Vector3::new(p.x, p.y, self.z);
        if self.segment_free(self.start, self.goal, None) {
            return PlannerStatus::Exact(vec![to3(self.start), to3(self.goal)]);
        }
        let circles = self.circles();
        let mut nodes: Vec<Node> = vec![
            Node { point: self.start, angle: 0.0 },
            Node { point: self.goal, angle: 0.0 },
        ];
        let mut adjacency: Vec<Vec<(usize, f64, Edge)>> = vec![Vec::new(), Vec::new()];
        let mut on_circle: Vec<Vec<usize>> = vec![Vec::new(); circles.len()];
        let mut node_at = |circle: usize, point: P2, nodes: &mut Vec<Node>, adjacency: &mut Vec<Vec<(usize, f64, Edge)>>| -> usize {
            if circle < 2 {
                return circle;
            }
            let c = &circles[circle];
            let d = point - c.centre;
            nodes.push(Node { point, angle: d.y.atan2(d.x) });
            adjacency.push(Vec::new());
            on_circle[circle].push(nodes.len() - 1);
            nodes.len() - 1
        };
        for i in 0..circles.len() {
            for j in (i + 1)..circles.len() {
                for (pa, pb) in bitangents(&circles[i], &circles[j]) {
                    if !self.point_free(pa) || !self.point_free(pb) || !self.segment_free(pa, pb, None) {
                        continue;
                    }
                    let a = node_at(i, pa, &mut nodes, &mut adjacency);
                    let b = node_at(j, pb, &mut nodes, &mut adjacency);
                    let len = (pb - pa).norm();
                    adjacency[a].push((b, len, Edge::Straight));
                    adjacency[b].push((a, len, Edge::Straight));
                }
            }
        }
        for (ci, ids) in on_circle.iter_mut().enumerate() {
            if ids.len() < 2 {
                continue;
            }
            let c = circles[ci];
            ids.sort_by(|&a, &b| nodes[a].angle.total_cmp(&nodes[b].angle));
            for k in 0..ids.len() {
                let (a, b) = (ids[k], ids[(k + 1) % ids.len()]);
                let from = nodes[a].angle;
                let sweep = (nodes[b].angle - from).rem_euclid(TAU);
                if sweep < 1e-12 {
                    adjacency[a].push((b, 0.0, Edge::Straight));
                    adjacency[b].push((a, 0.0, Edge::Straight));
                    continue;
                }
                if !self.arc_free(&c, from, sweep) {
                    continue;
                }
                let len = c.radius * sweep;
                adjacency[a].push((b, len, Edge::Arc { circle: ci, from, sweep }));
                adjacency[b].push((a, len, Edge::Arc { circle: ci, from: from + sweep, sweep: -sweep }));
            }
        }
        match dijkstra(&adjacency, 0, 1) {
            None => PlannerStatus::NoPath { reason: "the goal cannot be reached without crossing an obstacle's footprint".into() },
            Some(route) => {
                let mut out = vec![to3(self.start)];
                for (node, edge) in route {
                    if let Edge::Arc { circle, from, sweep } = edge {
                        out.extend(Self::arc_vertices(&circles[circle], from, sweep).into_iter().map(to3));
                    }
                    let p = to3(nodes[node].point);
                    if (p - out[out.len() - 1]).norm() > 1e-9 {
                        out.push(p);
                    }
                }
                PlannerStatus::Exact(out)
            }
        }
    }
}

/// The tangent segments between two circles (radius 0 = a point), as point pairs.
fn bitangents(a: &Circle, b: &Circle) -> Vec<(P2, P2)> {
    let d = b.centre - a.centre;
    let dist = d.norm();
    if dist < 1e-12 {
        return Vec::new();
    }
    if a.radius == 0.0 && b.radius == 0.0 {
        return vec![(a.centre, b.centre)];
    }
    let u = d / dist;
    let perp = P2::new(-u.y, u.x);
    let mut out = Vec::with_capacity(4);
    for s in [1.0, -1.0] {
        if s < 0.0 && (a.radius == 0.0 || b.radius == 0.0) {
            break; // inner and outer tangents coincide at a point
        }
        let c = (a.radius - s * b.radius) / dist;
        if c.abs() > 1.0 {
            continue;
        }
        let h = (1.0 - c * c).max(0.0).sqrt();
        for side in [1.0, -1.0] {
            let n = u * c + perp * (side * h);
            out.push((a.centre + n * a.radius, b.centre + n * (s * b.radius)));
        }
    }
    out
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

/// Shortest route as (node, edge into it) pairs after the source.
fn dijkstra(adjacency: &[Vec<(usize, f64, Edge)>], source: usize, target: usize) -> Option<Vec<(usize, Edge)>> {
    let n = adjacency.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut prev: Vec<Option<(usize, Edge)>> = vec![None; n];
    let mut heap = BinaryHeap::new();
    dist[source] = 0.0;
    heap.push(Queued(0.0, source));
    while let Some(Queued(d, u)) = heap.pop() {
        if d > dist[u] {
            continue;
        }
        if u == target {
            break;
        }
        for &(v, w, e) in &adjacency[u] {
            let nd = d + w;
            if nd < dist[v] {
                dist[v] = nd;
                prev[v] = Some((u, e));
                heap.push(Queued(nd, v));
            }
        }
    }
    if !dist[target].is_finite() {
        return None;
    }
    let mut route = Vec::new();
    let mut at = target;
    while at != source {
        let (p, e) = prev[at]?;
        route.push((at, e));
        at = p;
    }
    route.reverse();
    Some(route)
}
