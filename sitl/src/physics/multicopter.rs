//! A multicopter rigid body under a cascade of loops, as in ArduPilot's and the
//! paper's controller: position → velocity (PID) → attitude (P) → body rate (P),
//! with thrust and tilt limits, quadratic drag and ground contact.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use super::demand::{Demand, Motion, YawDemand};
use super::pid::Pid;

pub const GRAVITY_M_S2: f64 = 9.80665;

/// Airframe constants.
#[derive(Debug, Clone, Copy)]
pub struct CopterParams {
    pub mass_kg: f64,
    /// Maximum thrust over the airframe's own weight.
    pub thrust_to_weight: f64,
    pub max_tilt_rad: f64,
    /// Quadratic drag: force = coefficient · |v| · v.
    pub drag_n_s2_m2: f64,
    pub max_accel_m_s2: f64,
    /// Body angular acceleration the motors can produce.
    pub max_angular_accel_rad_s2: f64,
    pub max_yaw_rate_rad_s: f64,
}

impl CopterParams {
    pub fn for_mass(mass_kg: f64, max_accel_m_s2: f64) -> CopterParams {
        CopterParams {
            mass_kg,
            // Enough to lift a UGV several times its own weight, with less
            // acceleration to spare: the valve yard's 12 kg UGV leaves 2 m/s².
            thrust_to_weight: 7.0,
            max_tilt_rad: 30f64.to_radians(),
            drag_n_s2_m2: 0.08 * mass_kg,
            max_accel_m_s2,
            max_angular_accel_rad_s2: 40.0,
            max_yaw_rate_rad_s: 90f64.to_radians(),
        }
    }
}

/// Where the body rests when it touches down: the ground, a deck, or the
/// ground under a carried UGV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Support {
    /// Height of the surface under the body.
    pub z_m: f64,
    /// The surface's own velocity (a moving deck).
    pub vel_m_s: Vector3<f64>,
}

#[derive(Debug, Clone)]
pub struct Multicopter {
    pub params: CopterParams,
    pub pos_m: Vector3<f64>,
    pub vel_m_s: Vector3<f64>,
    /// Body (x forward, y left, z up) to ENU.
    pub attitude: UnitQuaternion<f64>,
    /// Body rates, rad/s.
    pub rate_rad_s: Vector3<f64>,
    /// Current total thrust, newtons.
    pub thrust_n: f64,
    /// Whether the body rests on its support.
    pub in_contact: bool,
    yaw_target_rad: f64,
    vel_pid: [Pid; 3],
}

const POS_P: f64 = 1.0;
const VEL_P: f64 = 2.5;
const VEL_I: f64 = 0.8;
const ATT_P: f64 = 9.0;
const YAW_P: f64 = 2.5;
const RATE_P: f64 = 35.0;

impl Multicopter {
    pub fn new(params: CopterParams, pos_m: Vector3<f64>, yaw_rad: f64) -> Multicopter {
        let vel_pid = [
            Pid::new(VEL_P, VEL_I, 0.0, 2.0),
            Pid::new(VEL_P, VEL_I, 0.0, 2.0),
            Pid::new(VEL_P * 1.5, VEL_I * 2.0, 0.0, 4.0),
        ];
        Multicopter {
            params,
            pos_m,
            vel_m_s: Vector3::zeros(),
            attitude: UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_rad),
            rate_rad_s: Vector3::zeros(),
            thrust_n: 0.0,
            in_contact: true,
            yaw_target_rad: yaw_rad,
            vel_pid,
        }
    }

    /// ENU yaw, radians.
    pub fn yaw_rad(&self) -> f64 {
        self.attitude.euler_angles().2
    }

    /// Advances `dt_s` under `demand`, carrying `payload_kg` below, resting on `support`.
    pub fn step(&mut self, dt_s: f64, demand: &Demand, payload_kg: f64, support: Support) {
        let mass = self.params.mass_kg + payload_kg;
        let max_thrust = self.params.thrust_to_weight * self.params.mass_kg * GRAVITY_M_S2;
        let (thrust_cmd, body_z_des) = match demand.motion {
            Motion::Idle => {
                self.reset_integrators();
                self.yaw_target_rad = self.yaw_rad();
                (0.0, Vector3::z())
            }
            motion => {
                let v_des = self.velocity_demand(&motion, demand);
                self.apply_yaw(&motion, dt_s);
                let a_des = self.accel_demand(v_des, dt_s);
                // Feed-forward the drag the body feels at its current speed.
                let drag_ff = self.params.drag_n_s2_m2 * self.vel_m_s.norm() * self.vel_m_s;
                let mut force = mass * (a_des + Vector3::z() * GRAVITY_M_S2) + drag_ff;
                force.z = force.z.max(0.1 * mass * GRAVITY_M_S2);
                let horizontal = Vector3::new(force.x, force.y, 0.0);
                let max_h = force.z * self.params.max_tilt_rad.tan();
                if horizontal.norm() > max_h {
                    let scaled = horizontal * (max_h / horizontal.norm());
                    force.x = scaled.x;
                    force.y = scaled.y;
                }
                (force.norm().min(max_thrust), force.normalize())
            }
        };
        self.attitude_step(body_z_des, dt_s);
        self.thrust_n = thrust_cmd;

        let thrust_world = self.attitude * Vector3::new(0.0, 0.0, self.thrust_n);
        let drag = -self.params.drag_n_s2_m2 * self.vel_m_s.norm() * self.vel_m_s;
        let accel = (thrust_world + drag) / mass - Vector3::z() * GRAVITY_M_S2;
        self.vel_m_s += accel * dt_s;
        self.pos_m += self.vel_m_s * dt_s;
        self.ground_contact(support, accel);
    }

    fn velocity_demand(&mut self, motion: &Motion, demand: &Demand) -> Vector3<f64> {
        let mut v = match *motion {
            Motion::Position { pos_m, .. } => (pos_m - self.pos_m) * POS_P,
            Motion::Track { pos_m, vel_m_s, .. } => (pos_m - self.pos_m) * POS_P + vel_m_s,
            Motion::Velocity { vel_m_s, .. } => vel_m_s,
            Motion::Descend { x_m, y_m, speed_m_s } => {
                Vector3::new((x_m - self.pos_m.x) * POS_P, (y_m - self.pos_m.y) * POS_P, -speed_m_s)
            }
            Motion::Idle => Vector3::zeros(),
        };
        let h = (v.x * v.x + v.y * v.y).sqrt();
        if h > demand.speed_limit_m_s {
            let k = demand.speed_limit_m_s / h;
            v.x *= k;
            v.y *= k;
        }
        v.z = v.z.clamp(-demand.descent_limit_m_s, demand.climb_limit_m_s);
        v
    }

    fn apply_yaw(&mut self, motion: &Motion, dt_s: f64) {
        let yaw = match *motion {
            Motion::Position { yaw, .. } | Motion::Track { yaw, .. } | Motion::Velocity { yaw, .. } => yaw,
            _ => YawDemand::Hold,
        };
        match yaw {
            YawDemand::Hold => {}
            YawDemand::Angle(a) => self.yaw_target_rad = a,
            YawDemand::Rate(r) => {
                let r = r.clamp(-self.params.max_yaw_rate_rad_s, self.params.max_yaw_rate_rad_s);
                self.yaw_target_rad = world::frame::wrap_pi(self.yaw_target_rad + r * dt_s);
            }
        }
    }

    fn accel_demand(&mut self, v_des: Vector3<f64>, dt_s: f64) -> Vector3<f64> {
        let err = v_des - self.vel_m_s;
        let mut a = Vector3::from_fn(|i, _| self.vel_pid[i].update(err[i], 0.0, dt_s));
        let h = (a.x * a.x + a.y * a.y).sqrt();
        let max_a = self.params.max_accel_m_s2;
        if h > max_a {
            a.x *= max_a / h;
            a.y *= max_a / h;
        }
        a.z = a.z.clamp(-0.8 * GRAVITY_M_S2, 1.5 * max_a.max(2.0));
        a
    }

    /// Attitude P loop → rate P loop → angular acceleration, integrated.
    fn attitude_step(&mut self, body_z_des: Vector3<f64>, dt_s: f64) {
        let yaw = self.yaw_target_rad;
        let x_heading = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        let y_b = body_z_des.cross(&x_heading).normalize();
        let x_b = y_b.cross(&body_z_des);
        let rot = Matrix3::from_columns(&[x_b, y_b, body_z_des]);
        // The columns are orthonormal by construction: no iterative fit needed.
        let q_des = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rot));
        let q_err = self.attitude.inverse() * q_des;
        let err = q_err.scaled_axis();
        let max_yaw = self.params.max_yaw_rate_rad_s;
        let rate_des = Vector3::new(ATT_P * err.x, ATT_P * err.y, (YAW_P * err.z).clamp(-max_yaw, max_yaw));
        let mut alpha = RATE_P * (rate_des - self.rate_rad_s);
        let max_alpha = self.params.max_angular_accel_rad_s2;
        if alpha.norm() > max_alpha {
            alpha *= max_alpha / alpha.norm();
        }
        self.rate_rad_s += alpha * dt_s;
        self.attitude *= UnitQuaternion::from_scaled_axis(self.rate_rad_s * dt_s);
    }

    fn ground_contact(&mut self, support: Support, accel: Vector3<f64>) {
        if self.pos_m.z > support.z_m + 1e-6 {
            self.in_contact = false;
            return;
        }
        self.pos_m.z = support.z_m;
        // Only a net upward push lifts the body off its surface.
        if accel.z > 0.0 {
            self.vel_m_s.z = self.vel_m_s.z.max(support.vel_m_s.z);
            self.in_contact = false;
            return;
        }
        self.in_contact = true;
        // Resting: friction holds it on the surface, the frame sits level.
        self.vel_m_s = support.vel_m_s;
        let yaw = self.yaw_rad();
        self.attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
        self.rate_rad_s = Vector3::zeros();
        for pid in &mut self.vel_pid[..2] {
            pid.reset();
        }
    }

    pub fn reset_integrators(&mut self) {
        for pid in &mut self.vel_pid {
            pid.reset();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demand(motion: Motion) -> Demand {
        Demand { motion, speed_limit_m_s: 2.0, climb_limit_m_s: 1.5, descent_limit_m_s: 1.0 }
    }

    fn ground() -> Support {
        Support { z_m: 0.0, vel_m_s: Vector3::zeros() }
    }

    #[test]
    fn climbs_to_and_holds_a_position_within_ten_centimetres() {
        let mut c = Multicopter::new(CopterParams::for_mass(2.5, 2.0), Vector3::zeros(), 0.0);
        let target = Vector3::new(3.0, -2.0, 5.0);
        let d = demand(Motion::Position { pos_m: target, yaw: YawDemand::Angle(1.0) });
        for _ in 0..(400 * 20) {
            c.step(0.0025, &d, 0.0, ground());
        }
        assert!((c.pos_m - target).norm() < 0.1, "at {:?}", c.pos_m);
        assert!((c.yaw_rad() - 1.0).abs() < 0.05, "yaw {}", c.yaw_rad());
        assert!(!c.in_contact);
    }

    #[test]
    fn idle_on_the_ground_stays_put_and_idle_in_the_air_falls() {
        let mut c = Multicopter::new(CopterParams::for_mass(2.5, 2.0), Vector3::zeros(), 0.0);
        for _ in 0..400 {
            c.step(0.0025, &Demand::idle(), 0.0, ground());
        }
        assert_eq!(c.pos_m, Vector3::zeros());
        assert!(c.in_contact);
        c.pos_m.z = 3.0;
        c.in_contact = false;
        for _ in 0..400 {
            c.step(0.0025, &Demand::idle(), 0.0, ground());
        }
        assert_eq!(c.pos_m.z, 0.0);
    }

    #[test]
    fn lifts_a_payload_within_its_thrust_but_not_beyond() {
        let height_after_1s = |payload: f64| {
            let mut c = Multicopter::new(CopterParams::for_mass(2.5, 2.0), Vector3::zeros(), 0.0);
            let d = demand(Motion::Position { pos_m: Vector3::new(0.0, 0.0, 5.0), yaw: YawDemand::Hold });
            for _ in 0..400 {
                c.step(0.0025, &d, payload, ground());
            }
            c.pos_m.z
        };
        // Thrust is 7x the airframe's weight (2.5 kg): a 12 kg UGV is lifted,
        // more slowly; 20 kg (22.5 kg in all) is not.
        let (empty, ugv, too_heavy) = (height_after_1s(0.0), height_after_1s(12.0), height_after_1s(20.0));
        assert!(empty > 0.5, "{empty}");
        assert!(ugv > 0.3 && ugv < 0.9 * empty, "{ugv} vs {empty}");
        assert_eq!(too_heavy, 0.0);
    }
}
