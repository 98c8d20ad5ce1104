//! The UGV's floor planner on seeded random plant yards (world::generate): valid,
//! proven shortest, repeatable, within its budget, and the yards survive a file round trip.

use std::time::{Duration, Instant};

use world::generate::random_yard;
use world::plan::{plan_path, PlanOptions};
use world::{RobotKind, Scenario, VehicleKind, World};

#[test]
fn ugv_paths_in_random_yards_are_valid_shortest_and_repeatable() {
    for (seed, n) in [(1, 100), (2, 300), (3, 1000)] {
        let s = random_yard(seed, n);
        let w = World::new(&s);
        let from = s.first_of_kind(VehicleKind::Ugv).unwrap().start;
        let o = PlanOptions { budget: Duration::from_secs(5), ..PlanOptions::default() };
        let p = plan_path(&w, RobotKind::Ugv, from, s.valve().ugv_goal, &o).unwrap();
        assert_eq!(p.planner, "visibility");
        assert!(p.optimal, "{n} obstacles: not proven shortest");
        assert!(w.path_valid(w.robot(RobotKind::Ugv).unwrap(), &p.waypoints, 0.0));
        assert!(p.length_m >= (s.valve().ugv_goal - from).norm());
        let again = plan_path(&w, RobotKind::Ugv, from, s.valve().ugv_goal, &o).unwrap();
        assert_eq!(again.waypoints, p.waypoints, "the second query (cached index) gives the same path");
    }
}

#[test]
fn a_short_budget_gives_a_path_or_one_clear_line_and_never_hangs() {
    let s = random_yard(2, 3000);
    let w = World::new(&s);
    let from = s.first_of_kind(VehicleKind::Ugv).unwrap().start;
    for ms in [0, 2, 10] {
        let o = PlanOptions { budget: Duration::from_millis(ms), ..PlanOptions::default() };
        let t = Instant::now();
        match plan_path(&w, RobotKind::Ugv, from, s.valve().ugv_goal, &o) {
            Ok(p) => assert!(w.path_valid(w.robot(RobotKind::Ugv).unwrap(), &p.waypoints, 0.0)),
            Err(e) => {
                let e = e.to_string();
                assert_eq!(e, format!("no path for the ugv: no path found within {ms} ms"));
                assert!(!e.contains('\n'));
            }
        }
        // Generous: the point is that it stops, not how precisely (timings are in the report).
        assert!(t.elapsed() < Duration::from_millis(ms + 500), "{ms} ms budget took {:?}", t.elapsed());
    }
}

#[test]
fn a_random_yard_file_reads_back() {
    let s = random_yard(9, 50);
    let path = std::env::temp_dir().join(format!("random_yards_test_{}.toml", std::process::id()));
    std::fs::write(&path, s.to_toml()).unwrap();
    let back = Scenario::load(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    assert_eq!(back, s);
}
