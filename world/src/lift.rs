//! The ride-and-lift manoeuvre's geometry: where the UGV's straight way to its
//! goal first meets an obstacle, the point in front of it where the UAV picks
//! the UGV up, the point beyond it where it sets it down, and the carried hop.

use nalgebra::Vector3;

use crate::collision::{RobotKind, World};
use crate::plan::{plan_path, PlanError, PlanOptions, PlannedPath};

/// Default gap between the UGV and the obstacle at pick-up and set-down.
pub const LIFT_STANDOFF_M: f64 = 0.1;

/// An obstacle across a straight way.
#[derive(Debug, Clone, PartialEq)]
pub struct Blockage {
    /// The first obstacle the body meets.
    pub obstacle: String,
    /// The UGV's ground point `standoff` before the first contact.
    pub front_point: Vector3<f64>,
    /// The UGV's first free ground point `standoff` past the blocked stretch
    /// (every obstacle it overlaps there, not only the first).
    pub far_point: Vector3<f64>,
    /// Distance from the start of the line to `front_point`.
    pub along_m: f64,
}

/// The first obstacle a `kind` robot meets moving straight from `from` to `to`,
/// or `None` when the way is clear (or blocked only at the very end, with no free point past it).
pub fn first_obstacle_on_line(world: &World, kind: RobotKind, from: Vector3<f64>, to: Vector3<f64>, standoff_m: f64) -> Result<Option<Blockage>, PlanError> {
    let robot = world.robot(kind)?;
    let (a, b) = (robot.canonical(from), robot.canonical(to));
    let length = (b - a).norm();
    if !world.point_valid(robot, a, 0.0) {
        return Err(PlanError::InvalidStart { robot: kind.name(), point: from, why: "the line starts inside an obstacle".into() });
    }
    if length < 1e-9 || world.segment_valid(robot, a, b, 0.0) {
        return Ok(None);
    }
    let at = |t: f64| a + (b - a) * t;
    // Contact: the last t to which the straight motion is free (bisection; free is monotone in t).
    let (mut free, mut blocked) = (0.0, 1.0);
    for _ in 0..50 {
        let mid = (free + blocked) / 2.0;
        if world.segment_valid(robot, a, at(mid), 0.0) { free = mid } else { blocked = mid }
    }
    let probe = (blocked + 1e-6 / length).min(1.0);
    let obstacle = world.collision_at(robot, at(probe), 0.0).unwrap_or("an obstacle").to_string();
    // Exit: the first point past the contact where the body is free again (1 cm scan, then bisection).
    let step = 0.01 / length;
    let mut t = blocked;
    while t < 1.0 && !world.point_valid(robot, at(t), 0.0) {
        t += step;
    }
    if t >= 1.0 {
        return Ok(None);
    }
    let (mut lo, mut hi) = ((t - step).max(blocked), t);
    for _ in 0..40 {
        let mid = (lo + hi) / 2.0;
        if world.point_valid(robot, at(mid), 0.0) { hi = mid } else { lo = mid }
    }
    let dir = (b - a) / length;
    let front_point = at(free) - dir * standoff_m;
    let far_point = at(hi) + dir * standoff_m;
    Ok(Some(Blockage { obstacle, along_m: (front_point - a).norm(), front_point, far_point }))
}

/// The UAV's centre when the carried UGV's wheels stand on the floor at `ugv_ground`.
pub fn carry_point_over(world: &World, ugv_ground: Vector3<f64>) -> Result<Vector3<f64>, PlanError> {
    let robot = world.robot(RobotKind::UavCarryingUgv)?;
    let (lo, _) = robot.reach();
    Ok(Vector3::new(ugv_ground.x, ugv_ground.y, lo.z))
}

/// The carried hop: the UAV with the UGV below it, from over `front` to over `far`
/// (both UGV ground points), waypoints as the UAV's centre.
pub fn carry_hop(world: &World, front: Vector3<f64>, far: Vector3<f64>, options: &PlanOptions) -> Result<PlannedPath, PlanError> {
    let (a, b) = (carry_point_over(world, front)?, carry_point_over(world, far)?);
    plan_path(world, RobotKind::UavCarryingUgv, a, b, options)
}
