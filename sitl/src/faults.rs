//! Faults injected in simulated time: `--fault KIND:VEHICLE@START[+DURATION][=VALUE]`
//! parsed into [`FaultSpec`]s, then into a [`FaultSchedule`], a timeline of
//! parameter changes (the same SIM_ parameters a GCS can set with PARAM_SET)
//! that [`crate::Simulation`] applies as its clock passes them. Pure: no clock,
//! no I/O, so it works in lockstep and in real time alike.

use std::fmt;
use std::str::FromStr;

use serde::Serialize;
use world::{Scenario, VehicleKind};

/// The faults there are, and the parameter each one sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FaultKind {
    /// The UGV's drive fails: SIM_ENGINE_FAIL = 1 with SIM_ENGINE_MUL = VALUE (default 0).
    Drive,
    /// The UAV's gripper fails to grab: SIM_GRIP_FAIL = 1.
    Grip,
    /// The battery drains VALUE times as fast: SIM_BATT_DRAIN = VALUE.
    Battery,
    /// The GPS is lost: SIM_GPS1_ENABLE = 0.
    Gps,
    /// The link between the companion and the autopilot drops: SIM_LINK_DROP = DURATION.
    Link,
}

impl FaultKind {
    pub const ALL: [FaultKind; 5] = [FaultKind::Drive, FaultKind::Grip, FaultKind::Battery, FaultKind::Gps, FaultKind::Link];

    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Drive => "drive",
            FaultKind::Grip => "grip",
            FaultKind::Battery => "battery",
            FaultKind::Gps => "gps",
            FaultKind::Link => "link",
        }
    }

    /// The vehicle kind it applies to (None: any).
    fn only_for(self) -> Option<VehicleKind> {
        match self {
            FaultKind::Drive => Some(VehicleKind::Ugv),
            FaultKind::Grip => Some(VehicleKind::Multicopter),
            _ => None,
        }
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The accepted forms, for every error message.
pub const FAULT_FORMS: &str = "KIND:VEHICLE@START[+DURATION][=VALUE] with KIND drive (UGV; VALUE = SIM_ENGINE_MUL 0..1, default 0), \
grip (UAV), battery (VALUE = drain multiplier > 0, required), gps, link (DURATION required); START and DURATION in \
simulated seconds, e.g. drive:ugv@60, battery:uav@30=3, gps:uav@40+10, link:ugv@50+8";

/// A `--fault` that cannot be used: bad input (exit 2).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultError {
    #[error("--fault {spec}: {why}; expected {FAULT_FORMS}")]
    Syntax { spec: String, why: String },
    #[error("--fault {spec}: no vehicle `{vehicle}` (the scenario has {known})")]
    UnknownVehicle { spec: String, vehicle: String, known: String },
    #[error("--fault {spec}: a {kind} fault is for a {wants}, and `{vehicle}` is a {is}")]
    WrongVehicle { spec: String, kind: FaultKind, vehicle: String, wants: VehicleKind, is: VehicleKind },
}

/// One `--fault`.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultSpec {
    pub text: String,
    pub kind: FaultKind,
    pub vehicle: String,
    pub start_s: f64,
    pub duration_s: Option<f64>,
    pub value: Option<f64>,
}

fn seconds(t: &str) -> Option<f64> {
    t.trim().parse::<f64>().ok().filter(|v| v.is_finite() && *v >= 0.0)
}

impl FromStr for FaultSpec {
    type Err = FaultError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |why: &str| FaultError::Syntax { spec: s.to_string(), why: why.to_string() };
        let (kind, rest) = s.split_once(':').ok_or_else(|| bad("no `:` after the kind"))?;
        let kind = FaultKind::ALL.into_iter().find(|k| k.name() == kind.trim()).ok_or_else(|| bad("unknown kind"))?;
        let (vehicle, when) = rest.split_once('@').ok_or_else(|| bad("no `@START`"))?;
        let vehicle = vehicle.trim();
        if vehicle.is_empty() {
            return Err(bad("no vehicle"));
        }
        let (when, value) = match when.split_once('=') {
            Some((w, v)) => (w, Some(v.trim().parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| bad("VALUE is not a number"))?)),
            None => (when, None),
        };
        let (start, duration) = match when.split_once('+') {
            Some((a, d)) => (a, Some(seconds(d).filter(|d| *d > 0.0).ok_or_else(|| bad("DURATION must be a positive number of seconds"))?)),
            None => (when, None),
        };
        let start_s = seconds(start).ok_or_else(|| bad("START must be a non-negative number of seconds"))?;
        match (kind, value) {
            (FaultKind::Drive, Some(v)) if !(0.0..=1.0).contains(&v) => return Err(bad("a drive's VALUE (SIM_ENGINE_MUL) is 0..1")),
            (FaultKind::Battery, None) => return Err(bad("a battery fault needs =VALUE, the drain multiplier")),
            (FaultKind::Battery, Some(v)) if v <= 0.0 => return Err(bad("the drain multiplier must be positive")),
            (FaultKind::Grip | FaultKind::Gps | FaultKind::Link, Some(_)) => return Err(bad("this kind takes no VALUE")),
            _ => {}
        }
        if kind == FaultKind::Link && duration.is_none() {
            return Err(bad("a link fault needs +DURATION"));
        }
        Ok(FaultSpec { text: s.to_string(), kind, vehicle: vehicle.to_string(), start_s, duration_s: duration, value })
    }
}

/// One parameter change of the timeline.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamChange {
    pub at_us: u64,
    pub vehicle: usize,
    pub name: &'static str,
    pub value: f32,
}

/// The timeline of every `--fault`, in time order (stable for equal times).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaultSchedule {
    changes: Vec<ParamChange>,
    next: usize,
}

fn us(s: f64) -> u64 {
    (s * 1e6).round() as u64
}

impl FaultSchedule {
    /// Resolves each spec's vehicle in `scenario` and lays out its parameter changes.
    pub fn new(specs: &[FaultSpec], scenario: &Scenario) -> Result<FaultSchedule, FaultError> {
        let mut changes = Vec::new();
        for f in specs {
            let Some(i) = scenario.vehicle_index(&f.vehicle) else {
                let known = scenario.vehicles.iter().map(|v| v.name.as_str()).collect::<Vec<_>>().join(", ");
                return Err(FaultError::UnknownVehicle { spec: f.text.clone(), vehicle: f.vehicle.clone(), known });
            };
            let is = scenario.vehicles[i].kind;
            if let Some(wants) = f.kind.only_for().filter(|w| *w != is) {
                return Err(FaultError::WrongVehicle { spec: f.text.clone(), kind: f.kind, vehicle: f.vehicle.clone(), wants, is });
            }
            let start = us(f.start_s);
            let end = f.duration_s.map(|d| us(f.start_s + d));
            let mut at = |at_us: u64, name: &'static str, value: f64| changes.push(ParamChange { at_us, vehicle: i, name, value: value as f32 });
            match f.kind {
                FaultKind::Drive => {
                    at(start, "SIM_ENGINE_MUL", f.value.unwrap_or(0.0));
                    at(start, "SIM_ENGINE_FAIL", 1.0);
                    if let Some(e) = end {
                        at(e, "SIM_ENGINE_FAIL", 0.0);
                    }
                }
                FaultKind::Grip => {
                    at(start, "SIM_GRIP_FAIL", 1.0);
                    if let Some(e) = end {
                        at(e, "SIM_GRIP_FAIL", 0.0);
                    }
                }
                FaultKind::Battery => {
                    at(start, "SIM_BATT_DRAIN", f.value.unwrap_or(1.0));
                    if let Some(e) = end {
                        at(e, "SIM_BATT_DRAIN", 1.0);
                    }
                }
                FaultKind::Gps => {
                    at(start, "SIM_GPS1_ENABLE", 0.0);
                    if let Some(e) = end {
                        at(e, "SIM_GPS1_ENABLE", 1.0);
                    }
                }
                // The autopilot brings the link back itself after SIM_LINK_DROP seconds.
                FaultKind::Link => at(start, "SIM_LINK_DROP", f.duration_s.unwrap_or(0.0)),
            }
        }
        changes.sort_by_key(|c| c.at_us);
        Ok(FaultSchedule { changes, next: 0 })
    }

    pub fn is_empty(&self) -> bool {
        self.changes.is_empty()
    }

    /// The changes due by `now_us` that have not been handed out yet.
    pub fn due(&mut self, now_us: u64) -> &[ParamChange] {
        let from = self.next;
        while self.next < self.changes.len() && self.changes[self.next].at_us <= now_us {
            self.next += 1;
        }
        &self.changes[from..self.next]
    }
}

/// A fault starting or ending on a vehicle (whatever set its parameter).
#[derive(Debug, Clone, PartialEq)]
pub struct FaultEvent {
    pub kind: FaultKind,
    pub started: bool,
    pub at_us: u64,
    /// The fault's figure: SIM_ENGINE_MUL, the drain multiplier, the link's seconds.
    pub value: Option<f64>,
}

/// A fault in the summary.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FaultRecord {
    pub kind: String,
    pub vehicle: String,
    pub start_s: f64,
    /// None while it lasts.
    pub end_s: Option<f64>,
    pub value: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(s: &str) -> FaultSpec {
        s.parse().unwrap()
    }

    #[test]
    fn the_documented_examples_parse() {
        assert_eq!(spec("drive:ugv@60"), FaultSpec { text: "drive:ugv@60".into(), kind: FaultKind::Drive, vehicle: "ugv".into(), start_s: 60.0, duration_s: None, value: None });
        let b = spec("battery:uav@30=3");
        assert_eq!((b.kind, b.start_s, b.value), (FaultKind::Battery, 30.0, Some(3.0)));
        let g = spec("gps:uav@40+10");
        assert_eq!((g.kind, g.start_s, g.duration_s), (FaultKind::Gps, 40.0, Some(10.0)));
        assert_eq!(spec("link:ugv@50+8").duration_s, Some(8.0));
        assert_eq!(spec("grip:uav@0").kind, FaultKind::Grip);
        assert_eq!(spec("drive:ugv@1.5+2=0.5").value, Some(0.5));
    }

    #[test]
    fn bad_specs_say_which_forms_are_accepted() {
        for bad in ["", "drive", "drive:ugv", "motor:ugv@1", "drive:@1", "drive:ugv@-1", "drive:ugv@x", "gps:uav@1+0", "battery:uav@1", "battery:uav@1=0", "drive:ugv@1=2", "grip:uav@1=1", "link:ugv@5", "gps:uav@1=x"] {
            let e = bad.parse::<FaultSpec>().unwrap_err().to_string();
            assert!(e.starts_with(&format!("--fault {bad}:")) && e.contains("KIND:VEHICLE@START") && !e.contains('\n'), "{bad}: {e}");
        }
    }

    #[test]
    fn the_schedule_is_a_timeline_of_parameter_changes_checked_against_the_scenario() {
        let s = Scenario::builtin();
        let specs = [spec("gps:uav@40+10"), spec("drive:ugv@5"), spec("link:ugv@50+8")];
        let mut t = FaultSchedule::new(&specs, &s).unwrap();
        assert!(t.due(4_999_999).is_empty());
        let first: Vec<_> = t.due(5_000_000).iter().map(|c| (c.vehicle, c.name, c.value)).collect();
        assert_eq!(first, vec![(1, "SIM_ENGINE_MUL", 0.0), (1, "SIM_ENGINE_FAIL", 1.0)]);
        assert!(t.due(5_000_000).is_empty(), "each change once");
        let rest: Vec<_> = t.due(u64::MAX).iter().map(|c| (c.at_us, c.vehicle, c.name, c.value)).collect();
        assert_eq!(rest, vec![(40_000_000, 0, "SIM_GPS1_ENABLE", 0.0), (50_000_000, 0, "SIM_GPS1_ENABLE", 1.0), (50_000_000, 1, "SIM_LINK_DROP", 8.0)]);
        let e = FaultSchedule::new(&[spec("drive:uav@1")], &s).unwrap_err().to_string();
        assert!(e.contains("for a ugv") && e.contains("`uav` is a multicopter"), "{e}");
        let e = FaultSchedule::new(&[spec("gps:boat@1")], &s).unwrap_err().to_string();
        assert!(e.contains("no vehicle `boat`") && e.contains("uav, ugv"), "{e}");
    }
}
