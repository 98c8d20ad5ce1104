//! The demo's replay: one self-contained HTML page (no network: inline CSS and
//! JS, the data embedded as JSON) with the yard from above and every vehicle
//! moving on a time slider, its trail, phase and height, and the faults and
//! replans marked on the slider. The page itself is `replay.html` beside this file.

use std::path::Path;

use nalgebra::Vector3;
use serde::Serialize;
use world::{Scenario, Shape};

use super::plots::{Mark, Phase, Track};

/// The page, with [`PLACEHOLDER`] where the data goes.
const TEMPLATE: &str = include_str!("replay.html");
/// Stands for the embedded JSON in [`TEMPLATE`].
const PLACEHOLDER: &str = "__REPLAY_DATA__";

/// The colours of `plots.rs` (its `color_of`), in the same order; vehicles past
/// these get hues spread round the colour wheel, so a fleet stays tellable apart.
const PALETTE: [&str; 4] = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"];

/// Points on each cap's circle when a slanted cylinder's footprint is outlined.
const CAP_POINTS: usize = 32;

/// What the page shows, all of it plain data.
#[derive(Debug, Clone, Copy)]
pub struct Replay<'a> {
    /// The yard: bounds, obstacles, the valves, and the vehicles (their order gives the colours).
    pub scenario: &'a Scenario,
    /// The flown tracks, mission time (s) against local ENU (m).
    pub tracks: &'a [Track],
    /// The phases (primitives run), mission time.
    pub phases: &'a [Phase],
    /// Faults and replans, mission time; a text starting with "fault" is a fault.
    pub marks: &'a [Mark],
    /// Each vehicle's planned legs (local ENU points).
    pub planned: &'a [(String, Vec<Vec<[f64; 3]>>)],
    /// The mission's duration, the slider's right end; `None`: up to the last
    /// sample, phase or mark.
    pub duration_s: Option<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("cannot encode the replay's data: {0}")]
    Json(#[from] serde_json::Error),
    #[error("cannot write {file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
}

#[derive(Debug, Serialize)]
struct Data {
    name: String,
    bounds: [[f64; 3]; 2],
    obstacles: Vec<ObstacleData>,
    valves: Vec<ValveData>,
    vehicles: Vec<VehicleData>,
    marks: Vec<MarkData>,
    /// Mission time at the slider's right end.
    duration: f64,
}

#[derive(Debug, Serialize)]
struct ObstacleData {
    name: String,
    hidden: bool,
    /// "box" or "cylinder".
    kind: &'static str,
    /// The axis-aligned bounds (min, max).
    aabb: [[f64; 3]; 2],
    /// A vertical cylinder's centre and radius (drawn as a circle).
    #[serde(skip_serializing_if = "Option::is_none")]
    circle: Option<([f64; 2], f64)>,
    /// Any other cylinder's footprint from above (a convex polygon).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    outline: Vec<[f64; 2]>,
}

#[derive(Debug, Serialize)]
struct ValveData {
    name: String,
    /// The grip point's element id: `valve-grip` for the first (as when there
    /// was only one), `valve-grip-{index}` for the others.
    id: String,
    /// Where the UAV holds to grip it: the point drawn.
    grip: [f64; 3],
}

#[derive(Debug, Serialize)]
struct VehicleData {
    name: String,
    /// Safe for an element id: `marker-{id}`, `trail-{id}`, `legend-{id}`.
    id: String,
    colour: String,
    /// [t, x, y, z], by time.
    samples: Vec<[f64; 4]>,
    /// (label, start, end), by start.
    phases: Vec<(String, f64, f64)>,
    planned: Vec<Vec<[f64; 3]>>,
}

#[derive(Debug, Serialize)]
struct MarkData {
    time: f64,
    text: String,
    /// "fault" or "replan".
    kind: &'static str,
}

/// The colour of the `i`-th vehicle: the plots' palette, then spread hues.
pub fn colour_of(i: usize) -> String {
    match PALETTE.get(i) {
        Some(c) => (*c).to_string(),
        None => format!("hsl({:.0}, 65%, 42%)", (i as f64 * 137.508 + 30.0) % 360.0),
    }
}

/// `name` made fit for an element id: letters, digits, `-` and `_` kept, the rest `_`.
fn slug(name: &str) -> String {
    let s: String = name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect();
    if s.is_empty() { "_".into() } else { s }
}

/// The `i`-th valve's element id; by index, since valve names need not be id-safe.
fn valve_id(i: usize) -> String {
    if i == 0 { "valve-grip".into() } else { format!("valve-grip-{i}") }
}

fn xyz(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// The convex hull of `points` (Andrew's monotone chain), counter-clockwise.
fn convex_hull(mut points: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    points.retain(|p| p[0].is_finite() && p[1].is_finite());
    points.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    points.dedup();
    if points.len() < 3 {
        return points;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(points.len() * 2);
    for pass in 0..2 {
        let start = hull.len();
        let ordered: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 { Box::new(points.iter()) } else { Box::new(points.iter().rev()) };
        for &p in ordered {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

fn obstacle(o: &world::scenario::Obstacle) -> ObstacleData {
    let (lo, hi) = o.shape.aabb();
    let mut data = ObstacleData { name: o.name.clone(), hidden: o.hidden, kind: "box", aabb: [xyz(&lo), xyz(&hi)], circle: None, outline: Vec::new() };
    if let Shape::Cylinder { from, to, radius } = o.shape {
        data.kind = "cylinder";
        let axis = to - from;
        if axis.xy().norm() < 1e-9 {
            data.circle = Some(([from.x, from.y], radius));
        } else {
            // Both caps' rims, seen from above; the footprint is their hull.
            let d = axis.normalize();
            let helper = if d.z.abs() < 0.9 { Vector3::z() } else { Vector3::x() };
            let u = d.cross(&helper).normalize();
            let v = d.cross(&u);
            let rim = (0..CAP_POINTS).flat_map(|k| {
                let a = std::f64::consts::TAU * k as f64 / CAP_POINTS as f64;
                let off = (u * a.cos() + v * a.sin()) * radius;
                [from + off, to + off].map(|p| [p.x, p.y])
            });
            data.outline = convex_hull(rim.collect());
        }
    }
    data
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The data the page embeds.
fn data(r: &Replay<'_>) -> Data {
    // The scenario's vehicles in its order, then any other vehicle named by a track or a plan.
    let mut names: Vec<String> = r.scenario.vehicles.iter().map(|v| v.name.clone()).collect();
    for n in r.tracks.iter().map(|t| &t.vehicle).chain(r.planned.iter().map(|(n, _)| n)) {
        if !names.contains(n) {
            names.push(n.clone());
        }
    }
    let mut ids: Vec<String> = Vec::new();
    let vehicles: Vec<VehicleData> = names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let mut id = slug(name);
            if ids.contains(&id) {
                id = format!("{id}-{i}");
            }
            ids.push(id.clone());
            let mut samples: Vec<[f64; 4]> = r
                .tracks
                .iter()
                .filter(|t| t.vehicle == *name)
                .flat_map(|t| t.samples.iter().map(|(t, p)| [*t, p[0], p[1], p[2]]))
                .filter(|s| finite(s))
                .collect();
            samples.sort_by(|a, b| a[0].total_cmp(&b[0]));
            let mut phases: Vec<(String, f64, f64)> =
                r.phases.iter().filter(|p| p.vehicle == *name && finite(&[p.start_s, p.end_s])).map(|p| (p.label.clone(), p.start_s, p.end_s)).collect();
            phases.sort_by(|a, b| a.1.total_cmp(&b.1));
            let planned = r
                .planned
                .iter()
                .filter(|(n, _)| n == name)
                .flat_map(|(_, legs)| legs.iter().map(|leg| leg.iter().copied().filter(|p| finite(p)).collect::<Vec<_>>()))
                .filter(|leg| !leg.is_empty())
                .collect();
            VehicleData { name: name.clone(), id, colour: colour_of(i), samples, phases, planned }
        })
        .collect();
    let mut marks: Vec<MarkData> = r
        .marks
        .iter()
        .filter(|m| m.time_s.is_finite())
        .map(|m| MarkData { time: m.time_s, text: m.text.clone(), kind: if m.text.starts_with("fault") { "fault" } else { "replan" } })
        .collect();
    marks.sort_by(|a, b| a.time.total_cmp(&b.time));
    let last = vehicles
        .iter()
        .flat_map(|v| v.samples.last().map(|s| s[0]).into_iter().chain(v.phases.iter().map(|p| p.2)))
        .chain(marks.iter().map(|m| m.time))
        .fold(0.0, f64::max);
    let duration = r.duration_s.filter(|d| d.is_finite() && *d > 0.0).unwrap_or(last);
    let b = &r.scenario.bounds;
    Data {
        name: r.scenario.name.clone(),
        bounds: [xyz(&b.min), xyz(&b.max)],
        obstacles: r.scenario.obstacles.iter().map(obstacle).collect(),
        valves: r.scenario.valves.iter().enumerate().map(|(i, v)| ValveData { name: v.name.clone(), id: valve_id(i), grip: xyz(&v.grip_point) }).collect(),
        vehicles,
        marks,
        duration,
    }
}

/// JSON made safe inside a `<script>` element: no `<`, `>` or `&` (so no
/// `</script>` or `<!--` in any name can end it early), and no line separators.
fn script_safe_json(json: &str) -> String {
    let mut out = String::with_capacity(json.len() + 16);
    for c in json.chars() {
        match c {
            '<' => out.push_str("\\u003c"),
            '>' => out.push_str("\\u003e"),
            '&' => out.push_str("\\u0026"),
            '\u{2028}' => out.push_str("\\u2028"),
            '\u{2029}' => out.push_str("\\u2029"),
            c => out.push(c),
        }
    }
    out
}

/// The replay page for `r`, complete and self-contained.
pub fn replay_html(r: &Replay<'_>) -> Result<String, ReplayError> {
    let json = script_safe_json(&serde_json::to_string(&data(r))?);
    Ok(TEMPLATE.replacen(PLACEHOLDER, &json, 1))
}

/// Writes the replay page for `r` to `path` (whole, or not at all).
pub fn write_replay(path: &Path, r: &Replay<'_>) -> Result<(), ReplayError> {
    let html = replay_html(r)?;
    let file = path.display().to_string();
    let tmp = path.with_extension("html.part");
    std::fs::write(&tmp, html).and_then(|_| std::fs::rename(&tmp, path)).map_err(|source| ReplayError::Io { file, source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_template_has_one_placeholder_and_no_network() {
        assert_eq!(TEMPLATE.matches(PLACEHOLDER).count(), 1);
        // The SVG namespace is a name, not an address; nothing else may look like one.
        let page = TEMPLATE.replace("http://www.w3.org/2000/svg", "");
        for word in ["http", "//cdn", "@import", "<link", " src=", "url("] {
            assert!(!page.contains(word), "the template has {word}");
        }
    }

    #[test]
    fn names_cannot_end_the_script_and_vehicles_get_distinct_ids() {
        let mut s = Scenario::builtin();
        s.vehicles[1].name = "a</script><!--b".into();
        s.vehicles[0].name = "a__script___--b".into();
        let tracks = vec![Track { vehicle: "extra".into(), samples: vec![(2.0, [1.0, 1.0, 0.0]), (1.0, [0.0, 0.0, f64::NAN])] }];
        let marks = [Mark { time_s: 50.0, text: "fault x: <b>".into() }];
        let html = replay_html(&Replay { scenario: &s, tracks: &tracks, phases: &[], marks: &marks, planned: &[], duration_s: None }).unwrap();
        let at = html.find("id=\"replay-data\"").unwrap();
        let json_text = &html[at..];
        let json_text = &json_text[json_text.find('>').unwrap() + 1..json_text.find("</script>").unwrap()];
        assert!(!json_text.contains('<') && !json_text.contains('>'));
        let v: serde_json::Value = serde_json::from_str(json_text).unwrap();
        let ids: Vec<&str> = v["vehicles"].as_array().unwrap().iter().map(|v| v["id"].as_str().unwrap()).collect();
        assert_eq!(ids, ["a__script___--b", "a__script___--b-1", "extra"]);
        assert_eq!(v["vehicles"][1]["name"], "a</script><!--b");
        assert_eq!(v["vehicles"][2]["samples"].as_array().unwrap().len(), 1);
        assert_eq!(v["vehicles"][2]["colour"], colour_of(2));
        assert_eq!(v["duration"], 50.0);
        assert_eq!(v["marks"][0]["kind"], "fault");
        let given = Replay { scenario: &s, tracks: &tracks, phases: &[], marks: &marks, planned: &[], duration_s: Some(42.5) };
        assert_eq!(data(&given).duration, 42.5);
    }

    #[test]
    fn every_valve_is_drawn_with_its_name_and_a_distinct_id() {
        let s = Scenario::parse_with(world::scenario::FLEET_YARD_TOML, "fleet_yard.toml", &[]).unwrap();
        let r = Replay { scenario: &s, tracks: &[], phases: &[], marks: &[], planned: &[], duration_s: None };
        let d = data(&r);
        let drawn: Vec<(&str, &str)> = d.valves.iter().map(|v| (v.name.as_str(), v.id.as_str())).collect();
        assert_eq!(drawn, [("east", "valve-grip"), ("field", "valve-grip-1"), ("near", "valve-grip-2")]);
        assert_eq!(d.valves[1].grip, xyz(&s.valves[1].grip_point));
        let html = replay_html(&r).unwrap();
        for name in ["east", "field", "near"] {
            assert!(html.contains(&format!("\"name\":\"{name}\"")), "the page's data lacks the valve {name}");
        }
        // The page draws from the list, naming each; nothing reads the old single field.
        assert!(TEMPLATE.contains("data.valves.forEach") && TEMPLATE.contains("label(v.name,") && !TEMPLATE.contains("data.valve["));
        // One valve keeps the old id, so a single-valve page looks as before.
        let b = Scenario::builtin();
        let one = data(&Replay { scenario: &b, ..r });
        assert_eq!(one.valves.iter().map(|v| (v.name.as_str(), v.id.as_str())).collect::<Vec<_>>(), [("valve", "valve-grip")]);
    }

    #[test]
    fn a_slanted_cylinder_outlines_its_footprint() {
        let o = world::scenario::Obstacle {
            name: "pipe".into(),
            shape: Shape::Cylinder { from: Vector3::new(0.0, 0.0, 1.0), to: Vector3::new(10.0, 0.0, 1.0), radius: 0.5 },
            hidden: true,
        };
        let d = obstacle(&o);
        assert!(d.circle.is_none() && d.hidden);
        let (xs, ys): (Vec<f64>, Vec<f64>) = d.outline.iter().map(|p| (p[0], p[1])).unzip();
        let span = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max) - v.iter().copied().fold(f64::INFINITY, f64::min);
        assert!((span(&xs) - 10.0).abs() < 1e-6 && (span(&ys) - 1.0).abs() < 1e-6, "{:?}", d.outline);
        let tank = world::scenario::Obstacle { name: "tank".into(), shape: Shape::Cylinder { from: Vector3::new(3.0, 4.0, 0.0), to: Vector3::new(3.0, 4.0, 2.0), radius: 1.0 }, hidden: false };
        assert_eq!(obstacle(&tank).circle, Some(([3.0, 4.0], 1.0)));
    }
}
