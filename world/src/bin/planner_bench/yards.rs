//! `planner_bench --yards`: random yards of growing size, the UAV's lifted start
//! to the grip point and the UGV's start to its goal, ours next to native C++
//! OMPL and OMPL's Python bindings on the same problem and budgets, every path
//! re-checked independently.

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use nalgebra::Vector3;
use world::generate::random_yard;
use world::plan::{plan_path, PlanOptions};
use world::scenario::Shape;
use world::{RobotKind, Scenario, VehicleKind, World};

use super::{median, repo_root, Args};

/// A problem of a yard: the UAV's start lifted to 1 m (as the peer scripts do)
/// to the grip point, or the UGV's start to its goal (the clearance the disc
/// robot's radius, plus the extra clearance).
struct Problem {
    kind: RobotKind,
    from: Vector3<f64>,
    to: Vector3<f64>,
    radius: f64,
    clearance_m: f64,
}

impl Problem {
    /// The name the peer scripts give the robot (`--robots`).
    fn peer_name(&self) -> &'static str {
        if self.kind == RobotKind::Ugv { "ugv" } else { "uav" }
    }

    /// Independent re-check: the least clearance beyond the body, and whether in bounds.
    fn check(&self, scenario: &Scenario, path: &[Vector3<f64>]) -> (f64, bool) {
        let r = self.radius + self.clearance_m;
        if self.kind == RobotKind::Ugv { check_floor_path(scenario, r, path) } else { check_path(scenario, r, path) }
    }
}

/// Independent re-check of a UAV path: the exact minimum, over every segment and
/// every obstacle near it, of the scenario's analytic distance from the ball's
/// centre (convex along a segment, so a golden-section search finds it), and the
/// bounds. Returns the smallest clearance left beyond the ball (negative: an
/// intrusion) and whether the path stays in bounds.
pub(crate) fn check_path(scenario: &Scenario, radius: f64, path: &[Vector3<f64>]) -> (f64, bool) {
    let b = &scenario.bounds;
    let in_bounds = path.iter().all(|p| (0..3).all(|i| p[i] >= b.min[i] + radius - 1e-6 && p[i] <= b.max[i] - radius + 1e-6));
    let mut least = f64::INFINITY;
    for w in path.windows(2) {
        let (a, c) = (w[0], w[1]);
        let (lo, hi) = (a.inf(&c), a.sup(&c));
        for o in &scenario.obstacles {
            let (olo, ohi) = o.shape.aabb();
            let gap = Vector3::from_fn(|i, _| (olo[i] - hi[i]).max(lo[i] - ohi[i]).max(0.0)).norm();
            if gap - radius > least.min(1.0) {
                continue;
            }
            least = least.min(segment_min_distance(&o.shape, a, c) - radius);
        }
    }
    if path.len() == 1 {
        least = scenario.obstacles.iter().map(|o| o.shape.distance(path[0]) - radius).fold(f64::INFINITY, f64::min);
    }
    (least, in_bounds)
}

/// The same for a ground robot, a disc of `radius` at every height: the
/// horizontal distance from the path to every obstacle, as the minimum over
/// heights of the scenario's distance (convex in the height and along a segment
/// for a convex solid, so nested golden-section searches find it), and the bounds
/// in x and y.
pub(crate) fn check_floor_path(scenario: &Scenario, radius: f64, path: &[Vector3<f64>]) -> (f64, bool) {
    let b = &scenario.bounds;
    let in_bounds = path.iter().all(|p| (0..2).all(|i| p[i] >= b.min[i] + radius - 1e-6 && p[i] <= b.max[i] - radius + 1e-6));
    let mut least = f64::INFINITY;
    let flat = |p: Vector3<f64>| Vector3::new(p.x, p.y, 0.0);
    for w in path.windows(2) {
        let (a, c) = (flat(w[0]), flat(w[1]));
        let (lo, hi) = (a.inf(&c), a.sup(&c));
        for o in &scenario.obstacles {
            let (olo, ohi) = o.shape.aabb();
            let gap = Vector3::from_fn(|i, _| if i == 2 { 0.0 } else { (olo[i] - hi[i]).max(lo[i] - ohi[i]).max(0.0) }).norm();
            if gap - radius > least.min(1.0) {
                continue;
            }
            let at = |p: Vector3<f64>| golden_min(|z| o.shape.distance(Vector3::new(p.x, p.y, z)), olo.z, ohi.z);
            least = least.min(golden_min(|t| at(a + (c - a) * t), 0.0, 1.0) - radius);
        }
    }
    (least, in_bounds)
}

/// The least value of a convex function on `lo..hi` (golden-section search).
fn golden_min(f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> f64 {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let (mut lo, mut hi) = (lo, hi);
    let (mut x1, mut x2) = (hi - r * (hi - lo), lo + r * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    let (f_lo, f_hi) = (f(lo), f(hi));
    for _ in 0..60 {
        if f1 < f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - r * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + r * (hi - lo);
            f2 = f(x2);
        }
    }
    f_lo.min(f_hi).min(f1).min(f2)
}

fn segment_min_distance(shape: &Shape, a: Vector3<f64>, b: Vector3<f64>) -> f64 {
    let f = |t: f64| shape.distance(a + (b - a) * t);
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    let (mut x1, mut x2) = (hi - r * (hi - lo), lo + r * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..80 {
        if f1 < f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - r * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + r * (hi - lo);
            f2 = f(x2);
        }
    }
    f(0.0).min(f(1.0)).min(f1).min(f2)
}

/// Paths within this much of touching count as clear (our obstacles are modelled
/// 0.1 mm small so that touching is allowed; the golden section leaves ~1e-9).
const TOUCH_M: f64 = 2e-4;

struct Ours {
    length_m: f64,
    ms: f64,
    clear: bool,
}

fn ours(scenario: &Scenario, world: &World, pr: &Problem, planner: &str, seed: u64, budget_s: f64) -> Option<Ours> {
    let options = PlanOptions { planner: Some(planner.into()), seed, budget: Duration::from_secs_f64(budget_s), max_iterations: None, clearance_m: pr.clearance_m };
    let t0 = Instant::now();
    let result = plan_path(world, pr.kind, pr.from, pr.to, &options);
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let p = result.ok()?;
    let (least, in_bounds) = pr.check(scenario, &p.waypoints);
    Some(Ours { length_m: p.length_m, ms, clear: in_bounds && least >= -TOUCH_M })
}

/// One OMPL row: (planner, budget) -> (lengths of the simplified paths, how many
/// solved, how many re-checked clear, median CPU time to the first solution).
struct OmplRow {
    planner: String,
    budget: f64,
    best_len: Vec<f64>,
    solved: usize,
    clear: usize,
    runs: usize,
    t_first_ms: f64,
}

/// A peer's paths, each with the budget it was planned in.
type PeerPaths = Vec<(f64, Vec<Vector3<f64>>)>;

fn run_peer(args: &Args, peer: &str, toml: &PathBuf, robot: &str, budgets: &[f64], seeds: u64, clearance_m: f64) -> Result<(Vec<OmplRow>, PeerPaths)> {
    let bench = repo_root().join("../shared/bench");
    let (script, python) = match peer {
        "native" => ("ompl_native.py", "python3".to_string()),
        "python" => ("ompl_bench.py", args.python.clone()),
        other => bail!("--ompl {other}: expected native, python or none"),
    };
    let json = std::env::temp_dir().join(format!("planner_bench_yard_{peer}_{robot}_{}.json", std::process::id()));
    let list = budgets.iter().map(|b| b.to_string()).collect::<Vec<_>>().join(",");
    let mut cmd = Command::new(&python);
    cmd.arg(bench.join(script)).arg(toml).args(["--robots", robot, "--budgets", &list, "--seeds", &seeds.to_string()]);
    cmd.args(["--uav-extra-margin", &clearance_m.to_string(), "--json"]).arg(&json);
    // The reference optimum of the peer scripts builds a dense visibility graph,
    // far too large at this scale: a shim makes its numpy import fail, so they skip it.
    let shim = repo_root().join("target/planner-bench/no-numpy");
    std::fs::create_dir_all(shim.join("numpy"))?;
    std::fs::write(shim.join("numpy/__init__.py"), "raise ImportError('planner_bench: no reference optimum at yard scale')\n")?;
    cmd.env("PYTHONPATH", &shim);
    cmd.arg("--keep-paths");
    if peer == "native" {
        cmd.arg("--build-dir").arg(repo_root().join("target/ompl-native-build")).args(["--selftest", "200"]);
    } else {
        cmd.args(["--motion", "exact"]);
    }
    eprintln!("running {cmd:?}");
    let out = cmd.output().with_context(|| format!("cannot run {python}"))?;
    if !out.status.success() {
        bail!("{script} failed: {}", String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or(""));
    }
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).with_context(|| format!("{script} wrote no JSON"))?)?;
    let _ = std::fs::remove_file(&json);
    let mut paths = Vec::new();
    for r in v["runs"].as_array().into_iter().flatten() {
        for key in ["raw_path", "simp_path"] {
            if let Some(pts) = r[key].as_array() {
                let pts: Vec<Vector3<f64>> = pts
                    .iter()
                    // 2D points (the UGV's) are on the floor.
                    .filter_map(|p| p.as_array().map(|c| {
                        let at = |i: usize| c.get(i).and_then(|x| x.as_f64());
                        Vector3::new(at(0).unwrap_or(f64::NAN), at(1).unwrap_or(f64::NAN), if c.len() == 2 { 0.0 } else { at(2).unwrap_or(f64::NAN) })
                    }))
                    .collect();
                if pts.len() >= 2 {
                    paths.push((r["budget"].as_f64().unwrap_or(0.0), pts));
                }
            }
        }
    }
    let rows = v["rows"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|r| {
            let first = |k: &str| r[k].as_array().and_then(|a| a.first()).and_then(|x| x.as_f64());
            let budget = r["budget"].as_f64().unwrap_or(0.0);
            let planner = r["planner"].as_str().unwrap_or("?").to_string();
            let solved = || v["runs"].as_array().into_iter().flatten().filter(|x| x["planner"] == r["planner"] && x["budget"].as_f64() == Some(budget) && x["solved"] == true);
            // The peer's own exact re-check of both of its paths.
            let clear = solved().filter(|x| x["raw_valid_exact"] == true && x["simp_valid_exact"] == true).count();
            let lens: Vec<f64> = solved()
                .filter_map(|x| match (x["raw_len"].as_f64(), x["simp_len"].as_f64()) {
                    (Some(a), Some(b)) => Some(a.min(b)),
                    (a, b) => a.or(b),
                })
                .collect();
            OmplRow {
                planner,
                budget,
                best_len: lens,
                solved: r["solved"].as_u64().unwrap_or(0) as usize,
                clear,
                runs: r["n"].as_u64().unwrap_or(0) as usize,
                t_first_ms: first("t_first").map_or(f64::NAN, |t| t * 1e3),
            }
        })
        .collect();
    Ok((rows, paths))
}

/// The scenario as the peer scripts read it: they take axis-aligned cylinders
/// only, and grow every obstacle as its bounding box; so a cylinder along another
/// direction is written as its bounding box, which they grow the same way.
fn peer_scenario(scenario: &Scenario) -> Scenario {
    let mut s = scenario.clone();
    for o in &mut s.obstacles {
        if let Shape::Cylinder { from, to, .. } = o.shape {
            let d = to - from;
            if (0..3).filter(|&i| d[i].abs() > 1e-9).count() != 1 {
                let (min, max) = o.shape.aabb();
                o.shape = Shape::Box { min, max };
            }
        }
    }
    s
}

/// Runs the yard benchmark.
pub(crate) fn run(args: &Args) -> Result<()> {
    let dir = repo_root().join("target/planner-bench");
    std::fs::create_dir_all(&dir)?;
    let peers: Vec<&str> = args.ompl.split(',').map(str::trim).filter(|p| *p != "none" && !p.is_empty()).collect();
    println!("planner bench on random yards (world::generate, seed {}): {}; clearance {} m", args.yard_seed, args.robots.join(", "), args.clearance_m);
    println!("budgets {:?} s, {} seeds; OMPL peers: {:?}, best-known run {} s (UAV)\n", args.budgets_s, args.seeds, peers, args.best_budget_s);
    for &n in &args.yards {
        let scenario = random_yard(args.yard_seed, n);
        let toml = dir.join(format!("yard_{n}_s{}.toml", args.yard_seed));
        std::fs::write(&toml, scenario.to_toml())?;
        let peer_toml = dir.join(format!("yard_{n}_s{}_peers.toml", args.yard_seed));
        std::fs::write(&peer_toml, peer_scenario(&scenario).to_toml())?;
        let t0 = Instant::now();
        let world = World::new(&scenario);
        let build_ms = t0.elapsed().as_secs_f64() * 1e3;
        println!("## {n} obstacles ({}; world built in {build_ms:.1} ms)", toml.display());
        for robot in &args.robots {
            let pr = match robot.as_str() {
                "uav" => {
                    let uav = scenario.first_of_kind(VehicleKind::Multicopter).context("no multicopter")?;
                    Problem { kind: RobotKind::Uav, from: Vector3::new(uav.start.x, uav.start.y, 1.0), to: scenario.valve().grip_point, radius: uav.radius, clearance_m: args.clearance_m }
                }
                "ugv" => {
                    let ugv = scenario.first_of_kind(VehicleKind::Ugv).context("no UGV")?;
                    Problem { kind: RobotKind::Ugv, from: ugv.start, to: scenario.valve().ugv_goal, radius: ugv.radius, clearance_m: args.clearance_m }
                }
                other => bail!("--robots {other}: expected uav or ugv"),
            };
            compare(args, &peers, &scenario, &world, &pr, &peer_toml)?;
        }
        println!();
    }
    Ok(())
}

/// Ours next to the peers on one problem: a row per budget.
fn compare(args: &Args, peers: &[&str], scenario: &Scenario, world: &World, pr: &Problem, peer_toml: &PathBuf) -> Result<()> {
    let straight = (pr.to - pr.from).norm();
    let ugv = pr.kind == RobotKind::Ugv;
    println!("### {}: straight line {straight:.4} m", if ugv { "UGV start -> goal (disc robot)" } else { "UAV start@1m -> grip point" });
    let unbounded = ours(scenario, world, pr, "visibility", 1, 30.0);
    let mut best_known = unbounded.as_ref().map_or(f64::INFINITY, |o| o.length_m);
    if let Some(u) = &unbounded {
        println!("   ours visibility unbounded: {:.4} m in {:.1} ms, re-check {}", u.length_m, u.ms, if u.clear { "clear" } else { "FAILED" });
    }
    let mut ompl: Vec<(String, OmplRow)> = Vec::new();
    let mut all_budgets = args.budgets_s.clone();
    // Ours is the exact optimum on the floor: the peers need no long run there.
    if args.best_budget_s > 0.0 && !ugv {
        all_budgets.push(args.best_budget_s);
    }
    for peer in peers {
        match run_peer(args, peer, peer_toml, pr.peer_name(), &all_budgets, args.seeds, args.clearance_m) {
            Ok((rows, paths)) => {
                let failed = paths.iter().filter(|(_, p)| pr.check(scenario, p).0 < -TOUCH_M).count();
                println!("   OMPL {peer}: {} paths re-checked independently, {failed} intrude", paths.len());
                for r in rows {
                    if (r.budget - args.best_budget_s).abs() < 1e-9 && !ugv {
                        best_known = best_known.min(r.best_len.iter().cloned().fold(f64::INFINITY, f64::min));
                    }
                    ompl.push((peer.to_string(), r));
                }
            }
            Err(e) => println!("   OMPL {peer} not run: {e:#}"),
        }
    }
    println!("   best known length: {best_known:.4} m ({:.3}% over the straight line)", 100.0 * (best_known / straight - 1.0));
    let best_row: Vec<String> = ompl.iter().filter(|(_, r)| (r.budget - args.best_budget_s).abs() < 1e-9).map(|(peer, r)| format!("{peer} {} {:.3}", r.planner, r.best_len.iter().cloned().fold(f64::INFINITY, f64::min))).collect();
    if !best_row.is_empty() {
        println!("   OMPL at {} s: {}", args.best_budget_s, best_row.join("; "));
    }
    println!("   | budget s | ours visibility m (ms) | ×best known | ours rrt* m | ours informed m | OMPL best m (who) | ours / OMPL best | OMPL rows: best of seeds (solved/clear/runs), t_first |");
    println!("   |---|---|---|---|---|---|---|---|");
    for &b in &args.budgets_s {
        let vis = ours(scenario, world, pr, "visibility", 1, b);
        let vis_s = vis.as_ref().map_or("none".into(), |o| format!("{:.3} ({:.1}){}", o.length_m, o.ms, if o.clear { "" } else { " FAIL" }));
        let ratio_known = vis.as_ref().map_or("-".into(), |o| format!("{:.5}", o.length_m / best_known));
        let sampled = |planner: &str| {
            let runs: Vec<Ours> = (1..=args.seeds).filter_map(|s| ours(scenario, world, pr, planner, s, b)).collect();
            let bad = runs.iter().filter(|o| !o.clear).count();
            format!("{:.3} ({}/{}){}", median(runs.iter().map(|o| o.length_m).collect()), runs.len(), args.seeds, if bad > 0 { " FAIL" } else { "" })
        };
        let at_budget: Vec<&(String, OmplRow)> = ompl.iter().filter(|(_, r)| (r.budget - b).abs() < 1e-9).collect();
        let peers_s: Vec<String> = at_budget
            .iter()
            .map(|(peer, r)| format!("{peer} {} {:.3} ({}/{}/{}) {:.1} ms", r.planner, r.best_len.iter().cloned().fold(f64::INFINITY, f64::min), r.solved, r.clear, r.runs, r.t_first_ms))
            .collect();
        let ompl_best = at_budget
            .iter()
            .flat_map(|(peer, r)| r.best_len.iter().map(move |&l| (l, format!("{peer} {}", r.planner))))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let (best_s, ratio) = match (&ompl_best, &vis) {
            (Some((l, who)), Some(v)) => (format!("{l:.3} ({who})"), format!("{:.5}{}", v.length_m / l, if v.length_m > l + 1e-9 { " LONGER" } else { "" })),
            (Some((l, who)), None) => (format!("{l:.3} ({who})"), "ours none".into()),
            (None, _) => ("none".into(), "-".into()),
        };
        println!("   | {b} | {vis_s} | {ratio_known} | {} | {} | {best_s} | {ratio} | {} |", sampled("rrt_star"), sampled("informed_rrt_star"), peers_s.join("; "));
    }
    Ok(())
}
