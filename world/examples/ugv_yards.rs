//! The UGV's exact planner on random yards (`world::generate`): time of the
//! first and of a repeated query (the floor index is cached per world), length,
//! and what a short budget gives. `cargo run --release -p world --example ugv_yards`.

use std::time::{Duration, Instant};

use world::generate::random_yard;
use world::{PlanOptions, RobotKind, VehicleKind, World, plan_path};

fn main() {
    println!("| obstacles | seed | first ms | again ms | length m | 5 ms budget | 20 ms budget |");
    println!("|---|---|---|---|---|---|---|");
    for n in [100, 300, 1000, 3000] {
        for seed in 1..=3 {
            let yard = random_yard(seed, n);
            let world = World::new(&yard);
            let Some(ugv) = yard.first_of_kind(VehicleKind::Ugv) else { return };
            let run = |ms: u64| {
                let options = PlanOptions { budget: Duration::from_millis(ms), ..PlanOptions::default() };
                let t = Instant::now();
                let path = plan_path(&world, RobotKind::Ugv, ugv.start, yard.valve.ugv_goal, &options);
                (t.elapsed().as_secs_f64() * 1e3, path)
            };
            let (first, path) = run(10_000);
            let (again, _) = run(10_000);
            let outcome = |ms| match run(ms) {
                (t, Ok(p)) => format!("{t:.1} ms, {:.3} m{}", p.length_m, if p.optimal { " (optimal)" } else { "" }),
                (t, Err(e)) => format!("{t:.1} ms, {e}"),
            };
            let length = path.map(|p| format!("{:.4}", p.length_m)).unwrap_or_else(|e| e.to_string());
            println!("| {n} | {seed} | {first:.2} | {again:.2} | {length} | {} | {} |", outcome(5), outcome(20));
        }
    }
}
