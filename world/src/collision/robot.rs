//! Robot bodies: what sweeps through the world when a vehicle moves.
//!
//! A robot is a few convex parts rigidly attached to a *reference point*, the
//! point the planners move:
//! - UAV: a ball of the vehicle's radius; the reference point is its centre.
//! - UGV: a vertical column of its radius through the whole height of the
//!   bounds, so it can pass neither over nor under any obstacle: every
//!   obstacle's footprint blocks it. The reference point is on the ground, at
//!   the centre of its footprint; the planners keep its `z` at the floor.
//! - UGV with the UAV standing on its deck: the same column, of the larger of
//!   the two radii (the UAV's arms reach past a small UGV's sides).
//! - UAV carrying the UGV: the UAV's ball plus the UGV hanging below it as a
//!   vertical cylinder of the UGV's radius and `deck_height` tall whose top (the
//!   deck) is [`CARRY_DECK_BELOW_UAV_CENTRE`] × the UAV's radius below the UAV's
//!   centre, i.e. the UAV's ball touches the deck it grips. The reference point
//!   is the UAV's centre; with the UGV's wheels on the ground it is
//!   `deck_height + uav radius` above the floor.

use nalgebra::Vector3;
use parry3d::shape::{Ball, Cylinder, SharedShape};

use super::convert::{pose_along, pose_at, Real};
use crate::scenario::{Bounds, Scenario, Vehicle, VehicleKind};

/// The carried UGV's deck sits this many UAV radii below the UAV's centre.
pub const CARRY_DECK_BELOW_UAV_CENTRE: f64 = 1.0;

/// Which body moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RobotKind {
    Uav,
    Ugv,
    UgvWithRider,
    UavCarryingUgv,
}

impl RobotKind {
    /// A short name for messages and JSON: `uav`, `ugv`, `uav+ugv`.
    pub fn name(self) -> &'static str {
        match self {
            RobotKind::Uav => "uav",
            RobotKind::Ugv => "ugv",
            RobotKind::UgvWithRider => "ugv+rider",
            RobotKind::UavCarryingUgv => "uav+ugv",
        }
    }

    /// Whether the robot moves on the floor only (planning in 2D).
    pub fn is_ground(self) -> bool {
        matches!(self, RobotKind::Ugv | RobotKind::UgvWithRider)
    }
}

/// Why a robot cannot be built from a scenario.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    #[error("the scenario has no {0} vehicle")]
    MissingVehicle(VehicleKind),
    #[error("the world has no {} robot", .0.name())]
    NotInWorld(RobotKind),
}

/// A vertical cylinder or a ball, relative to the reference point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Solid {
    Ball { radius: f64 },
    /// Axis along z, centred on the part's offset.
    Column { radius: f64, half_height: f64 },
}

#[derive(Clone)]
pub(crate) struct Part {
    pub(crate) offset: Vector3<f64>,
    pub(crate) solid: Solid,
    pub(crate) shape: SharedShape,
}

impl Part {
    fn new(offset: Vector3<f64>, solid: Solid) -> Part {
        let shape = match solid {
            Solid::Ball { radius } => SharedShape::new(Ball::new(radius as Real)),
            Solid::Column { radius, half_height } => SharedShape::new(Cylinder::new(half_height as Real, radius as Real)),
        };
        Part { offset, solid, shape }
    }

    /// The part's pose when the reference point is at `p` (parry's cylinders stand on
    /// their local y axis; ours stand on z).
    pub(crate) fn pose(&self, p: Vector3<f64>) -> parry3d::math::Pose {
        match self.solid {
            Solid::Ball { .. } => pose_at(p + self.offset),
            Solid::Column { .. } => pose_along(p + self.offset, Vector3::z()),
        }
    }

    /// Half extents of the part's bounding box.
    fn half_extents(&self) -> Vector3<f64> {
        match self.solid {
            Solid::Ball { radius } => Vector3::repeat(radius),
            Solid::Column { radius, half_height } => Vector3::new(radius, radius, half_height),
        }
    }
}

/// A moving body and the box its reference point must stay in.
#[derive(Clone)]
pub struct Robot {
    kind: RobotKind,
    parts: Vec<Part>,
    /// The body's bounding box relative to the reference point.
    body_lo: Vector3<f64>,
    body_hi: Vector3<f64>,
    /// Where the reference point may be (the bounds shrunk by the body).
    reach_lo: Vector3<f64>,
    reach_hi: Vector3<f64>,
}

impl std::fmt::Debug for Robot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<_> = self.parts.iter().map(|p| (p.offset, p.solid)).collect();
        f.debug_struct("Robot").field("kind", &self.kind).field("body_lo", &self.body_lo).field("body_hi", &self.body_hi).field("parts", &parts).finish()
    }
}

impl Robot {
    /// The robot of `kind` from the scenario's first vehicles of the kinds it needs.
    pub fn of(scenario: &Scenario, kind: RobotKind) -> Result<Robot, RobotError> {
        let uav = || scenario.first_of_kind(VehicleKind::Multicopter).ok_or(RobotError::MissingVehicle(VehicleKind::Multicopter));
        let ugv = || scenario.first_of_kind(VehicleKind::Ugv).ok_or(RobotError::MissingVehicle(VehicleKind::Ugv));
        Ok(match kind {
            RobotKind::Uav => Robot::uav(uav()?.radius, &scenario.bounds),
            RobotKind::Ugv => Robot::ugv(ugv()?.radius, &scenario.bounds),
            RobotKind::UgvWithRider => Robot::column(RobotKind::UgvWithRider, ugv()?.radius.max(uav()?.radius), &scenario.bounds),
            RobotKind::UavCarryingUgv => Robot::carrying(uav()?, ugv()?, &scenario.bounds),
        })
    }

    /// A ball of `radius`.
    pub fn uav(radius: f64, bounds: &Bounds) -> Robot {
        Robot::build(RobotKind::Uav, vec![Part::new(Vector3::zeros(), Solid::Ball { radius })], bounds)
    }

    /// A column of `radius` through the whole height of `bounds`.
    pub fn ugv(radius: f64, bounds: &Bounds) -> Robot {
        Robot::column(RobotKind::Ugv, radius, bounds)
    }

    fn column(kind: RobotKind, radius: f64, bounds: &Bounds) -> Robot {
        let half_height = (bounds.max.z - bounds.min.z) / 2.0 + 1.0;
        let offset = Vector3::new(0.0, 0.0, (bounds.max.z - bounds.min.z) / 2.0);
        let mut robot = Robot::build(kind, vec![Part::new(offset, Solid::Column { radius, half_height })], bounds);
        robot.reach_lo.z = bounds.min.z;
        robot.reach_hi.z = bounds.min.z;
        robot
    }

    /// The UAV with the UGV hanging below it.
    pub fn carrying(uav: &Vehicle, ugv: &Vehicle, bounds: &Bounds) -> Robot {
        let deck_below = CARRY_DECK_BELOW_UAV_CENTRE * uav.radius;
        let half_height = ugv.deck_height_m / 2.0;
        let parts = vec![
            Part::new(Vector3::zeros(), Solid::Ball { radius: uav.radius }),
            Part::new(Vector3::new(0.0, 0.0, -deck_below - half_height), Solid::Column { radius: ugv.radius, half_height }),
        ];
        Robot::build(RobotKind::UavCarryingUgv, parts, bounds)
    }

    fn build(kind: RobotKind, parts: Vec<Part>, bounds: &Bounds) -> Robot {
        let mut body_lo = Vector3::repeat(f64::INFINITY);
        let mut body_hi = Vector3::repeat(f64::NEG_INFINITY);
        for p in &parts {
            body_lo = body_lo.inf(&(p.offset - p.half_extents()));
            body_hi = body_hi.sup(&(p.offset + p.half_extents()));
        }
        let (reach_lo, reach_hi) = (bounds.min - body_lo, bounds.max - body_hi);
        Robot { kind, parts, body_lo, body_hi, reach_lo, reach_hi }
    }

    pub fn kind(&self) -> RobotKind {
        self.kind
    }

    pub(crate) fn parts(&self) -> &[Part] {
        &self.parts
    }

    /// The body's bounding box relative to the reference point.
    pub fn body_box(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.body_lo, self.body_hi)
    }

    /// The box the reference point must stay in (a flat one for the UGV).
    pub fn reach(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.reach_lo, self.reach_hi)
    }

    /// Whether the reference point is within reach (1 nm tolerance).
    pub fn in_reach(&self, p: Vector3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.reach_lo[i] - 1e-9 && p[i] <= self.reach_hi[i] + 1e-9)
    }

    /// `p` as this robot holds it: a UGV's point goes down to the floor.
    pub fn canonical(&self, mut p: Vector3<f64>) -> Vector3<f64> {
        if self.kind.is_ground() {
            p.z = self.reach_lo.z;
        }
        p
    }

    /// The horizontal radius of the body (largest of its parts).
    pub fn horizontal_radius(&self) -> f64 {
        self.body_hi.x.max(self.body_hi.y)
    }
}
