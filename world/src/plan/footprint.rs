//! Obstacles seen from above: the 2D footprints a ground robot cannot cross,
//! with exact distances (f64) for the planar visibility planner.

use nalgebra::{Vector2, Vector3};

use crate::scenario::Shape;

pub(crate) type P2 = Vector2<f64>;

/// A convex footprint.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Footprint {
    /// Counter-clockwise vertices.
    Polygon(Vec<P2>),
    Disc { centre: P2, radius: f64 },
}

fn xy(v: Vector3<f64>) -> P2 {
    P2::new(v.x, v.y)
}

fn cross(a: P2, b: P2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Convex hull, counter-clockwise (Andrew's monotone chain).
fn hull(mut pts: Vec<P2>) -> Vec<P2> {
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup_by(|a, b| (*a - *b).norm() < 1e-12);
    if pts.len() < 3 {
        return pts;
    }
    let mut lower: Vec<P2> = Vec::new();
    for &p in &pts {
        while lower.len() >= 2 && cross(lower[lower.len() - 1] - lower[lower.len() - 2], p - lower[lower.len() - 2]) <= 0.0 {
            lower.pop();
        }
        lower.push(p);
    }
    let mut upper: Vec<P2> = Vec::new();
    for &p in pts.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 1] - upper[upper.len() - 2], p - upper[upper.len() - 2]) <= 0.0 {
            upper.pop();
        }
        upper.push(p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

impl Footprint {
    /// The footprint of a solid (a tilted cylinder's is over-approximated by a
    /// hull of points just outside its end rims).
    pub(crate) fn of(shape: &Shape) -> Footprint {
        match *shape {
            Shape::Box { min, max } => Footprint::Polygon(vec![
                P2::new(min.x, min.y),
                P2::new(max.x, min.y),
                P2::new(max.x, max.y),
                P2::new(min.x, max.y),
            ]),
            Shape::Cylinder { from, to, radius } => {
                let d = to - from;
                let dxy = xy(d);
                if dxy.norm() < 1e-9 {
                    return Footprint::Disc { centre: xy(from), radius };
                }
                if d.z.abs() < 1e-9 {
                    let n = P2::new(-dxy.y, dxy.x).normalize() * radius;
                    let (a, b) = (xy(from), xy(to));
                    return Footprint::Polygon(hull(vec![a - n, b - n, b + n, a + n]));
                }
                let axis = d.normalize();
                let helper = if axis.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
                let u = axis.cross(&helper).normalize();
                let v = axis.cross(&u);
                let n = 32;
                let r_out = radius / (std::f64::consts::PI / n as f64).cos();
                let mut pts = Vec::with_capacity(2 * n);
                for k in 0..n {
                    let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                    let rim = (u * a.cos() + v * a.sin()) * r_out;
                    pts.push(xy(from + rim));
                    pts.push(xy(to + rim));
                }
                Footprint::Polygon(hull(pts))
            }
        }
    }

    /// Euclidean distance from `p` (0 inside).
    pub(crate) fn point_distance(&self, p: P2) -> f64 {
        match self {
            Footprint::Disc { centre, radius } => ((p - centre).norm() - radius).max(0.0),
            // An axis-aligned box (as `Footprint::of` writes one): the distance to its extent.
            Footprint::Polygon(v) if v.len() == 4 && v[0].y == v[1].y && v[1].x == v[2].x && v[2].y == v[3].y && v[3].x == v[0].x && v[0].x <= v[1].x && v[0].y <= v[3].y => {
                (v[0] - p).sup(&(p - v[2])).sup(&P2::zeros()).norm()
            }
            Footprint::Polygon(v) => {
                let n = v.len();
                let inside = (0..n).all(|i| cross(v[(i + 1) % n] - v[i], p - v[i]) >= 0.0);
                if inside {
                    return 0.0;
                }
                (0..n).map(|i| point_segment_distance(p, v[i], v[(i + 1) % n])).fold(f64::INFINITY, f64::min)
            }
        }
    }

    /// Euclidean distance from the segment `a`–`b` (0 when they meet).
    pub(crate) fn segment_distance(&self, a: P2, b: P2) -> f64 {
        match self {
            Footprint::Disc { centre, radius } => (point_segment_distance(*centre, a, b) - radius).max(0.0),
            Footprint::Polygon(v) => {
                let n = v.len();
                let mut best = self.point_distance(a).min(self.point_distance(b));
                for i in 0..n {
                    let (c, d) = (v[i], v[(i + 1) % n]);
                    if segments_cross(a, b, c, d) {
                        return 0.0;
                    }
                    best = best.min(point_segment_distance(c, a, b));
                }
                best
            }
        }
    }
}

pub(crate) fn point_segment_distance(p: P2, a: P2, b: P2) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 < 1e-24 { 0.0 } else { ((p - a).dot(&ab) / len2).clamp(0.0, 1.0) };
    (a + ab * t - p).norm()
}

fn segments_cross(a: P2, b: P2, c: P2, d: P2) -> bool {
    let d1 = cross(b - a, c - a);
    let d2 = cross(b - a, d - a);
    let d3 = cross(d - c, a - c);
    let d4 = cross(d - c, b - c);
    (d1 * d2 < 0.0) && (d3 * d4 < 0.0)
}

/// Largest angle one output piece of an arc spans.
pub const ARC_PIECE_RAD: f64 = std::f64::consts::PI / 32.0;

/// An arc's output pieces (interior vertices only), circumscribed about the circle.
pub(crate) fn arc_vertices(centre: P2, radius: f64, from: f64, sweep: f64) -> Vec<P2> {
    arc_vertex_iter(centre, radius, from, sweep).collect()
}

/// [`arc_vertices`] without the allocation.
pub(crate) fn arc_vertex_iter(centre: P2, radius: f64, from: f64, sweep: f64) -> impl Iterator<Item = P2> {
    let pieces = (sweep.abs() / ARC_PIECE_RAD).ceil().max(1.0) as usize;
    let step = sweep / pieces as f64;
    let r_out = radius / (step / 2.0).cos();
    (0..pieces).map(move |k| {
        let a = from + step * (k as f64 + 0.5);
        centre + P2::new(a.cos(), a.sin()) * r_out
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_and_pipeline_footprints() {
        let b = Footprint::of(&Shape::Box { min: Vector3::new(0.0, 0.0, 0.0), max: Vector3::new(2.0, 1.0, 3.0) });
        assert!((b.point_distance(P2::new(3.0, 0.5)) - 1.0).abs() < 1e-12);
        assert_eq!(b.point_distance(P2::new(1.0, 0.5)), 0.0);
        assert!((b.segment_distance(P2::new(-1.0, 2.0), P2::new(3.0, 2.0)) - 1.0).abs() < 1e-12);
        assert_eq!(b.segment_distance(P2::new(-1.0, 0.5), P2::new(3.0, 0.5)), 0.0);
        let pipe = Footprint::of(&Shape::Cylinder { from: Vector3::new(15.0, 0.0, 0.5), to: Vector3::new(15.0, 75.0, 0.5), radius: 0.3 });
        assert!((pipe.point_distance(P2::new(14.0, 10.0)) - 0.7).abs() < 1e-12);
        let post = Footprint::of(&Shape::Cylinder { from: Vector3::new(1.0, 1.0, 0.0), to: Vector3::new(1.0, 1.0, 2.0), radius: 0.5 });
        assert!((post.point_distance(P2::new(3.0, 1.0)) - 1.5).abs() < 1e-12);
    }
}

/// Slack of the distance tests (as in the eager planner).
pub(crate) const EPS: f64 = 1e-9;

/// A circle of the tangent graph: a footprint's corner grown by the radius, or a disc grown by it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Circle {
    pub centre: P2,
    pub radius: f64,
    pub owner: u32,
    /// Directions (unit, from the centre) where the circle is the grown footprint's
    /// boundary: counter-clockwise from `cone_from` to `cone_to` (less than a half
    /// turn), or every direction when `full`.
    pub cone_from: P2,
    pub cone_to: P2,
    pub full: bool,
    /// The cone's angle (a full turn when `full`).
    pub width: f64,
    /// Directions where the circle is inside other grown footprints (see
    /// `free_arcs`): `FloorIndex::blocked[blocked.0..blocked.1]`.
    pub blocked: (u32, u32),
    /// Blocked in every direction: no shortest path touches it.
    pub buried: bool,
    /// No other footprint comes near it and it is well inside the robot's box: every
    /// arc along it (as output pieces, within `floor_index::ARC_REACH` radii of its centre) is clear.
    pub lonely: bool,
}

impl Circle {
    /// A circle that is a boundary in every direction (a disc, the start, the goal).
    pub(crate) fn round(centre: P2, radius: f64, owner: u32) -> Circle {
        Circle { centre, radius, owner, cone_from: P2::x(), cone_to: P2::x(), full: true, width: std::f64::consts::TAU, blocked: (0, 0), buried: false, lonely: false }
    }

    /// Whether the unit direction `n` lies in the circle's cone (`tol` ≈ radians of slack).
    pub(crate) fn in_cone(&self, n: P2, tol: f64) -> bool {
        let cross = |a: P2, b: P2| a.x * b.y - a.y * b.x;
        self.full || (cross(self.cone_from, n) >= -tol && cross(n, self.cone_to) >= -tol && n.dot(&(self.cone_from + self.cone_to)) > 0.0)
    }
}
