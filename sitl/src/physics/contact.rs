//! Contact between vehicles: two bodies that overlap crash, as they would in a
//! yard. A copter's body is its ball; a UGV's is an upright cylinder of its
//! radius from its wheels to its deck. The couplings the mission means are not
//! contacts: a copter standing on a deck, and a copter with the UGV it holds.

use nalgebra::Vector3;

use super::{Body, GripTarget, Gripper, VehicleSim};

/// Overlap that counts as a touch; less is numerical (a copter settling on a deck).
const TOUCH_M: f64 = 0.01;

/// A body in the yard's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Shape {
    Ball { centre: Vector3<f64>, radius: f64 },
    /// Upright, from `base` up `height`.
    Column { base: Vector3<f64>, radius: f64, height: f64 },
}

fn shape(v: &VehicleSim) -> Shape {
    match &v.body {
        Body::Copter(c) => Shape::Ball { centre: c.pos_m + Vector3::z() * v.spec.radius, radius: v.spec.radius },
        Body::Ugv(u) => Shape::Column { base: u.pos_m, radius: v.spec.radius, height: v.spec.deck_height_m },
    }
}

/// How far two shapes overlap (negative: the gap between them).
fn overlap(a: Shape, b: Shape) -> f64 {
    match (a, b) {
        (Shape::Ball { centre: p, radius: r }, Shape::Ball { centre: q, radius: s }) => r + s - (p - q).norm(),
        (Shape::Ball { centre, radius }, Shape::Column { base, radius: cr, height })
        | (Shape::Column { base, radius: cr, height }, Shape::Ball { centre, radius }) => {
            // The nearest point of the column to the ball's centre.
            let across = ((centre.xy() - base.xy()).norm() - cr).max(0.0);
            let up = (base.z - centre.z).max(centre.z - (base.z + height)).max(0.0);
            radius - across.hypot(up)
        }
        (Shape::Column { base: p, radius: r, height: h }, Shape::Column { base: q, radius: s, height: k }) => {
            let across = r + s - (p.xy() - q.xy()).norm();
            let up = (p.z + h).min(q.z + k) - p.z.max(q.z);
            across.min(up)
        }
    }
}

/// Whether copter `a` is coupled to UGV `b` (standing on its deck, gripping or holding it).
fn coupled(a: &VehicleSim, b: usize) -> bool {
    let target = match a.gripper {
        Gripper::Holding(t) | Gripper::Closing { target: t, .. } | Gripper::Opening { target: t, .. } => Some(t),
        Gripper::Open => None,
    };
    a.on_deck.is_some_and(|d| d.ugv == b) || target == Some(GripTarget::Ugv(b))
}

/// Every pair of vehicles `(i, j)`, `i < j`, whose bodies touch and that the
/// mission does not couple. Two wrecks are left alone.
pub fn touching_pairs(vehicles: &[VehicleSim]) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    for i in 0..vehicles.len() {
        for j in i + 1..vehicles.len() {
            let (a, b) = (&vehicles[i], &vehicles[j]);
            if (a.crashed.is_some() && b.crashed.is_some()) || coupled(a, j) || coupled(b, i) {
                continue;
            }
            if overlap(shape(a), shape(b)) > TOUCH_M {
                pairs.push((i, j));
            }
        }
    }
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ball(x: f64, y: f64, z: f64, r: f64) -> Shape {
        Shape::Ball { centre: Vector3::new(x, y, z), radius: r }
    }
    fn column(x: f64, y: f64, z: f64) -> Shape {
        Shape::Column { base: Vector3::new(x, y, z), radius: 0.4, height: 0.35 }
    }

    #[test]
    fn overlaps_are_measured_between_the_nearest_points() {
        assert!((overlap(ball(0.0, 0.0, 1.0, 0.5), ball(0.8, 0.0, 1.0, 0.5)) - 0.2).abs() < 1e-12);
        assert!((overlap(ball(0.0, 0.0, 1.0, 0.5), ball(2.0, 0.0, 1.0, 0.5)) + 1.0).abs() < 1e-12);
        // A ball resting on the deck (its lowest point at 0.35 m) just touches, beside it at deck height it overlaps.
        assert!(overlap(ball(0.0, 0.0, 0.85, 0.5), column(0.0, 0.0, 0.0)).abs() < 1e-12);
        assert!((overlap(ball(0.7, 0.0, 0.2, 0.5), column(0.0, 0.0, 0.0)) - 0.2).abs() < 1e-12);
        assert!((overlap(column(0.0, 0.0, 0.0), ball(0.7, 0.0, 0.2, 0.5)) - 0.2).abs() < 1e-12);
        // Past the deck's rim and above it: the rim is the nearest point.
        let rim = overlap(ball(0.7, 0.0, 0.75, 0.5), column(0.0, 0.0, 0.0));
        assert!((rim - (0.5 - 0.3f64.hypot(0.4))).abs() < 1e-12);
        // Two UGVs side by side overlap; one carried over the other clears it.
        assert!((overlap(column(0.0, 0.0, 0.0), column(0.7, 0.0, 0.0)) - 0.1).abs() < 1e-12);
        assert!(overlap(column(0.0, 0.0, 0.0), column(0.0, 0.0, 1.0)) < 0.0);
    }
}
