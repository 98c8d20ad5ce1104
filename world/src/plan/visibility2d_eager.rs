//! The eager tangent-graph planner the lazy one replaced, kept for the tests:
//! it builds every bitangent between every two circles and runs Dijkstra, so
//! its optimum is an independent reference for `lazy2d`.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::f64::consts::TAU;

use nalgebra::Vector3;

use super::footprint::{Footprint, P2};
use super::status::PlannerStatus;
use super::footprint::arc_vertices;
use super::visibility2d::DiscProblem;

const EPS: f64 = 1e-9;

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
    fn point_free(&self, p: P2) -> bool {
        self.in_box(p) && self.footprints.iter().all(|f| f.point_distance(p) >= self.radius - EPS)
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

    fn arc_free(&self, c: &Circle, from: f64, sweep: f64) -> bool {
        let mid = from + sweep / 2.0;
        let mid_point = c.centre + P2::new(mid.cos(), mid.sin()) * c.radius;
        if let Some(o) = c.owner
            && self.footprints[o].point_distance(mid_point) < self.radius - EPS
        {
            return false;
        }
        let mut pts = vec![c.centre + P2::new(from.cos(), from.sin()) * c.radius];
        pts.extend(arc_vertices(c.centre, c.radius, from, sweep));
        let end = from + sweep;
        pts.push(c.centre + P2::new(end.cos(), end.sin()) * c.radius);
        pts.windows(2).all(|w| self.segment_free(w[0], w[1], c.owner))
    }

    /// Solves the problem exactly (up to the arcs' output pieces) by building the
    /// whole tangent graph; also gives the path's exact length (arcs as arcs).
    pub(crate) fn solve_eager(&self) -> (PlannerStatus, f64) {
        if !self.endpoint_free(self.start) {
            return (PlannerStatus::InvalidStart, f64::INFINITY);
        }
        if !self.endpoint_free(self.goal) {
            return (PlannerStatus::InvalidGoal, f64::INFINITY);
        }
        let to3 = |p: P2| Vector3::new(p.x, p.y, self.z);
        if self.segment_free(self.start, self.goal, None) {
            return (PlannerStatus::Exact(vec![to3(self.start), to3(self.goal)]), (self.goal - self.start).norm());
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
            None => (PlannerStatus::NoPath { reason: "the goal cannot be reached without crossing an obstacle's footprint".into() }, f64::INFINITY),
            Some((route, cost)) => {
                let mut out = vec![to3(self.start)];
                for (node, edge) in route {
                    if let Edge::Arc { circle, from, sweep } = edge {
                        out.extend(arc_vertices(circles[circle].centre, circles[circle].radius, from, sweep).into_iter().map(to3));
                    }
                    let p = to3(nodes[node].point);
                    if (p - out[out.len() - 1]).norm() > 1e-9 {
                        out.push(p);
                    }
                }
                (PlannerStatus::Exact(out), cost)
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

/// Shortest route as (node, edge into it) pairs after the source, and its length.
fn dijkstra(adjacency: &[Vec<(usize, f64, Edge)>], source: usize, target: usize) -> Option<(Vec<(usize, Edge)>, f64)> {
    let n = adjacency.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut prev: Vec<Option<(usize, Edge)>> = vec![None; n];
    let mut heap = BinaryHeap::new();
    dist[source] = 0.0;
    // Distances are never negative, so their bit patterns sort as they do.
    heap.push(Reverse((0f64.to_bits(), source)));
    while let Some(Reverse((bits, u))) = heap.pop() {
        let d = f64::from_bits(bits);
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
                heap.push(Reverse((nd.to_bits(), v)));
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
    Some((route, dist[target]))
}

#[cfg(test)]
mod tests {
    use std::time::{Duration, Instant};

    use nalgebra::Vector3;
    use proptest::prelude::*;

    use super::super::problem::Problem;
    use super::super::visibility2d::DiscOutcome;
    use super::*;
    use crate::generate::{random_yard, random_yard_with, YardOptions};
    use crate::{RobotKind, Scenario, VehicleKind, World};

    fn problem_of(s: &Scenario, w: &World) -> DiscProblem {
        let robot = w.robot(RobotKind::Ugv).unwrap();
        let (lo, hi) = robot.reach();
        let start = robot.canonical(s.first_of_kind(VehicleKind::Ugv).unwrap().start);
        let p = Problem { start, goal: robot.canonical(s.valve().ugv_goal), lo, hi };
        super::super::disc_problem(w, robot, &p, 0.0)
    }

    fn lazy(p: &DiscProblem) -> DiscOutcome {
        p.clone().solve_within(None, Duration::MAX)
    }

    /// Both planners on one scenario: same outcome, same exact length, paths clear.
    fn compare(s: &Scenario) -> Result<(), TestCaseError> {
        let w = World::new(s);
        let robot = w.robot(RobotKind::Ugv).unwrap();
        let p = problem_of(s, &w);
        let (eager, eager_cost) = p.solve_eager();
        let new = lazy(&p);
        match (&eager, &new.status) {
            (PlannerStatus::Exact(_), PlannerStatus::Exact(path)) => {
                prop_assert!((new.cost - eager_cost).abs() <= 1e-6 * eager_cost, "{}: lazy {} vs eager {}", s.name, new.cost, eager_cost);
                prop_assert!(new.optimal);
                prop_assert!(w.path_valid(robot, &path[..], 0.0), "{}: lazy path fails the collision check", s.name);
            }
            (PlannerStatus::NoPath { .. }, PlannerStatus::NoPath { .. }) => {}
            (a, b) => prop_assert!(false, "{}: eager {a} vs lazy {b}", s.name),
        }
        Ok(())
    }

    #[test]
    fn the_reference_yard_keeps_its_optimum() {
        let s = Scenario::builtin();
        let w = World::new(&s);
        let p = problem_of(&s, &w);
        let (eager, eager_cost) = p.solve_eager();
        let new = lazy(&p);
        assert!((new.cost - eager_cost).abs() < 1e-9, "{} vs {}", new.cost, eager_cost);
        let len = |st: &PlannerStatus| super::super::path_length(st.exact().unwrap());
        assert!((len(&new.status) - len(&eager)).abs() < 1e-3, "{} vs {}", len(&new.status), len(&eager));
        assert!(new.optimal);
    }

    #[test]
    fn a_walled_in_goal_is_no_path_and_a_zero_budget_says_so_in_one_line() {
        let s = random_yard(5, 300);
        let w = World::new(&s);
        let p = problem_of(&s, &w);
        let out = p.clone().solve_within(Some(Instant::now()), Duration::ZERO);
        match out.status {
            PlannerStatus::NoPath { reason } => assert_eq!(reason, "no path found within 0 ms"),
            PlannerStatus::Exact(_) => assert!(!out.optimal),
            other => panic!("{other}"),
        }
        let mut walled = p;
        let g = walled.goal;
        walled.footprints.push(super::super::footprint::Footprint::Polygon(vec![
            g + P2::new(-2.0, -2.0), g + P2::new(2.0, -2.0), g + P2::new(2.0, -1.5), g + P2::new(-2.0, -1.5),
        ]));
        for (dx, dy, w, h) in [(-2.0, 1.5, 4.0, 0.5), (-2.0, -2.0, 0.5, 4.0), (1.5, -2.0, 0.5, 4.0)] {
            let a = g + P2::new(dx, dy);
            walled.footprints.push(super::super::footprint::Footprint::Polygon(vec![a, a + P2::new(w, 0.0), a + P2::new(w, h), a + P2::new(0.0, h)]));
        }
        let t = Instant::now();
        let out = walled.solve_within(Some(t + Duration::from_millis(200)), Duration::from_millis(200));
        assert!(matches!(out.status, PlannerStatus::NoPath { .. }), "{}", out.status);
        assert!(t.elapsed() < Duration::from_millis(220));
    }

    fn small_yard(seed: u64, n: usize, roads: bool) -> Scenario {
        let o = YardOptions {
            size: Vector3::new(40.0, 40.0, 10.0),
            road_spacing_m: if roads { 20.0 } else { 0.0 },
            keep_out_m: 1.0,
            ..YardOptions::default()
        };
        random_yard_with(seed, n, &o)
    }

    /// A small yard whose boxes mostly touch or overlap one another (merged footprints).
    fn clustered_yard(seed: u64, n: usize, roads: bool) -> Scenario {
        let o = YardOptions {
            size: Vector3::new(40.0, 40.0, 10.0),
            road_spacing_m: if roads { 20.0 } else { 0.0 },
            keep_out_m: 1.0,
            ..YardOptions::clustered()
        };
        random_yard_with(seed, n, &o)
    }

    #[test]
    fn clustered_yards_have_touching_and_overlapping_boxes() {
        let s = clustered_yard(3, 40, false);
        let boxes: Vec<_> = s.obstacles.iter().filter_map(|o| match o.shape {
            crate::scenario::Shape::Box { min, max } => Some((min, max)),
            _ => None,
        }).collect();
        let (mut touching, mut overlapping) = (0, 0);
        for (i, a) in boxes.iter().enumerate() {
            for b in &boxes[i + 1..] {
                let gap = (0..2).map(|k| (b.0[k] - a.1[k]).max(a.0[k] - b.1[k])).fold(f64::NEG_INFINITY, f64::max);
                if gap == 0.0 {
                    touching += 1;
                } else if gap < 0.0 {
                    overlapping += 1;
                }
            }
        }
        assert!(touching >= 3 && overlapping >= 3, "{touching} touching, {overlapping} overlapping pairs");
    }

    #[test]
    fn lazy_matches_eager_on_full_size_clustered_yards() {
        for seed in 1..=2 {
            compare(&random_yard_with(seed, 100, &YardOptions::clustered())).unwrap();
        }
    }

    /// Found by the property test: the cheaper of two edges into one state was blocked
    /// (in the arc before it), and an early "best g per state" rule had dropped the other.
    #[test]
    fn an_edge_into_a_state_is_not_dropped_for_a_cheaper_blocked_one() {
        compare(&small_yard(17693, 30, false)).unwrap();
    }

    #[test]
    fn lazy_matches_eager_on_full_size_yards_of_100_obstacles() {
        for seed in 1..=2 {
            compare(&random_yard(seed, 100)).unwrap();
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
        #[test]
        fn lazy_matches_eager_on_random_small_yards(seed in 0u64..100_000, n in 1usize..60, roads in any::<bool>()) {
            compare(&small_yard(seed, n, roads))?;
        }

        /// Touching and overlapping boxes, merged into one footprint by the lazy planner.
        #[test]
        fn lazy_matches_eager_on_clustered_small_yards(seed in 0u64..100_000, n in 1usize..60, roads in any::<bool>()) {
            compare(&clustered_yard(seed, n, roads))?;
        }
    }

}
