//! The demo's pictures: trajectories against time, a top view of the yard, and a
//! Gantt chart of the schedules. SVG, so they open in any browser.

use std::collections::BTreeMap;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use world::{Scenario, Shape};

/// One vehicle's measured positions (local ENU, metres) against mission time.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Track {
    pub vehicle: String,
    /// (mission time s, [x, y, z] m).
    pub samples: Vec<(f64, [f64; 3])>,
}

/// A labelled interval of one vehicle's mission (a primitive it ran).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Phase {
    pub vehicle: String,
    pub label: String,
    pub start_s: f64,
    pub end_s: f64,
}

/// One entry of a timed schedule, as the coordination reports it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Slot {
    pub label: String,
    pub name: String,
    pub start: f64,
    pub end: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("cannot draw {file}: {message}")]
    Draw { file: String, message: String },
    #[error("cannot write {file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
}

const PALETTE: [RGBColor; 4] = [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(44, 160, 44), RGBColor(148, 103, 189)];
const PHASE_FILL: [RGBColor; 6] = [
    RGBColor(255, 224, 178),
    RGBColor(200, 230, 201),
    RGBColor(187, 222, 251),
    RGBColor(248, 187, 208),
    RGBColor(225, 190, 231),
    RGBColor(255, 249, 196),
];

/// What drawing on an SVG can fail with.
type DrawError = plotters::drawing::DrawingAreaErrorKind<std::io::Error>;

fn color_of(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Draws into an in-memory SVG and writes it to `path` in one step, so a
/// failed plot leaves no half-written file behind.
fn write_svg(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), DrawError>,
) -> Result<(), PlotError> {
    let file = path.display().to_string();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw(&root).and_then(|_| root.present()).map_err(|e| PlotError::Draw { file: file.clone(), message: e.to_string() })?;
    }
    let tmp = path.with_extension("svg.part");
    std::fs::write(&tmp, svg).and_then(|_| std::fs::rename(&tmp, path)).map_err(|source| PlotError::Io { file, source })
}

fn span(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(0.5);
    (lo - pad, hi + pad)
}

/// x, y and z of every vehicle against time, one panel each, with the phases
/// (take-off, land on UGV, lift, grip, turn, ...) shaded and named.
/// A moment to mark across every panel (a fault, a replan), mission time.
#[derive(Debug, Clone, PartialEq)]
pub struct Mark {
    pub time_s: f64,
    pub text: String,
}

pub fn trajectories_svg(path: &Path, tracks: &[Track], phases: &[Phase], marks: &[Mark]) -> Result<(), PlotError> {
    let t_end = tracks.iter().flat_map(|t| t.samples.last().map(|s| s.0)).chain(phases.iter().map(|p| p.end_s)).fold(1.0, f64::max);
    write_svg(path, (1100, 900), |root| {
        root.fill(&WHITE)?;
        let (title, body) = root.split_vertically(40);
        title.titled("Vehicle positions against mission time (local ENU)", ("sans-serif", 24))?;
        let panels = body.split_evenly((3, 1));
        for (axis, panel) in panels.iter().enumerate() {
            let (lo, hi) = span(tracks.iter().flat_map(|t| t.samples.iter().map(move |s| s.1[axis])));
            let mut chart = ChartBuilder::on(panel)
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(50)
                .build_cartesian_2d(0.0..t_end, lo..hi)?;
            chart
                .configure_mesh()
                .x_desc("mission time [s]")
                .y_desc(["x (east) [m]", "y (north) [m]", "z (up) [m]"][axis])
                .light_line_style(WHITE.mix(0.0))
                .draw()?;
            // Phases as bands behind the curves: one row of bands per vehicle.
            let names: Vec<&str> = tracks.iter().map(|t| t.vehicle.as_str()).collect();
            let rows = names.len().max(1) as f64;
            for (k, p) in phases.iter().enumerate() {
                let row = names.iter().position(|n| *n == p.vehicle).unwrap_or(0) as f64;
                let band_lo = lo + (hi - lo) * row / rows;
                let band_hi = lo + (hi - lo) * (row + 1.0) / rows;
                let fill = PHASE_FILL[k % PHASE_FILL.len()].mix(0.6);
                chart.draw_series(std::iter::once(Rectangle::new([(p.start_s, band_lo), (p.end_s, band_hi)], fill.filled())))?;
                // Every phase is named in the top panel; neighbours step down so short ones stay readable.
                if axis == 0 {
                    let step = (band_hi - band_lo) / 4.0;
                    chart.draw_series(std::iter::once(Text::new(
                        format!("{}: {}", p.vehicle, p.label),
                        (p.start_s, band_hi - step * (k % 3) as f64),
                        ("sans-serif", 11).into_font().color(&BLACK),
                    )))?;
                }
            }
            for (i, t) in tracks.iter().enumerate() {
                let c = color_of(i);
                chart
                    .draw_series(LineSeries::new(t.samples.iter().map(|s| (s.0, s.1[axis])), c.stroke_width(2)))?
                    .label(t.vehicle.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            }
            // Faults in red, replans in blue: a vertical line each, named in the top panel.
            for (k, m) in marks.iter().enumerate() {
                let colour = if m.text.starts_with("fault") { RED } else { BLUE };
                chart.draw_series(std::iter::once(PathElement::new(vec![(m.time_s, lo), (m.time_s, hi)], colour.stroke_width(2))))?;
                if axis == 0 {
                    let y = hi - (hi - lo) * (0.05 + 0.08 * (k % 4) as f64);
                    chart.draw_series(std::iter::once(Text::new(m.text.clone(), (m.time_s, y), ("sans-serif", 12).into_font().color(&colour))))?;
                }
            }
            chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
        }
        Ok(())
    })
}

/// Top view of the yard: obstacles, the valves, and each vehicle's planned and flown paths.
pub fn map_svg(path: &Path, scenario: &Scenario, planned: &[(String, Vec<Vec<[f64; 3]>>)], flown: &[Track]) -> Result<(), PlotError> {
    let (min, max) = (scenario.bounds.min, scenario.bounds.max);
    let (w, h) = (max.x - min.x, max.y - min.y);
    let px_per_m = (1000.0 / h).min(700.0 / w);
    let size = ((w * px_per_m) as u32 + 180, (h * px_per_m) as u32 + 80);
    write_svg(path, size, |root| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption(format!("{}: top view (planned dashed, flown solid)", scenario.name), ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .right_y_label_area_size(110)
            .build_cartesian_2d(min.x..max.x, min.y..max.y)?;
        chart.configure_mesh().x_desc("x (east) [m]").y_desc("y (north) [m]").light_line_style(WHITE.mix(0.0)).draw()?;
        // Label places taken so far: obstacles side by side (a pipeline on its
        // supports) get their names one under the other, not on top of each other.
        let mut placed: Vec<(f64, f64)> = Vec::new();
        for o in &scenario.obstacles {
            let (lo, hi) = o.shape.aabb();
            let fill = match o.shape {
                Shape::Box { .. } => RGBColor(120, 120, 120).mix(0.5),
                Shape::Cylinder { .. } => RGBColor(90, 90, 160).mix(0.6),
            };
            chart.draw_series(std::iter::once(Rectangle::new([(lo.x, lo.y), (hi.x, hi.y)], fill.filled())))?;
            let label_x = hi.x + 0.3;
            let mut label_y = (lo.y + hi.y) / 2.0;
            while placed.iter().any(|&(x, y)| (x - label_x).abs() < 4.0 && (y - label_y).abs() < 1.5) {
                label_y -= 1.5;
            }
            placed.push((label_x, label_y));
            chart.draw_series(std::iter::once(Text::new(o.name.clone(), (label_x, label_y), ("sans-serif", 11))))?;
        }
        // Every valve, named; a name that would land on another valve's steps up.
        let mut valve_labels: Vec<(f64, f64)> = Vec::new();
        for valve in &scenario.valves {
            let v = valve.handle;
            chart.draw_series(std::iter::once(Circle::new((v.x, v.y), 6, RED.filled())))?;
            let (x, mut y) = (v.x - 3.0, v.y + 1.0);
            while valve_labels.iter().any(|&(lx, ly)| (lx - x).abs() < 6.0 && (ly - y).abs() < 1.5) {
                y += 1.5;
            }
            valve_labels.push((x, y));
            chart.draw_series(std::iter::once(Text::new(valve.name.clone(), (x, y), ("sans-serif", 13))))?;
        }
        for (i, veh) in scenario.vehicles.iter().enumerate() {
            let c = color_of(i);
            chart.draw_series(std::iter::once(Circle::new((veh.start.x, veh.start.y), 5, c.filled())))?;
            if let Some((_, legs)) = planned.iter().find(|(n, _)| *n == veh.name) {
                for (k, leg) in legs.iter().enumerate() {
                    let drawn = chart.draw_series(DashedLineSeries::new(leg.iter().map(|p| (p[0], p[1])), 6, 4, c.stroke_width(2)))?;
                    if k == 0 {
                        drawn.label(format!("{} planned", veh.name)).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(1)));
                    }
                }
            }
            if let Some(t) = flown.iter().find(|t| t.vehicle == veh.name) {
                chart
                    .draw_series(LineSeries::new(t.samples.iter().map(|s| (s.1[0], s.1[1])), c.mix(0.8).stroke_width(2)))?
                    .label(format!("{} flown", veh.name))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
            }
        }
        chart.configure_series_labels().position(SeriesLabelPosition::UpperLeft).background_style(WHITE.mix(0.9)).border_style(BLACK).draw()?;
        Ok(())
    })
}

/// A Gantt chart: one row per agent, one bar per scheduled method, slack grey.
/// A bar wide enough carries its name and times; a narrower one its number,
/// which the key below the chart spells out, so short bars never overlap.
pub fn schedule_svg(path: &Path, title: &str, schedules: &BTreeMap<String, Vec<Slot>>) -> Result<(), PlotError> {
    const WIDTH: u32 = 1200;
    const KEY_LINE_PX: u32 = 16;
    const KEY_CHARS: usize = 150;
    let t_end = schedules.values().flatten().map(|s| s.end).fold(1.0, f64::max);
    let rows = schedules.len().max(1);
    let key = schedule_key(schedules, KEY_CHARS);
    let chart_h = 120 + 110 * rows as u32;
    write_svg(path, (WIDTH, chart_h + KEY_LINE_PX * (key.len() as u32 + 1)), |root| {
        root.fill(&WHITE)?;
        let (top, bottom) = root.split_vertically(chart_h);
        let mut chart = ChartBuilder::on(&top)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end * 1.02, 0.0..rows as f64)?;
        let agents: Vec<&String> = schedules.keys().collect();
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_labels(rows * 2 + 1)
            .y_label_formatter(&|y| {
                let k = (*y - 0.5).round();
                if (*y - 0.5 - k).abs() < 1e-6 && k >= 0.0 { agents.get(k as usize).map(|a| a.to_string()).unwrap_or_default() } else { String::new() }
            })
            .disable_y_mesh()
            .draw()?;
        let px_per_s = chart.plotting_area().dim_in_pixel().0 as f64 / (t_end * 1.02);
        for (row, (_agent, slots)) in schedules.iter().enumerate() {
            let (y0, y1) = (row as f64 + 0.15, row as f64 + 0.85);
            for (k, s) in slots.iter().enumerate() {
                let end = if s.end - s.start < t_end * 0.002 { s.start + t_end * 0.002 } else { s.end };
                let fill = if s.label == SLACK { RGBColor(200, 200, 200).mix(0.5) } else { PHASE_FILL[k % PHASE_FILL.len()].mix(1.0) };
                chart.draw_series(std::iter::once(Rectangle::new([(s.start, y0), (end, y1)], fill.filled())))?;
                chart.draw_series(std::iter::once(Rectangle::new([(s.start, y0), (end, y1)], BLACK.stroke_width(1))))?;
                let full = slot_text(k, s);
                let bar_px = (s.end - s.start) * px_per_s;
                let text = if bar_px >= text_px(&full) {
                    full
                } else if bar_px >= text_px(&format!("{}", k + 1)) {
                    format!("{}", k + 1)
                } else {
                    continue;
                };
                chart.draw_series(std::iter::once(Text::new(text, (s.start, (y0 + y1) / 2.0), ("sans-serif", 11).into_font().color(&BLACK))))?;
            }
        }
        for (i, line) in key.iter().enumerate() {
            bottom.draw(&Text::new(line.clone(), (16, (KEY_LINE_PX as usize * i) as i32), ("sans-serif", 12).into_font().color(&BLACK)))?;
        }
        Ok(())
    })
}

/// The slack label used by the schedulers.
const SLACK: &str = "slack";

/// A bar's full label: its number, name and times.
fn slot_text(k: usize, s: &Slot) -> String {
    let name = if s.label == SLACK { SLACK } else { s.name.as_str() };
    format!("{} {name} ({:.0}–{:.0} s)", k + 1, s.start, s.end)
}

/// About how wide `text` is at 11 px sans-serif, with a little room.
fn text_px(text: &str) -> f64 {
    6.2 * text.chars().count() as f64 + 6.0
}

/// The key under the chart: each agent's bars by number, wrapped at `width` characters.
fn schedule_key(schedules: &BTreeMap<String, Vec<Slot>>, width: usize) -> Vec<String> {
    let mut lines = Vec::new();
    for (agent, slots) in schedules {
        // SVG collapses runs of spaces, so items are set apart by a middle dot.
        let mut line = format!("{agent}:");
        for (k, s) in slots.iter().enumerate() {
            let item = slot_text(k, s);
            if line.chars().count() + item.chars().count() + 3 > width {
                lines.push(std::mem::replace(&mut line, format!("{agent} (cont.):")));
            }
            line.push_str(if line.ends_with(':') { " " } else { " · " });
            line.push_str(&item);
        }
        lines.push(line);
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("companion-plots-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn all_three_plots_are_well_formed_svg_with_their_labels() {
        let dir = temp_dir("all");
        let s = Scenario::builtin();
        let tracks = vec![
            Track { vehicle: "uav".into(), samples: (0..50).map(|i| (i as f64, [3.0 + i as f64 * 0.5, 5.5, (i as f64 * 0.2).min(3.0)])).collect() },
            Track { vehicle: "ugv".into(), samples: (0..50).map(|i| (i as f64, [3.0, 3.0 + i as f64, 0.0])).collect() },
        ];
        let phases = vec![
            Phase { vehicle: "uav".into(), label: "take-off".into(), start_s: 0.0, end_s: 10.0 },
            Phase { vehicle: "ugv".into(), label: "drive".into(), start_s: 5.0, end_s: 40.0 },
        ];
        trajectories_svg(&dir.join("t.svg"), &tracks, &phases, &[Mark { time_s: 1.0, text: "fault ugv: drive failed".into() }]).unwrap();
        map_svg(&dir.join("m.svg"), &s, &[("ugv".into(), vec![vec![[3.0, 3.0, 0.0], [26.5, 3.0, 0.0]]])], &tracks).unwrap();
        let mut sched = BTreeMap::new();
        sched.insert("uav".to_string(), vec![
            Slot { label: "a".into(), name: "Land on UGV".into(), start: 0.0, end: 2.0 },
            Slot { label: "slack".into(), name: "slack".into(), start: 2.0, end: 17.0 },
        ]);
        schedule_svg(&dir.join("s.svg"), "schedules", &sched).unwrap();
        for (f, words) in [("t.svg", vec!["take-off", "uav"]), ("m.svg", vec!["pipeline", "valve"]), ("s.svg", vec!["Land on UGV", "slack"])] {
            let text = std::fs::read_to_string(dir.join(f)).unwrap();
            assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"), "{f}");
            for w in words {
                assert!(text.contains(w), "{f} lacks {w}");
            }
        }
        assert!(!dir.join("t.svg.part").exists());
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn the_map_names_every_valve() {
        let dir = temp_dir("valves");
        let s = Scenario::parse_with(world::scenario::FLEET_YARD_TOML, "fleet_yard.toml", &[]).unwrap();
        let names: Vec<&str> = s.valves.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(names, ["east", "field", "near"]);
        map_svg(&dir.join("m.svg"), &s, &[], &[]).unwrap();
        // What each <text> element says (plotters puts it on a line of its own).
        let texts = |file: &str| -> Vec<String> {
            let svg = std::fs::read_to_string(dir.join(file)).unwrap();
            svg.split("</text>").filter_map(|chunk| chunk.rsplit_once('>').map(|(_, t)| t.trim().to_string())).collect()
        };
        let drawn = texts("m.svg");
        for name in names {
            assert_eq!(drawn.iter().filter(|t| *t == name).count(), 1, "the map lacks the valve {name}: {drawn:?}");
        }
        // The single-valve yard keeps its one "valve" label.
        map_svg(&dir.join("b.svg"), &Scenario::builtin(), &[], &[]).unwrap();
        assert_eq!(texts("b.svg").iter().filter(|t| *t == "valve").count(), 1);
        std::fs::remove_dir_all(dir).ok();
    }
}
