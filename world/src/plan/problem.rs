//! What a planner is asked: start, goal, where to sample, and a validity checker
//! it may only query (it never sees the obstacles through this interface).

use nalgebra::Vector3;

use crate::collision::{Robot, World};

/// State and motion validity, kept apart from the planning algorithms.
pub trait Validity {
    /// Whether the robot may be at `p`.
    fn point_valid(&self, p: Vector3<f64>) -> bool;
    /// Whether the straight motion `a`→`b` is valid at every instant.
    fn motion_valid(&self, a: Vector3<f64>, b: Vector3<f64>) -> bool;
}

/// The world's collision model for one robot with an extra clearance.
#[derive(Debug, Clone, Copy)]
pub struct WorldValidity<'a> {
    pub world: &'a World,
    pub robot: &'a Robot,
    /// Distance to keep from obstacles beyond the body itself.
    pub clearance_m: f64,
}

impl Validity for WorldValidity<'_> {
    fn point_valid(&self, p: Vector3<f64>) -> bool {
        self.world.point_valid(self.robot, p, self.clearance_m)
    }
    fn motion_valid(&self, a: Vector3<f64>, b: Vector3<f64>) -> bool {
        self.world.segment_valid(self.robot, a, b, self.clearance_m)
    }
}

/// A planning query. `lo..hi` is the sampling box; `lo.z == hi.z` makes it planar.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Problem {
    pub start: Vector3<f64>,
    pub goal: Vector3<f64>,
    pub lo: Vector3<f64>,
    pub hi: Vector3<f64>,
}

impl Problem {
    /// Dimension of the sampling space (2 when planar).
    pub fn dimension(&self) -> usize {
        if (self.hi.z - self.lo.z).abs() < 1e-12 { 2 } else { 3 }
    }
}

/// Length of a polyline.
pub fn path_length(waypoints: &[Vector3<f64>]) -> f64 {
    waypoints.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}
