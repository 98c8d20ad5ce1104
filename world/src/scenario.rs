//! Scenario files: the yard, the valve and the vehicles (TOML, local ENU metres).
//!
//! The schema is documented in `world/scenarios/README.md`. Parsing goes
//! through a raw layer that keeps source spans, so every error names the file,
//! line and column; [`Scenario`] itself is plain data.

use std::collections::HashSet;
use std::fmt;
use std::path::Path;

use nalgebra::Vector3;
use serde::Deserialize;
use toml::Spanned;

use crate::frame::GeoOrigin;

/// The reference yard, embedded so the binaries run with no file at hand.
pub const VALVE_YARD_TOML: &str = include_str!("../scenarios/valve_yard.toml");

/// A whole scenario, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub bounds: Bounds,
    pub obstacles: Vec<Obstacle>,
    pub valve: Valve,
    /// In file order: vehicle i has MAVLink system id i + 1.
    pub vehicles: Vec<Vehicle>,
    /// Where local ENU (0, 0, 0) is on the Earth.
    pub origin: GeoOrigin,
}

/// The box the vehicles must stay in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub min: Vector3<f64>,
    pub max: Vector3<f64>,
}

impl Bounds {
    /// Whether `p` lies in the box (faces included).
    pub fn contains(&self, p: Vector3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] - 1e-9 && p[i] <= self.max[i] + 1e-9)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    pub name: String,
    pub shape: Shape,
    /// Marked `hidden = true`: in the world (the SITL collides with it) but not on the
    /// maps the companions start from (see [`Scenario::known_map`]).
    pub hidden: bool,
}

/// An obstacle's solid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// An axis-aligned box.
    Box { min: Vector3<f64>, max: Vector3<f64> },
    /// A cylinder of `radius` around the axis segment `from`–`to` (flat caps).
    Cylinder { from: Vector3<f64>, to: Vector3<f64>, radius: f64 },
}

impl Shape {
    /// The axis-aligned box that encloses the solid.
    pub fn aabb(&self) -> (Vector3<f64>, Vector3<f64>) {
        match *self {
            Shape::Box { min, max } => (min, max),
            Shape::Cylinder { from, to, radius } => {
                // Exact for the caps' discs: extent along axis i is r·sqrt(1 - d_i²).
                let d = (to - from).normalize();
                let ext = Vector3::from_fn(|i, _| radius * (1.0 - d[i] * d[i]).max(0.0).sqrt());
                (from.inf(&to) - ext, from.sup(&to) + ext)
            }
        }
    }

    /// Euclidean distance from `p` to the solid (0 inside).
    pub fn distance(&self, p: Vector3<f64>) -> f64 {
        match *self {
            Shape::Box { min, max } => {
                let outside = Vector3::from_fn(|i, _| (min[i] - p[i]).max(p[i] - max[i]).max(0.0));
                outside.norm()
            }
            Shape::Cylinder { from, to, radius } => {
                let axis = to - from;
                let len = axis.norm();
                let d = axis / len;
                let t = (p - from).dot(&d);
                let radial = ((p - from) - d * t).norm();
                let along = (t - len).max(-t).max(0.0);
                let across = (radial - radius).max(0.0);
                (along * along + across * across).sqrt()
            }
        }
    }
}

/// The valve and the points the mission needs near it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Valve {
    pub handle: Vector3<f64>,
    /// Where the UAV holds position to grip and turn it.
    pub grip_point: Vector3<f64>,
    /// Where the UGV can bring the UAV, next to the valve.
    pub ugv_goal: Vector3<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VehicleKind {
    Multicopter,
    Ugv,
}

impl fmt::Display for VehicleKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            VehicleKind::Multicopter => "multicopter",
            VehicleKind::Ugv => "ugv",
        })
    }
}

/// One vehicle and its energy figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    pub name: String,
    pub kind: VehicleKind,
    /// Start position, on the ground.
    pub start: Vector3<f64>,
    /// Horizontal extent for collision checks, metres.
    pub radius: f64,
    pub max_speed_m_s: f64,
    /// Acceleration limit for trajectories and the SITL's controllers.
    pub max_accel_m_s2: f64,
    /// E_UAV for a multicopter, E_UGV for a UGV.
    pub energy_per_m: f64,
    /// E'_UAV: energy per metre while carrying a UGV (multicopter only).
    pub energy_per_m_carrying: f64,
    /// Height of the deck a UAV lands on (UGV only; 0 for a multicopter).
    pub deck_height_m: f64,
    /// Mass used by the SITL's physics.
    pub mass_kg: f64,
    pub manipulation: Manipulation,
    /// The battery's capacity in the scenario's energy units (as `energy_per_m` × metres):
    /// the SITL's BATTERY_STATUS counts down from it.
    pub battery_energy: f64,
    /// How far the vehicle's obstacle sensor sees, metres (its companion uses it; 0 = blind).
    pub sensing_range_m: f64,
}

/// Fixed costs and durations of the multicopter's manipulation primitives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Manipulation {
    pub perch_cost: f64,
    pub release_cost: f64,
    pub grip_cost: f64,
    pub turn_cost: f64,
    pub perch_duration_s: f64,
    pub release_duration_s: f64,
    pub grip_duration_s: f64,
    pub turn_duration_s: f64,
}

/// Why a scenario was refused.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The reason is in the message (not a `source`), so it is printed once.
    #[error("cannot read {file}: {reason}")]
    Io { file: String, reason: std::io::Error },
    /// A syntax or schema error, or a value that makes no sense, at a place in the file.
    #[error("{file}:{line}:{column}: {message}")]
    Invalid { file: String, line: usize, column: usize, message: String },
    /// A `--set KEY=VALUE` override that names no key or has a bad value.
    #[error("--set {key}: {message}")]
    Override { key: String, message: String },
}

/// A `KEY=VALUE` override of one scenario key, e.g. `uav.energy_per_m_carrying=20`.
///
/// `KEY` is `<vehicle name>.<key>` for a vehicle's key, or `<table>.<key>` /
/// `<key>` for the top-level tables (`valve.grip_point`, `bounds.max`, `name`).
/// `VALUE` is a TOML value (`20`, `[1.0, 2.0, 0.0]`, `"text"`); a bare word is a string.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    pub key: String,
    pub value: String,
}

impl std::str::FromStr for Override {
    type Err = ScenarioError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.split_once('=') {
            Some((k, v)) if !k.trim().is_empty() => {
                Ok(Override { key: k.trim().to_string(), value: v.trim().to_string() })
            }
            _ => Err(ScenarioError::Override {
                key: s.to_string(),
                message: "expected KEY=VALUE, e.g. uav.energy_per_m_carrying=20".into(),
            }),
        }
    }
}

const VEHICLE_KEYS: &[&str] = &[
    "name", "kind", "start", "radius", "max_speed", "max_accel", "energy_per_m",
    "energy_per_m_carrying", "deck_height", "mass", "perch_cost", "release_cost", "grip_cost",
    "turn_cost", "perch_duration", "release_duration", "grip_duration", "turn_duration",
    "battery_energy", "sensing_range_m",
];
/// An obstacle's keys, for `--set obstacle.<name>.<key>=VALUE`.
const OBSTACLE_KEYS: &[&str] = &["name", "shape", "min", "max", "from", "to", "radius", "hidden"];
/// Defaults of the keys the fault scenarios added (documented in `world/scenarios/README.md`).
pub const DEFAULT_BATTERY_ENERGY: f64 = 2000.0;
pub const DEFAULT_SENSING_RANGE_M: f64 = 8.0;
const TABLE_KEYS: &[(&str, &[&str])] = &[
    ("bounds", &["min", "max"]),
    ("valve", &["handle", "grip_point", "ugv_goal"]),
    ("origin", &["lat_deg", "lon_deg", "alt_m"]),
];

// ---- raw layer: what serde reads, with spans ---------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    bounds: RawBounds,
    #[serde(default)]
    obstacle: Vec<RawObstacle>,
    valve: RawValve,
    vehicle: Vec<RawVehicle>,
    #[serde(default)]
    origin: Option<GeoOrigin>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBounds {
    min: Spanned<[f64; 3]>,
    max: Spanned<[f64; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObstacle {
    name: Spanned<String>,
    shape: Spanned<String>,
    min: Option<Spanned<[f64; 3]>>,
    max: Option<Spanned<[f64; 3]>>,
    from: Option<Spanned<[f64; 3]>>,
    to: Option<Spanned<[f64; 3]>>,
    radius: Option<Spanned<f64>>,
    hidden: Option<Spanned<bool>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawValve {
    handle: Spanned<[f64; 3]>,
    grip_point: Spanned<[f64; 3]>,
    ugv_goal: Spanned<[f64; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVehicle {
    name: Spanned<String>,
    kind: Spanned<VehicleKind>,
    start: Spanned<[f64; 3]>,
    radius: Spanned<f64>,
    max_speed: Spanned<f64>,
    max_accel: Option<Spanned<f64>>,
    energy_per_m: Spanned<f64>,
    energy_per_m_carrying: Option<Spanned<f64>>,
    deck_height: Option<Spanned<f64>>,
    mass: Option<Spanned<f64>>,
    perch_cost: Option<Spanned<f64>>,
    release_cost: Option<Spanned<f64>>,
    grip_cost: Option<Spanned<f64>>,
    turn_cost: Option<Spanned<f64>>,
    perch_duration: Option<Spanned<f64>>,
    release_duration: Option<Spanned<f64>>,
    grip_duration: Option<Spanned<f64>>,
    turn_duration: Option<Spanned<f64>>,
    battery_energy: Option<Spanned<f64>>,
    sensing_range_m: Option<Spanned<f64>>,
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

/// Turns byte spans into `file:line:column` errors.
struct Source<'a> {
    file: &'a str,
    text: &'a str,
}

impl Source<'_> {
    fn at(&self, span: std::ops::Range<usize>, message: impl Into<String>) -> ScenarioError {
        let (line, column) = line_column(self.text, span.start);
        ScenarioError::Invalid { file: self.file.to_string(), line, column, message: message.into() }
    }
}

/// 1-based line and column (in characters) of a byte offset.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..text.floor_char_boundary(offset)];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

impl Scenario {
    /// The embedded reference yard (`valve_yard`).
    pub fn builtin() -> Scenario {
        Scenario::parse(VALVE_YARD_TOML, "valve_yard.toml (built in)")
            .expect("the embedded scenario is valid: checked by a unit test")
    }

    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        Scenario::load_with(path, &[])
    }

    /// Reads a scenario file and applies `--set` overrides before validating.
    pub fn load_with(path: &Path, overrides: &[Override]) -> Result<Scenario, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|reason| ScenarioError::Io { file: file.clone(), reason })?;
        Scenario::parse_with(&text, &file, overrides)
    }

    /// The file at `path`, or the built-in yard when `None`, with overrides applied.
    pub fn load_or_builtin(path: Option<&Path>, overrides: &[Override]) -> Result<Scenario, ScenarioError> {
        match path {
            Some(p) => Scenario::load_with(p, overrides),
            None => Scenario::parse_with(VALVE_YARD_TOML, "valve_yard.toml (built in)", overrides),
        }
    }

    /// Parses scenario text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
        Scenario::parse_with(text, file, &[])
    }

    /// Parses scenario text after applying overrides.
    pub fn parse_with(text: &str, file: &str, overrides: &[Override]) -> Result<Scenario, ScenarioError> {
        if overrides.is_empty() {
            return Scenario::parse_raw(text, file);
        }
        let edited = apply_overrides(text, file, overrides)?;
        Scenario::parse_raw(&edited, file).map_err(|e| match Scenario::parse_raw(text, file) {
            // The file alone is fine, so an override broke it: say which.
            Ok(_) => ScenarioError::Override {
                key: overrides.iter().map(|o| format!("{}={}", o.key, o.value)).collect::<Vec<_>>().join(" "),
                message: match e {
                    ScenarioError::Invalid { message, .. } => message,
                    other => other.to_string(),
                },
            },
            Err(original) => original,
        })
    }

    fn parse_raw(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
        let src = Source { file, text };
        let raw: RawScenario = toml::from_str(text).map_err(|e| {
            let span = e.span().unwrap_or(0..0);
            src.at(span, e.message().trim().to_string())
        })?;
        raw.validate(&src)
    }

    /// The vehicle called `name`.
    pub fn vehicle(&self, name: &str) -> Option<&Vehicle> {
        self.vehicles.iter().find(|v| v.name == name)
    }

    /// Vehicle index in file order (MAVLink system id − 1).
    pub fn vehicle_index(&self, name: &str) -> Option<usize> {
        self.vehicles.iter().position(|v| v.name == name)
    }

    /// The first vehicle of a kind.
    pub fn first_of_kind(&self, kind: VehicleKind) -> Option<&Vehicle> {
        self.vehicles.iter().find(|v| v.kind == kind)
    }

    /// Distance from `p` to the nearest obstacle (infinite in an empty yard).
    pub fn obstacle_distance(&self, p: Vector3<f64>) -> f64 {
        self.obstacles.iter().map(|o| o.shape.distance(p)).fold(f64::INFINITY, f64::min)
    }
}

impl RawScenario {
    fn validate(self, src: &Source<'_>) -> Result<Scenario, ScenarioError> {
        let bounds = Bounds { min: v3(*self.bounds.min.get_ref()), max: v3(*self.bounds.max.get_ref()) };
        if (0..3).any(|i| bounds.min[i] >= bounds.max[i]) {
            return Err(src.at(self.bounds.max.span(), "bounds: every component of max must exceed min"));
        }
        let mut obstacles = Vec::with_capacity(self.obstacle.len());
        let mut obstacle_names = HashSet::new();
        for o in self.obstacle {
            let name = o.name.get_ref().clone();
            if !obstacle_names.insert(name.clone()) {
                return Err(src.at(o.name.span(), format!("obstacle `{name}` is defined twice")));
            }
            let need = |f: Option<Spanned<[f64; 3]>>, key: &str| {
                f.ok_or_else(|| src.at(o.shape.span(), format!("obstacle `{name}`: shape `{}` needs `{key}`", o.shape.get_ref())))
            };
            let shape = match o.shape.get_ref().as_str() {
                "box" => {
                    let (min, max) = (need(o.min, "min")?, need(o.max, "max")?);
                    if (0..3).any(|i| min.get_ref()[i] >= max.get_ref()[i]) {
                        return Err(src.at(max.span(), format!("obstacle `{name}`: every component of max must exceed min")));
                    }
                    Shape::Box { min: v3(*min.get_ref()), max: v3(*max.get_ref()) }
                }
                "cylinder" => {
                    let (from, to) = (need(o.from, "from")?, need(o.to, "to")?);
                    let radius = o.radius.ok_or_else(|| src.at(o.shape.span(), format!("obstacle `{name}`: a cylinder needs `radius`")))?;
                    if !(*radius.get_ref() > 0.0) {
                        return Err(src.at(radius.span(), format!("obstacle `{name}`: radius must be positive")));
                    }
                    if (v3(*to.get_ref()) - v3(*from.get_ref())).norm() < 1e-9 {
                        return Err(src.at(to.span(), format!("obstacle `{name}`: `from` and `to` must differ")));
                    }
                    Shape::Cylinder { from: v3(*from.get_ref()), to: v3(*to.get_ref()), radius: *radius.get_ref() }
                }
                other => return Err(src.at(o.shape.span(), format!("obstacle `{name}`: unknown shape `{other}` (expected `box` or `cylinder`)"))),
            };
            let (lo, hi) = shape.aabb();
            if !bounds.contains(lo) || !bounds.contains(hi) {
                return Err(src.at(o.name.span(), format!("obstacle `{name}` reaches outside the bounds")));
            }
            let hidden = o.hidden.as_ref().is_some_and(|h| *h.get_ref());
            obstacles.push(Obstacle { name, shape, hidden });
        }

        let free = |p: Vector3<f64>, clearance: f64, span: std::ops::Range<usize>, what: &str| -> Result<(), ScenarioError> {
            if !bounds.contains(p) {
                return Err(src.at(span, format!("{what} is outside the bounds")));
            }
            if let Some(o) = obstacles.iter().find(|o| o.shape.distance(p) < clearance.max(1e-9)) {
                return Err(src.at(span, format!("{what} is inside obstacle `{}` (or closer to it than {clearance} m)", o.name)));
            }
            Ok(())
        };

        let mut vehicles = Vec::with_capacity(self.vehicle.len());
        let mut names = HashSet::new();
        for v in self.vehicle {
            let name = v.name.get_ref().clone();
            if name.is_empty() || name.contains(['.', ' ', '=']) {
                return Err(src.at(v.name.span(), format!("vehicle name `{name}` must be non-empty, without spaces, dots or `=`")));
            }
            if !names.insert(name.clone()) {
                return Err(src.at(v.name.span(), format!("two vehicles are called `{name}`")));
            }
            let kind = *v.kind.get_ref();
            let positive = |f: &Spanned<f64>, key: &str| -> Result<f64, ScenarioError> {
                let x = *f.get_ref();
                if x > 0.0 && x.is_finite() { Ok(x) } else { Err(src.at(f.span(), format!("vehicle `{name}`: {key} must be positive"))) }
            };
            let non_negative = |f: Option<Spanned<f64>>, key: &str, default: f64| -> Result<f64, ScenarioError> {
                match f {
                    None => Ok(default),
                    Some(f) if *f.get_ref() >= 0.0 && f.get_ref().is_finite() => Ok(*f.get_ref()),
                    Some(f) => Err(src.at(f.span(), format!("vehicle `{name}`: {key} must not be negative"))),
                }
            };
            let radius = positive(&v.radius, "radius")?;
            let max_speed_m_s = positive(&v.max_speed, "max_speed")?;
            let max_accel_m_s2 = match &v.max_accel {
                Some(a) => positive(a, "max_accel")?,
                None => match kind { VehicleKind::Multicopter => 2.0, VehicleKind::Ugv => 1.0 },
            };
            let mass_kg = match &v.mass {
                Some(m) => positive(m, "mass")?,
                None => match kind { VehicleKind::Multicopter => 2.5, VehicleKind::Ugv => 12.0 },
            };
            let energy_per_m = non_negative(Some(v.energy_per_m.clone()), "energy_per_m", 0.0)?;
            let (energy_per_m_carrying, deck_height_m) = match kind {
                VehicleKind::Multicopter => {
                    let e = v.energy_per_m_carrying.clone().ok_or_else(|| src.at(v.kind.span(), format!("vehicle `{name}`: a multicopter needs energy_per_m_carrying")))?;
                    if let Some(d) = &v.deck_height {
                        return Err(src.at(d.span(), format!("vehicle `{name}`: deck_height is for a UGV")));
                    }
                    (non_negative(Some(e), "energy_per_m_carrying", 0.0)?, 0.0)
                }
                VehicleKind::Ugv => {
                    let d = v.deck_height.as_ref().ok_or_else(|| src.at(v.kind.span(), format!("vehicle `{name}`: a UGV needs deck_height")))?;
                    if let Some(e) = &v.energy_per_m_carrying {
                        return Err(src.at(e.span(), format!("vehicle `{name}`: energy_per_m_carrying is for a multicopter")));
                    }
                    (0.0, positive(d, "deck_height")?)
                }
            };
            let manipulation = Manipulation {
                perch_cost: non_negative(v.perch_cost, "perch_cost", 0.0)?,
                release_cost: non_negative(v.release_cost, "release_cost", 0.0)?,
                grip_cost: non_negative(v.grip_cost, "grip_cost", 0.0)?,
                turn_cost: non_negative(v.turn_cost, "turn_cost", 0.0)?,
                perch_duration_s: non_negative(v.perch_duration, "perch_duration", 1.0)?,
                release_duration_s: non_negative(v.release_duration, "release_duration", 1.0)?,
                grip_duration_s: non_negative(v.grip_duration, "grip_duration", 10.0)?,
                turn_duration_s: non_negative(v.turn_duration, "turn_duration", 15.0)?,
            };
            let battery_energy = match &v.battery_energy {
                Some(b) => positive(b, "battery_energy")?,
                None => DEFAULT_BATTERY_ENERGY,
            };
            let sensing_range_m = non_negative(v.sensing_range_m, "sensing_range_m", DEFAULT_SENSING_RANGE_M)?;
            let start = v3(*v.start.get_ref());
            free(start, radius, v.start.span(), &format!("vehicle `{name}`: start"))?;
            vehicles.push(Vehicle {
                name, kind, start, radius, max_speed_m_s, max_accel_m_s2, energy_per_m,
                energy_per_m_carrying, deck_height_m, mass_kg, manipulation, battery_energy,
                sensing_range_m,
            });
        }
        if vehicles.is_empty() {
            return Err(src.at(0..0, "the scenario has no [[vehicle]]"));
        }

        let valve = Valve {
            handle: v3(*self.valve.handle.get_ref()),
            grip_point: v3(*self.valve.grip_point.get_ref()),
            ugv_goal: v3(*self.valve.ugv_goal.get_ref()),
        };
        if !bounds.contains(valve.handle) {
            return Err(src.at(self.valve.handle.span(), "valve: handle is outside the bounds"));
        }
        let clearance_of = |kind: VehicleKind| vehicles.iter().filter(|v| v.kind == kind).map(|v| v.radius).fold(0.0, f64::max);
        free(valve.grip_point, clearance_of(VehicleKind::Multicopter), self.valve.grip_point.span(), "valve: grip_point")?;
        free(valve.ugv_goal, clearance_of(VehicleKind::Ugv), self.valve.ugv_goal.span(), "valve: ugv_goal")?;

        Ok(Scenario { name: self.name, bounds, obstacles, valve, vehicles, origin: self.origin.unwrap_or_default() })
    }
}

/// Applies `--set` overrides to the TOML text, keeping the rest of it (and its
/// line numbers) as it was.
fn apply_overrides(text: &str, file: &str, overrides: &[Override]) -> Result<String, ScenarioError> {
    let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e: toml_edit::TomlError| {
        let (line, column) = line_column(text, e.span().map_or(0, |s| s.start));
        ScenarioError::Invalid { file: file.to_string(), line, column, message: e.message().trim().to_string() }
    })?;
    for o in overrides {
        let bad = |message: String| ScenarioError::Override { key: o.key.clone(), message };
        let value: toml_edit::Value = match format!("v = {}", o.value).parse::<toml_edit::DocumentMut>() {
            Ok(d) => d.get("v").and_then(|i| i.as_value()).cloned().ok_or_else(|| bad("bad value".into()))?,
            Err(_) => toml_edit::Value::from(o.value.as_str()),
        };
        let (head, key) = match o.key.split_once('.') {
            Some((h, k)) => (Some(h), k),
            None => (None, o.key.as_str()),
        };
        match head {
            None if key == "name" => {
                doc["name"] = toml_edit::Item::Value(value);
            }
            None => return Err(bad(format!("unknown key; use <vehicle>.<key> or one of {}", known_keys()))),
            Some(table) if TABLE_KEYS.iter().any(|(t, _)| *t == table) => {
                let keys = TABLE_KEYS.iter().find(|(t, _)| *t == table).map(|(_, k)| *k).unwrap_or(&[]);
                if !keys.contains(&key) {
                    return Err(bad(format!("`{table}` has no key `{key}` (keys: {})", keys.join(", "))));
                }
                if doc.get(table).is_none() {
                    doc[table] = toml_edit::table();
                }
                doc[table][key] = toml_edit::Item::Value(value);
            }
            Some("obstacle") => {
                let Some((name, field)) = key.rsplit_once('.') else {
                    return Err(bad(format!("expected obstacle.<name>.<key> (keys: {})", OBSTACLE_KEYS.join(", "))));
                };
                if !OBSTACLE_KEYS.contains(&field) {
                    return Err(bad(format!("an obstacle has no key `{field}` (keys: {})", OBSTACLE_KEYS.join(", "))));
                }
                let tables = doc.get_mut("obstacle").and_then(|i| i.as_array_of_tables_mut());
                let found = tables.and_then(|ts| ts.iter_mut().find(|t| t.get("name").and_then(|n| n.as_str()) == Some(name)));
                let Some(t) = found else { return Err(bad(format!("no obstacle is called `{name}`"))) };
                t[field] = toml_edit::Item::Value(value);
            }
            Some(vehicle) => {
                if !VEHICLE_KEYS.contains(&key) {
                    return Err(bad(format!("a vehicle has no key `{key}` (keys: {})", VEHICLE_KEYS.join(", "))));
                }
                let tables = doc.get_mut("vehicle").and_then(|i| i.as_array_of_tables_mut());
                let Some(tables) = tables else { return Err(bad("the scenario has no [[vehicle]]".into())) };
                let Some(t) = tables.iter_mut().find(|t| t.get("name").and_then(|n| n.as_str()) == Some(vehicle)) else {
                    return Err(bad(format!("no vehicle or table is called `{vehicle}`; {}", known_keys())));
                };
                t[key] = toml_edit::Item::Value(value);
            }
        }
    }
    Ok(doc.to_string())
}

fn known_keys() -> String {
    let tables: Vec<String> = TABLE_KEYS.iter().map(|(t, k)| format!("{t}.{{{}}}", k.join(","))).collect();
    format!("tables: name, {}, obstacle.<name>.{{{}}}", tables.join(", "), OBSTACLE_KEYS.join(","))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        Scenario::parse(text, "t.toml").unwrap_err().to_string()
    }

    #[test]
    fn builtin_yard_parses_with_its_vehicles_in_order() {
        let s = Scenario::builtin();
        assert_eq!(s.name, "valve_yard");
        assert_eq!(s.obstacles.len(), 7);
        assert_eq!(s.vehicles[0].name, "uav");
        assert_eq!(s.vehicles[0].kind, VehicleKind::Multicopter);
        assert_eq!(s.vehicles[1].kind, VehicleKind::Ugv);
        assert_eq!(s.vehicles[1].deck_height_m, 0.35);
        assert_eq!(s.vehicles[0].manipulation.turn_duration_s, 15.0);
        assert_eq!(s.valve.ugv_goal, Vector3::new(26.5, 3.0, 0.0));
    }

    #[test]
    fn unknown_key_points_at_its_line() {
        let text = VALVE_YARD_TOML.replace("max_speed = 1.0", "max_sped = 1.0");
        let e = err(&text);
        let line = VALVE_YARD_TOML.lines().position(|l| l.starts_with("max_speed = 1.0")).unwrap() + 1;
        assert!(e.starts_with(&format!("t.toml:{line}:")), "{e}");
        assert!(e.contains("max_sped"), "{e}");
    }

    #[test]
    fn obstacle_outside_bounds_is_refused() {
        let e = err(&VALVE_YARD_TOML.replace("max = [28.5, 8.0, 4.0]", "max = [31.0, 8.0, 4.0]"));
        assert!(e.contains("valve_wall") && e.contains("outside the bounds"), "{e}");
    }

    #[test]
    fn start_inside_obstacle_is_refused_with_position() {
        let e = err(&VALVE_YARD_TOML.replace("start = [3.0, 3.0, 0.0]", "start = [7.0, 10.0, 0.0]"));
        assert!(e.contains("inside obstacle `crates_a`"), "{e}");
        assert!(e.starts_with("t.toml:"), "{e}");
    }

    #[test]
    fn non_positive_radius_and_speed_are_refused() {
        assert!(err(&VALVE_YARD_TOML.replace("radius = 0.4", "radius = 0.0")).contains("radius must be positive"));
        assert!(err(&VALVE_YARD_TOML.replace("max_speed = 2.0", "max_speed = -2.0")).contains("max_speed must be positive"));
    }

    #[test]
    fn two_vehicles_with_one_name_are_refused() {
        let e = err(&VALVE_YARD_TOML.replace("name = \"ugv\"", "name = \"uav\""));
        assert!(e.contains("two vehicles are called `uav`"), "{e}");
    }

    #[test]
    fn goal_inside_obstacle_is_refused() {
        let e = err(&VALVE_YARD_TOML.replace("ugv_goal = [26.5, 3.0, 0.0]", "ugv_goal = [28.2, 3.0, 0.0]"));
        assert!(e.contains("ugv_goal") && e.contains("valve_wall"), "{e}");
    }

    #[test]
    fn truncated_file_gives_a_line_and_column() {
        let cut = &VALVE_YARD_TOML[..VALVE_YARD_TOML.find("radius = 0.3").unwrap() + 8];
        let e = err(cut);
        assert!(e.starts_with("t.toml:"), "{e}");
    }

    #[test]
    fn overrides_change_a_vehicle_key_and_refuse_unknown_ones() {
        let o: Override = "uav.energy_per_m_carrying=20".parse().unwrap();
        let s = Scenario::parse_with(VALVE_YARD_TOML, "t", &[o]).unwrap();
        assert_eq!(s.vehicle("uav").unwrap().energy_per_m_carrying, 20.0);
        let o: Override = "valve.grip_point=[26.0, 3.0, 1.5]".parse().unwrap();
        let s = Scenario::parse_with(VALVE_YARD_TOML, "t", &[o]).unwrap();
        assert_eq!(s.valve.grip_point, Vector3::new(26.0, 3.0, 1.5));
        for bad in ["uav.energy=3", "boat.radius=1", "speed=2", "valve.knob=1"] {
            let o: Override = bad.parse().unwrap();
            let e = Scenario::parse_with(VALVE_YARD_TOML, "t", &[o]).unwrap_err();
            assert!(matches!(e, ScenarioError::Override { .. }), "{bad}: {e}");
        }
        assert!("novalue".parse::<Override>().is_err());
    }

    #[test]
    fn bad_override_value_type_is_a_clear_error() {
        let o: Override = "ugv.radius=wide".parse().unwrap();
        let e = Scenario::parse_with(VALVE_YARD_TOML, "t", &[o]).unwrap_err().to_string();
        assert!(e.starts_with("--set ugv.radius=wide:") && e.contains("expected f64"), "{e}");
    }

    #[test]
    fn cylinder_aabb_and_distance() {
        let c = Shape::Cylinder { from: Vector3::new(15.0, 0.0, 0.5), to: Vector3::new(15.0, 75.0, 0.5), radius: 0.3 };
        let (lo, hi) = c.aabb();
        assert!((lo - Vector3::new(14.7, 0.0, 0.2)).norm() < 1e-9);
        assert!((hi - Vector3::new(15.3, 75.0, 0.8)).norm() < 1e-9);
        assert!((c.distance(Vector3::new(16.0, 10.0, 0.5)) - 0.7).abs() < 1e-9);
        assert_eq!(c.distance(Vector3::new(15.1, 10.0, 0.5)), 0.0);
        assert!((c.distance(Vector3::new(15.0, 76.0, 0.5)) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn line_column_counts_from_one() {
        assert_eq!(line_column("ab\ncd", 0), (1, 1));
        assert_eq!(line_column("ab\ncd", 4), (2, 2));
    }
}
