//! Path following as pure geometry: where on the path the vehicle is, and the
//! carrot (target point) a little ahead of it.

use nalgebra::Vector3;

/// How far the straight line from the vehicle's place on the path to the carrot
/// may stray from the path. The vehicle, chasing the carrot, cuts bends by
/// several times this (at 0.1 m the UGV's rider passed the pipeline's end with
/// 8 cm to spare on a path planned 30 cm clear; at 0.03 m, 26 cm).
const CUT_TOLERANCE_M: f64 = 0.03;
/// How far ahead of the progress point the closest-point search looks.
const SEARCH_AHEAD_M: f64 = 3.0;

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
    /// segments that start within `SEARCH_AHEAD_M` of the progress point (at least
    /// the next two), so a path that loops back on itself is not skipped ahead.
    pub fn update(&mut self, position_m: Vector3<f64>) -> f64 {
        let segments = self.points.len().saturating_sub(1);
        if segments == 0 {
            self.progress_m = 0.0;
            return 0.0;
        }
        let mut best = (f64::INFINITY, self.segment, self.progress_m);
        let window_end = (self.segment..segments)
            .find(|&s| s >= self.segment + 3 && self.at_m[s] > self.progress_m + SEARCH_AHEAD_M)
            .unwrap_or(segments);
        for s in self.segment..window_end {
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

    /// The point `ahead_m` further along the path than the current progress, or
    /// nearer where going straight there would stray more than `CUT_TOLERANCE_M`
    /// from the path: planned paths hug obstacles at their corners, so the carrot
    /// waits at a sharp corner until the vehicle has reached it, and follows an arc
    /// of short segments chord by chord.
    pub fn carrot(&self, ahead_m: f64) -> Vector3<f64> {
        let from = self.point_at(self.progress_m);
        let goal_s = (self.progress_m + ahead_m).min(self.length_m());
        // Vertices strictly between the progress point and each candidate carrot.
        let first = self.segment + 1;
        let mut best = from;
        for k in first..self.points.len() {
            let (candidate, done) =
                if self.at_m[k] >= goal_s { (self.point_at(goal_s), true) } else { (self.points[k], false) };
            let strays = self.points[first..k].iter().any(|&v| self.off_chord(from, candidate, v) > CUT_TOLERANCE_M);
            if strays {
                return best;
            }
            best = candidate;
            if done {
                break;
            }
        }
        best
    }

    /// The carrot shifted by the vehicle's cross-track error, so the target
    /// also pulls a vehicle that drifted off the path back onto it: chasing the
    /// carrot alone, it would stay inside a bend (and the rider on a UGV came
    /// within 8 cm of the pipeline's end on a path planned 30 cm clear).
    /// Only the error across the path counts, so the pull along it is the carrot's.
    pub fn aim(&self, position_m: Vector3<f64>, ahead_m: f64) -> Vector3<f64> {
        let on_path = self.point_at(self.progress_m);
        let error = flat(on_path - position_m, self.planar);
        // The direction of the segment the vehicle is on (none on a one-point path).
        let along = match (self.points.get(self.segment), self.points.get(self.segment + 1)) {
            (Some(a), Some(b)) => flat(b - a, self.planar).try_normalize(1e-12).unwrap_or_default(),
            _ => Vector3::zeros(),
        };
        self.carrot(ahead_m) + (error - along * error.dot(&along))
    }

    /// Distance of `v` from the segment `a`–`b`.
    fn off_chord(&self, a: Vector3<f64>, b: Vector3<f64>, v: Vector3<f64>) -> f64 {
        let ab = flat(b - a, self.planar);
        let len2 = ab.norm_squared();
        let t = if len2 < 1e-12 { 0.0 } else { (flat(v - a, self.planar).dot(&ab) / len2).clamp(0.0, 1.0) };
        flat(v - (a + (b - a) * t), self.planar).norm()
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
        p.update(v(9.95, 0.0, 2.0));
        assert!((p.carrot(2.0) - v(10.0, 0.0, 2.0)).norm() < 1e-9, "still 5 cm from it");
        p.update(v(9.99, 0.0, 2.0));
        assert!((p.carrot(2.0) - v(10.0, 1.99, 2.0)).norm() < 1e-9);
        p.update(v(10.2, 3.0, 2.0));
        assert!((p.progress_m() - 13.0).abs() < 1e-9);
        assert!((p.carrot(100.0) - v(10.0, 10.0, 2.0)).norm() < 1e-9, "carrot stops at the end");
        // Progress never goes back when the vehicle drifts.
        p.update(v(5.0, 0.0, 2.0));
        assert!((p.progress_m() - 13.0).abs() < 1e-9);
        assert!((p.percent() - 65.0).abs() < 1e-9);
    }

    #[test]
    fn the_aim_pulls_a_vehicle_that_drifted_off_the_path_back_onto_it() {
        let mut p = PathTracker::new(vec![v(0.0, 0.0, 0.0), v(10.0, 0.0, 0.0)], true).unwrap();
        p.update(v(4.0, -0.2, 0.0));
        // 0.2 m to the right of the path: the carrot at x = 6 moves 0.2 m to the left.
        assert!((p.aim(v(4.0, -0.2, 0.0), 2.0) - v(6.0, 0.2, 0.0)).norm() < 1e-9);
        // On the path the aim is the carrot; behind it nothing is added along the path.
        assert!((p.aim(v(4.0, 0.0, 0.0), 2.0) - p.carrot(2.0)).norm() < 1e-9);
        let mut q = PathTracker::new(vec![v(0.0, 0.0, 0.0), v(10.0, 0.0, 0.0)], true).unwrap();
        q.update(v(-1.0, 0.0, 0.0));
        assert!((q.aim(v(-1.0, 0.0, 0.0), 2.0) - q.carrot(2.0)).norm() < 1e-9);
    }

    #[test]
    fn carrot_follows_an_arc_of_short_segments_without_cutting_it() {
        // A half circle of radius 1 around the origin, in 60 segments.
        let arc: Vec<_> = (0..=60)
            .map(|i| {
                let a = std::f64::consts::PI * f64::from(i) / 60.0;
                v(a.cos(), a.sin(), 0.0)
            })
            .collect();
        let mut p = PathTracker::new(arc.clone(), true).unwrap();
        let mut here = arc[0];
        for _ in 0..200 {
            p.update(here);
            let c = p.carrot(1.5);
            // The chord to the carrot never comes nearer the centre than the tolerance allows.
            let closest = p.off_chord(here, c, Vector3::zeros());
            assert!(closest > 1.0 - CUT_TOLERANCE_M - 0.01 || (c - here).norm() < 1e-9, "cuts the arc at {here:?}");
            assert!((c - here).norm() > 0.2 || p.distance_to_end(here) < 0.3, "carrot far enough ahead to make way");
            here = c;
        }
        assert!(p.distance_to_end(here) < 1e-9, "reaches the end");
        // A vehicle that jumps several short segments in one update is still tracked.
        let mut q = PathTracker::new(arc.clone(), true).unwrap();
        q.update(arc[10]);
        assert!((q.progress_m() - std::f64::consts::PI / 6.0).abs() < 1e-3, "{}", q.progress_m());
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
