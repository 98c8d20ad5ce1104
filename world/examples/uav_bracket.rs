//! The UAV's bracket on random yards (`world::generate`): the planned length and
//! the lower bound `plan_path` reports (the floor-prism bound of
//! `plan::bracket3d`, or the straight line), at a few budgets.
//! `cargo run --release -p world --example uav_bracket -- [--sizes 100,300,1000,3000] [--seeds 1-3] [--budgets 0.05,1]`

use std::time::{Duration, Instant};

use nalgebra::Vector3;
use world::generate::random_yard;
use world::{PlanOptions, RobotKind, VehicleKind, World, plan_path};

fn list<T: std::str::FromStr>(s: &str) -> Vec<T> {
    if let Some((a, b)) = s.split_once('-')
        && let (Ok(a), Ok(b)) = (a.parse::<u64>(), b.parse::<u64>())
    {
        return (a..=b).filter_map(|x| x.to_string().parse().ok()).collect();
    }
    s.split(',').filter_map(|x| x.trim().parse().ok()).collect()
}

fn main() {
    let (mut sizes, mut seeds, mut budgets) = (vec![100usize, 300, 1000, 3000], vec![1u64, 2, 3], vec![0.05f64, 1.0]);
    let mut it = std::env::args().skip(1);
    while let (Some(flag), Some(v)) = (it.next(), it.next()) {
        match flag.as_str() {
            "--sizes" => sizes = list(&v),
            "--seeds" => seeds = list(&v),
            "--budgets" => budgets = list(&v),
            other => eprintln!("ignored: {other}"),
        }
    }
    println!("| obstacles | seed | budget s | straight m | lower bound m | length m | gap % | ms |");
    println!("|---|---|---|---|---|---|---|---|");
    for &n in &sizes {
        for &seed in &seeds {
            let yard = random_yard(seed, n);
            let world = World::new(&yard);
            let Some(uav) = yard.first_of_kind(VehicleKind::Multicopter) else { return };
            let from = Vector3::new(uav.start.x, uav.start.y, 1.0);
            let to = yard.valve().grip_point;
            for &b in &budgets {
                let options = PlanOptions { budget: Duration::from_secs_f64(b), ..PlanOptions::default() };
                let t = Instant::now();
                match plan_path(&world, RobotKind::Uav, from, to, &options) {
                    Ok(p) => println!(
                        "| {n} | {seed} | {b} | {:.3} | {:.3} | {:.3} | {:.3} | {:.1} |",
                        (to - from).norm(),
                        p.lower_bound_m,
                        p.length_m,
                        100.0 * (p.length_m / p.lower_bound_m - 1.0),
                        t.elapsed().as_secs_f64() * 1e3
                    ),
                    Err(e) => println!("| {n} | {seed} | {b} | {e} |"),
                }
            }
        }
    }
}
