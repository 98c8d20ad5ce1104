//! The planners on the reference yard: lengths against the known optima.

use nalgebra::Vector3;
use world::plan::{plan_path, PlanOptions};
use world::{RobotKind, Scenario, World};

fn yard() -> (Scenario, World) {
    let s = Scenario::builtin();
    let w = World::new(&s);
    (s, w)
}

fn lifted(p: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(p.x, p.y, 1.0)
}

#[test]
fn ugv_start_to_goal_is_within_0_2_percent_of_the_disc_optimum() {
    let (s, w) = yard();
    let ugv = s.first_of_kind(world::VehicleKind::Ugv).unwrap();
    let p = plan_path(&w, RobotKind::Ugv, ugv.start, s.valve.ugv_goal, &PlanOptions::default()).unwrap();
    eprintln!("ugv {} m in {:.2} ms, {} waypoints", p.length_m, p.planning_ms, p.waypoints.len());
    assert!(p.length_m >= 147.654 * 0.9999, "{}", p.length_m);
    assert!(p.length_m <= 147.654 * 1.002, "{}", p.length_m);
}

#[test]
fn uav_lifted_start_to_grip_point() {
    let (s, w) = yard();
    let uav = s.first_of_kind(world::VehicleKind::Multicopter).unwrap();
    for clearance_m in [0.0, 0.5] {
        let o = PlanOptions { clearance_m, ..PlanOptions::default() };
        let p = plan_path(&w, RobotKind::Uav, lifted(uav.start), s.valve.grip_point, &o).unwrap();
        eprintln!("uav +{clearance_m}: {} m in {:.2} ms, {:?}", p.length_m, p.planning_ms, p.waypoints);
    }
}
