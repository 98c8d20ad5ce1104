//! Path following as pure geometry: where on the path the vehicle is, and the
//! carrot (target point) a little ahead of it.

use nalgebra::Vector3;

/// How close to a corner the carrot may start round it.
const CORNER_M: f64 = 0.25;

/// A polyline path with its arc length, in ENU metres.
#[derive(Debug, Clone)]
pub struct PathTracker {
    points: Vec<Vector3<f64>>,
    /// Arc length at each point.
    at_m: Vec<f64>,
    /// Only x and y count (ground vehicles).
    planar: bool,
    /// The segment the vehicle was last on (progress never goes back).
    segment: usize,
    progress_m: f64,
}

impl PathTracker {
    /// `points` must hold at least one point.
    pub fn new(points: Vec<Vector3<f64>>, planar: bool) -> Option<PathTracker> {
        if points.is_empty() {
            return None;
        }
        let mut at_m = vec![0.0];
        for w in points.windows(2) {
            let d = flat(w[1] - w[0], planar).norm();
            at_m.push(at_m.last().copied().unwrap_or(0.0) + d);
        }
        Some(PathTracker { points, at_m, planar, segment: 0, progress_m: 0.0 })
    }

    pub fn length_m(&self) -> f64 {
        *self.at_m.last().expect("at least one point")
    }

    pub fn end(&self) -> Vector3<f64> {
        *self.points.last().expect("at least one point")
    }

    pub fn progress_m(&self) -> f64 {
        self.progress_m
    }

    /// Progress in percent (100 for a one-point path).
    pub fn percent(&self) -> f64 {
        if self.length_m() <= 1e-9 { 100.0 } else { (100.0 * self.progress_m / self.length_m()).clamp(0.0, 100.0) }
    }

    /// Updates progress from the vehicle position: the closest point on the
    /// current or the next two segments (so a path that loops back on itself is
    /// not skipped ahead).
    pub fn update(&mut self, position_m: Vector3<f64>) -> f64 {
        let segments = self.points.len().saturating_sub(1);
        if segments == 0 {
            self.progress_m = 0.0;
            return 0.0;
        }
        let mut best = (f64::INFINITY, self.segment, self.progress_m);
        for s in self.segment..(self.segment + 3).min(segments) {
            let a = self.points[s];
            let b = self.points[s + 1];
            let ab = flat(b - a, self.planar);
            let len2 = ab.norm_squared();
            let t = if len2 < 1e-12 { 0.0 } else { (flat(position_m - a, self.planar).dot(&ab) / len2).clamp(0.0, 1.0) };
            let closest = a + (b - a) * t;
            let d = flat(position_m - closest, self.planar).norm();
            if d < best.0 {
                best = (d, s, self.at_m[s] + t * len2.sqrt());
            }
        }
        if best.2 >= self.progress_m {
            self.segment = best.1;
            self.progress_m = best.2;
        }
        self.progress_m
    }

    /// The point `ahead_m` further along the path than the current progress, but
    /// never past the end of the current segment until the vehicle is within
    /// `CORNER_M` of it: a carrot that rounds a corner early would cut it, and
    /// planned paths hug obstacles at their corners.
    pub fn carrot(&self, ahead_m: f64) -> Vector3<f64> {
        let last = self.points.len() - 1;
        let seg_end = self.at_m[(self.segment + 1).min(last)];
        let limit = if self.progress_m >= seg_end - CORNER_M { self.at_m[(self.segment + 2).min(last)] } else { seg_end };
        self.point_at((self.progress_m + ahead_m).min(limit))
    }

    /// The point at arc length `s_m` (clamped to the path).
    pub fn point_at(&self, s_m: f64) -> Vector3<f64> {
        let s = s_m.clamp(0.0, self.length_m());
        for i in 0..self.points.len().saturating_sub(1) {
            if s <= self.at_m[i + 1] {
                let seg = self.at_m[i + 1] - self.at_m[i];
                let t = if seg < 1e-12 { 1.0 } else { (s - self.at_m[i]) / seg };
                return self.points[i] + (self.points[i + 1] - self.points[i]) * t;
            }
        }
        self.end()
    }

    /// Distance from `position_m` to the end point (planar for ground vehicles).
    pub fn distance_to_end(&self, position_m: Vector3<f64>) -> f64 {
        flat(self.end() - position_m, self.planar).norm()
    }
}

fn flat(v: Vector3<f64>, planar: bool) -> Vector3<f64> {
    if planar { Vector3::new(v.x, v.y, 0.0) } else { v }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn progress_and_carrot_along_an_l_shaped_path() {
        let mut p = PathTracker::new(vec![v(0.0, 0.0, 2.0), v(10.0, 0.0, 2.0), v(10.0, 10.0, 2.0)], false).unwrap();
        assert_eq!(p.length_m(), 20.0);
        assert!((p.update(v(4.0, 0.5, 2.0)) - 4.0).abs() < 1e-9);
        assert!((p.carrot(2.0) - v(6.0, 0.0, 2.0)).norm() < 1e-9);
        // Near the corner the carrot waits at it, then rounds it.
        p.update(v(9.0, 0.2, 2.0));
        assert!((p.carrot(2.0) - v(10.0, 0.0, 2.0)).norm() < 1e-9, "does not cut the corner");
        p.update(v(9.9, 0.0, 2.0));
        assert!((p.carrot(2.0) - v(10.0, 1.9, 2.0)).norm() < 1e-9);
        p.update(v(10.2, 3.0, 2.0));
        assert!((p.progress_m() - 13.0).abs() < 1e-9);
        assert!((p.carrot(100.0) - v(10.0, 10.0, 2.0)).norm() < 1e-9, "carrot stops at the end");
        // Progress never goes back when the vehicle drifts.
        p.update(v(5.0, 0.0, 2.0));
        assert!((p.progress_m() - 13.0).abs() < 1e-9);
        assert!((p.percent() - 65.0).abs() < 1e-9);
    }

    #[test]
    fn planar_paths_ignore_height() {
        let mut p = PathTracker::new(vec![v(0.0, 0.0, 0.0), v(0.0, 5.0, 3.0)], true).unwrap();
        assert_eq!(p.length_m(), 5.0);
        p.update(v(0.1, 2.5, 9.0));
        assert!((p.progress_m() - 2.5).abs() < 1e-9);
        assert!((p.distance_to_end(v(0.0, 5.0, -4.0))).abs() < 1e-9);
        assert!(PathTracker::new(vec![], true).is_none());
        let one = PathTracker::new(vec![v(1.0, 1.0, 1.0)], false).unwrap();
        assert_eq!(one.percent(), 100.0);
    }
}
