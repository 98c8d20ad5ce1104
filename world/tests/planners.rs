//! Conformance, property and no-path tests run over every planner.

mod common;

use std::time::{Duration, Instant};

use common::*;
use nalgebra::Vector3;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use world::plan::{path_length, plan_path, solve, PlanOptions, PlannerStatus, PLANNERS};
use world::scenario::Bounds;
use world::RobotKind;

fn options(planner: &str, iterations: u64) -> PlanOptions {
    PlanOptions { planner: Some(planner.into()), seed: 7, budget: Duration::from_secs(20), max_iterations: Some(iterations), clearance_m: 0.0 }
}

fn open_bounds() -> Bounds {
    Bounds { min: Vector3::zeros(), max: Vector3::new(20.0, 20.0, 6.0) }
}

/// Known cases: (name, field, robot, from, to, the optimum where it is simple).
fn conformance_cases() -> Vec<(&'static str, Field, RobotKind, Vector3<f64>, Vector3<f64>, Option<f64>)> {
    let wall = || field(open_bounds(), vec![boxed("wall", [9.0, 0.0, 0.0], [11.0, 15.0, 6.0])]);
    let low = || field(open_bounds(), vec![boxed("low", [9.0, 0.0, 0.0], [11.0, 20.0, 1.0])]);
    let (a, b) = (Vector3::new(5.0, 5.0, 0.0), Vector3::new(15.0, 5.0, 0.0));
    vec![
        ("open floor", field(open_bounds(), vec![]), RobotKind::Ugv, Vector3::new(2.0, 2.0, 0.0), Vector3::new(18.0, 17.0, 0.0), Some((16.0f64.powi(2) + 15.0f64.powi(2)).sqrt())),
        ("around a wall", wall(), RobotKind::Ugv, a, b, None),
        ("over a low wall", low(), RobotKind::Uav, Vector3::new(5.0, 10.0, 1.0), Vector3::new(15.0, 10.0, 1.0), None),
        ("around a tall wall", wall(), RobotKind::Uav, Vector3::new(5.0, 10.0, 2.0), Vector3::new(15.0, 10.0, 2.0), None),
    ]
}

#[test]
fn every_planner_solves_the_conformance_cases() {
    for planner in PLANNERS {
        for (name, f, kind, from, to, optimum) in conformance_cases() {
            let p = plan_path(&f.world, kind, from, to, &options(planner, 3000)).unwrap_or_else(|e| panic!("{planner} / {name}: {e}"));
            assert_eq!(dense_recheck(&f, kind, &p.waypoints, 0.0), None, "{planner} / {name}");
            assert!((p.waypoints[0] - from).norm() < 1e-9 && (p.waypoints.last().unwrap() - to).norm() < 1e-9, "{planner} / {name}");
            assert!(p.length_m >= (to - from).norm() - 1e-9, "{planner} / {name}");
            // Exact planners are at the optimum; sampling ones within 10 % after 3000 iterations.
            let tolerance = if *planner == "visibility" { 1.002 } else { 1.10 };
            if let Some(optimum) = optimum {
                assert!(p.length_m <= optimum * tolerance, "{planner} / {name}: {} vs {optimum}", p.length_m);
            }
            assert!((p.length_m - path_length(&p.waypoints)).abs() < 1e-9);
        }
    }
}

#[test]
fn visibility_is_at_least_as_short_as_the_sampling_planners() {
    for (name, f, kind, from, to, _) in conformance_cases() {
        let exact = plan_path(&f.world, kind, from, to, &options("visibility", 1)).unwrap();
        for planner in ["rrt_star", "informed_rrt_star"] {
            let p = plan_path(&f.world, kind, from, to, &options(planner, 3000)).unwrap();
            // Exact on the floor; in 3D the refinement is local, so allow a little.
            let tolerance = if kind == RobotKind::Ugv { 1.0005 } else { 1.003 };
            assert!(exact.length_m <= p.length_m * tolerance, "{name}: visibility {} vs {planner} {}", exact.length_m, p.length_m);
        }
    }
}

fn walled_goal() -> Field {
    field(
        open_bounds(),
        vec![
            boxed("n", [8.0, 12.0, 0.0], [12.0, 12.5, 6.0]),
            boxed("s", [8.0, 7.5, 0.0], [12.0, 8.0, 6.0]),
            boxed("w", [7.5, 7.5, 0.0], [8.0, 12.5, 6.0]),
            boxed("e", [12.0, 7.5, 0.0], [12.5, 12.5, 6.0]),
        ],
    )
}

#[test]
fn no_path_cases_end_quickly_with_the_right_outcome() {
    let budget = Duration::from_millis(150);
    for planner in PLANNERS {
        let opts = PlanOptions { planner: Some(planner.to_string()), budget, ..PlanOptions::default() };
        for kind in [RobotKind::Ugv, RobotKind::Uav] {
            let f = walled_goal();
            let z = if kind == RobotKind::Ugv { 0.0 } else { 2.0 };
            let t = Instant::now();
            let s = solve(&f.world, kind, Vector3::new(2.0, 2.0, z), Vector3::new(10.0, 10.0, z), &opts).unwrap();
            assert!(matches!(s.status, PlannerStatus::NoPath { .. } | PlannerStatus::Approximate { .. }), "{planner} {kind:?}: {}", s.status);
            assert!(t.elapsed() < budget + Duration::from_millis(300), "{planner} took {:?}", t.elapsed());
            let e = plan_path(&f.world, kind, Vector3::new(2.0, 2.0, z), Vector3::new(10.0, 10.0, z), &opts).unwrap_err();
            assert!(e.to_string().starts_with("no path for the"), "{e}");

            let s = solve(&f.world, kind, Vector3::new(10.0, 12.2, z), Vector3::new(2.0, 2.0, z), &opts).unwrap();
            assert_eq!(s.status, PlannerStatus::InvalidStart, "{planner}");
            let e = plan_path(&f.world, kind, Vector3::new(10.0, 12.2, z), Vector3::new(2.0, 2.0, z), &opts).unwrap_err();
            assert!(e.to_string().contains("inside obstacle `n`"), "{e}");

            let s = solve(&f.world, kind, Vector3::new(2.0, 2.0, z), Vector3::new(25.0, 2.0, z), &opts).unwrap();
            assert_eq!(s.status, PlannerStatus::InvalidGoal, "{planner}");
            let e = plan_path(&f.world, kind, Vector3::new(2.0, 2.0, z), Vector3::new(25.0, 2.0, z), &opts).unwrap_err();
            assert!(e.to_string().contains("outside the reachable box"), "{e}");
        }
    }
}

#[test]
fn unknown_planner_is_refused() {
    let f = field(open_bounds(), vec![]);
    let opts = PlanOptions { planner: Some("prm".into()), ..PlanOptions::default() };
    let e = plan_path(&f.world, RobotKind::Uav, Vector3::new(1.0, 1.0, 1.0), Vector3::new(2.0, 2.0, 2.0), &opts).unwrap_err();
    assert!(e.to_string().contains("unknown planner `prm`"), "{e}");
}

/// Every planner between two random free points of `f` for each robot of
/// `kinds`: the paths are clear by the dense recheck, never longer with more
/// iterations, and the same when asked again.
fn check_random_paths(f: &Field, kinds: &[RobotKind], seed: u64) -> Result<(), TestCaseError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    for &kind in kinds {
        let (Some(a), Some(b)) = (random_free_point(f, kind, &mut rng), random_free_point(f, kind, &mut rng)) else { continue };
        for planner in PLANNERS {
            let mut previous = f64::INFINITY;
            for iterations in [150u64, 600, 1500] {
                let s = solve(&f.world, kind, a, b, &options(planner, iterations)).unwrap();
                let PlannerStatus::Exact(w) = &s.status else {
                    prop_assert!(!matches!(s.status, PlannerStatus::InvalidStart | PlannerStatus::InvalidGoal));
                    continue;
                };
                prop_assert_eq!(dense_recheck(f, kind, w, 0.0), None, "{} {:?} seed {}", planner, kind, seed);
                let len = path_length(w);
                prop_assert!(len <= previous + 1e-9, "{} {:?}: {} after {}", planner, kind, len, previous);
                previous = len;
                let again = solve(&f.world, kind, a, b, &options(planner, iterations)).unwrap();
                prop_assert_eq!(&again.status, &s.status);
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn paths_in_random_fields_are_clear_in_bounds_monotone_and_repeatable(seed in 0u64..10_000) {
        check_random_paths(&random_field(seed), &[RobotKind::Ugv, RobotKind::Uav], seed)?;
    }

    #[test]
    fn carried_paths_among_random_pipes_and_tanks_are_clear_monotone_and_repeatable(seed in 0u64..10_000) {
        check_random_paths(&random_pipe_field(seed), &[RobotKind::UavCarryingUgv], seed)?;
    }
}
