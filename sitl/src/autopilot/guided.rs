//! GUIDED setpoints: SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT under
//! ArduPilot's type_mask rules, turned into a target in the scenario's ENU.
//! Local positions are NED from the vehicle's EKF origin (its [`LocalFrame`]),
//! global ones geodetic (placed by the scenario's origin).

use nalgebra::Vector3;
use world::frame::{self, GeoOrigin, Geodetic, LocalFrame};
use world::VehicleKind;

/// type_mask bits: a set bit means "ignore this field".
pub mod mask {
    pub const POS: u16 = 0b111;
    pub const VEL: u16 = 0b111 << 3;
    pub const ACC: u16 = 0b111 << 6;
    pub const FORCE: u16 = 1 << 9;
    pub const YAW: u16 = 1 << 10;
    pub const YAW_RATE: u16 = 1 << 11;
}

/// The active guided target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GuidedTarget {
    /// Hold where the vehicle is (latched when it started holding).
    Hold { pos_m: Vector3<f64>, yaw_rad: Option<f64> },
    Position { pos_m: Vector3<f64>, yaw_rad: Option<f64> },
    /// A position with a velocity that feeds forward (a point moving along a
    /// path); after GUID_TIMEOUT since `set_us` only the position is kept.
    Track { pos_m: Vector3<f64>, vel_m_s: Vector3<f64>, yaw_rad: Option<f64>, set_us: u64 },
    /// A velocity, timing out after GUID_TIMEOUT since `set_us`.
    Velocity { vel_m_s: Vector3<f64>, yaw_rad: Option<f64>, yaw_rate_rad_s: Option<f64>, set_us: u64 },
}

/// A setpoint's fields, already in NED as the message carries them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    pub frame: u8,
    pub type_mask: u16,
    /// Position: local NED metres, or for global frames (lat degE7, lon degE7, alt m).
    pub pos: [f64; 3],
    pub vel_ned_m_s: [f64; 3],
    pub yaw_ned_rad: f64,
    pub yaw_rate_ned_rad_s: f64,
}

/// What the vehicle knows that a frame may refer to.
#[derive(Debug, Clone, Copy)]
pub struct Reference {
    pub pos_m: Vector3<f64>,
    pub yaw_rad: f64,
    pub home_m: Vector3<f64>,
    /// The vehicle's local NED frame (LOCAL_NED and BODY_NED positions).
    pub frame: LocalFrame,
    /// The scenario's geodetic origin (global frames).
    pub origin: GeoOrigin,
}

/// Why a setpoint is refused: ArduPilot then stops (holds) without an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refused {
    Mask,
    Frame,
}

/// Applies ArduPilot's rules: each group is all-or-nothing; accepted
/// combinations are position, velocity, position+velocity (velocity then
/// only feeds forward), yaw / yaw-rate alone (hold, turn); the copter's
/// acceleration targets and force are not offered by this emulator.
pub fn interpret(kind: VehicleKind, sp: &Setpoint, r: &Reference, now_us: u64) -> Result<GuidedTarget, Refused> {
    let m = sp.type_mask;
    let group = |bits: u16| -> Result<bool, Refused> {
        match m & bits {
            0 => Ok(true),
            x if x == bits => Ok(false),
            // Rover and the holonomic base ignore z: a position without z is fine.
            x if kind == VehicleKind::Ugv && bits == mask::POS && x == 0b100 => Ok(true),
            x if kind == VehicleKind::Ugv && bits == mask::VEL && x == 0b100_000 => Ok(true),
            _ => Err(Refused::Mask),
        }
    };
    let (use_pos, use_vel, use_acc) = (group(mask::POS)?, group(mask::VEL)?, group(mask::ACC)?);
    if use_acc || m & mask::FORCE != 0 {
        return Err(Refused::Mask);
    }
    let yaw = (m & mask::YAW == 0 && sp.yaw_ned_rad.is_finite()).then(|| frame::ned_yaw_to_enu(sp.yaw_ned_rad));
    let yaw_rate = (m & mask::YAW_RATE == 0 && sp.yaw_rate_ned_rad_s.is_finite()).then_some(frame::ned_yaw_rate_to_enu(sp.yaw_rate_ned_rad_s));
    let finite = |a: [f64; 3]| a.iter().all(|x| x.is_finite());
    if (use_pos && !finite(sp.pos)) || (use_vel && !finite(sp.vel_ned_m_s)) {
        return Err(Refused::Mask);
    }
    let heading_ned = frame::enu_yaw_to_ned(r.yaw_rad);
    let rotate_body = |v: [f64; 3]| -> Vector3<f64> {
        let (s, c) = heading_ned.sin_cos();
        Vector3::new(v[0] * c - v[1] * s, v[0] * s + v[1] * c, v[2])
    };
    let (pos_enu, vel_enu) = match sp.frame {
        // LOCAL_NED: from the EKF origin; BODY_NED: velocity along the heading.
        1 | 8 => (
            r.frame.ned_to_world(Vector3::from(sp.pos)),
            frame::ned_to_enu(if sp.frame == 8 { rotate_body(sp.vel_ned_m_s) } else { Vector3::from(sp.vel_ned_m_s) }),
        ),
        // LOCAL_OFFSET_NED: from the vehicle; BODY_OFFSET_NED: from the vehicle, along the heading.
        7 | 9 => {
            let off = if sp.frame == 9 { rotate_body(sp.pos) } else { Vector3::from(sp.pos) };
            let vel = if sp.frame == 9 { rotate_body(sp.vel_ned_m_s) } else { Vector3::from(sp.vel_ned_m_s) };
            (r.pos_m + frame::ned_to_enu(off), frame::ned_to_enu(vel))
        }
        // GLOBAL / GLOBAL_INT (AMSL), RELATIVE_ALT (above home), TERRAIN_ALT (above the flat ground).
        0 | 3 | 5 | 6 | 10 | 11 => {
            let g = Geodetic { lat_deg: sp.pos[0] * 1e-7, lon_deg: sp.pos[1] * 1e-7, alt_m: r.origin.alt_m };
            let mut p = r.origin.geodetic_to_enu(g);
            p.z = match sp.frame {
                0 | 5 => sp.pos[2] - r.origin.alt_m,
                3 | 6 => r.home_m.z + sp.pos[2],
                _ => sp.pos[2],
            };
            if matches!(sp.frame, 10 | 11) && use_pos && use_vel {
                return Err(Refused::Frame);
            }
            (p, frame::ned_to_enu(Vector3::from(sp.vel_ned_m_s)))
        }
        _ => return Err(Refused::Frame),
    };
    let keep_z = |mut p: Vector3<f64>| {
        if kind == VehicleKind::Ugv {
            p.z = r.pos_m.z;
        }
        p
    };
    let planar = |mut v: Vector3<f64>| {
        if kind == VehicleKind::Ugv {
            v.z = 0.0;
        }
        v
    };
    match (use_pos, use_vel) {
        (true, false) => Ok(GuidedTarget::Position { pos_m: keep_z(pos_enu), yaw_rad: yaw }),
        (true, true) => Ok(GuidedTarget::Track { pos_m: keep_z(pos_enu), vel_m_s: planar(vel_enu), yaw_rad: yaw, set_us: now_us }),
        (false, true) => Ok(GuidedTarget::Velocity { vel_m_s: planar(vel_enu), yaw_rad: yaw, yaw_rate_rad_s: yaw_rate, set_us: now_us }),
        (false, false) if yaw.is_some() || yaw_rate.is_some() => {
            // Yaw alone: hold here and turn (a rate turns until the timeout).
            match yaw_rate {
                Some(_) if yaw.is_none() => {
                    Ok(GuidedTarget::Velocity { vel_m_s: Vector3::zeros(), yaw_rad: None, yaw_rate_rad_s: yaw_rate, set_us: now_us })
                }
                _ => Ok(GuidedTarget::Hold { pos_m: r.pos_m, yaw_rad: yaw }),
            }
        }
        (false, false) => Err(Refused::Mask),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference() -> Reference {
        Reference {
            pos_m: Vector3::new(1.0, 2.0, 3.0),
            yaw_rad: 0.0,
            home_m: Vector3::zeros(),
            frame: LocalFrame { origin_enu: Vector3::zeros() },
            origin: GeoOrigin::default(),
        }
    }

    fn sp(frame: u8, type_mask: u16, pos: [f64; 3], vel: [f64; 3]) -> Setpoint {
        Setpoint { frame, type_mask, pos, vel_ned_m_s: vel, yaw_ned_rad: 0.0, yaw_rate_ned_rad_s: 0.0 }
    }

    #[test]
    fn position_only_3576_in_local_ned_becomes_enu() {
        let t = interpret(VehicleKind::Multicopter, &sp(1, 3576, [10.0, 5.0, -3.0], [0.0; 3]), &reference(), 0).unwrap();
        assert_eq!(t, GuidedTarget::Position { pos_m: Vector3::new(5.0, 10.0, 3.0), yaw_rad: None });
    }

    #[test]
    fn position_and_velocity_3520_is_a_track() {
        let t = interpret(VehicleKind::Multicopter, &sp(1, 3520, [10.0, 5.0, -3.0], [1.0, 2.0, -0.5]), &reference(), 9).unwrap();
        assert_eq!(t, GuidedTarget::Track { pos_m: Vector3::new(5.0, 10.0, 3.0), vel_m_s: Vector3::new(2.0, 1.0, 0.5), yaw_rad: None, set_us: 9 });
    }

    #[test]
    fn velocity_only_3527_and_body_frame_rotation() {
        let mut r = reference();
        r.yaw_rad = 0.0; // facing east: body forward = east
        let t = interpret(VehicleKind::Multicopter, &sp(8, 3527, [0.0; 3], [1.0, 0.0, 0.0]), &r, 7).unwrap();
        match t {
            GuidedTarget::Velocity { vel_m_s, set_us, .. } => {
                assert!((vel_m_s - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-9, "{vel_m_s:?}");
                assert_eq!(set_us, 7);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn partial_groups_acceleration_and_unknown_frames_are_refused() {
        let k = VehicleKind::Multicopter;
        assert_eq!(interpret(k, &sp(1, 3576 | 1, [0.0; 3], [0.0; 3]), &reference(), 0), Err(Refused::Mask));
        assert_eq!(interpret(k, &sp(1, 3135, [0.0; 3], [0.0; 3]), &reference(), 0), Err(Refused::Mask));
        assert_eq!(interpret(k, &sp(2, 3576, [0.0; 3], [0.0; 3]), &reference(), 0), Err(Refused::Frame));
    }

    #[test]
    fn rover_masks_without_z_and_sideways_velocity() {
        let k = VehicleKind::Ugv;
        let t = interpret(k, &sp(1, 3580, [0.0, 4.0, 0.0], [0.0; 3]), &reference(), 0).unwrap();
        assert_eq!(t, GuidedTarget::Position { pos_m: Vector3::new(4.0, 0.0, 3.0), yaw_rad: None });
        let t = interpret(k, &sp(1, 3559, [0.0; 3], [0.0, 1.0, 0.0]), &reference(), 0).unwrap();
        assert!(matches!(t, GuidedTarget::Velocity { vel_m_s, .. } if (vel_m_s - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-9));
    }

    #[test]
    fn local_positions_are_from_the_ekf_origin_and_offsets_from_the_vehicle() {
        let mut r = reference();
        r.frame = LocalFrame { origin_enu: Vector3::new(20.0, 0.0, 0.0) };
        let t = interpret(VehicleKind::Multicopter, &sp(1, 3576, [10.0, 5.0, -3.0], [0.0; 3]), &r, 0).unwrap();
        assert_eq!(t, GuidedTarget::Position { pos_m: Vector3::new(25.0, 10.0, 3.0), yaw_rad: None });
        let t = interpret(VehicleKind::Multicopter, &sp(7, 3576, [1.0, 0.0, 0.0], [0.0; 3]), &r, 0).unwrap();
        assert_eq!(t, GuidedTarget::Position { pos_m: Vector3::new(1.0, 3.0, 3.0), yaw_rad: None });
    }

    #[test]
    fn relative_altitude_global_target() {
        let r = reference();
        let g = r.origin.enu_to_geodetic(Vector3::new(3.0, 4.0, 0.0));
        let s = sp(6, 3576, [g.lat_deg * 1e7, g.lon_deg * 1e7, 5.0], [0.0; 3]);
        match interpret(VehicleKind::Multicopter, &s, &r, 0).unwrap() {
            GuidedTarget::Position { pos_m, .. } => assert!((pos_m - Vector3::new(3.0, 4.0, 5.0)).norm() < 0.02, "{pos_m:?}"),
            other => panic!("{other:?}"),
        }
    }
}
