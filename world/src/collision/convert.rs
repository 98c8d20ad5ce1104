//! The one boundary between the crate's nalgebra `Vector3<f64>` and parry's
//! glam types. Nothing outside `collision` sees a parry type. parry is built in
//! double precision (the `parry3d-f64` package under the name `parry3d`): in
//! single precision its distances between a hanging cylinder and a lying one
//! came out millimetres apart from one query to the next, so swept checks
//! accepted millimetre overlaps and path shortening stalled on them.

use nalgebra::Vector3;
use parry3d::bounding_volume::Aabb;
use parry3d::math::{Pose, Rotation, Vector};
/// parry's scalar: `f64` (see the module note).
pub(crate) use parry3d::math::Real;

/// A point or vector in parry's precision.
pub(crate) fn to_parry(v: Vector3<f64>) -> Vector {
    Vector::new(v.x as Real, v.y as Real, v.z as Real)
}

/// A parry vector back in the crate's type.
pub(crate) fn from_parry(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// A pure translation to `p`.
pub(crate) fn pose_at(p: Vector3<f64>) -> Pose {
    Pose::from_translation(to_parry(p))
}

/// A pose at `p` whose local +y axis (parry's cylinder axis) points along `axis`.
pub(crate) fn pose_along(p: Vector3<f64>, axis: Vector3<f64>) -> Pose {
    let rotation = Rotation::from_rotation_arc(Vector::Y, to_parry(axis.normalize()));
    Pose::from_parts(to_parry(p), rotation)
}

/// An axis-aligned box in parry's precision.
pub(crate) fn aabb(min: Vector3<f64>, max: Vector3<f64>) -> Aabb {
    Aabb::new(to_parry(min), to_parry(max))
}
