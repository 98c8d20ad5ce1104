//! The planners on the reference yard: lengths against the known optima (timings are in the bench).

use std::time::Duration;

use nalgebra::Vector3;
use world::lift::{carry_hop, carry_point_over, first_obstacle_on_line, LIFT_STANDOFF_M};
use world::path_query::{self, PathRequest, PathVehicle};
use world::plan::{plan_path, PlanOptions, PlannedPath};
use world::{RobotKind, Scenario, VehicleKind, World};

/// The disc robot's exact optimum, from `optimal_paths.py` (bracket 147.653–147.654 m).
const UGV_DISC_OPTIMUM_M: f64 = 147.654;
/// The UAV's start lifted to 1 m → grip point: the straight line (a lower bound for every case).
const UAV_STRAIGHT_M: f64 = 24.143;
/// With 0.5 m extra clearance, exact for box-grown obstacles (a superset of ours, so an upper bound).
const UAV_CLEARANCE_BOX_OPTIMUM_M: f64 = 24.160;

fn yard() -> (Scenario, World) {
    let s = Scenario::builtin();
    let w = World::new(&s);
    (s, w)
}

fn lifted_uav_start(s: &Scenario) -> Vector3<f64> {
    let p = s.first_of_kind(VehicleKind::Multicopter).unwrap().start;
    Vector3::new(p.x, p.y, 1.0)
}

/// The best path a long informed RRT* run finds, as an independent reference.
fn long_search(w: &World, kind: RobotKind, from: Vector3<f64>, to: Vector3<f64>, clearance_m: f64) -> PlannedPath {
    let o = PlanOptions { planner: Some("informed_rrt_star".into()), seed: 3, budget: Duration::from_millis(1500), max_iterations: None, clearance_m };
    plan_path(w, kind, from, to, &o).unwrap()
}

#[test]
fn ugv_start_to_goal_is_within_0_2_percent_of_the_disc_optimum() {
    let (s, w) = yard();
    let ugv = s.first_of_kind(VehicleKind::Ugv).unwrap();
    let p = plan_path(&w, RobotKind::Ugv, ugv.start, s.valve().ugv_goal, &PlanOptions::default()).unwrap();
    assert_eq!(p.planner, "visibility");
    assert!(p.length_m >= UGV_DISC_OPTIMUM_M - 0.002, "{}", p.length_m);
    assert!(p.length_m <= UGV_DISC_OPTIMUM_M * 1.002, "{}", p.length_m);
    assert!(p.waypoints.iter().all(|q| q.z == 0.0));
    // It goes round the pipeline's far end: the only way for a ground robot.
    assert!(p.waypoints.iter().any(|q| q.y > 75.0));
}

#[test]
fn uav_lifted_start_to_grip_point_with_and_without_extra_clearance() {
    let (s, w) = yard();
    let from = lifted_uav_start(&s);
    let p = plan_path(&w, RobotKind::Uav, from, s.valve().grip_point, &PlanOptions::default()).unwrap();
    assert_eq!(p.waypoints.len(), 2, "the straight line is free");
    assert!((p.length_m - UAV_STRAIGHT_M).abs() < 1e-3, "{}", p.length_m);

    let o = PlanOptions { clearance_m: 0.5, ..PlanOptions::default() };
    let p = plan_path(&w, RobotKind::Uav, from, s.valve().grip_point, &o).unwrap();
    let best = long_search(&w, RobotKind::Uav, from, s.valve().grip_point, 0.5).length_m.min(UAV_CLEARANCE_BOX_OPTIMUM_M);
    assert!(p.length_m >= UAV_STRAIGHT_M - 1e-3, "{}", p.length_m);
    assert!(p.length_m <= best * 1.005, "{} vs best known {best}", p.length_m);
    assert!(w.path_valid(w.robot(RobotKind::Uav).unwrap(), &p.waypoints, 0.5));
}

#[test]
fn the_ugv_is_blocked_by_the_pipeline_and_carried_across_it() {
    let (s, w) = yard();
    let ugv = s.first_of_kind(VehicleKind::Ugv).unwrap();
    let b = first_obstacle_on_line(&w, RobotKind::Ugv, ugv.start, s.valve().ugv_goal, LIFT_STANDOFF_M).unwrap().unwrap();
    assert_eq!(b.obstacle, "pipeline");
    // The UGV (radius 0.4) stops the standoff before the pipeline's face at x = 14.7 and is set
    // down the standoff past the far face at x = 15.3, on the straight line y = 3.
    assert!((b.front_point - Vector3::new(14.7 - 0.4 - LIFT_STANDOFF_M, 3.0, 0.0)).norm() < 1e-3, "{:?}", b.front_point);
    assert!((b.far_point - Vector3::new(15.3 + 0.4 + LIFT_STANDOFF_M, 3.0, 0.0)).norm() < 2e-3, "{:?}", b.far_point);
    assert!((b.along_m - (b.front_point.x - 3.0)).abs() < 1e-6);

    let hop = carry_hop(&w, b.front_point, b.far_point, &PlanOptions::default()).unwrap();
    let (a, z) = (carry_point_over(&w, b.front_point).unwrap(), carry_point_over(&w, b.far_point).unwrap());
    assert!((a.z - (0.35 + 0.5)).abs() < 1e-9, "UAV centre over the UGV on the ground");
    assert_eq!((hop.waypoints[0], *hop.waypoints.last().unwrap()), (a, z));
    // Over the pipeline's axis (x = 15) the carried UGV's bottom, 0.85 m below the UAV's
    // centre, clears the pipeline's top at 0.8 m.
    let over = hop.waypoints.windows(2).find(|w| w[0].x <= 15.0 && w[1].x >= 15.0).unwrap();
    let z_at_axis = over[0].z + (over[1].z - over[0].z) * (15.0 - over[0].x) / (over[1].x - over[0].x);
    assert!(z_at_axis - 0.85 >= 0.8 - 1e-3, "{z_at_axis}");
    // Reference: the best symmetric two-bend hop in the vertical plane of the line
    // (a grid search; a sampling planner rarely finds this narrow hop at all).
    let carry = w.robot(RobotKind::UavCarryingUgv).unwrap();
    let mut best = f64::INFINITY;
    for i in 0..=24 {
        for j in 0..=24 {
            let x1 = a.x + 0.8 * i as f64 / 24.0;
            let z1 = a.z + 0.6 + 0.8 * j as f64 / 24.0;
            let (p1, p2) = (Vector3::new(x1, a.y, z1), Vector3::new(a.x + z.x - x1, a.y, z1));
            let len = (p1 - a).norm() + (p2 - p1).norm() + (z - p2).norm();
            if len < best && w.path_valid(carry, &[a, p1, p2, z], 0.0) {
                best = len;
            }
        }
    }
    assert!(best.is_finite());
    assert!(hop.length_m <= best * 1.005, "{} vs best known {best}", hop.length_m);
    assert!(hop.length_m > (z - a).norm());
}

#[test]
fn the_straight_way_of_the_uav_is_clear() {
    let (s, w) = yard();
    assert_eq!(first_obstacle_on_line(&w, RobotKind::Uav, lifted_uav_start(&s), s.valve().grip_point, 0.1).unwrap(), None);
}

#[test]
fn path_query_defaults_and_json_shape() {
    let s = Scenario::builtin();
    let req = PathRequest { vehicle: PathVehicle::Ugv, from: None, to: None, carrying: false, planner: None, seed: 1, budget_ms: 100, clearance_m: 0.0 };
    let report = path_query::run(&s, &req).unwrap();
    let v: serde_json::Value = serde_json::from_str(&report.to_json()).unwrap();
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    assert_eq!(keys.len(), 5, "{keys:?}");
    assert!((v["length_m"].as_f64().unwrap() - UGV_DISC_OPTIMUM_M).abs() < 0.3);
    assert_eq!(v["waypoints"][0], serde_json::json!([3.0, 3.0, 0.0]));
    assert_eq!(v["planner"], "visibility");
    assert_eq!(v["collision_free"], true);
    assert!(v["planning_ms"].as_f64().unwrap() >= 0.0);

    let req = PathRequest { vehicle: PathVehicle::Uav, ..req };
    let report = path_query::run(&s, &req).unwrap();
    assert_eq!(report.path.waypoints[0], Vector3::new(3.0, 5.5, 1.0));
    assert_eq!(*report.path.waypoints.last().unwrap(), s.valve().grip_point);

    // The UGV "carrying" has the UAV on its deck: a wider body, so a longer way.
    let ridden = PathRequest { vehicle: PathVehicle::Ugv, carrying: true, ..req.clone() };
    let ridden = path_query::run(&s, &ridden).unwrap();
    assert_eq!(ridden.robot, RobotKind::UgvWithRider);
    let alone = path_query::run(&s, &PathRequest { vehicle: PathVehicle::Ugv, ..req.clone() }).unwrap();
    assert!(ridden.path.length_m > alone.path.length_m, "{} vs {}", ridden.path.length_m, alone.path.length_m);
    let inside = PathRequest { to: Some(Vector3::new(7.0, 10.0, 1.0)), ..req };
    let e = path_query::run(&s, &inside).unwrap_err().to_string();
    assert!(e.contains("inside obstacle `crates_a`"), "{e}");
    assert!(path_query::parse_point("1,2").is_err());
    assert!(path_query::parse_point("1,x,2").is_err());
    assert_eq!(path_query::parse_point(" 1, -2.5 ,3").unwrap(), Vector3::new(1.0, -2.5, 3.0));
}
