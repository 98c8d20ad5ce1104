//! Planner bench: our planners next to OMPL's on the reference yard, same
//! start, goal and budget, in one run.
//!
//! ```text
//! cargo run --release -p world --bin planner_bench -- [--scenario FILE] [--budgets 0.01,0.05,0.2,1,5]
//!     [--seeds 3] [--ompl native|python|none] [--python PATH]
//! cargo run --release -p world --bin planner_bench -- --yards 100,300,1000,3000 [--yard-seed 1]
//!     [--budgets 0.05,0.2,1] [--best-budget 30] [--ompl native,python] [--robots uav,ugv]
//! ```
//! With `--yards`, each size is a random yard from `world::generate` (seeded),
//! written as a scenario file the peer scripts read, and the UAV's lifted start
//! to the grip point and the UGV's start to its goal are planned by ours and by
//! OMPL (native C++ and the Python bindings) in one run, same budgets and
//! clearances; every path is re-checked by `yards::check_path` (a ball) or
//! `yards::check_floor_path` (a disc at every height), which use the scenario's
//! own analytic distances, not the collision model. The UGV rows print ours over
//! OMPL's best at the same budget (the peers grow obstacles as boxes, a superset
//! of the disc robot's; ours is exact for the disc).
//! OMPL runs through the peer scripts in `../shared/bench` (relative to the
//! repository): `ompl_native.py` (C++ OMPL, `apt-get install libompl-dev ...`)
//! or `ompl_bench.py` (OMPL's Python bindings, `pip install ompl numpy` in a
//! venv such as `target/bench-venv`). Those scripts grow obstacles as boxes (a
//! superset of the disc robot's true obstacles); ours are exact, so the UGV
//! rows also show the disc optimum 147.654 m from `optimal_paths.py`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use nalgebra::Vector3;
use world::lift::{first_obstacle_on_line, LIFT_STANDOFF_M};
use world::plan::{plan_path, PlanOptions};
use world::{RobotKind, Scenario, VehicleKind, World};

#[path = "planner_bench/yards.rs"]
mod yards;

const USAGE: &str = "\
planner_bench: our planners next to OMPL's on a scenario (default: the reference yard),
same start, goal and budget, in one run.

Usage: planner_bench [--scenario FILE] [--budgets 0.01,0.05,0.2,1,5] [--seeds 3]
                     [--ompl native|python|none] [--python PATH]

  --ompl native   C++ OMPL through the shared bench's ompl_native.py (default)
  --ompl python   OMPL's Python bindings through ompl_bench.py (--python picks the interpreter)
  --ompl none     our planners only

  --yards N,N,..  random yards of N obstacles instead of the scenario (see the file's note);
                  --ompl may then name both peers: native,python
  --yard-seed S   the yards' seed (default 1)
  --best-budget S OMPL's long run for the best known length (default 30 s; 0 to skip)
  --clearance M   extra clearance of the yard problems (default 0)
  --robots R,R    the yard problems: uav (lifted start to the grip point), ugv (start to
                  its goal, a disc robot); default both";

struct Args {
    scenario: PathBuf,
    budgets_s: Vec<f64>,
    seeds: u64,
    ompl: String,
    python: String,
    yards: Vec<usize>,
    yard_seed: u64,
    best_budget_s: f64,
    clearance_m: f64,
    /// `--robots`: the yard problems to run (uav, ugv).
    robots: Vec<String>,
}

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn parse_args() -> Result<Args> {
    let mut a = Args {
        scenario: repo_root().join("world/scenarios/valve_yard.toml"),
        budgets_s: vec![0.01, 0.05, 0.2, 1.0, 5.0],
        seeds: 3,
        ompl: "native".into(),
        python: {
            let venv = repo_root().join("target/bench-venv/bin/python");
            if venv.exists() { venv.display().to_string() } else { "python3".into() }
        },
        yards: Vec::new(),
        yard_seed: 1,
        best_budget_s: 30.0,
        clearance_m: 0.0,
        robots: vec!["uav".into(), "ugv".into()],
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().with_context(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--scenario" => a.scenario = PathBuf::from(value()?),
            "--budgets" => a.budgets_s = value()?.split(',').map(|s| s.trim().parse::<f64>().context("--budgets: seconds, comma-separated")).collect::<Result<_>>()?,
            "--seeds" => a.seeds = value()?.parse().context("--seeds: a count")?,
            "--ompl" => a.ompl = value()?,
            "--python" => a.python = value()?,
            "--yards" => a.yards = value()?.split(',').map(|s| s.trim().parse::<usize>().context("--yards: obstacle counts, comma-separated")).collect::<Result<_>>()?,
            "--yard-seed" => a.yard_seed = value()?.parse().context("--yard-seed: a number")?,
            "--best-budget" => a.best_budget_s = value()?.parse().context("--best-budget: seconds")?,
            "--clearance" => a.clearance_m = value()?.parse().context("--clearance: metres")?,
            "--robots" => a.robots = value()?.split(',').map(|s| s.trim().to_string()).collect(),
            "--help" | "-h" => {
                println!("{USAGE}");
                std::process::exit(0);
            }
            other => bail!("unknown argument `{other}` (see --help)"),
        }
    }
    Ok(a)
}

struct Case {
    name: &'static str,
    kind: RobotKind,
    from: Vector3<f64>,
    to: Vector3<f64>,
    clearance_m: f64,
    /// `ompl_native.py --robots` and `--uav-extra-margin` for the same problem.
    ompl: Option<(&'static str, f64)>,
}

fn cases(scenario: &Scenario, world: &World) -> Result<Vec<Case>> {
    let uav = scenario.first_of_kind(VehicleKind::Multicopter).context("no multicopter")?;
    let ugv = scenario.first_of_kind(VehicleKind::Ugv).context("no UGV")?;
    let lifted = Vector3::new(uav.start.x, uav.start.y, 1.0);
    let mut out = vec![
        Case { name: "UGV start -> ugv_goal", kind: RobotKind::Ugv, from: ugv.start, to: scenario.valve().ugv_goal, clearance_m: 0.0, ompl: Some(("ugv", 0.0)) },
        Case { name: "UAV start@1m -> grip_point", kind: RobotKind::Uav, from: lifted, to: scenario.valve().grip_point, clearance_m: 0.0, ompl: Some(("uav", 0.0)) },
        Case { name: "UAV +0.5 m -> grip_point", kind: RobotKind::Uav, from: lifted, to: scenario.valve().grip_point, clearance_m: 0.5, ompl: Some(("uav", 0.5)) },
    ];
    if let Some(b) = first_obstacle_on_line(world, RobotKind::Ugv, ugv.start, scenario.valve().ugv_goal, LIFT_STANDOFF_M)? {
        let from = world::lift::carry_point_over(world, b.front_point)?;
        let to = world::lift::carry_point_over(world, b.far_point)?;
        out.push(Case { name: "carry UGV across the first obstacle", kind: RobotKind::UavCarryingUgv, from, to, clearance_m: 0.0, ompl: None });
    }
    Ok(out)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { f64::NAN } else { v[v.len() / 2] }
}

/// OMPL rows from the peer script: (robot, extra margin) -> rows.
fn run_ompl(args: &Args, robot: &str, margin: f64) -> Result<Vec<serde_json::Value>> {
    let bench = repo_root().join("../shared/bench");
    let script = match args.ompl.as_str() {
        "native" => "ompl_native.py",
        "python" => "ompl_bench.py",
        other => bail!("--ompl {other}: expected native, python or none"),
    };
    let json = std::env::temp_dir().join(format!("planner_bench_{robot}_{margin}_{}.json", std::process::id()));
    let budgets = args.budgets_s.iter().map(|b| b.to_string()).collect::<Vec<_>>().join(",");
    let mut cmd = Command::new(&args.python);
    cmd.arg(bench.join(script)).arg(&args.scenario).args(["--robots", robot, "--budgets", &budgets, "--seeds", &args.seeds.to_string()]);
    cmd.args(["--uav-extra-margin", &margin.to_string(), "--json"]).arg(&json);
    if script == "ompl_bench.py" {
        cmd.args(["--motion", "exact"]);
    } else {
        // Build the C++ peer inside our target dir, never in the shared folder.
        cmd.arg("--build-dir").arg(repo_root().join("target/ompl-native-build"));
    }
    eprintln!("running {cmd:?}");
    let out = cmd.output().with_context(|| format!("cannot run {}", args.python))?;
    if !out.status.success() {
        bail!("{script} failed: {}", String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or(""));
    }
    let text = std::fs::read_to_string(&json).with_context(|| format!("{script} wrote no {}", json.display()))?;
    let _ = std::fs::remove_file(&json);
    let v: serde_json::Value = serde_json::from_str(&text)?;
    Ok(v["rows"].as_array().cloned().unwrap_or_default())
}

fn med(row: &serde_json::Value, key: &str) -> Option<f64> {
    row[key].as_array().and_then(|a| a.first()).and_then(|x| x.as_f64())
}

fn main() -> Result<()> {
    let args = parse_args()?;
    if !args.yards.is_empty() {
        return yards::run(&args);
    }
    let scenario = Scenario::load(&args.scenario)?;
    let world = World::new(&scenario);
    println!("planner bench on {} ({} seeds; OMPL: {})\n", args.scenario.display(), args.seeds, args.ompl);
    for case in cases(&scenario, &world)? {
        let opts = |planner: &str, seed: u64, budget_s: f64| PlanOptions {
            planner: Some(planner.into()),
            seed,
            budget: Duration::from_secs_f64(budget_s),
            max_iterations: None,
            clearance_m: case.clearance_m,
        };
        // The default planner: median time over repeated runs (it ignores the budget).
        let mut times = Vec::new();
        let mut best = f64::NAN;
        for _ in 0..21 {
            let p = plan_path(&world, case.kind, case.from, case.to, &opts("visibility", 1, 5.0))?;
            times.push(p.planning_ms);
            best = p.length_m;
        }
        let t_vis = median(times);
        println!("## {}: ours visibility {:.4} m in {:.3} ms (median of 21)", case.name, best, t_vis);
        if case.kind == RobotKind::Ugv {
            println!("   disc optimum 147.654 m (optimal_paths.py): ours / optimum = {:.5}", best / 147.654);
        }
        let ompl_rows = match (&case.ompl, args.ompl.as_str()) {
            (_, "none") | (None, _) => Vec::new(),
            (Some((robot, margin)), _) => run_ompl(&args, robot, *margin).unwrap_or_else(|e| {
                println!("   OMPL not run: {e:#}");
                Vec::new()
            }),
        };
        println!("   {:>8}  {:>22} {:>22} | {:>16} {:>16} {:>16}", "budget s", "ours rrt_star m", "ours informed m", "OMPL RRT* raw/simp", "Informed raw/simp", "BIT* raw/simp");
        for &b in &args.budgets_s {
            let ours = |planner: &str| {
                let lens: Vec<f64> = (1..=args.seeds).filter_map(|s| plan_path(&world, case.kind, case.from, case.to, &opts(planner, s, b)).ok()).map(|p| p.length_m).collect();
                format!("{:.3} ({}/{})", median(lens.clone()), lens.len(), args.seeds)
            };
            let ompl = |planner: &str| {
                ompl_rows
                    .iter()
                    .find(|r| r["planner"] == planner && (r["budget"].as_f64().unwrap_or(-1.0) - b).abs() < 1e-9)
                    .map(|r| format!("{:.3}/{:.3}", med(r, "raw_len").unwrap_or(f64::NAN), med(r, "simp_len").unwrap_or(f64::NAN)))
                    .unwrap_or_else(|| "-".into())
            };
            println!("   {:>8}  {:>22} {:>22} | {:>18} {:>17} {:>16}", b, ours("rrt_star"), ours("informed_rrt_star"), ompl("RRTstar"), ompl("InformedRRTstar"), ompl("BITstar"));
        }
        // How much sooner we reach the best length OMPL reaches at its largest budget.
        let b_max = args.budgets_s.iter().cloned().fold(0.0, f64::max);
        let ompl_best = ompl_rows
            .iter()
            .filter(|r| (r["budget"].as_f64().unwrap_or(-1.0) - b_max).abs() < 1e-9)
            .flat_map(|r| [med(r, "raw_len"), med(r, "simp_len")])
            .flatten()
            .fold(f64::INFINITY, f64::min);
        if ompl_best.is_finite() {
            println!(
                "   best OMPL length at {b_max} s: {ompl_best:.4} m; ours {best:.4} m ({}) in {t_vis:.3} ms = {:.0}x sooner",
                if best <= ompl_best + 1e-9 { "shorter or equal" } else { "LONGER" },
                b_max * 1e3 / t_vis
            );
        }
        println!();
    }
    Ok(())
}
