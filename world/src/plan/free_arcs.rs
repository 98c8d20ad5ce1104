//! Merged footprints. Where footprints grown by the robot's radius touch or
//! overlap (boxes side by side, a row of containers, a pipe on a tank), their
//! union is one obstacle, and the boundary of that union is all a shortest path
//! can wrap around: a circle of the tangent graph counts only where no other
//! grown footprint covers it. For every circle this module finds the directions
//! (from its centre) in which its points are provably inside the union of the
//! others (or outside the robot's box), so the planner never proposes a tangent
//! that arrives or leaves there, e.g. one that passes between two touching
//! boxes; a circle covered everywhere (a corner buried inside a cluster) drops
//! out of the graph.
//!
//! "Provably": the signed clearance G(θ) of the circle's point at angle θ (the
//! least distance to another footprint minus the radius, or to the box's
//! edges) changes no faster than the circle's radius R per radian (a distance is 1-Lipschitz and the point moves at speed
//! R). So if G(m) + R·w < -2·EPS at the middle m of an interval of half-width w,
//! every point of the interval fails the planner's own point test (which rejects
//! G < -EPS): the interval is blocked. Intervals are halved until proven blocked,
//! proven clear (G(m) - R·w ≥ 0) or narrower than [`MIN_WIDTH_RAD`] (then kept,
//! as if clear). The planner still checks every edge exactly; the blocked
//! directions only drop candidates that check would reject, so the optimum is
//! the one of the whole graph.

use std::f64::consts::{PI, TAU};

use super::footprint::{Circle, Footprint, EPS, P2};

/// Intervals narrower than this are not halved further.
const MIN_WIDTH_RAD: f64 = 1e-2;
/// A corner's cone is searched this much wider on either side, so a tangent along
/// one of its edges, whose normal is the cone's edge up to rounding, is covered.
const EDGE_SLACK_RAD: f64 = 1e-6;

/// How deep `p` is inside footprint `f` (the distance to its boundary; 0 or less outside).
fn inside_depth(f: &Footprint, p: P2) -> f64 {
    match f {
        Footprint::Disc { centre, radius } => radius - (p - centre).norm(),
        Footprint::Polygon(v) if v.len() >= 3 => {
            let n = v.len();
            (0..n)
                .map(|i| {
                    let e = v[(i + 1) % n] - v[i];
                    let q = p - v[i];
                    (e.x * q.y - e.y * q.x) / e.norm()
                })
                .fold(f64::INFINITY, f64::min)
        }
        Footprint::Polygon(_) => 0.0,
    }
}

/// The angles (radians, increasing, merged) in which the circle's points are
/// provably blocked, given the other footprints `near` it and the robot's box
/// `lo..hi`, searched over the directions where the circle bounds its own grown
/// footprint (its cone, a hair wider; or the whole circle). True with them when
/// they cover all of it: the circle is buried.
pub(crate) fn blocked_angles(c: &Circle, near: &[&Footprint], radius: f64, lo: P2, hi: P2) -> (Vec<(f64, f64)>, bool) {
    let (from, width) = if c.full {
        (0.0, TAU)
    } else {
        let a = c.cone_from.y.atan2(c.cone_from.x);
        let w = (c.cone_to.y.atan2(c.cone_to.x) - a).rem_euclid(TAU);
        (a - EDGE_SLACK_RAD, w + 2.0 * EDGE_SLACK_RAD)
    };
    // A centre deeper than R - radius inside another footprint: every point of the
    // circle is nearer to it than the radius.
    if near.iter().any(|f| inside_depth(f, c.centre) > c.radius - radius + 2.0 * EPS) {
        return (vec![(from, from + width)], true);
    }
    // G(θ), the signed clearance; evaluation stops early once it is below `enough`.
    let depth = |t: f64, enough: f64| {
        let p = c.centre + P2::new(t.cos(), t.sin()) * c.radius;
        let mut g = (p.x - lo.x).min(hi.x - p.x).min(p.y - lo.y).min(hi.y - p.y);
        for f in near {
            if g < enough {
                break;
            }
            g = g.min(f.point_distance(p) - radius);
        }
        g
    };
    let mut out: Vec<(f64, f64)> = Vec::new();
    // Depth-first, left to right, so the spans come out sorted.
    let mut stack = vec![(from, from + width)];
    while let Some((a, b)) = stack.pop() {
        let (m, w) = ((a + b) / 2.0, (b - a) / 2.0);
        let slack = c.radius * w;
        let g = depth(m, -slack - 2.0 * EPS);
        if g + slack < -2.0 * EPS {
            match out.last_mut() {
                Some(last) if last.1 >= a => last.1 = b,
                _ => out.push((a, b)),
            }
        } else if g - slack < 0.0 && 2.0 * w > MIN_WIDTH_RAD {
            stack.push((m, b));
            stack.push((a, m));
        }
    }
    let buried = out.len() == 1 && out[0].0 <= from && out[0].1 >= from + width;
    (out, buried)
}

/// The blocked angles as direction pairs (counter-clockwise from `.0` to `.1`,
/// each less than half a turn), for cheap tests on unit vectors.
pub(crate) fn as_directions(spans: &[(f64, f64)], out: &mut Vec<(P2, P2)>) {
    for &(a, b) in spans {
        let pieces = ((b - a) / (0.9 * PI)).ceil().max(1.0) as usize;
        let step = (b - a) / pieces as f64;
        for k in 0..pieces {
            let (s, e) = (a + step * k as f64, a + step * (k + 1) as f64);
            out.push((P2::new(s.cos(), s.sin()), P2::new(e.cos(), e.sin())));
        }
    }
}

/// Whether unit direction `n` is strictly inside one of the blocked pairs.
#[inline]
pub(crate) fn is_blocked(spans: &[(P2, P2)], n: P2) -> bool {
    let cross = |a: P2, b: P2| a.x * b.y - a.y * b.x;
    spans.iter().any(|&(s, e)| cross(s, n) > 0.0 && cross(n, e) > 0.0)
}
