//! The raw layer of a scenario file: what serde reads, with source spans, and
//! its validation into a [`Scenario`] (every refusal names its line and column).

use std::collections::HashSet;
use std::fmt;

use nalgebra::Vector3;
use serde::de::value::MapAccessDeserializer;
use serde::de::{MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer};
use toml::Spanned;

use super::model::{
    line_column, Bounds, Manipulation, Obstacle, Scenario, ScenarioError, Shape, Valve, Vehicle, VehicleKind,
    DEFAULT_BATTERY_ENERGY, DEFAULT_SENSING_RANGE_M, DEFAULT_VALVE_NAME,
};
use crate::frame::GeoOrigin;

/// Turns byte spans into `file:line:column` errors.
pub(super) struct Source<'a> {
    pub(super) file: &'a str,
    pub(super) text: &'a str,
}

impl Source<'_> {
    pub(super) fn at(&self, span: std::ops::Range<usize>, message: impl Into<String>) -> ScenarioError {
        let (line, column) = line_column(self.text, span.start);
        ScenarioError::Invalid { file: self.file.to_string(), line, column, message: message.into() }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawScenario {
    name: String,
    bounds: RawBounds,
    #[serde(default)]
    obstacle: Vec<RawObstacle>,
    /// `[valve]` or `[[valve]]`; missing is refused by `validate` with a clear message.
    #[serde(default)]
    valve: Option<RawValves>,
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
    /// Optional in a single `[valve]` table, required in each `[[valve]]`.
    name: Option<Spanned<String>>,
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

/// The valves as the file gives them: one `[valve]` table, or `[[valve]]` entries
/// (each with its span, to point at an entry that lacks its `name`).
enum RawValves {
    One(RawValve),
    Many(Vec<Spanned<RawValve>>),
}

impl<'de> Deserialize<'de> for RawValves {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct TableOrArray;
        impl<'de> Visitor<'de> for TableOrArray {
            type Value = RawValves;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a [valve] table or [[valve]] tables")
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RawValves, A::Error> {
                RawValve::deserialize(MapAccessDeserializer::new(map)).map(RawValves::One)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawValves, A::Error> {
                let mut valves = Vec::new();
                while let Some(v) = seq.next_element()? {
                    valves.push(v);
                }
                Ok(RawValves::Many(valves))
            }
        }
        deserializer.deserialize_any(TableOrArray)
    }
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

/// The validated bounds and obstacles, against which points are checked.
struct Yard<'a> {
    src: &'a Source<'a>,
    bounds: Bounds,
    obstacles: Vec<Obstacle>,
}

impl Yard<'_> {
    /// `p` lies in the bounds and at least `clearance` from every obstacle.
    fn free(&self, p: Vector3<f64>, clearance: f64, span: std::ops::Range<usize>, what: &str) -> Result<(), ScenarioError> {
        if !self.bounds.contains(p) {
            return Err(self.src.at(span, format!("{what} is outside the bounds")));
        }
        if let Some(o) = self.obstacles.iter().find(|o| o.shape.distance(p) < clearance.max(1e-9)) {
            return Err(self.src.at(span, format!("{what} is inside obstacle `{}` (or closer to it than {clearance} m)", o.name)));
        }
        Ok(())
    }
}

/// A vehicle or valve name: usable as a `--set` key part.
fn plain_name(name: &str) -> bool {
    !name.is_empty() && !name.contains(['.', ' ', '='])
}

impl RawScenario {
    pub(super) fn validate(self, src: &Source<'_>) -> Result<Scenario, ScenarioError> {
        let bounds = Bounds { min: v3(*self.bounds.min.get_ref()), max: v3(*self.bounds.max.get_ref()) };
        if (0..3).any(|i| bounds.min[i] >= bounds.max[i]) {
            return Err(src.at(self.bounds.max.span(), "bounds: every component of max must exceed min"));
        }
        let obstacles = obstacles(self.obstacle, src, &bounds)?;
        let yard = Yard { src, bounds, obstacles };
        let vehicles = vehicles(self.vehicle, &yard)?;
        let valves = valves(self.valve, &yard, &vehicles)?;
        let Yard { bounds, obstacles, .. } = yard;
        Ok(Scenario { name: self.name, bounds, obstacles, valves, vehicles, origin: self.origin.unwrap_or_default() })
    }
}

fn obstacles(raw: Vec<RawObstacle>, src: &Source<'_>, bounds: &Bounds) -> Result<Vec<Obstacle>, ScenarioError> {
    let mut obstacles = Vec::with_capacity(raw.len());
    let mut obstacle_names = HashSet::new();
    for o in raw {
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
    Ok(obstacles)
}

fn vehicles(raw: Vec<RawVehicle>, yard: &Yard<'_>) -> Result<Vec<Vehicle>, ScenarioError> {
    let src = yard.src;
    let mut vehicles = Vec::with_capacity(raw.len());
    let mut names = HashSet::new();
    for v in raw {
        let name = v.name.get_ref().clone();
        if !plain_name(&name) {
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
        yard.free(start, radius, v.start.span(), &format!("vehicle `{name}`: start"))?;
        vehicles.push(Vehicle {
            name, kind, start, radius, max_speed_m_s, max_accel_m_s2, energy_per_m,
            energy_per_m_carrying, deck_height_m, mass_kg, manipulation, battery_energy,
            sensing_range_m,
        });
    }
    if vehicles.is_empty() {
        return Err(src.at(0..0, "the scenario has no [[vehicle]]"));
    }
    Ok(vehicles)
}

/// The valves in file order, each checked as the single valve always was: its
/// handle in the bounds, its grip point clear for the widest multicopter, its
/// UGV goal clear for the widest UGV.
fn valves(raw: Option<RawValves>, yard: &Yard<'_>, vehicles: &[Vehicle]) -> Result<Vec<Valve>, ScenarioError> {
    let src = yard.src;
    // Each table with its name and the name's span (a single [valve] table may have none).
    let entries: Vec<(Option<Spanned<String>>, RawValve)> = match raw {
        None => Vec::new(),
        Some(RawValves::One(v)) => vec![(v.name.clone(), v)],
        Some(RawValves::Many(all)) => {
            let mut entries = Vec::with_capacity(all.len());
            for (i, entry) in all.into_iter().enumerate() {
                let span = entry.span();
                let v = entry.into_inner();
                let Some(name) = v.name.clone() else {
                    return Err(src.at(span, format!("[[valve]] number {}: every [[valve]] needs a `name` (a single [valve] table may leave it out)", i + 1)));
                };
                entries.push((Some(name), v));
            }
            entries
        }
    };
    if entries.is_empty() {
        return Err(src.at(0..0, "the scenario has no valve: add a [valve] table, or [[valve]] tables each with a `name`"));
    }
    let clearance_of = |kind: VehicleKind| vehicles.iter().filter(|v| v.kind == kind).map(|v| v.radius).fold(0.0, f64::max);
    let mut valves = Vec::with_capacity(entries.len());
    let mut names = HashSet::new();
    for (name, v) in entries {
        let what = name.as_ref().map_or_else(|| "valve".to_string(), |n| format!("valve `{}`", n.get_ref()));
        let name = match name {
            None => DEFAULT_VALVE_NAME.to_string(),
            Some(n) => {
                let text = n.get_ref().clone();
                if !plain_name(&text) {
                    return Err(src.at(n.span(), format!("valve name `{text}` must be non-empty, without spaces, dots or `=`")));
                }
                if !names.insert(text.clone()) {
                    return Err(src.at(n.span(), format!("two valves are called `{text}`")));
                }
                text
            }
        };
        let valve = Valve {
            name,
            handle: v3(*v.handle.get_ref()),
            grip_point: v3(*v.grip_point.get_ref()),
            ugv_goal: v3(*v.ugv_goal.get_ref()),
        };
        if !yard.bounds.contains(valve.handle) {
            return Err(src.at(v.handle.span(), format!("{what}: handle is outside the bounds")));
        }
        yard.free(valve.grip_point, clearance_of(VehicleKind::Multicopter), v.grip_point.span(), &format!("{what}: grip_point"))?;
        yard.free(valve.ugv_goal, clearance_of(VehicleKind::Ugv), v.ugv_goal.span(), &format!("{what}: ugv_goal"))?;
        valves.push(valve);
    }
    Ok(valves)
}
