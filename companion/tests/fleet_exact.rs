//! On small random fleets (up to 3 vehicles and 3 valves), `companion plan`'s
//! search finds a plan of the same least energy as an exhaustive search over
//! every order, assignment and transfer candidate, never dearer than the greedy
//! baseline, and its agents agree on that plan over the generated mission.

use std::time::{Duration, Instant};

use companion::fleet::{self, Fleet};
use companion::mission::geometry::default_plan_options;
use world::generate::{random_fleet_yard, YardOptions};
use world::Scenario;

/// (UAVs, UGVs, valves): every mix of up to 3 vehicles and 3 valves that the
/// exhaustive search gets through in seconds.
const FLEETS: [(usize, usize, usize); 7] = [(1, 0, 3), (1, 1, 1), (1, 1, 2), (1, 1, 3), (2, 1, 2), (2, 0, 3), (2, 1, 3)];

#[test]
fn the_search_matches_the_exhaustive_search_on_small_random_fleets() {
    let options = YardOptions { size: nalgebra::Vector3::new(40.0, 40.0, 10.0), road_spacing_m: 12.0, ..YardOptions::default() };
    let criteria = companion::mission::load_criteria(None).unwrap();
    let mut checked = 0;
    for seed in 1..=4u64 {
        for &(uavs, ugvs, valves) in &FLEETS {
            let made = random_fleet_yard(seed, 12, uavs, ugvs, valves, &options);
            let Ok(scenario) = Scenario::parse(&made.to_toml(), &made.name) else { continue };
            if scenario.valves.len() < valves {
                continue;
            }
            let fleet = Fleet::new(&scenario, &default_plan_options()).unwrap();
            let Ok(plan) = fleet::solve(&fleet, Instant::now() + Duration::from_secs(120)) else {
                assert!(fleet::exhaustive(&fleet).is_none(), "{}: the search found nothing, the exhaustive search did", scenario.name);
                continue;
            };
            assert!(plan.proven, "{}", scenario.name);
            let all = fleet::exhaustive(&fleet).unwrap();
            let tol = 1e-6 * all.energy.max(1.0);
            assert!((plan.energy - all.energy).abs() <= tol, "{}: search {} exhaustive {}", scenario.name, plan.energy, all.energy);
            if let Some(g) = fleet::greedy(&fleet) {
                assert!(plan.energy <= g.energy + tol, "{}: search {} greedy {}", scenario.name, plan.energy, g.energy);
            }
            let report = fleet::plan::plan_fleet(&scenario, &criteria, &default_plan_options(), Duration::from_secs(120)).unwrap();
            assert!((report.agreed.cost - plan.energy).abs() <= tol, "{}: agreed {} planned {}", scenario.name, report.agreed.cost, plan.energy);
            eprintln!("{}: {:.2} (exhaustive {:.2} over {} plans; search {} plans)", scenario.name, plan.energy, all.energy, all.explored, plan.explored);
            checked += 1;
        }
    }
    assert!(checked >= 20, "only {checked} random fleets could be checked");
}
