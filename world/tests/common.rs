//! Helpers shared by the planner tests: random obstacle fields and an
//! independent dense collision re-check that does not use parry.

#![allow(dead_code)]

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use world::scenario::{Bounds, Obstacle, Scenario, Shape, VehicleKind};
use world::collision::CARRY_DECK_BELOW_UAV_CENTRE;
use world::{Robot, RobotKind, World};

pub const UAV_RADIUS: f64 = 0.4;
pub const UGV_RADIUS: f64 = 0.35;
/// The carried UGV's height (its deck above its wheels).
pub const UGV_DECK_M: f64 = 0.3;

pub struct Field {
    pub world: World,
    pub bounds: Bounds,
    pub obstacles: Vec<Obstacle>,
}

pub fn field(bounds: Bounds, obstacles: Vec<Obstacle>) -> Field {
    let mut world = World::from_obstacles(bounds, &obstacles);
    world.set_robot(Robot::uav(UAV_RADIUS, &bounds));
    world.set_robot(Robot::ugv(UGV_RADIUS, &bounds));
    let yard = Scenario::builtin();
    let uav = world::scenario::Vehicle { radius: UAV_RADIUS, ..yard.first_of_kind(VehicleKind::Multicopter).unwrap().clone() };
    let ugv = world::scenario::Vehicle { radius: UGV_RADIUS, deck_height_m: UGV_DECK_M, ..yard.first_of_kind(VehicleKind::Ugv).unwrap().clone() };
    world.set_robot(Robot::carrying(&uav, &ugv, &bounds));
    Field { world, bounds, obstacles }
}

pub fn boxed(name: &str, min: [f64; 3], max: [f64; 3]) -> Obstacle {
    Obstacle { name: name.into(), shape: Shape::Box { min: Vector3::from(min), max: Vector3::from(max) }, hidden: false }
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

/// A 20 × 20 × 6 m field of 2–5 boxes, one or two lying pipes at random
/// heights and headings, and sometimes an upright tank: the solids the carried
/// UGV's closed-form distances cover.
pub fn random_pipe_field(seed: u64) -> Field {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let bounds = Bounds { min: Vector3::zeros(), max: Vector3::new(20.0, 20.0, 6.0) };
    let mut obstacles: Vec<Obstacle> = (0..rng.random_range(2..=5))
        .map(|i| {
            let (x, y) = (rng.random_range(1.0..17.0), rng.random_range(1.0..17.0));
            let (w, d, h) = (rng.random_range(0.5..3.0), rng.random_range(0.5..3.0), rng.random_range(0.5..3.0));
            boxed(&format!("box{i}"), [x, y, 0.0], [x + w, y + d, h])
        })
        .collect();
    for i in 0..rng.random_range(1..=2) {
        let (centre, heading) = (Vector3::new(rng.random_range(6.0..14.0), rng.random_range(6.0..14.0), rng.random_range(0.5..2.5)), rng.random_range(0.0..std::f64::consts::PI));
        let half = Vector3::new(heading.cos(), heading.sin(), 0.0) * rng.random_range(2.0..5.0);
        let radius = rng.random_range(0.15..0.5);
        obstacles.push(Obstacle { name: format!("pipe{i}"), shape: Shape::Cylinder { from: centre - half, to: centre + half, radius }, hidden: false });
    }
    if rng.random_bool(0.5) {
        let (x, y) = (rng.random_range(3.0..17.0), rng.random_range(3.0..17.0));
        let top = rng.random_range(1.0..4.0);
        obstacles.push(Obstacle { name: "tank".into(), shape: Shape::Cylinder { from: Vector3::new(x, y, 0.0), to: Vector3::new(x, y, top), radius: rng.random_range(0.5..1.5) }, hidden: false });
    }
    field(bounds, obstacles)
}

/// A random valid point for the robot (a UGV's on the floor, a UAV's between 0.5 and 5 m).
pub fn random_free_point(f: &Field, kind: RobotKind, rng: &mut ChaCha8Rng) -> Option<Vector3<f64>> {
    let robot = f.world.robot(kind).unwrap();
    for _ in 0..200 {
        let z = match kind {
            RobotKind::Ugv => 0.0,
            RobotKind::UavCarryingUgv => rng.random_range(1.0..5.0),
            _ => rng.random_range(0.5..5.0),
        };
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

/// The planners keep a sub-millimetre margin to the collision model; the
/// rechecks allow for it.
const SLACK_M: f64 = 1e-3;

/// Points on the surface of the UGV hanging below a UAV centred at the origin:
/// rings round its side at five heights, every 15°, and its bottom disc.
fn hanging_ugv_surface() -> Vec<Vector3<f64>> {
    let top = -CARRY_DECK_BELOW_UAV_CENTRE * UAV_RADIUS;
    let ring = |r: f64, z: f64| (0..24).map(move |k| {
        let a = k as f64 * std::f64::consts::PI / 12.0;
        Vector3::new(r * a.cos(), r * a.sin(), z)
    });
    let side = (0..=4).flat_map(|h| ring(UGV_RADIUS, top - UGV_DECK_M * h as f64 / 4.0));
    let bottom = [UGV_RADIUS / 3.0, 2.0 * UGV_RADIUS / 3.0].into_iter().flat_map(|r| ring(r, top - UGV_DECK_M));
    side.chain(bottom).chain([Vector3::new(0.0, 0.0, top - UGV_DECK_M)]).collect()
}

/// Re-checks a path every centimetre with exact f64 point distances (for the
/// carried UGV, at points on its surface): `None` if it is clear and in
/// bounds, else what is wrong.
pub fn dense_recheck(f: &Field, kind: RobotKind, waypoints: &[Vector3<f64>], clearance_m: f64) -> Option<String> {
    let r = if kind == RobotKind::Ugv { UGV_RADIUS } else { UAV_RADIUS };
    let hanging = if kind == RobotKind::UavCarryingUgv { hanging_ugv_surface() } else { Vec::new() };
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
                if let Some(q) = hanging.iter().map(|s| p + s).find(|q| o.shape.distance(*q) < clearance_m - SLACK_M || q.z < f.bounds.min.z - 1e-6) {
                    return Some(format!("the carried UGV's {q:?}, at {p:?}, is in {} or below the floor", o.name));
                }
            }
        }
    }
    None
}
