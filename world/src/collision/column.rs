//! Closed-form signed distances between a vertical column (the carried UGV) and
//! the obstacle solids where one exists: axis-aligned boxes, vertical cylinders,
//! and horizontal cylinders away from their caps. They are exact, and about a
//! hundred times cheaper than parry's GJK/EPA on two cylinders, which the
//! carried UGV's swept checks would otherwise spend nearly all their time in.
//!
//! Each is the signed distance from the column's centre to the *configuration
//! obstacle* (the solid grown by the column, a Minkowski sum): for a box or an
//! upright cylinder that is a product of a rounded 2D set (in x, y) and an
//! interval (in z); for a lying cylinder it is bracketed by prisms over a
//! rounded rectangle in the plane across its axis, which decide it exactly while
//! the centre is within the cylinder's length.

use nalgebra::{Vector2, Vector3};

/// An obstacle solid in the form the closed forms need (already shrunk by the
/// contact tolerance, as the parry solid is).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum ClosedForm {
    Box { centre: Vector3<f64>, half: Vector3<f64> },
    Upright { centre: Vector2<f64>, radius: f64, z_lo: f64, z_hi: f64 },
    /// Axis from `start` along the horizontal unit vector `dir` for `length`.
    Lying { start: Vector3<f64>, dir: Vector2<f64>, length: f64, radius: f64 },
    /// A tilted cylinder: no closed form here.
    Other,
}

impl ClosedForm {
    /// A cylinder of `radius` around the segment `from`–`to`.
    pub(crate) fn cylinder(from: Vector3<f64>, to: Vector3<f64>, radius: f64) -> ClosedForm {
        let d = to - from;
        let horizontal = Vector2::new(d.x, d.y).norm();
        if horizontal <= 1e-12 * d.norm() {
            let (z_lo, z_hi) = (from.z.min(to.z), from.z.max(to.z));
            ClosedForm::Upright { centre: Vector2::new(from.x, from.y), radius, z_lo, z_hi }
        } else if d.z.abs() <= 1e-12 * d.norm() {
            ClosedForm::Lying { start: from, dir: Vector2::new(d.x, d.y) / horizontal, length: horizontal, radius }
        } else {
            ClosedForm::Other
        }
    }

    /// Signed distance (minus the penetration depth on overlap) between this
    /// solid and an upright column of `radius` and `half_height` centred at `c`;
    /// `None` where there is no closed form (then ask GJK).
    pub(crate) fn column_signed_distance(&self, c: Vector3<f64>, radius: f64, half_height: f64) -> Option<f64> {
        match *self {
            ClosedForm::Box { centre, half } => {
                let across = rect_signed_distance(Vector2::new(c.x - centre.x, c.y - centre.y), Vector2::new(half.x, half.y)) - radius;
                let vertical = (c.z - centre.z).abs() - (half.z + half_height);
                Some(product(across, vertical))
            }
            ClosedForm::Upright { centre, radius: r, z_lo, z_hi } => {
                let across = (Vector2::new(c.x, c.y) - centre).norm() - (r + radius);
                let vertical = (c.z - (z_lo + z_hi) / 2.0).abs() - ((z_hi - z_lo) / 2.0 + half_height);
                Some(product(across, vertical))
            }
            ClosedForm::Lying { start, dir, length, radius: r } => {
                let w = Vector2::new(c.x - start.x, c.y - start.y);
                let along = w.dot(&dir);
                if !(0.0..=length).contains(&along) {
                    return None;
                }
                // Across the axis the column is a rectangle (its width by its
                // height) and the cylinder a disc: their gap is the 3D one.
                let sideways = w.perp(&dir);
                let across = rect_signed_distance(Vector2::new(sideways, c.z - start.z), Vector2::new(radius, half_height)) - r;
                // Overlapping, the way out through the nearer cap might be shorter.
                (across >= 0.0 || along.min(length - along) >= -across).then_some(across)
            }
            ClosedForm::Other => None,
        }
    }
}

/// Signed distance from `p` to the centred rectangle of half extents `half`.
fn rect_signed_distance(p: Vector2<f64>, half: Vector2<f64>) -> f64 {
    let q = p.abs() - half;
    let outside = Vector2::new(q.x.max(0.0), q.y.max(0.0)).norm();
    outside + q.x.max(q.y).min(0.0)
}

/// Signed distance to a product of two convex sets in orthogonal subspaces,
/// from the signed distances to each.
fn product(a: f64, b: f64) -> f64 {
    if a > 0.0 && b > 0.0 {
        a.hypot(b)
    } else {
        a.max(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_column_beside_above_and_inside_a_box() {
        let b = ClosedForm::Box { centre: Vector3::new(0.0, 0.0, 1.0), half: Vector3::new(1.0, 2.0, 1.0) };
        let d = |x, y, z| b.column_signed_distance(Vector3::new(x, y, z), 0.5, 0.25).unwrap();
        assert!((d(2.0, 0.0, 1.0) - 0.5).abs() < 1e-12);
        assert!((d(0.0, 0.0, 2.75) - 0.5).abs() < 1e-12);
        // Off the corner, diagonally in x and z.
        assert!((d(1.8, 0.0, 2.55) - 0.3f64.hypot(0.3)).abs() < 1e-12);
        // Off the corner in the plan, level with the box.
        assert!((d(1.8, 2.4, 1.0) - (0.8f64.hypot(0.4) - 0.5)).abs() < 1e-12);
        // Inside: the shallower way out.
        assert!((d(0.0, 0.0, 1.0) + 1.25).abs() < 1e-12);
        assert!((d(1.2, 0.0, 1.0) + 0.3).abs() < 1e-12);
    }

    #[test]
    fn a_column_against_an_upright_cylinder() {
        let s = ClosedForm::cylinder(Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.0, 0.0, 2.0), 1.0);
        assert!(matches!(s, ClosedForm::Upright { .. }));
        let d = |x, y, z| s.column_signed_distance(Vector3::new(x, y, z), 0.5, 0.25).unwrap();
        assert!((d(3.0, 4.0, 1.0) - 3.5).abs() < 1e-12);
        assert!((d(0.0, 0.0, 3.0) - 0.75).abs() < 1e-12);
        assert!((d(0.0, 0.0, 1.0) + 1.25).abs() < 1e-12);
    }

    #[test]
    fn a_column_over_a_lying_cylinder_and_near_its_caps() {
        // The pipeline: along y, radius 0.3, axis at z 0.5.
        let s = ClosedForm::cylinder(Vector3::new(15.0, 0.0, 0.5), Vector3::new(15.0, 75.0, 0.5), 0.3);
        assert!(matches!(s, ClosedForm::Lying { .. }));
        let d = |x, y, z| s.column_signed_distance(Vector3::new(x, y, z), 0.4, 0.175);
        // Straight above: bottom at z - 0.175 over the top at 0.8.
        assert!((d(15.0, 3.0, 1.2).unwrap() - 0.225).abs() < 1e-12);
        // Beside it, level with the axis.
        assert!((d(14.0, 3.0, 0.5).unwrap() - 0.3).abs() < 1e-12);
        // Bottom corner over the round top: from (x - 0.4, z - 0.175) to the circle.
        let (x, z) = (15.6f64, 1.0f64);
        let expected = (x - 0.4 - 15.0).hypot(z - 0.175 - 0.5) - 0.3;
        assert!((d(x, 3.0, z).unwrap() - expected).abs() < 1e-12);
        // Beyond a cap there is no closed form; deep inside near a cap neither.
        assert_eq!(d(15.0, -0.5, 1.2), None);
        assert_eq!(d(15.0, 0.1, 0.5), None);
        assert!((d(15.0, 3.0, 0.5).unwrap() + 0.475).abs() < 1e-12);
    }

    #[test]
    fn tilted_cylinders_have_no_closed_form() {
        let s = ClosedForm::cylinder(Vector3::zeros(), Vector3::new(1.0, 0.0, 1.0), 0.2);
        assert_eq!(s, ClosedForm::Other);
        assert_eq!(s.column_signed_distance(Vector3::new(3.0, 0.0, 0.0), 0.4, 0.2), None);
    }
}
