//! The one boundary between the crate's nalgebra `Vector3<f64>` and parry's
//! glam types (`f32`). Nothing outside `collision` sees a parry type.

use nalgebra::Vector3;
use parry3d::bounding_volume::Aabb;
use parry3d::math::{Pose, Rotation, Vector};

/// A point or vector in parry's precision.
pub(crate) fn to_parry(v: Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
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
