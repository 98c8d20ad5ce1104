//! Time-parameterised paths: how long a motion primitive takes and where the
//! vehicle should be (and how fast) at each instant.
//!
//! [`Trajectory::new`] moves along the polyline with a speed profile limited by
//! `max_speed` and `max_accel`: it starts and ends at rest, slows at each bend
//! to a speed that lets it turn within the acceleration limit (nearly straight
//! bends, like the pieces of an arc, are taken at speed), and is trapezoidal
//! between bends. [`Trajectory::constant_speed`] is the paper's baseline:
//! linear interpolation at one speed, with no acceleration limit.

use nalgebra::Vector3;

/// A bend is taken as if rounded within this distance of its waypoint.
pub const BEND_BLEND_M: f64 = 0.25;

/// Why a trajectory cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    #[error("a trajectory needs at least one waypoint")]
    Empty,
    #[error("max_speed must be positive and finite (got {0})")]
    Speed(f64),
    #[error("max_accel must be positive (got {0})")]
    Accel(f64),
    #[error("waypoint {0} is not finite")]
    NotFinite(usize),
}

/// One setpoint: where to be and how fast to move at `t_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    pub t_s: f64,
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    from: Vector3<f64>,
    dir: Vector3<f64>,
    length_m: f64,
    t0_s: f64,
    v_in: f64,
    v_peak: f64,
    v_out: f64,
    t_acc_s: f64,
    t_cruise_s: f64,
    t_dec_s: f64,
    /// Infinite for the constant-speed baseline.
    accel: f64,
}

impl Segment {
    fn duration_s(&self) -> f64 {
        self.t_acc_s + self.t_cruise_s + self.t_dec_s
    }

    /// Distance along the segment and speed, `t` seconds into it.
    fn at(&self, t: f64) -> (f64, f64) {
        let a = self.accel;
        if !a.is_finite() {
            return ((self.v_peak * t).min(self.length_m), self.v_peak);
        }
        if t < self.t_acc_s {
            (self.v_in * t + 0.5 * a * t * t, self.v_in + a * t)
        } else if t < self.t_acc_s + self.t_cruise_s {
            let d_acc = self.v_in * self.t_acc_s + 0.5 * a * self.t_acc_s * self.t_acc_s;
            (d_acc + self.v_peak * (t - self.t_acc_s), self.v_peak)
        } else {
            let td = (t - self.t_acc_s - self.t_cruise_s).min(self.t_dec_s);
            let before = self.length_m - (self.v_peak * self.t_dec_s - 0.5 * a * self.t_dec_s * self.t_dec_s);
            (before + self.v_peak * td - 0.5 * a * td * td, (self.v_peak - a * td).max(0.0))
        }
    }
}

/// A path with a speed profile.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    segments: Vec<Segment>,
    end: Vector3<f64>,
    duration_s: f64,
    length_m: f64,
}

fn check(waypoints: &[Vector3<f64>], max_speed: f64) -> Result<Vec<Vector3<f64>>, TrajectoryError> {
    if waypoints.is_empty() {
        return Err(TrajectoryError::Empty);
    }
    if !(max_speed > 0.0 && max_speed.is_finite()) {
        return Err(TrajectoryError::Speed(max_speed));
    }
    if let Some(i) = waypoints.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(TrajectoryError::NotFinite(i));
    }
    let mut pts = vec![waypoints[0]];
    for p in &waypoints[1..] {
        if (p - pts[pts.len() - 1]).norm() > 1e-9 {
            pts.push(*p);
        }
    }
    Ok(pts)
}

impl Trajectory {
    /// Speed- and acceleration-limited motion along `waypoints`, from rest to rest.
    pub fn new(waypoints: &[Vector3<f64>], max_speed_m_s: f64, max_accel_m_s2: f64) -> Result<Trajectory, TrajectoryError> {
        let pts = check(waypoints, max_speed_m_s)?;
        if !(max_accel_m_s2 > 0.0) {
            return Err(TrajectoryError::Accel(max_accel_m_s2));
        }
        let a = max_accel_m_s2;
        let n = pts.len();
        let lengths: Vec<f64> = pts.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
        // Speed allowed at each waypoint: rest at the ends; at a bend, the speed at which
        // the acceleration limit rounds it within BEND_BLEND_M of the waypoint.
        let mut v = vec![0.0; n];
        for i in 1..n.saturating_sub(1) {
            let (d0, d1) = ((pts[i] - pts[i - 1]) / lengths[i - 1], (pts[i + 1] - pts[i]) / lengths[i]);
            let turn = d0.dot(&d1).clamp(-1.0, 1.0).acos();
            let blend = (lengths[i - 1].min(lengths[i]) / 2.0).min(BEND_BLEND_M);
            let radius = blend / (turn / 2.0).tan().max(1e-12);
            v[i] = (a * radius).sqrt().min(max_speed_m_s);
        }
        for i in 1..n {
            v[i] = v[i].min((v[i - 1] * v[i - 1] + 2.0 * a * lengths[i - 1]).sqrt());
        }
        for i in (0..n.saturating_sub(1)).rev() {
            v[i] = v[i].min((v[i + 1] * v[i + 1] + 2.0 * a * lengths[i]).sqrt());
        }
        let mut segments = Vec::with_capacity(n.saturating_sub(1));
        let mut t = 0.0;
        for i in 0..n.saturating_sub(1) {
            let (l, v0, v1) = (lengths[i], v[i], v[i + 1]);
            let v_peak = ((2.0 * a * l + v0 * v0 + v1 * v1) / 2.0).sqrt().min(max_speed_m_s).max(v0.max(v1));
            let (t_acc, t_dec) = ((v_peak - v0) / a, (v_peak - v1) / a);
            let d_acc = (v_peak * v_peak - v0 * v0) / (2.0 * a);
            let d_dec = (v_peak * v_peak - v1 * v1) / (2.0 * a);
            let t_cruise = ((l - d_acc - d_dec).max(0.0)) / v_peak.max(1e-12);
            let seg = Segment { from: pts[i], dir: (pts[i + 1] - pts[i]) / l, length_m: l, t0_s: t, v_in: v0, v_peak, v_out: v1, t_acc_s: t_acc, t_cruise_s: t_cruise, t_dec_s: t_dec, accel: a };
            t += seg.duration_s();
            segments.push(seg);
        }
        Ok(Trajectory { segments, end: pts[n - 1], duration_s: t, length_m: lengths.iter().sum() })
    }

    /// The paper's baseline: linear interpolation at `speed_m_s` throughout.
    pub fn constant_speed(waypoints: &[Vector3<f64>], speed_m_s: f64) -> Result<Trajectory, TrajectoryError> {
        let pts = check(waypoints, speed_m_s)?;
        let mut segments = Vec::new();
        let mut t = 0.0;
        for w in pts.windows(2) {
            let l = (w[1] - w[0]).norm();
            let seg = Segment { from: w[0], dir: (w[1] - w[0]) / l, length_m: l, t0_s: t, v_in: speed_m_s, v_peak: speed_m_s, v_out: speed_m_s, t_acc_s: 0.0, t_cruise_s: l / speed_m_s, t_dec_s: 0.0, accel: f64::INFINITY };
            t += seg.duration_s();
            segments.push(seg);
        }
        let length_m = segments.iter().map(|s| s.length_m).sum();
        Ok(Trajectory { segments, end: pts[pts.len() - 1], duration_s: t, length_m })
    }

    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    pub fn length_m(&self) -> f64 {
        self.length_m
    }

    /// Position and velocity at `t_s` (clamped to the trajectory's span; at rest after it).
    pub fn sample(&self, t_s: f64) -> (Vector3<f64>, Vector3<f64>) {
        let t = t_s.max(0.0);
        let idx = self.segments.partition_point(|s| s.t0_s + s.duration_s() <= t);
        match self.segments.get(idx) {
            None => (self.end, Vector3::zeros()),
            Some(s) => {
                let (d, v) = s.at(t - s.t0_s);
                (s.from + s.dir * d, s.dir * v)
            }
        }
    }

    /// Setpoints every `dt_s` seconds, the last at the end of the trajectory.
    pub fn setpoints(&self, dt_s: f64) -> Vec<Setpoint> {
        let dt = if dt_s > 0.0 { dt_s } else { 0.1 };
        let steps = (self.duration_s / dt).ceil() as usize;
        (0..=steps)
            .map(|k| {
                let t = (k as f64 * dt).min(self.duration_s);
                let (position, velocity) = self.sample(t);
                Setpoint { t_s: t, position, velocity }
            })
            .collect()
    }

    /// Speeds at the waypoints (for inspection and tests).
    pub fn waypoint_speeds(&self) -> Vec<f64> {
        let mut out: Vec<f64> = self.segments.iter().map(|s| s.v_in).collect();
        out.push(self.segments.last().map_or(0.0, |s| s.v_out));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_line_is_trapezoidal() {
        let t = Trajectory::new(&[Vector3::zeros(), Vector3::new(10.0, 0.0, 0.0)], 2.0, 1.0).unwrap();
        // 2 s up to 2 m/s (2 m), 3 s cruise (6 m), 2 s down (2 m).
        assert!((t.duration_s() - 7.0).abs() < 1e-9, "{}", t.duration_s());
        let (p, v) = t.sample(1.0);
        assert!((p.x - 0.5).abs() < 1e-9 && (v.x - 1.0).abs() < 1e-9);
        let (p, v) = t.sample(3.5);
        assert!((p.x - 5.0).abs() < 1e-9 && (v.x - 2.0).abs() < 1e-9);
        let (p, v) = t.sample(100.0);
        assert_eq!((p.x, v.x), (10.0, 0.0));
    }

    #[test]
    fn short_segment_is_triangular() {
        let t = Trajectory::new(&[Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0)], 5.0, 1.0).unwrap();
        assert!((t.duration_s() - 2.0).abs() < 1e-9);
        let (p, _) = t.sample(1.0);
        assert!((p.x - 0.5).abs() < 1e-9);
    }

    #[test]
    fn sharp_bend_stops_and_gentle_bend_does_not() {
        let sharp = Trajectory::new(&[Vector3::zeros(), Vector3::new(5.0, 0.0, 0.0), Vector3::new(5.0, 5.0, 0.0)], 2.0, 1.0).unwrap();
        let gentle = Trajectory::new(&[Vector3::zeros(), Vector3::new(5.0, 0.0, 0.0), Vector3::new(10.0, 0.05, 0.0)], 2.0, 1.0).unwrap();
        assert!(sharp.waypoint_speeds()[1] < 1.0);
        assert!((gentle.waypoint_speeds()[1] - 2.0).abs() < 1e-9);
        assert!(gentle.duration_s() < sharp.duration_s());
    }

    #[test]
    fn samples_are_continuous_and_never_exceed_limits() {
        let pts = [Vector3::zeros(), Vector3::new(3.0, 0.0, 0.0), Vector3::new(4.0, 2.0, 1.0), Vector3::new(9.0, 2.0, 1.0)];
        let t = Trajectory::new(&pts, 1.5, 0.8).unwrap();
        let sp = t.setpoints(0.01);
        for w in sp.windows(2) {
            assert!((w[1].position - w[0].position).norm() <= 1.5 * 0.01 + 1e-9);
            assert!(w[1].velocity.norm() <= 1.5 + 1e-9);
        }
        assert_eq!(sp.last().unwrap().position, pts[3]);
        assert!((t.length_m() - pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum::<f64>()).abs() < 1e-9);
    }

    #[test]
    fn baseline_is_distance_over_speed_and_bad_input_is_refused() {
        let t = Trajectory::constant_speed(&[Vector3::zeros(), Vector3::new(4.0, 3.0, 0.0)], 2.0).unwrap();
        assert!((t.duration_s() - 2.5).abs() < 1e-12);
        assert_eq!(Trajectory::new(&[], 1.0, 1.0), Err(TrajectoryError::Empty));
        assert!(Trajectory::new(&[Vector3::zeros()], 0.0, 1.0).is_err());
        assert!(Trajectory::new(&[Vector3::zeros()], 1.0, -1.0).is_err());
        assert_eq!(Trajectory::new(&[Vector3::zeros()], 1.0, 1.0).unwrap().duration_s(), 0.0);
    }
}
