//! The obstacles as parry solids in a bounding-volume hierarchy, and the
//! queries the planners ask of them: is a pose free, is a straight motion free
//! (continuously: the exact minimum distance along the motion), how far is the
//! nearest obstacle.

use nalgebra::Vector3;
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::partitioning::{Bvh, BvhBuildStrategy};
use parry3d::query;
use parry3d::math::Pose;
use parry3d::shape::{Cuboid, Cylinder, SharedShape};

use super::column::ClosedForm;
use super::convert::{aabb, from_parry, pose_along, pose_at, to_parry, Real};
use super::robot::{Part, Robot, RobotError, RobotKind, Solid};
use crate::scenario::{Bounds, Obstacle, Scenario, Shape};

/// Obstacles are modelled this much smaller than their solids, so a body that
/// exactly touches a face (a path hugging a corner, a UGV parked against the
/// pipeline) is not a collision and rounding never flips a contact.
pub const CONTACT_TOLERANCE_M: f64 = 1e-4;

struct Body {
    name: String,
    shape: Shape,
    solid: SharedShape,
    pose: Pose,
    /// The same solid for the closed-form distances to a hanging column.
    closed: ClosedForm,
    /// The solid extruded through the whole height of the bounds: what a ground
    /// robot's column meets is its distance to this, a point query.
    footprint: SharedShape,
    footprint_pose: Pose,
    lo: Vector3<f64>,
    hi: Vector3<f64>,
}

/// The collision model of a scenario's yard.
pub struct World {
    bounds: Bounds,
    bodies: Vec<Body>,
    bvh: Bvh,
    robots: Vec<Robot>,
    /// Ignore the tree and test every obstacle (see [`World::brute_force`]).
    brute_force: bool,
    /// A hash of the bounds and the obstacles (see [`World::fingerprint`]).
    fingerprint: u64,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World").field("bounds", &self.bounds).field("obstacles", &self.bodies.len()).finish()
    }
}

impl World {
    /// The scenario's obstacles and bounds, with the robots its vehicles make
    /// (the UAV, the UGV alone and with the UAV on its deck, and the UAV carrying
    /// the UGV, as far as the scenario has them).
    pub fn new(scenario: &Scenario) -> World {
        let mut world = World::from_obstacles(scenario.bounds, &scenario.obstacles);
        for kind in [RobotKind::Uav, RobotKind::Ugv, RobotKind::UgvWithRider, RobotKind::UavCarryingUgv] {
            if let Ok(robot) = Robot::of(scenario, kind) {
                world.set_robot(robot);
            }
        }
        world
    }

    /// Adds a robot, replacing the one of the same kind.
    pub fn set_robot(&mut self, robot: Robot) {
        self.robots.retain(|r| r.kind() != robot.kind());
        self.robots.push(robot);
    }

    /// The robot of `kind`.
    pub fn robot(&self, kind: RobotKind) -> Result<&Robot, RobotError> {
        self.robots.iter().find(|r| r.kind() == kind).ok_or(RobotError::NotInWorld(kind))
    }

    /// A world of the given obstacles inside `bounds`.
    pub fn from_obstacles(bounds: Bounds, obstacles: &[Obstacle]) -> World {
        let t = CONTACT_TOLERANCE_M;
        let bodies: Vec<Body> = obstacles
            .iter()
            .map(|o| {
                let (lo, hi) = o.shape.aabb();
                let (solid, pose, closed) = match o.shape {
                    Shape::Box { min, max } => {
                        let (centre, half) = ((min + max) / 2.0, ((max - min) / 2.0).map(|h| (h - t).max(t / 2.0)));
                        (SharedShape::new(Cuboid::new(to_parry(half))), pose_at(centre), ClosedForm::Box { centre, half })
                    }
                    Shape::Cylinder { from, to, radius } => {
                        let (mid, dir) = ((from + to) / 2.0, (to - from).normalize());
                        let (half_len, radius) = (((to - from).norm() / 2.0 - t).max(t / 2.0), (radius - t).max(t / 2.0));
                        let cyl = Cylinder::new(half_len as Real, radius as Real);
                        let closed = ClosedForm::cylinder(mid - dir * half_len, mid + dir * half_len, radius);
                        (SharedShape::new(cyl), pose_along(mid, to - from), closed)
                    }
                };
                let (footprint, footprint_pose) = extruded(&o.shape, &bounds);
                Body { name: o.name.clone(), shape: o.shape, solid, pose, closed, footprint, footprint_pose, lo, hi }
            })
            .collect();
        let leaves: Vec<Aabb> = bodies.iter().map(|b| aabb(b.lo, b.hi)).collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &leaves);
        let fingerprint = {
            use std::hash::{Hash, Hasher};
            let mut h = std::collections::hash_map::DefaultHasher::new();
            format!("{bounds:?}").hash(&mut h);
            for o in obstacles {
                format!("{:?}", o.shape).hash(&mut h);
            }
            h.finish()
        };
        World { bounds, bodies, bvh, robots: Vec::new(), brute_force: false, fingerprint }
    }

    /// A hash of the bounds and the obstacles' solids, with the robots' bodies:
    /// two worlds with the same fingerprint answer every query alike (for caches
    /// of planned paths).
    pub fn fingerprint(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        self.fingerprint.hash(&mut h);
        for r in &self.robots {
            format!("{r:?}{:?}", r.reach()).hash(&mut h);
        }
        h.finish()
    }

    pub fn bounds(&self) -> &Bounds {
        &self.bounds
    }

    /// The obstacles' names, in scenario order.
    pub fn obstacle_names(&self) -> impl Iterator<Item = &str> {
        self.bodies.iter().map(|b| b.name.as_str())
    }

    /// The obstacles' solids, in scenario order.
    pub fn obstacle_shapes(&self) -> impl Iterator<Item = (&str, &Shape)> {
        self.bodies.iter().map(|b| (b.name.as_str(), &b.shape))
    }

    /// Indices of the obstacles whose boxes meet `lo..hi`, in scenario order.
    fn candidates(&self, lo: Vector3<f64>, hi: Vector3<f64>) -> Vec<usize> {
        if self.brute_force {
            return (0..self.bodies.len()).collect();
        }
        let query = aabb(lo, hi).loosened(1e-3);
        let mut ids: Vec<usize> = self.bvh.intersect_aabb(&query).map(|i| i as usize).collect();
        ids.sort_unstable();
        ids
    }

    /// Indices of the obstacles whose boxes a box `lo..hi` (relative to the
    /// moving point) meets while its point moves from `a` to `b`, in scenario
    /// order: the tree is walked down only where the swept box reaches (a
    /// segment-against-grown-box slab test per node), so a long diagonal motion
    /// costs the obstacles along it, not every one under its bounding box.
    fn swept_candidates(&self, a: Vector3<f64>, b: Vector3<f64>, lo: Vector3<f64>, hi: Vector3<f64>) -> Vec<usize> {
        if self.brute_force {
            return (0..self.bodies.len()).collect();
        }
        let pad = Vector3::repeat(1e-3);
        let meets = |node_lo: Vector3<f64>, node_hi: Vector3<f64>| segment_meets_box(a, b, node_lo - hi - pad, node_hi - lo + pad);
        let mut ids: Vec<usize> = self.bvh.leaves(|node| meets(from_parry(node.mins()), from_parry(node.maxs()))).map(|i| i as usize).collect();
        ids.sort_unstable();
        ids
    }

    /// The same world answering every query by testing every obstacle (no
    /// index): what the indexed queries are compared with.
    pub fn brute_force(mut self) -> World {
        self.brute_force = true;
        self
    }

    /// Whether `robot` at `p` is within reach and at least `clearance_m` from every obstacle.
    pub fn point_valid(&self, robot: &Robot, p: Vector3<f64>, clearance_m: f64) -> bool {
        robot.in_reach(p) && self.collision_at(robot, p, clearance_m).is_none()
    }

    /// The first obstacle (scenario order) closer than `clearance_m` to `robot` at `p`.
    pub fn collision_at(&self, robot: &Robot, p: Vector3<f64>, clearance_m: f64) -> Option<&str> {
        let (lo, hi) = robot.body_box();
        let c = clearance_m.max(0.0);
        self.candidates(p + lo - Vector3::repeat(c), p + hi + Vector3::repeat(c))
            .into_iter()
            .map(|i| &self.bodies[i])
            .find(|body| robot.parts().iter().any(|part| part_too_close(robot, part, p, body, c)))
            .map(|body| body.name.as_str())
    }

    /// Whether `robot` moving in a straight line from `a` to `b` stays within reach and
    /// at least `clearance_m` from every obstacle, at every instant: the exact minimum
    /// of the (convex) distance along the motion, not samples.
    pub fn segment_valid(&self, robot: &Robot, a: Vector3<f64>, b: Vector3<f64>, clearance_m: f64) -> bool {
        if !self.point_valid(robot, a, clearance_m) || !self.point_valid(robot, b, clearance_m) {
            return false;
        }
        // The reach is a box, so it holds all along once it holds at both ends.
        let c = clearance_m.max(0.0);
        let (lo, hi) = robot.body_box();
        for body in self.swept_candidates(a, b, lo - Vector3::repeat(c), hi + Vector3::repeat(c)).into_iter().map(|i| &self.bodies[i]) {
            for part in robot.parts() {
                let clear = match part.solid {
                    // The distance from a moving point to a convex solid is convex in
                    // time, so its minimum along the segment is found exactly.
                    Solid::Ball { radius } => sweep_clear(a + part.offset, b + part.offset, radius + c, |p| body.solid.distance_to_point(&body.pose, to_parry(p), true) as f64),
                    Solid::Column { radius, .. } if robot.kind().is_ground() => {
                        sweep_clear(a, b, radius + c, |p| body.footprint.distance_to_point(&body.footprint_pose, to_parry(p), true) as f64)
                    }
                    // A hanging cylinder: the signed distance between the solids
                    // (minus the depth on overlap), again convex along the motion.
                    // The obstacles are shrunk, so a touch still counts as clear.
                    Solid::Column { radius, half_height } => sweep_clear(a, b, c.max(1e-7), |p| column_distance(part, radius, half_height, p, body)),
                };
                if !clear {
                    return false;
                }
            }
        }
        true
    }

    /// Whether every segment of the polyline is valid.
    pub fn path_valid(&self, robot: &Robot, waypoints: &[Vector3<f64>], clearance_m: f64) -> bool {
        match waypoints {
            [] => false,
            [p] => self.point_valid(robot, *p, clearance_m),
            _ => waypoints.windows(2).all(|w| self.segment_valid(robot, w[0], w[1], clearance_m)),
        }
    }

    /// Distance from the robot's body at `p` to the nearest obstacle (negative when they
    /// overlap: minus the penetration depth), with that obstacle's name; `None` when the
    /// yard has no obstacle.
    pub fn clearance(&self, robot: &Robot, p: Vector3<f64>) -> Option<(f64, &str)> {
        let mut best: Option<(f64, &str)> = None;
        for body in &self.bodies {
            for part in robot.parts() {
                let d = match part.solid {
                    Solid::Column { radius, half_height } if !robot.kind().is_ground() => column_distance(part, radius, half_height, p, body),
                    _ => match query::contact(&part.pose(p), part.shape.as_ref(), &body.pose, body.solid.as_ref(), 1e6) {
                        Ok(Some(c)) => c.dist as f64,
                        _ => continue,
                    },
                } - CONTACT_TOLERANCE_M;
                if best.is_none_or(|(b, _)| d < b) {
                    best = Some((d, body.name.as_str()));
                }
            }
        }
        best
    }
}

/// Whether the segment `a`–`b` meets the closed box `lo..hi` (slab test).
fn segment_meets_box(a: Vector3<f64>, b: Vector3<f64>, lo: Vector3<f64>, hi: Vector3<f64>) -> bool {
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for i in 0..3 {
        if d[i].abs() < 1e-300 {
            if a[i] < lo[i] || a[i] > hi[i] {
                return false;
            }
        } else {
            let (ta, tb) = ((lo[i] - a[i]) / d[i], (hi[i] - a[i]) / d[i]);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

fn part_too_close(robot: &Robot, part: &Part, p: Vector3<f64>, body: &Body, clearance_m: f64) -> bool {
    match part.solid {
        Solid::Ball { radius } => (body.solid.distance_to_point(&body.pose, to_parry(p + part.offset), true) as f64) < radius + clearance_m,
        Solid::Column { radius, .. } if robot.kind().is_ground() => (body.footprint.distance_to_point(&body.footprint_pose, to_parry(p), true) as f64) < radius + clearance_m,
        Solid::Column { radius, half_height } => column_distance(part, radius, half_height, p, body) < clearance_m,
    }
}

/// Signed distance between a hanging column part, with the robot at `p`, and
/// `body`: in closed form where there is one, else from GJK.
fn column_distance(part: &Part, radius: f64, half_height: f64, p: Vector3<f64>, body: &Body) -> f64 {
    body.closed
        .column_signed_distance(p + part.offset, radius, half_height)
        .unwrap_or_else(|| signed_distance(&part.pose(p), part.shape.as_ref(), &body.pose, body.solid.as_ref()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{Scenario, Vehicle};
    use crate::Robot;

    fn yard() -> (Scenario, World) {
        let s = Scenario::builtin();
        let w = World::new(&s);
        (s, w)
    }

    #[test]
    fn ugv_cannot_cross_the_pipeline_but_touching_it_is_allowed() {
        let (_, w) = yard();
        let ugv = w.robot(RobotKind::Ugv).unwrap();
        let (a, b) = (Vector3::new(3.0, 3.0, 0.0), Vector3::new(26.5, 3.0, 0.0));
        assert!(w.point_valid(ugv, a, 0.0) && w.point_valid(ugv, b, 0.0));
        assert!(!w.segment_valid(ugv, a, b, 0.0), "the pipeline blocks the straight way");
        assert_eq!(w.collision_at(ugv, Vector3::new(14.5, 3.0, 0.0), 0.0), Some("pipeline"));
        // Its face is at x = 14.7: a UGV of radius 0.4 may stand with its centre at 14.3.
        assert!(w.segment_valid(ugv, a, Vector3::new(14.3, 3.0, 0.0), 0.0));
        assert!(!w.segment_valid(ugv, a, Vector3::new(14.31, 3.0, 0.0), 0.0));
        assert!(!w.segment_valid(ugv, Vector3::new(14.2, 3.0, 0.0), Vector3::new(15.8, 3.0, 0.0), 0.0));
    }

    #[test]
    fn a_ugv_with_the_uav_on_its_deck_keeps_the_uavs_arms_clear() {
        let (_, w) = yard();
        let (alone, ridden) = (w.robot(RobotKind::Ugv).unwrap(), w.robot(RobotKind::UgvWithRider).unwrap());
        assert!(ridden.kind().is_ground());
        // The UAV's radius 0.5 is larger than the UGV's 0.4.
        assert!((ridden.horizontal_radius() - 0.5).abs() < 1e-9);
        let beside = Vector3::new(14.25, 3.0, 0.0);
        assert!(w.point_valid(alone, beside, 0.0));
        assert!(!w.point_valid(ridden, beside, 0.0), "the rider's arms would touch the pipeline");
        assert!(w.point_valid(ridden, Vector3::new(14.19, 3.0, 0.0), 0.0));
    }

    #[test]
    fn uav_flies_over_the_pipeline_and_clearance_counts() {
        let (_, w) = yard();
        let uav = w.robot(RobotKind::Uav).unwrap();
        let (a, b) = (Vector3::new(13.0, 3.0, 1.4), Vector3::new(17.0, 3.0, 1.4));
        assert!(w.segment_valid(uav, a, b, 0.0));
        assert!(!w.segment_valid(uav, a, b, 0.5));
        assert!(!w.segment_valid(uav, Vector3::new(13.0, 3.0, 1.0), Vector3::new(17.0, 3.0, 1.0), 0.0));
        // Out of reach: below its radius above the floor.
        assert!(!w.point_valid(uav, Vector3::new(3.0, 5.5, 0.0), 0.0));
        let (d, name) = w.clearance(uav, Vector3::new(15.0, 3.0, 2.0)).unwrap();
        assert_eq!(name, "pipeline");
        assert!((d - (2.0 - 0.8 - 0.5)).abs() < 1e-3, "{d}");
    }

    #[test]
    fn a_ball_skimming_a_box_top_is_caught() {
        // Regression: a shape cast let a ball slide through a box level with its top face.
        let bounds = Bounds { min: Vector3::zeros(), max: Vector3::new(20.0, 20.0, 6.0) };
        let obstacles = [Obstacle { name: "low".into(), shape: Shape::Box { min: Vector3::new(9.0, 0.0, 0.0), max: Vector3::new(11.0, 20.0, 1.0) }, hidden: false }];
        let w = World::from_obstacles(bounds, &obstacles);
        let ball = Robot::uav(0.4, &bounds);
        let (a, b) = (Vector3::new(8.4837, 9.9515, 0.99778), Vector3::new(12.1536, 10.0145, 0.99726));
        assert!(w.point_valid(&ball, a, 0.0) && w.point_valid(&ball, b, 0.0));
        assert!(!w.segment_valid(&ball, a, b, 0.0));
        assert!(w.segment_valid(&ball, Vector3::new(8.0, 10.0, 1.41), Vector3::new(12.0, 10.0, 1.41), 0.0));
        assert!(!w.segment_valid(&ball, Vector3::new(8.0, 10.0, 1.39), Vector3::new(12.0, 10.0, 1.39), 0.0));
        let column = Robot::ugv(0.4, &bounds);
        assert!(!w.segment_valid(&column, Vector3::new(8.0, 10.0, 0.0), Vector3::new(12.0, 10.1, 0.0), 0.0));
        assert!(w.segment_valid(&column, Vector3::new(8.0, 20.0 - 0.4, 0.0), Vector3::new(8.59, 19.6, 0.0), 0.0));
        assert!(!w.segment_valid(&column, Vector3::new(8.0, 19.6, 0.0), Vector3::new(8.61, 19.6, 0.0), 0.0));
    }

    #[test]
    fn indexed_queries_answer_as_testing_every_obstacle_on_random_yards() {
        use rand::{RngExt, SeedableRng};
        for seed in 1..=3u64 {
            let scenario = crate::generate::random_yard(seed, 300);
            let (indexed, brute) = (World::new(&scenario), World::new(&scenario).brute_force());
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut disagreements = Vec::new();
            let (mut blocked, mut total) = (0, 0);
            for kind in [RobotKind::Uav, RobotKind::Ugv, RobotKind::UgvWithRider, RobotKind::UavCarryingUgv] {
                let (ri, rb) = (indexed.robot(kind).unwrap(), brute.robot(kind).unwrap());
                let (lo, hi) = ri.reach();
                // Low enough to meet the obstacles (at most about 15 m tall).
                let top = |i: usize| if i == 2 { hi[i].min(lo[i] + 12.0) } else { hi[i] };
                let mut point = || ri.canonical(Vector3::from_fn(|i, _| if top(i) > lo[i] { rng.random_range(lo[i]..top(i)) } else { lo[i] }));
                for k in 0..150 {
                    let a = point();
                    // Short and long motions, some across the whole yard.
                    let b = if k % 3 == 0 { point() } else { a + (point() - a) * 0.05 };
                    let b = Vector3::new(b.x, b.y, if kind.is_ground() { a.z } else { b.z });
                    let c = if k % 4 == 0 { 0.3 } else { 0.0 };
                    let (si, sb) = (indexed.segment_valid(ri, a, b, c), brute.segment_valid(rb, a, b, c));
                    if si != sb || indexed.collision_at(ri, a, c) != brute.collision_at(rb, a, c) {
                        disagreements.push(format!("{kind:?} {a:?} -> {b:?} clearance {c}"));
                    }
                    blocked += !sb as usize;
                    total += 1;
                }
            }
            assert!(disagreements.is_empty(), "seed {seed}: {disagreements:?}");
            assert!(blocked > total / 20 && blocked < total, "seed {seed}: {blocked} of {total} blocked");
        }
    }


    #[test]
    fn carried_ugv_hangs_below_the_uav() {
        let (_, w) = yard();
        let carry = w.robot(RobotKind::UavCarryingUgv).unwrap();
        let (lo, hi) = carry.body_box();
        assert!((lo.z + 0.85).abs() < 1e-12 && (hi.z - 0.5).abs() < 1e-12);
        // Over the pipeline the UGV's bottom (0.85 m below) must clear its top at 0.8 m.
        assert!(!w.point_valid(carry, Vector3::new(15.0, 3.0, 1.6), 0.0));
        assert!(w.point_valid(carry, Vector3::new(15.0, 3.0, 1.7), 0.0));
        assert!(!w.segment_valid(carry, Vector3::new(14.2, 3.0, 0.85), Vector3::new(15.8, 3.0, 0.85), 0.0));
    }

    #[test]
    fn closed_form_column_distances_agree_with_gjk() {
        let bounds = Bounds { min: Vector3::zeros(), max: Vector3::new(10.0, 10.0, 5.0) };
        let obstacles = [
            Obstacle { name: "crate".into(), shape: Shape::Box { min: Vector3::new(2.0, 2.0, 0.0), max: Vector3::new(4.0, 3.0, 1.5) }, hidden: false },
            Obstacle { name: "tank".into(), shape: Shape::Cylinder { from: Vector3::new(7.0, 7.0, 0.0), to: Vector3::new(7.0, 7.0, 2.0), radius: 0.8 }, hidden: false },
            Obstacle { name: "pipe".into(), shape: Shape::Cylinder { from: Vector3::new(1.0, 6.0, 0.6), to: Vector3::new(5.0, 9.0, 0.6), radius: 0.3 }, hidden: false },
        ];
        let w = World::from_obstacles(bounds, &obstacles);
        let (uav, ugv) = (Vehicle { radius: 0.5, ..Scenario::builtin().vehicles[0].clone() }, Scenario::builtin().vehicles[1].clone());
        let carry = Robot::carrying(&uav, &ugv, &bounds);
        let part = &carry.parts()[1];
        let Solid::Column { radius, half_height } = part.solid else { panic!("the second part hangs") };
        // A fixed pseudo-random walk of placements around each obstacle.
        let mut state = 0x9e3779b97f4a7c15u64;
        let mut unit = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut closed, mut overlapping) = (0, 0);
        for body in &w.bodies {
            let centre = (body.lo + body.hi) / 2.0;
            let spread = body.hi - body.lo + Vector3::repeat(2.0);
            for _ in 0..400 {
                let p = centre + Vector3::from_fn(|i, _| (unit() - 0.5) * spread[i]) - part.offset;
                let Some(d) = body.closed.column_signed_distance(p + part.offset, radius, half_height) else { continue };
                closed += 1;
                let gjk = signed_distance(&part.pose(p), part.shape.as_ref(), &body.pose, body.solid.as_ref());
                if d >= 0.0 {
                    assert!((d - gjk).abs() < 1e-5, "{}: closed form {d}, GJK {gjk} at {p:?}", body.name);
                } else {
                    overlapping += 1;
                    assert!(gjk < 0.0 && (d - gjk).abs() < 1e-3, "{}: closed form {d}, EPA {gjk} at {p:?}", body.name);
                }
            }
        }
        assert!(closed > 900 && overlapping > 100, "{closed} placements in closed form, {overlapping} overlapping");
    }

    #[test]
    fn a_carried_ugv_grazing_the_pipeline_by_a_millimetre_is_caught() {
        // Regression: GJK distances called this motion clear; midway the UGV's
        // bottom edge dips about 1 mm into the (rounded) pipeline.
        let (_, w) = yard();
        let carry = w.robot(RobotKind::UavCarryingUgv).unwrap();
        let (a, b) = (Vector3::new(14.275965963246305, 3.0, 1.601249704360962), Vector3::new(14.600657812108595, 3.0, 1.6529036458333333));
        let deepest = (0..=400).map(|k| w.clearance(carry, a + (b - a) * (k as f64 / 400.0)).unwrap().0).fold(f64::INFINITY, f64::min);
        assert!(deepest < -5e-4, "the motion does overlap: {deepest}");
        assert!(!w.segment_valid(carry, a, b, 0.0));
        // Lifted by 2 mm it clears.
        let up = Vector3::new(0.0, 0.0, 0.002);
        assert!(w.segment_valid(carry, a + up, b + up, 0.0));
    }
}

/// Distance between two solids, or minus their penetration depth when they
/// overlap (parry's plain distance is 0 on any overlap: flat where the search
/// for the closest approach needs a slope). Minus infinity, a collision, when
/// parry cannot compare them.
fn signed_distance(pa: &Pose, a: &dyn parry3d::shape::Shape, pb: &Pose, b: &dyn parry3d::shape::Shape) -> f64 {
    match query::contact(pa, a, pb, b, Real::MAX) {
        Ok(Some(c)) => c.dist as f64,
        _ => f64::NEG_INFINITY,
    }
}

/// Whether `distance(p)` stays at least `needed` for every `p` on the segment `a`–`b`,
/// for a `distance` convex along the segment (golden-section search for its minimum).
fn sweep_clear(a: Vector3<f64>, b: Vector3<f64>, needed: f64, distance: impl Fn(Vector3<f64>) -> f64) -> bool {
    let length = (b - a).norm();
    let at = |t: f64| a + (b - a) * t;
    let (da, db) = (distance(a), distance(b));
    if da < needed || db < needed {
        return false;
    }
    // Moving `length` changes the distance by at most `length`.
    if da.min(db) - length >= needed {
        return true;
    }
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let (mut lo, mut hi) = (0.0, 1.0);
    let (mut x1, mut x2) = (hi - ratio * (hi - lo), lo + ratio * (hi - lo));
    let (mut f1, mut f2) = (distance(at(x1)), distance(at(x2)));
    while (hi - lo) * length > 1e-7 {
        if f1.min(f2) < needed {
            return false;
        }
        // Outside [lo, hi] convexity has ruled the minimum out; inside, every
        // instant is within (hi - lo) of an evaluated one, and the distance moves
        // no faster than the body: clear for sure once that margin is met.
        if f1.min(f2) - (hi - lo) * length >= needed {
            return true;
        }
        if f1 < f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - ratio * (hi - lo);
            f1 = distance(at(x1));
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + ratio * (hi - lo);
            f2 = distance(at(x2));
        }
    }
    f1.min(f2) >= needed
}

/// A solid extruded through the bounds' whole height (a superset of the solid's
/// footprint prism), placed as parry wants it.
fn extruded(shape: &Shape, bounds: &Bounds) -> (SharedShape, Pose) {
    let (z0, z1) = (bounds.min.z - 1.0, bounds.max.z + 1.0);
    let zc = (z0 + z1) / 2.0;
    let half_z = (z1 - z0) / 2.0;
    let t = CONTACT_TOLERANCE_M;
    match *shape {
        Shape::Box { min, max } => {
            let half = Vector3::new((max.x - min.x) / 2.0 - t, (max.y - min.y) / 2.0 - t, half_z).map(|h| h.max(t / 2.0));
            let centre = Vector3::new((min.x + max.x) / 2.0, (min.y + max.y) / 2.0, zc);
            (SharedShape::new(Cuboid::new(to_parry(half))), pose_at(centre))
        }
        Shape::Cylinder { from, to, radius } => {
            let d = to - from;
            let dxy = nalgebra::Vector2::new(d.x, d.y);
            if dxy.norm() < 1e-9 {
                let c = Vector3::new(from.x, from.y, zc);
                (SharedShape::new(Cylinder::new(half_z as Real, (radius - t) as Real)), pose_along(c, Vector3::z()))
            } else {
                // The footprint of a cylinder with a horizontal component: the box around
                // its axis's shadow, as wide as the cylinder (exact for horizontal axes).
                let along = dxy.norm() / 2.0 + radius * (d.z.abs() / d.norm());
                let half = Vector3::new(along - t, radius - t, half_z);
                let mid = (from + to) / 2.0;
                let yaw = dxy.y.atan2(dxy.x) as Real;
                let rotation = parry3d::math::Rotation::from_rotation_z(yaw);
                (SharedShape::new(Cuboid::new(to_parry(half))), Pose::from_parts(to_parry(Vector3::new(mid.x, mid.y, zc)), rotation))
            }
        }
    }
}
