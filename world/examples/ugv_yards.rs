//! The UGV's exact planner on random yards (`world::generate`): time of the
//! first and of repeated queries (the floor index is cached per world), length,
//! and what a short budget gives.
//!
//! ```text
//! cargo run --release -p world --example ugv_yards -- [--sizes 100,300,1000,3000] [--seeds 1-3]
//!     [--reps 5] [--clustered] [--loop N] [--reference]
//! ```
//! `--reference` plans on the built-in reference yard instead (one row, size 7).
//! `--reps` repeats the query in the same world (the median is shown); `--loop N`
//! only plans N times on each yard and prints nothing else (for a profiler).

use std::time::{Duration, Instant};

use world::generate::{random_yard, random_yard_with, YardOptions};
use world::{PlanOptions, RobotKind, Scenario, VehicleKind, World, plan_path};

struct Args {
    sizes: Vec<usize>,
    seeds: Vec<u64>,
    reps: usize,
    clustered: bool,
    profile_loops: usize,
    reference: bool,
}

fn parse() -> Result<Args, String> {
    let mut a = Args { sizes: vec![100, 300, 1000, 3000], seeds: vec![1, 2, 3], reps: 5, clustered: false, profile_loops: 0, reference: false };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--sizes" => a.sizes = value()?.split(',').map(|s| s.trim().parse().map_err(|_| "--sizes: counts".to_string())).collect::<Result<_, _>>()?,
            "--seeds" => {
                let v = value()?;
                a.seeds = match v.split_once('-') {
                    Some((x, y)) => {
                        let (x, y): (u64, u64) = (x.parse().map_err(|_| "--seeds: A-B")?, y.parse().map_err(|_| "--seeds: A-B")?);
                        (x..=y).collect()
                    }
                    None => v.split(',').map(|s| s.trim().parse().map_err(|_| "--seeds: numbers".to_string())).collect::<Result<_, _>>()?,
                }
            }
            "--reps" => a.reps = value()?.parse().map_err(|_| "--reps: a count")?,
            "--clustered" => a.clustered = true,
            "--reference" => a.reference = true,
            "--loop" => a.profile_loops = value()?.parse().map_err(|_| "--loop: a count")?,
            other => return Err(format!("unknown argument `{other}`")),
        }
    }
    Ok(a)
}

fn yard(seed: u64, n: usize, clustered: bool) -> Scenario {
    if clustered { random_yard_with(seed, n, &YardOptions::clustered()) } else { random_yard(seed, n) }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

fn main() {
    let args = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("ugv_yards: {e}");
            std::process::exit(2);
        }
    };
    if args.profile_loops == 0 {
        println!("| obstacles | seed | first ms | median of {} ms | best ms | worst ms | length m | 5 ms budget | 20 ms budget |", args.reps);
        println!("|---|---|---|---|---|---|---|---|---|");
    }
    let (sizes, seeds) = if args.reference { (vec![0], vec![0]) } else { (args.sizes.clone(), args.seeds.clone()) };
    for &n in &sizes {
        for &seed in &seeds {
            let yard = if args.reference { Scenario::builtin() } else { yard(seed, n, args.clustered) };
            let n = yard.obstacles.len();
            let world = World::new(&yard);
            let Some(ugv) = yard.first_of_kind(VehicleKind::Ugv) else { return };
            let run = |ms: u64| {
                let options = PlanOptions { budget: Duration::from_millis(ms), ..PlanOptions::default() };
                let t = Instant::now();
                let path = plan_path(&world, RobotKind::Ugv, ugv.start, yard.valve().ugv_goal, &options);
                (t.elapsed().as_secs_f64() * 1e3, path)
            };
            if args.profile_loops > 0 {
                for _ in 0..args.profile_loops {
                    let _ = run(10_000);
                }
                continue;
            }
            let (first, path) = run(10_000);
            let again: Vec<f64> = (0..args.reps).map(|_| run(10_000).0).collect();
            let worst = again.iter().cloned().fold(first, f64::max);
            let best = again.iter().cloned().fold(first, f64::min);
            let outcome = |ms| match run(ms) {
                (t, Ok(p)) => format!("{t:.1} ms, {:.3} m{}", p.length_m, if p.optimal { " (optimal)" } else { "" }),
                (t, Err(e)) => format!("{t:.1} ms, {e}"),
            };
            let length = path.map(|p| format!("{:.4}{}", p.length_m, if p.optimal { " (optimal)" } else { "" })).unwrap_or_else(|e| e.to_string());
            println!("| {n} | {seed} | {first:.2} | {:.2} | {best:.2} | {worst:.2} | {length} | {} | {} |", median(again), outcome(5), outcome(20));
        }
    }
}
