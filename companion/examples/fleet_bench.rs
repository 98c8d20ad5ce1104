//! How fast `companion plan` plans a fleet, and how much energy it saves over the
//! greedy baseline (each valve to the nearest UAV, flying alone), on seeded random
//! yards (`world::generate::random_fleet_yard`).
//!
//! ```text
//! cargo run --release -p companion --example fleet_bench -- --fleets 4:4,8:8 --seeds 1-5
//! ```
//!
//! A fleet `V:K` has V vehicles (half UAVs, rounded up, and half UGVs) and K valves.
//! Each row is one yard: the whole of `companion plan` (search, mission tree, every
//! agent agreeing on it in memory), its energy and the baseline's.

use std::time::{Duration, Instant};

use clap::Parser;
use companion::fleet::plan::plan_fleet;
use companion::mission::geometry::default_plan_options;
use world::generate::{random_fleet_yard, YardOptions};
use world::Scenario;

#[derive(Parser)]
struct Args {
    /// Fleets as VEHICLES:VALVES, comma-separated.
    #[arg(long, default_value = "4:4,8:8", value_delimiter = ',')]
    fleets: Vec<String>,
    /// Seeds, as FIRST-LAST.
    #[arg(long, default_value = "1-5")]
    seeds: String,
    /// Obstacles per yard.
    #[arg(long, default_value_t = 60)]
    obstacles: usize,
    /// Side of the square yard, metres.
    #[arg(long, default_value_t = 100.0)]
    size: f64,
    /// The search's time limit, seconds.
    #[arg(long, default_value_t = 5.0)]
    search_s: f64,
}

fn range(s: &str) -> Result<std::ops::RangeInclusive<u64>, String> {
    let (a, b) = s.split_once('-').unwrap_or((s, s));
    let parse = |x: &str| x.trim().parse::<u64>().map_err(|e| format!("--seeds {s}: {e}"));
    Ok(parse(a)?..=parse(b)?)
}

fn main() -> Result<(), String> {
    let args = Args::parse();
    let criteria = companion::mission::load_criteria(None).map_err(|e| e.to_string())?;
    let options = YardOptions { size: nalgebra::Vector3::new(args.size, args.size, 20.0), ..YardOptions::default() };
    println!("{:>8} {:>5} {:>10} {:>10} {:>7} {:>9} {:>9} {:>7} {:>8}", "fleet", "seed", "energy", "greedy", "ratio", "plan_s", "search_s", "proven", "agreed");
    for fleet in &args.fleets {
        let (v, k) = fleet.split_once(':').ok_or(format!("--fleets {fleet}: expected VEHICLES:VALVES"))?;
        let vehicles: usize = v.parse().map_err(|e| format!("--fleets {fleet}: {e}"))?;
        let valves: usize = k.parse().map_err(|e| format!("--fleets {fleet}: {e}"))?;
        let (mut worst_s, mut ratios) = (0.0f64, Vec::new());
        for seed in range(&args.seeds)? {
            let made = random_fleet_yard(seed, args.obstacles, vehicles.div_ceil(2), vehicles / 2, valves, &options);
            // Written and read back, so the yard passes every check a scenario file does.
            let scenario = Scenario::parse(&made.to_toml(), &made.name).map_err(|e| e.to_string())?;
            let started = Instant::now();
            let report = plan_fleet(&scenario, &criteria, &default_plan_options(), Duration::from_secs_f64(args.search_s)).map_err(|e| format!("{}: {e}", scenario.name))?;
            let took = started.elapsed().as_secs_f64();
            worst_s = worst_s.max(took);
            let greedy = report.greedy.as_ref().map_or(f64::NAN, |g| g.energy);
            let agreed = (report.agreed.cost - report.energy).abs() <= 1e-6 * report.energy.max(1.0);
            ratios.push(report.energy / greedy);
            println!(
                "{:>8} {:>5} {:>10.1} {:>10.1} {:>7.3} {:>9.3} {:>9.3} {:>7} {:>8}",
                fleet, seed, report.energy, greedy, report.energy / greedy, took, report.search_s, report.proven, agreed
            );
        }
        let worst_ratio = ratios.iter().copied().fold(0.0, f64::max);
        println!("{fleet}: slowest plan {worst_s:.3} s; energy over the baseline's at most {worst_ratio:.3}");
    }
    Ok(())
}
