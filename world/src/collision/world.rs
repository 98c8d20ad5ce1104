//! The obstacles as parry solids in a bounding-volume hierarchy, and the
//! queries the planners ask of them: is a pose free, is a straight motion free
//! (continuously, by shape casting), how far is the nearest obstacle.

use nalgebra::Vector3;
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::partitioning::{Bvh, BvhBuildStrategy};
use parry3d::query::{self, ShapeCastOptions};
use parry3d::shape::{Cuboid, Cylinder, SharedShape};

use super::convert::{aabb, pose_along, pose_at, to_parry};
use super::robot::{Part, Robot, RobotError, RobotKind};
use crate::scenario::{Bounds, Obstacle, Scenario, Shape};

/// Obstacles are modelled this much smaller than their solids, so a body that
/// exactly touches a face (a path hugging a corner, a UGV parked against the
/// pipeline) is not a collision and `f32` rounding never flips a contact.
pub const CONTACT_TOLERANCE_M: f64 = 1e-4;

struct Body {
    name: String,
    shape: Shape,
    solid: SharedShape,
    pose: parry3d::math::Pose,
    lo: Vector3<f64>,
    hi: Vector3<f64>,
}

/// The collision model of a scenario's yard.
pub struct World {
    bounds: Bounds,
    bodies: Vec<Body>,
    bvh: Bvh,
    robots: Vec<Robot>,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World").field("bounds", &self.bounds).field("obstacles", &self.bodies.len()).finish()
    }
}

impl World {
    /// The scenario's obstacles and bounds, with the robots its vehicles make
    /// (the UAV, the UGV and the UAV carrying the UGV, as far as the scenario has them).
    pub fn new(scenario: &Scenario) -> World {
        let mut world = World::from_obstacles(scenario.bounds, &scenario.obstacles);
        for kind in [RobotKind::Uav, RobotKind::Ugv, RobotKind::UavCarryingUgv] {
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
                let (solid, pose) = match o.shape {
                    Shape::Box { min, max } => {
                        let half = ((max - min) / 2.0).map(|h| (h - t).max(t / 2.0));
                        (SharedShape::new(Cuboid::new(to_parry(half))), pose_at((min + max) / 2.0))
                    }
                    Shape::Cylinder { from, to, radius } => {
                        let half_len = ((to - from).norm() / 2.0 - t).max(t / 2.0);
                        let cyl = Cylinder::new(half_len as f32, (radius - t).max(t / 2.0) as f32);
                        (SharedShape::new(cyl), pose_along((from + to) / 2.0, to - from))
                    }
                };
                Body { name: o.name.clone(), shape: o.shape, solid, pose, lo, hi }
            })
            .collect();
        let leaves: Vec<Aabb> = bodies.iter().map(|b| aabb(b.lo, b.hi)).collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &leaves);
        World { bounds, bodies, bvh, robots: Vec::new() }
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
        let query = aabb(lo, hi).loosened(1e-3);
        let mut ids: Vec<usize> = self.bvh.intersect_aabb(&query).map(|i| i as usize).collect();
        ids.sort_unstable();
        ids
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
            .find(|body| robot.parts().iter().any(|part| part_too_close(part, p, body, c)))
            .map(|body| body.name.as_str())
    }

    /// Whether `robot` moving in a straight line from `a` to `b` stays within reach and
    /// at least `clearance_m` from every obstacle, at every instant (shape casting, not
    /// sampling).
    pub fn segment_valid(&self, robot: &Robot, a: Vector3<f64>, b: Vector3<f64>, clearance_m: f64) -> bool {
        if !self.point_valid(robot, a, clearance_m) || !self.point_valid(robot, b, clearance_m) {
            return false;
        }
        // The reach is a box, so it holds all along once it holds at both ends.
        let c = clearance_m.max(0.0);
        let (lo, hi) = robot.body_box();
        let sweep_lo = a.inf(&b) + lo - Vector3::repeat(c);
        let sweep_hi = a.sup(&b) + hi + Vector3::repeat(c);
        let options = ShapeCastOptions {
            max_time_of_impact: 1.0,
            target_distance: c as f32,
            stop_at_penetration: false,
            compute_impact_geometry_on_penetration: false,
        };
        let motion = to_parry(b - a);
        for body in self.candidates(sweep_lo, sweep_hi).into_iter().map(|i| &self.bodies[i]) {
            for part in robot.parts() {
                let start = part.pose(a);
                let cast = query::cast_shapes(&start, motion, part.shape.as_ref(), &body.pose, parry3d::math::Vector::ZERO, body.solid.as_ref(), options);
                match cast {
                    Ok(None) => {}
                    // An impact, or a pair parry cannot cast: refuse the motion.
                    Ok(Some(_)) | Err(_) => return false,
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
                let pose = part.pose(p);
                let d = match query::contact(&pose, part.shape.as_ref(), &body.pose, body.solid.as_ref(), 1e6) {
                    Ok(Some(c)) => c.dist as f64 - CONTACT_TOLERANCE_M,
                    _ => continue,
                };
                if best.is_none_or(|(b, _)| d < b) {
                    best = Some((d, body.name.as_str()));
                }
            }
        }
        best
    }
}

fn part_too_close(part: &Part, p: Vector3<f64>, body: &Body, clearance_m: f64) -> bool {
    let pose = part.pose(p);
    match query::contact(&pose, part.shape.as_ref(), &body.pose, body.solid.as_ref(), clearance_m as f32) {
        Ok(Some(c)) => (c.dist as f64) < clearance_m,
        Ok(None) => false,
        Err(_) => true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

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
}
