//! A PID term with an integrator clamp, used by every loop of both vehicles.

/// One PID loop on a scalar error. The derivative acts on the measurement
/// rate the caller passes in (no derivative kick on setpoint steps).
#[derive(Debug, Clone, Copy)]
pub struct Pid {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// The integrator's contribution is clamped to ±this.
    pub i_limit: f64,
    integral: f64,
}

impl Pid {
    pub fn new(kp: f64, ki: f64, kd: f64, i_limit: f64) -> Pid {
        Pid { kp, ki, kd, i_limit, integral: 0.0 }
    }

    /// Output for `error`, with `rate` the measured value's derivative.
    pub fn update(&mut self, error: f64, rate: f64, dt_s: f64) -> f64 {
        if self.ki > 0.0 {
            self.integral = (self.integral + error * dt_s * self.ki).clamp(-self.i_limit, self.i_limit);
        }
        self.kp * error + self.integral - self.kd * rate
    }

    pub fn reset(&mut self) {
        self.integral = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integrator_removes_a_constant_offset_and_stays_clamped() {
        let mut pid = Pid::new(1.0, 2.0, 0.0, 0.5);
        let mut out = 0.0;
        for _ in 0..1000 {
            out = pid.update(1.0, 0.0, 0.01);
        }
        assert!((out - 1.5).abs() < 1e-9, "P 1.0 + I clamped at 0.5, got {out}");
        pid.reset();
        assert_eq!(pid.update(0.0, 0.0, 0.01), 0.0);
    }
}
