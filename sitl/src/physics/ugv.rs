//! A holonomic ground vehicle: PID loops on x, y and heading produce velocity
//! demands, which the drive tracks within its speed and acceleration limits.

use nalgebra::Vector3;

use super::demand::{Demand, Motion, YawDemand};
use super::pid::Pid;
use world::frame::wrap_pi;

#[derive(Debug, Clone, Copy)]
pub struct UgvParams {
    pub max_accel_m_s2: f64,
    pub max_yaw_rate_rad_s: f64,
}

#[derive(Debug, Clone)]
pub struct Ugv {
    pub params: UgvParams,
    /// Base of the body; z is the ground under it (or its height while carried).
    pub pos_m: Vector3<f64>,
    pub vel_m_s: Vector3<f64>,
    pub yaw_rad: f64,
    pub yaw_rate_rad_s: f64,
    x_pid: Pid,
    y_pid: Pid,
    yaw_pid: Pid,
    yaw_target_rad: f64,
}

impl Ugv {
    pub fn new(params: UgvParams, pos_m: Vector3<f64>, yaw_rad: f64) -> Ugv {
        Ugv {
            params,
            pos_m,
            vel_m_s: Vector3::zeros(),
            yaw_rad,
            yaw_rate_rad_s: 0.0,
            // The drive tracks velocity exactly, so the position loops need no
            // integrator (one wound up on a long leg would overshoot every corner).
            x_pid: Pid::new(1.2, 0.0, 0.0, 0.0),
            y_pid: Pid::new(1.2, 0.0, 0.0, 0.0),
            yaw_pid: Pid::new(2.0, 0.0, 0.0, 0.0),
            yaw_target_rad: yaw_rad,
        }
    }

    /// One step towards `demand`, the drive giving `drive_scale` (0..1) of its
    /// speed and turn rate: a dead drive (0) brakes to a stop and stays.
    pub fn step(&mut self, dt_s: f64, demand: &Demand, drive_scale: f64) {
        let (v_des, yaw) = match demand.motion {
            Motion::Position { pos_m, yaw } => {
                let e = pos_m - self.pos_m;
                (Vector3::new(self.x_pid.update(e.x, self.vel_m_s.x, dt_s), self.y_pid.update(e.y, self.vel_m_s.y, dt_s), 0.0), yaw)
            }
            Motion::Track { pos_m, vel_m_s, yaw } => {
                let e = pos_m - self.pos_m;
                let (vx, vy) = (self.x_pid.update(e.x, self.vel_m_s.x, dt_s), self.y_pid.update(e.y, self.vel_m_s.y, dt_s));
                (Vector3::new(vx + vel_m_s.x, vy + vel_m_s.y, 0.0), yaw)
            }
            Motion::Velocity { vel_m_s, yaw } => (Vector3::new(vel_m_s.x, vel_m_s.y, 0.0), yaw),
            Motion::Idle | Motion::Descend { .. } => {
                self.x_pid.reset();
                self.y_pid.reset();
                (Vector3::zeros(), YawDemand::Hold)
            }
        };
        let limit = demand.speed_limit_m_s * drive_scale;
        let v_des = if v_des.norm() > limit { v_des * (limit / v_des.norm()) } else { v_des };
        let dv = v_des - self.vel_m_s;
        let max_dv = self.params.max_accel_m_s2 * dt_s;
        self.vel_m_s += if dv.norm() > max_dv { dv * (max_dv / dv.norm()) } else { dv };
        self.pos_m += self.vel_m_s * dt_s;

        let rate = match yaw {
            YawDemand::Rate(r) => {
                self.yaw_target_rad = self.yaw_rad;
                r
            }
            YawDemand::Angle(a) => {
                self.yaw_target_rad = a;
                self.yaw_pid.update(wrap_pi(a - self.yaw_rad), 0.0, dt_s)
            }
            YawDemand::Hold => self.yaw_pid.update(wrap_pi(self.yaw_target_rad - self.yaw_rad), 0.0, dt_s),
        };
        let max_rate = self.params.max_yaw_rate_rad_s * drive_scale;
        let rate = rate.clamp(-max_rate, max_rate);
        self.yaw_rate_rad_s = rate;
        self.yaw_rad = wrap_pi(self.yaw_rad + rate * dt_s);
    }

    /// Forgets motion when something else moves the body (a UAV carrying it).
    pub fn carried_to(&mut self, pos_m: Vector3<f64>, vel_m_s: Vector3<f64>) {
        self.pos_m = pos_m;
        self.vel_m_s = vel_m_s;
        self.yaw_rate_rad_s = 0.0;
        self.yaw_target_rad = self.yaw_rad;
        self.x_pid.reset();
        self.y_pid.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drives_sideways_keeping_its_heading() {
        let params = UgvParams { max_accel_m_s2: 1.0, max_yaw_rate_rad_s: 1.0 };
        let mut u = Ugv::new(params, Vector3::zeros(), 0.0);
        let d = Demand {
            motion: Motion::Position { pos_m: Vector3::new(0.0, 5.0, 0.0), yaw: YawDemand::Hold },
            speed_limit_m_s: 1.0,
            climb_limit_m_s: 0.0,
            descent_limit_m_s: 0.0,
        };
        let mut max_yaw: f64 = 0.0;
        for _ in 0..(400 * 15) {
            u.step(0.0025, &d, 1.0);
            max_yaw = max_yaw.max(u.yaw_rad.abs());
        }
        assert!((u.pos_m - Vector3::new(0.0, 5.0, 0.0)).norm() < 0.05, "{:?}", u.pos_m);
        assert!(max_yaw < 1e-9, "a holonomic base strafes without turning");
    }

    #[test]
    fn a_dead_drive_brakes_to_a_stop_and_stays() {
        let params = UgvParams { max_accel_m_s2: 1.0, max_yaw_rate_rad_s: 1.0 };
        let mut u = Ugv::new(params, Vector3::zeros(), 0.0);
        let go = Demand { motion: Motion::Velocity { vel_m_s: Vector3::new(1.0, 0.0, 0.0), yaw: YawDemand::Rate(0.5) }, speed_limit_m_s: 1.0, climb_limit_m_s: 0.0, descent_limit_m_s: 0.0 };
        for _ in 0..800 {
            u.step(0.0025, &go, 1.0);
        }
        assert!((u.vel_m_s.x - 1.0).abs() < 1e-9);
        for _ in 0..400 {
            u.step(0.0025, &go, 0.0);
        }
        assert!(u.vel_m_s.norm() < 1e-9 && u.yaw_rate_rad_s == 0.0, "stopped within a second: {:?}", u.vel_m_s);
        let held = u.pos_m;
        for _ in 0..4000 {
            u.step(0.0025, &go, 0.0);
        }
        assert_eq!(u.pos_m, held, "it cannot move");
    }
}
