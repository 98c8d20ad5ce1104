//! Where and when each vehicle boots: `--boot-offset NAME=DX,DY` moves a
//! vehicle's start (and with it its EKF origin) off the scenario's, and
//! [`BootTimes`] says when, after boot, its GPS gets a fix, its EKF sets the
//! origin and its position estimate is good enough to arm. [`ParamSetting`] is
//! `--param [VEHICLE.]NAME=VALUE`, a parameter set at boot (as ArduPilot SITL's
//! defaults file); `Simulation::apply_params` applies it.

use std::collections::HashSet;
use std::str::FromStr;

use nalgebra::Vector3;
use world::Scenario;

/// `NAME=DX,DY`: vehicle NAME boots DX m east and DY m north of its scenario start.
#[derive(Debug, Clone, PartialEq)]
pub struct BootOffset {
    pub vehicle: String,
    pub east_m: f64,
    pub north_m: f64,
}

/// A `--boot-offset` that cannot be applied: bad input, like a bad `--set`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BootError {
    #[error("--boot-offset {0}: expected NAME=DX,DY (metres east and north), e.g. uav=20,0")]
    Syntax(String),
    #[error("--boot-offset {name}: no such vehicle (the scenario has {known})")]
    UnknownVehicle { name: String, known: String },
    #[error("--boot-offset {0}: given twice")]
    Twice(String),
    #[error("--boot-offset {name}: the boot point ({x:.2}, {y:.2}) is {why}")]
    NotFree { name: String, x: f64, y: f64, why: String },
}

impl FromStr for BootOffset {
    type Err = BootError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || BootError::Syntax(s.to_string());
        let (name, xy) = s.split_once('=').ok_or_else(bad)?;
        let (dx, dy) = xy.split_once(',').ok_or_else(bad)?;
        let number = |t: &str| t.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(bad);
        let name = name.trim();
        if name.is_empty() {
            return Err(bad());
        }
        Ok(BootOffset { vehicle: name.to_string(), east_m: number(dx)?, north_m: number(dy)? })
    }
}

/// Moves each named vehicle's start by its offset: it stands and boots there.
/// The new point must be inside the bounds and clear of the obstacles by the
/// vehicle's radius, as a scenario's starts must. On an error nothing moves.
pub fn apply_boot_offsets(scenario: &mut Scenario, offsets: &[BootOffset]) -> Result<(), BootError> {
    let mut seen = HashSet::new();
    let mut moves = Vec::with_capacity(offsets.len());
    for o in offsets {
        if !seen.insert(o.vehicle.as_str()) {
            return Err(BootError::Twice(o.vehicle.clone()));
        }
        let Some(i) = scenario.vehicle_index(&o.vehicle) else {
            let known = scenario.vehicles.iter().map(|v| v.name.as_str()).collect::<Vec<_>>().join(", ");
            return Err(BootError::UnknownVehicle { name: o.vehicle.clone(), known });
        };
        let v = &scenario.vehicles[i];
        let p = v.start + Vector3::new(o.east_m, o.north_m, 0.0);
        let not_free = |why: String| BootError::NotFree { name: o.vehicle.clone(), x: p.x, y: p.y, why };
        if !scenario.bounds.contains(p) {
            return Err(not_free("outside the bounds".into()));
        }
        if scenario.obstacle_distance(p) < v.radius {
            return Err(not_free(format!("within {} m (its radius) of an obstacle", v.radius)));
        }
        moves.push((i, p));
    }
    for (i, p) in moves {
        scenario.vehicles[i].start = p;
    }
    Ok(())
}

/// `--param [VEHICLE.]NAME=VALUE`: parameter NAME of VEHICLE (without it: of every
/// vehicle that has one) set to VALUE at boot.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSetting {
    pub text: String,
    pub vehicle: Option<String>,
    pub name: String,
    pub value: f32,
}

/// A `--param` that cannot be applied: bad input, like a bad `--set`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("--param {0}: expected [VEHICLE.]NAME=VALUE with a number, e.g. BATT_FS_LOW_ACT=2 or uav.BATT_LOW_MAH=1500")]
    Syntax(String),
    #[error("--param {text}: no vehicle `{vehicle}` (the scenario has {known})")]
    UnknownVehicle { text: String, vehicle: String, known: String },
    #[error("--param {text}: unknown parameter `{name}` ({whose} no such parameter)")]
    Unknown { text: String, name: String, whose: String },
}

impl FromStr for ParamSetting {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || ParamError::Syntax(s.to_string());
        let (key, value) = s.split_once('=').ok_or_else(bad)?;
        let value = value.trim().parse::<f32>().ok().filter(|v| v.is_finite()).ok_or_else(bad)?;
        let (vehicle, name) = match key.trim().split_once('.') {
            Some((v, n)) => (Some(v.trim().to_string()), n.trim()),
            None => (None, key.trim()),
        };
        if name.is_empty() || vehicle.as_deref() == Some("") {
            return Err(bad());
        }
        Ok(ParamSetting { text: s.to_string(), vehicle, name: name.to_string(), value })
    }
}

/// Simulated seconds from boot to each step of the navigation start-up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BootTimes {
    /// The GPS has a 3D fix: GLOBAL_POSITION_INT and GPS_RAW_INT give the place
    /// (before it, lat = lon = 0).
    pub fix_s: f64,
    /// The EKF sets its origin at the boot point: GPS_GLOBAL_ORIGIN and
    /// HOME_POSITION are sent and LOCAL_POSITION_NED starts.
    pub origin_s: f64,
    /// The EKF uses the GPS: arming no longer fails with "Need Position Estimate".
    pub armable_s: f64,
}

impl BootTimes {
    /// `--fix-delay`'s default.
    pub const DEFAULT_FIX_DELAY_S: f64 = 1.0;

    /// Fix, origin and a usable estimate all `delay_s` after boot.
    pub fn after(delay_s: f64) -> BootTimes {
        BootTimes { fix_s: delay_s, origin_s: delay_s, armable_s: delay_s }
    }

    /// As a real ArduPilot SITL booted (`../data/ardupilot/`): GPS fix at
    /// about 10 s, EKF origin at 20 s, arming possible at about 40 s.
    pub fn ardupilot() -> BootTimes {
        BootTimes { fix_s: 10.0, origin_s: 20.0, armable_s: 40.0 }
    }
}

impl Default for BootTimes {
    fn default() -> Self {
        BootTimes::after(BootTimes::DEFAULT_FIX_DELAY_S)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_parse_and_move_the_start() {
        let o: BootOffset = "uav=20,-1.5".parse().unwrap();
        assert_eq!(o, BootOffset { vehicle: "uav".into(), east_m: 20.0, north_m: -1.5 });
        for bad in ["uav", "uav=1", "uav=x,0", "=1,2", "uav=1,inf"] {
            assert!(matches!(bad.parse::<BootOffset>(), Err(BootError::Syntax(_))), "{bad}");
        }
        let mut s = Scenario::builtin();
        let start = s.vehicles[0].start;
        apply_boot_offsets(&mut s, &[o]).unwrap();
        assert_eq!(s.vehicles[0].start, start + Vector3::new(20.0, -1.5, 0.0));
    }

    #[test]
    fn param_settings_parse_with_or_without_a_vehicle() {
        let p: ParamSetting = "BATT_FS_LOW_ACT=2".parse().unwrap();
        assert_eq!((p.vehicle, p.name.as_str(), p.value), (None, "BATT_FS_LOW_ACT", 2.0));
        let p: ParamSetting = "uav.BATT_LOW_MAH = 1500".parse().unwrap();
        assert_eq!((p.vehicle.as_deref(), p.name.as_str(), p.value), (Some("uav"), "BATT_LOW_MAH", 1500.0));
        for bad in ["X", "X=", "X=y", "=1", ".X=1", "uav.=1", "X=nan"] {
            assert!(matches!(bad.parse::<ParamSetting>(), Err(ParamError::Syntax(_))), "{bad}");
        }
    }

    #[test]
    fn unknown_repeated_or_blocked_offsets_are_refused() {
        let mut s = Scenario::builtin();
        let e = apply_boot_offsets(&mut s, &["ufo=1,0".parse().unwrap()]).unwrap_err();
        assert_eq!(e.to_string(), "--boot-offset ufo: no such vehicle (the scenario has uav, ugv)");
        let twice = ["uav=1,0".parse().unwrap(), "uav=2,0".parse().unwrap()];
        assert_eq!(apply_boot_offsets(&mut s, &twice), Err(BootError::Twice("uav".into())));
        // uav starts at (3, 5.5): crates_a is at x 6..8, y 8..12; the bounds end at x 0.
        assert!(matches!(apply_boot_offsets(&mut s, &["uav=4,4".parse().unwrap()]), Err(BootError::NotFree { .. })));
        assert!(matches!(apply_boot_offsets(&mut s, &["uav=-5,0".parse().unwrap()]), Err(BootError::NotFree { .. })));
    }
}
