//! Seeded random yards at the scale of a real plant (hundreds to thousands of
//! obstacles), for benchmarks and property tests, and a TOML writer so a yard
//! can be saved as a scenario file that [`Scenario::load`] reads back.
//!
//! A yard is a grid of blocks separated by roads (kept free, so every yard is
//! passable for the vehicles whatever its density); obstacles stand inside the
//! blocks and may touch or overlap one another: boxes, upright tanks and pipes
//! lying on low supports. The vehicles start in the south-west corner, the
//! valve is in the north-east one, and no obstacle comes near either.

use std::fmt::Write as _;

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::frame::GeoOrigin;
use crate::scenario::{Bounds, Obstacle, Scenario, Shape, Valve, Vehicle, VehicleKind, DEFAULT_VALVE_NAME};

/// How a random yard is drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct YardOptions {
    /// Yard size (x, y, z), metres; the yard spans `0..size`.
    pub size: Vector3<f64>,
    /// Side of the obstacles' footprints and height range of the boxes, metres.
    pub box_size_m: (f64, f64),
    /// Distance between road centres; 0 for no roads (then a dense yard may be impassable).
    pub road_spacing_m: f64,
    /// Road width (half of it along the yard's edges).
    pub road_width_m: f64,
    /// No obstacle comes closer than this to a start or goal (horizontally).
    pub keep_out_m: f64,
    /// Fractions of boxes and upright tanks; the rest are lying pipes.
    pub box_fraction: f64,
    pub tank_fraction: f64,
    /// Fraction of the boxes placed against an earlier box (sharing part of a
    /// side, or overlapping it by up to a quarter of its side): rows of
    /// containers, clustered buildings. 0 for independent boxes.
    pub cluster_fraction: f64,
}

impl Default for YardOptions {
    fn default() -> Self {
        YardOptions {
            size: Vector3::new(200.0, 200.0, 30.0),
            box_size_m: (1.0, 8.0),
            road_spacing_m: 25.0,
            road_width_m: 5.0,
            keep_out_m: 3.0,
            box_fraction: 0.6,
            tank_fraction: 0.2,
            cluster_fraction: 0.0,
        }
    }
}

impl YardOptions {
    /// The default yard with most boxes clustered: touching and overlapping
    /// rows, the case where footprints merge.
    pub fn clustered() -> YardOptions {
        YardOptions { cluster_fraction: 0.7, box_fraction: 0.8, tank_fraction: 0.1, ..YardOptions::default() }
    }
}

/// A 200 × 200 × 30 m yard of `obstacles` obstacles drawn from `seed` (same seed, same yard).
pub fn random_yard(seed: u64, obstacles: usize) -> Scenario {
    random_yard_with(seed, obstacles, &YardOptions::default())
}

/// A random yard with explicit options.
pub fn random_yard_with(seed: u64, obstacles: usize, o: &YardOptions) -> Scenario {
    let reference = Scenario::builtin();
    let mut vehicles: Vec<Vehicle> = reference.vehicles.clone();
    let (sx, sy) = (o.size.x, o.size.y);
    for v in &mut vehicles {
        v.start = match v.kind {
            VehicleKind::Ugv => Vector3::new(3.0, 3.0, 0.0),
            VehicleKind::Multicopter => Vector3::new(3.0, 5.5, 0.0),
        };
    }
    let valve = Valve {
        name: DEFAULT_VALVE_NAME.to_string(),
        handle: Vector3::new(sx - 2.0, sy - 3.0, 1.8),
        grip_point: Vector3::new(sx - 3.0, sy - 3.0, 1.8),
        ugv_goal: Vector3::new(sx - 3.5, sy - 3.0, 0.0),
    };
    let max_radius = vehicles.iter().map(|v| v.radius).fold(0.0, f64::max);
    let mut keep_clear: Vec<Vector3<f64>> = vehicles.iter().map(|v| v.start).collect();
    keep_clear.extend([valve.grip_point, valve.ugv_goal]);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let out = draw_obstacles(&mut rng, obstacles, o, &keep_clear, max_radius + o.keep_out_m);
    Scenario {
        name: format!("random_yard_s{seed}_n{obstacles}"),
        bounds: Bounds { min: Vector3::zeros(), max: o.size },
        obstacles: out,
        valves: vec![valve],
        vehicles,
        origin: reference.origin,
    }
}

/// A random yard for a fleet: `uavs` multicopters and `ugvs` UGVs (the reference
/// yard's figures, named `uav1`…, `ugv1`…) starting in pairs along the west edge,
/// a UGV beside each UAV, and `valves` valves (`v1`…) at least 8 m apart, each on
/// a post facing west (its grip point in front, the UGV's goal below that), with
/// `obstacles` obstacles drawn as in [`random_yard_with`] clear of all of them.
pub fn random_fleet_yard(seed: u64, obstacles: usize, uavs: usize, ugvs: usize, valves: usize, o: &YardOptions) -> Scenario {
    let reference = Scenario::builtin();
    let of = |kind: VehicleKind| reference.vehicles.iter().find(|v| v.kind == kind).cloned();
    let (Some(uav), Some(ugv)) = (of(VehicleKind::Multicopter), of(VehicleKind::Ugv)) else {
        return random_yard_with(seed, obstacles, o);
    };
    let mut vehicles = Vec::new();
    for k in 0..uavs.max(ugvs) {
        let y = 3.0 + 7.0 * k as f64;
        if k < uavs {
            vehicles.push(Vehicle { name: format!("uav{}", k + 1), start: Vector3::new(3.0, y + 2.5, 0.0), ..uav.clone() });
        }
        if k < ugvs {
            vehicles.push(Vehicle { name: format!("ugv{}", k + 1), start: Vector3::new(3.0, y, 0.0), ..ugv.clone() });
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (sx, sy) = (o.size.x, o.size.y);
    let mut placed: Vec<Valve> = Vec::new();
    let mut tries = 0;
    while placed.len() < valves && tries < 10_000 {
        tries += 1;
        let grip = Vector3::new(rng.random_range(0.2 * sx..sx - 3.0), rng.random_range(4.0..sy - 4.0), 1.8);
        let apart = placed.iter().all(|v| (v.grip_point - grip).xy().norm() >= 8.0) && vehicles.iter().all(|v| (v.start - grip).xy().norm() >= 8.0);
        if apart {
            let name = format!("v{}", placed.len() + 1);
            placed.push(Valve { name, handle: grip + Vector3::new(0.9, 0.0, 0.0), grip_point: grip, ugv_goal: Vector3::new(grip.x - 0.5, grip.y, 0.0) });
        }
    }
    let max_radius = vehicles.iter().map(|v| v.radius).fold(0.0, f64::max);
    let mut keep_clear: Vec<Vector3<f64>> = vehicles.iter().map(|v| v.start).collect();
    keep_clear.extend(placed.iter().flat_map(|v| [v.grip_point, v.ugv_goal, v.handle]));
    let mut out = draw_obstacles(&mut rng, obstacles, o, &keep_clear, max_radius + o.keep_out_m);
    for v in &placed {
        let (x, y) = (v.handle.x + 0.1, v.handle.y);
        let shape = Shape::Box { min: Vector3::new(x, y - 0.6, 0.0), max: Vector3::new(x + 0.4, y + 0.6, 3.0) };
        out.push(Obstacle { name: format!("{}_post", v.name), shape, hidden: false });
    }
    Scenario {
        name: format!("fleet_yard_s{seed}_n{obstacles}_{uavs}uav_{ugvs}ugv_{valves}v"),
        bounds: Bounds { min: Vector3::zeros(), max: o.size },
        obstacles: out,
        valves: placed,
        vehicles,
        origin: reference.origin,
    }
}

/// `obstacles` obstacles drawn inside the blocks, none within `clear` of a point of
/// `keep_clear` (horizontally); fewer if the blocks are full.
fn draw_obstacles(rng: &mut ChaCha8Rng, obstacles: usize, o: &YardOptions, keep_clear: &[Vector3<f64>], clear: f64) -> Vec<Obstacle> {
    let blocks = block_cells(o);
    let mut out = Vec::with_capacity(obstacles);
    let mut attempts = 0usize;
    while out.len() < obstacles && attempts < obstacles * 1000 + 1000 {
        attempts += 1;
        let (lo, hi) = blocks[rng.random_range(0..blocks.len())];
        let mut shape = draw_shape(rng, o, lo, hi);
        // (The default draws no extra number, so its yards stay as they were.)
        if let Shape::Box { min, max } = shape
            && o.cluster_fraction > 0.0
            && !out.is_empty()
            && rng.random_range(0.0..1.0) < o.cluster_fraction
        {
            let Obstacle { shape: other, .. } = &out[rng.random_range(0..out.len())];
            shape = against(rng, other, max - min).unwrap_or(shape);
        }
        let (a, b) = shape.aabb();
        let within = |(lo, hi): &((f64, f64), (f64, f64))| a.x >= lo.0 - 1e-9 && a.y >= lo.1 - 1e-9 && b.x <= hi.0 + 1e-9 && b.y <= hi.1 + 1e-9;
        let inside = within(&(lo, hi)) || (o.cluster_fraction > 0.0 && blocks.iter().any(within));
        let in_bounds = (0..3).all(|i| a[i] >= 0.0 && b[i] <= o.size[i]);
        let near = keep_clear.iter().any(|p| {
            let dx = (a.x - p.x).max(p.x - b.x).max(0.0);
            let dy = (a.y - p.y).max(p.y - b.y).max(0.0);
            dx.hypot(dy) < clear
        });
        if inside && in_bounds && !near {
            out.push(Obstacle { name: format!("o{}", out.len()), shape, hidden: false });
        }
    }
    out
}

/// The blocks between the roads, as (min x, min y), (max x, max y).
fn block_cells(o: &YardOptions) -> Vec<((f64, f64), (f64, f64))> {
    let axis = |len: f64| -> Vec<(f64, f64)> {
        if o.road_spacing_m <= 0.0 {
            return vec![(0.0, len)];
        }
        let half = o.road_width_m / 2.0;
        let n = (len / o.road_spacing_m).ceil().max(1.0) as usize;
        (0..n)
            .map(|k| (k as f64 * o.road_spacing_m + half, ((k + 1) as f64 * o.road_spacing_m).min(len) - half))
            .filter(|(a, b)| b - a > o.box_size_m.0)
            .collect()
    };
    let (xs, ys) = (axis(o.size.x), axis(o.size.y));
    xs.iter().flat_map(|&(x0, x1)| ys.iter().map(move |&(y0, y1)| ((x0, y0), (x1, y1)))).collect()
}

fn draw_shape(rng: &mut ChaCha8Rng, o: &YardOptions, lo: (f64, f64), hi: (f64, f64)) -> Shape {
    let (s0, s1) = o.box_size_m;
    let kind: f64 = rng.random_range(0.0..1.0);
    let (x, y) = (rng.random_range(lo.0..hi.0), rng.random_range(lo.1..hi.1));
    if kind < o.box_fraction {
        let (w, d, h) = (rng.random_range(s0..s1), rng.random_range(s0..s1), rng.random_range(s0..s1));
        Shape::Box { min: Vector3::new(x, y, 0.0), max: Vector3::new(x + w, y + d, h) }
    } else if kind < o.box_fraction + o.tank_fraction {
        let radius = rng.random_range(s0 / 2.0..s1 / 2.0);
        let height = rng.random_range(2.0..15.0f64).min(o.size.z);
        Shape::Cylinder { from: Vector3::new(x, y, 0.0), to: Vector3::new(x, y, height), radius }
    } else {
        let radius = rng.random_range(0.1..0.6);
        let support = rng.random_range(0.0..1.5);
        let length = rng.random_range(4.0..20.0);
        let angle = match rng.random_range(0..8u32) {
            0 => rng.random_range(0.0..std::f64::consts::PI),
            k => (k % 2) as f64 * std::f64::consts::FRAC_PI_2,
        };
        let z = support + radius;
        let from = Vector3::new(x, y, z);
        Shape::Cylinder { from, to: from + Vector3::new(angle.cos(), angle.sin(), 0.0) * length, radius }
    }
}

/// A box of `size` placed against box `other` (none if `other` is no box): on
/// a random side, flush with it (touching) or overlapping it by up to a quarter
/// of the side, shifted along it; sometimes with a coordinate copied exactly, so
/// corners and edges coincide.
fn against(rng: &mut ChaCha8Rng, other: &Shape, size: Vector3<f64>) -> Option<Shape> {
    let Shape::Box { min: a, max: b } = *other else { return None };
    let axis = rng.random_range(0..2usize);
    let along = 1 - axis;
    let overlap = if rng.random_range(0..2u32) == 0 { 0.0 } else { rng.random_range(0.0..0.25) * size[axis] };
    let mut min = Vector3::new(0.0, 0.0, 0.0);
    min[axis] = if rng.random_range(0..2u32) == 0 { b[axis] - overlap } else { a[axis] - size[axis] + overlap };
    min[along] = match rng.random_range(0..3u32) {
        0 => a[along],
        1 => b[along] - size[along],
        _ => rng.random_range(a[along] - size[along] * 0.9..b[along] - size[along] * 0.1),
    };
    Some(Shape::Box { min, max: min + size })
}

/// A TOML number that reads back to the same `f64`.
fn num(x: f64) -> String {
    let s = format!("{x:?}");
    if s.contains(['.', 'e', 'E', 'n', 'i']) { s } else { format!("{s}.0") }
}

fn vec3(v: Vector3<f64>) -> String {
    format!("[{}, {}, {}]", num(v.x), num(v.y), num(v.z))
}

fn quoted(s: &str) -> String {
    format!("{s:?}")
}

impl Scenario {
    /// The scenario as a TOML file in the schema of `world/scenarios/README.md`
    /// ([`Scenario::parse`] reads it back to an equal value).
    pub fn to_toml(&self) -> String {
        let mut t = String::new();
        let _ = writeln!(t, "# Written by world::generate (Scenario::to_toml).\nname = {}\n", quoted(&self.name));
        let _ = writeln!(t, "[bounds]\nmin = {}\nmax = {}\n", vec3(self.bounds.min), vec3(self.bounds.max));
        let GeoOrigin { lat_deg, lon_deg, alt_m } = self.origin;
        let _ = writeln!(t, "[origin]\nlat_deg = {}\nlon_deg = {}\nalt_m = {}\n", num(lat_deg), num(lon_deg), num(alt_m));
        for o in &self.obstacles {
            let _ = writeln!(t, "[[obstacle]]\nname = {}", quoted(&o.name));
            if o.hidden {
                let _ = writeln!(t, "hidden = true");
            }
            match o.shape {
                Shape::Box { min, max } => {
                    let _ = writeln!(t, "shape = \"box\"\nmin = {}\nmax = {}\n", vec3(min), vec3(max));
                }
                Shape::Cylinder { from, to, radius } => {
                    let _ = writeln!(t, "shape = \"cylinder\"\nfrom = {}\nto = {}\nradius = {}\n", vec3(from), vec3(to), num(radius));
                }
            }
        }
        // One valve as the single [valve] table, several as named [[valve]] tables.
        let header = if self.valves.len() == 1 { "[valve]" } else { "[[valve]]" };
        for v in &self.valves {
            let (name, handle, grip, goal) = (quoted(&v.name), vec3(v.handle), vec3(v.grip_point), vec3(v.ugv_goal));
            let _ = writeln!(t, "{header}\nname = {name}\nhandle = {handle}\ngrip_point = {grip}\nugv_goal = {goal}\n");
        }
        for v in &self.vehicles {
            let _ = writeln!(t, "[[vehicle]]\nname = {}\nkind = \"{}\"\nstart = {}", quoted(&v.name), v.kind, vec3(v.start));
            let _ = writeln!(t, "radius = {}\nmax_speed = {}\nmax_accel = {}", num(v.radius), num(v.max_speed_m_s), num(v.max_accel_m_s2));
            let _ = writeln!(t, "energy_per_m = {}\nmass = {}", num(v.energy_per_m), num(v.mass_kg));
            let _ = writeln!(t, "battery_energy = {}\nsensing_range_m = {}", num(v.battery_energy), num(v.sensing_range_m));
            match v.kind {
                VehicleKind::Multicopter => {
                    let _ = writeln!(t, "energy_per_m_carrying = {}", num(v.energy_per_m_carrying));
                }
                VehicleKind::Ugv => {
                    let _ = writeln!(t, "deck_height = {}", num(v.deck_height_m));
                }
            }
            let m = &v.manipulation;
            let _ = writeln!(t, "perch_cost = {}\nrelease_cost = {}\ngrip_cost = {}\nturn_cost = {}", num(m.perch_cost), num(m.release_cost), num(m.grip_cost), num(m.turn_cost));
            let _ = writeln!(
                t,
                "perch_duration = {}\nrelease_duration = {}\ngrip_duration = {}\nturn_duration = {}\n",
                num(m.perch_duration_s),
                num(m.release_duration_s),
                num(m.grip_duration_s),
                num(m.turn_duration_s)
            );
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_yard_and_other_seed_other_yard() {
        let a = random_yard(7, 300);
        assert_eq!(a, random_yard(7, 300));
        assert_eq!(a.obstacles.len(), 300);
        assert_ne!(a.obstacles, random_yard(8, 300).obstacles);
    }

    #[test]
    fn starts_and_goals_are_clear_with_a_margin() {
        for seed in 1..4 {
            let s = random_yard(seed, 1000);
            assert_eq!(s.obstacles.len(), 1000);
            let clear = |p: Vector3<f64>, r: f64| {
                s.obstacles.iter().all(|o| {
                    let (a, b) = o.shape.aabb();
                    let dx = (a.x - p.x).max(p.x - b.x).max(0.0);
                    let dy = (a.y - p.y).max(p.y - b.y).max(0.0);
                    dx.hypot(dy) >= r + 1.0
                })
            };
            for v in &s.vehicles {
                assert!(clear(v.start, v.radius), "{} start", v.name);
            }
            assert!(clear(s.valve().grip_point, 0.5) && clear(s.valve().ugv_goal, 0.4));
            assert!(s.obstacles.iter().all(|o| {
                let (a, b) = o.shape.aabb();
                s.bounds.contains(a) && s.bounds.contains(b)
            }));
        }
    }

    #[test]
    fn the_toml_file_reads_back_to_the_same_scenario() {
        let s = random_yard(3, 200);
        let text = s.to_toml();
        let back = Scenario::parse(&text, "yard.toml").unwrap();
        assert_eq!(back, s);
        let dir = std::env::temp_dir().join(format!("random_yard_{}.toml", std::process::id()));
        std::fs::write(&dir, &text).unwrap();
        assert_eq!(Scenario::load(&dir).unwrap(), s);
        let _ = std::fs::remove_file(&dir);
        let builtin = Scenario::builtin();
        assert_eq!(Scenario::parse(&builtin.to_toml(), "b.toml").unwrap(), builtin);
    }
}
