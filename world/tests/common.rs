//! Helpers shared by the planner tests: random obstacle fields and an
//! independent dense collision re-check that does not use parry.

#![allow(dead_code)]

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use world::scenario::{Bounds, Obstacle, Shape};
use world::{Robot, RobotKind, World};

pub const UAV_RADIUS: f64 = 0.4;
pub const UGV_RADIUS: f64 = 0.35;

pub struct Field {
    pub world: World,
    pub bounds: Bounds,
    pub obstacles: Vec<Obstacle>,
}

pub fn field(bounds: Bounds, obstacles: Vec<Obstacle>) -> Field {
    let mut world = World::from_obstacles(bounds, &obstacles);
    world.set_robot(Robot::uav(UAV_RADIUS, &bounds));
    world.set_robot(Robot::ugv(UGV_RADIUS, &bounds));
    Field { world, bounds, obstacles }
}

pub fn boxed(name: &str, min: [f64; 3], max: [f64; 3]) -> Obstacle {
    Obstacle { name: name.into(), shape: Shape::Box { min: Vector3::from(min), max: Vector3::from(max) } }
}

/// A 20 × 20 × 6 m field of 4–10 ground-standing boxes, some low enough to fly over.
pub fn random_field(seed: u64) -> Field {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let bounds = Bounds { min: Vector3::zeros(), max: Vector3::new(20.0, 20.0, 6.0) };
    let n = rng.random_range(4..=10);
    let obstacles = (0..n)
        .map(|i| {
            let (x, y) = (rng.random_range(1.0..17.0), rng.random_range(1.0..17.0));
            let (w, d, h) = (rng.random_range(0.5..4.0), rng.random_range(0.5..4.0), rng.random_range(0.5..5.0));
            boxed(&format!("box{i}"), [x, y, 0.0], [(x + w).min(20.0), (y + d).min(20.0), h])
        })
        .collect();
    field(bounds, obstacles)
}

/// A random valid point for the robot (a UGV's on the floor, a UAV's between 0.5 and 5 m).
pub fn random_free_point(f: &Field, kind: RobotKind, rng: &mut ChaCha8Rng) -> Option<Vector3<f64>> {
    let robot = f.world.robot(kind).unwrap();
    for _ in 0..200 {
        let z = if kind == RobotKind::Ugv { 0.0 } else { rng.random_range(0.5..5.0) };
        let p = Vector3::new(rng.random_range(0.5..19.5), rng.random_range(0.5..19.5), z);
        if f.world.point_valid(robot, p, 0.0) {
            return Some(p);
        }
    }
    None
}

fn rect_distance(p: Vector3<f64>, min: Vector3<f64>, max: Vector3<f64>) -> f64 {
    let dx = (min.x - p.x).max(p.x - max.x).max(0.0);
    let dy = (min.y - p.y).max(p.y - max.y).max(0.0);
    (dx * dx + dy * dy).sqrt()
}

/// Re-checks a path every centimetre with exact f64 point distances: `None` if it
/// is clear and in bounds, else what is wrong.
pub fn dense_recheck(f: &Field, kind: RobotKind, waypoints: &[Vector3<f64>], clearance_m: f64) -> Option<String> {
    // The planners keep a sub-millimetre margin to the collision model; the
    // recheck allows for it.
    const SLACK_M: f64 = 1e-3;
    let r = if kind == RobotKind::Ugv { UGV_RADIUS } else { UAV_RADIUS };
    for w in waypoints.windows(2) {
        let n = ((w[1] - w[0]).norm() / 0.01).ceil().max(1.0) as usize;
        for k in 0..=n {
            let p = w[0] + (w[1] - w[0]) * (k as f64 / n as f64);
            let axes = if kind == RobotKind::Ugv { 2 } else { 3 };
            for i in 0..axes {
                if p[i] < f.bounds.min[i] + r - 1e-6 || p[i] > f.bounds.max[i] - r + 1e-6 {
                    return Some(format!("{p:?} out of bounds"));
                }
            }
            for o in &f.obstacles {
                let d = match (kind, o.shape) {
                    (RobotKind::Ugv, Shape::Box { min, max }) => rect_distance(p, min, max),
                    _ => o.shape.distance(p),
                };
                if d < r + clearance_m - SLACK_M {
                    return Some(format!("{p:?} is {d:.4} m from {}", o.name));
                }
            }
        }
    }
    None
}
