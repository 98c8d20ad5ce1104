//! Frame conversions, in exactly one place.
//!
//! Scenario files and everything in this workspace use local ENU (x east,
//! y north, z up). MAVLink's local frames are NED (x north, y east, z down);
//! its global frames are WGS-84 latitude/longitude. Nothing outside this
//! module swaps axes or flips signs.

use nalgebra::Vector3;

/// ENU → NED for a position or velocity vector.
pub fn enu_to_ned(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// NED → ENU for a position or velocity vector.
pub fn ned_to_enu(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// ENU → NED in MAVLink's single precision, as `[x, y, z]` (north, east, down)
/// for the fields of LOCAL_POSITION_NED, SET_POSITION_TARGET_LOCAL_NED and kin.
pub fn enu_to_ned_f32(v: Vector3<f64>) -> [f32; 3] {
    let n = enu_to_ned(v);
    [n.x as f32, n.y as f32, n.z as f32]
}

/// MAVLink's single-precision NED `[x, y, z]` → ENU.
pub fn ned_f32_to_enu([x, y, z]: [f32; 3]) -> Vector3<f64> {
    ned_to_enu(Vector3::new(x as f64, y as f64, z as f64))
}

/// ENU yaw (counter-clockwise from east, radians) → NED heading (clockwise from north).
pub fn enu_yaw_to_ned(yaw_enu_rad: f64) -> f64 {
    wrap_pi(std::f64::consts::FRAC_PI_2 - yaw_enu_rad)
}

/// NED heading (clockwise from north, radians) → ENU yaw.
pub fn ned_yaw_to_enu(yaw_ned_rad: f64) -> f64 {
    wrap_pi(std::f64::consts::FRAC_PI_2 - yaw_ned_rad)
}

/// NED yaw rate (clockwise positive) → ENU yaw rate (counter-clockwise positive).
pub fn ned_yaw_rate_to_enu(rate_ned_rad_s: f64) -> f64 {
    -rate_ned_rad_s
}

/// The attitude of an FLU body (x forward, y left, z up) in ENU, as roll,
/// pitch and yaw → that of the FRD body (x forward, y right, z down) in NED:
/// roll keeps its sign, pitch flips, yaw becomes a heading.
pub fn flu_enu_to_frd_ned_euler(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> (f64, f64, f64) {
    (roll_rad, -pitch_rad, enu_yaw_to_ned(yaw_rad))
}

/// A body-axes vector (body rates) from FLU to FRD: y and z flip.
pub fn flu_to_frd(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.y, -v.z)
}

/// An angle wrapped into (-π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut r = a % two_pi;
    if r <= -std::f64::consts::PI {
        r += two_pi;
    } else if r > std::f64::consts::PI {
        r -= two_pi;
    }
    r
}

/// Mean Earth radius used by the flat-earth approximation, metres.
const EARTH_RADIUS_M: f64 = 6_378_137.0;

/// The geodetic point that local ENU (0, 0, 0) stands on.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeoOrigin {
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Altitude above mean sea level, metres.
    pub alt_m: f64,
}

impl Default for GeoOrigin {
    /// A quiet field near Zagreb, where the paper's lab is.
    fn default() -> Self {
        GeoOrigin { lat_deg: 45.8005, lon_deg: 15.9712, alt_m: 120.0 }
    }
}

/// A WGS-84 position: degrees and metres above mean sea level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geodetic {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

impl GeoOrigin {
    /// Local ENU → geodetic (flat earth; exact enough over a yard).
    pub fn enu_to_geodetic(&self, p: Vector3<f64>) -> Geodetic {
        let lat0 = self.lat_deg.to_radians();
        Geodetic {
            lat_deg: self.lat_deg + (p.y / EARTH_RADIUS_M).to_degrees(),
            lon_deg: self.lon_deg + (p.x / (EARTH_RADIUS_M * lat0.cos())).to_degrees(),
            alt_m: self.alt_m + p.z,
        }
    }

    /// Geodetic → local ENU, the inverse of [`GeoOrigin::enu_to_geodetic`].
    pub fn geodetic_to_enu(&self, g: Geodetic) -> Vector3<f64> {
        let lat0 = self.lat_deg.to_radians();
        Vector3::new(
            (g.lon_deg - self.lon_deg).to_radians() * EARTH_RADIUS_M * lat0.cos(),
            (g.lat_deg - self.lat_deg).to_radians() * EARTH_RADIUS_M,
            g.alt_m - self.alt_m,
        )
    }
}

/// A vehicle's local NED frame placed in the world: an autopilot's local
/// positions are relative to its EKF origin (where it got its first GPS fix),
/// which stands at `origin_enu` in the scenario's ENU frame. Positions go
/// through here; velocities only swap axes ([`ned_to_enu`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalFrame {
    /// The EKF origin in the scenario's ENU frame, metres.
    pub origin_enu: Vector3<f64>,
}

impl LocalFrame {
    /// The frame whose origin is `ekf_origin` (GPS_GLOBAL_ORIGIN), in the world anchored at `world`.
    pub fn from_geodetic(world: &GeoOrigin, ekf_origin: Geodetic) -> LocalFrame {
        LocalFrame { origin_enu: world.geodetic_to_enu(ekf_origin) }
    }

    /// A local NED position → the scenario's ENU.
    pub fn ned_to_world(&self, ned: Vector3<f64>) -> Vector3<f64> {
        self.origin_enu + ned_to_enu(ned)
    }

    /// A scenario ENU position → local NED.
    pub fn world_to_ned(&self, enu: Vector3<f64>) -> Vector3<f64> {
        enu_to_ned(enu - self.origin_enu)
    }

    /// MAVLink's single-precision local NED `[x, y, z]` → the scenario's ENU.
    pub fn ned_f32_to_world(&self, ned: [f32; 3]) -> Vector3<f64> {
        self.origin_enu + ned_f32_to_enu(ned)
    }

    /// A scenario ENU position → MAVLink's single-precision local NED `[x, y, z]`.
    pub fn world_to_ned_f32(&self, enu: Vector3<f64>) -> [f32; 3] {
        enu_to_ned_f32(enu - self.origin_enu)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ned_and_enu_are_inverse_and_swap_axes() {
        let enu = Vector3::new(1.0, 2.0, 3.0);
        let ned = enu_to_ned(enu);
        assert_eq!(ned, Vector3::new(2.0, 1.0, -3.0));
        assert_eq!(ned_to_enu(ned), enu);
        assert_eq!(enu_to_ned_f32(enu), [2.0, 1.0, -3.0]);
        assert_eq!(ned_f32_to_enu([2.0, 1.0, -3.0]), enu);
    }

    #[test]
    fn yaw_east_is_heading_ninety() {
        assert!((enu_yaw_to_ned(0.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((ned_yaw_to_enu(0.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        for a in [-3.0, -1.0, 0.0, 0.5, 3.1] {
            assert!((ned_yaw_to_enu(enu_yaw_to_ned(a)) - a).abs() < 1e-9);
        }
        assert_eq!(ned_yaw_rate_to_enu(0.5), -0.5);
    }

    #[test]
    fn flu_body_in_enu_is_frd_body_in_ned() {
        let (roll, pitch, heading) = flu_enu_to_frd_ned_euler(0.1, 0.2, 0.0);
        assert_eq!((roll, pitch), (0.1, -0.2));
        assert!((heading - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(flu_to_frd(Vector3::new(1.0, 2.0, 3.0)), Vector3::new(1.0, -2.0, -3.0));
    }

    #[test]
    fn geodetic_round_trip_within_a_millimetre() {
        let o = GeoOrigin::default();
        let p = Vector3::new(25.0, 70.0, 4.5);
        let g = o.enu_to_geodetic(p);
        assert!(g.lat_deg > o.lat_deg && g.lon_deg > o.lon_deg);
        assert!((o.geodetic_to_enu(g) - p).norm() < 1e-3);
    }

    #[test]
    fn a_local_frame_booted_off_the_origin_places_its_positions_in_the_world() {
        let world = GeoOrigin::default();
        let boot = Vector3::new(3.0, 5.5, 0.0);
        let f = LocalFrame::from_geodetic(&world, world.enu_to_geodetic(boot));
        assert!((f.origin_enu - boot).norm() < 1e-6);
        assert!((f.ned_to_world(Vector3::zeros()) - boot).norm() < 1e-6);
        let p = Vector3::new(10.0, 5.5, 3.0);
        assert!((f.ned_to_world(f.world_to_ned(p)) - p).norm() < 1e-9);
        let ned = f.world_to_ned_f32(p);
        assert!(ned.iter().zip([0.0, 7.0, -3.0]).all(|(a, b)| (a - b).abs() < 1e-6), "{ned:?}");
        assert!((f.ned_f32_to_world([0.0, 7.0, -3.0]) - p).norm() < 1e-6);
    }
}
