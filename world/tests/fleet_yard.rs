//! The fleet yard (`scenarios/fleet_yard.toml`): it loads, has its two pairs and
//! three valves, and the planners reach every valve from every vehicle, each
//! valve favouring a different way to get there.

use std::path::Path;

use nalgebra::Vector3;
use world::plan::{plan_path, PlanOptions, PlannedPath};
use world::{RobotKind, Scenario, Vehicle, VehicleKind, World};

fn fleet_yard() -> (Scenario, World) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/fleet_yard.toml");
    let s = Scenario::load(&path).unwrap();
    let w = World::new(&s);
    (s, w)
}

fn of_kind(s: &Scenario, kind: VehicleKind) -> Vec<&Vehicle> {
    s.vehicles.iter().filter(|v| v.kind == kind).collect()
}

fn lifted(v: &Vehicle) -> Vector3<f64> {
    Vector3::new(v.start.x, v.start.y, 1.0)
}

fn plan(w: &World, kind: RobotKind, from: Vector3<f64>, to: Vector3<f64>) -> PlannedPath {
    let p = plan_path(w, kind, from, to, &PlanOptions::default()).unwrap_or_else(|e| panic!("{kind:?} {from:?} -> {to:?}: {e}"));
    assert!(w.path_valid(w.robot(kind).unwrap(), &p.waypoints, 0.0), "{kind:?} {from:?} -> {to:?}");
    p
}

#[test]
fn it_loads_with_two_pairs_and_three_named_valves() {
    let (s, _) = fleet_yard();
    assert_eq!(s.name, "fleet_yard");
    assert_eq!(s.vehicles.len(), 4);
    let names = |kind| of_kind(&s, kind).iter().map(|v| v.name.clone()).collect::<Vec<_>>();
    assert_eq!(names(VehicleKind::Multicopter), ["uav1", "uav2"]);
    assert_eq!(names(VehicleKind::Ugv), ["ugv1", "ugv2"]);
    assert_eq!(s.valve_names(), ["east", "field", "near"]);
    assert_eq!(s.valve().name, "east");
    // Each UAV starts beside a UGV, and every vehicle of a kind has the same body
    // (the planners' robots are the first of each kind).
    for uav in of_kind(&s, VehicleKind::Multicopter) {
        let nearest = of_kind(&s, VehicleKind::Ugv).iter().map(|g| (g.start - uav.start).norm()).fold(f64::INFINITY, f64::min);
        assert!(nearest < 3.0, "{} starts {nearest} m from a UGV", uav.name);
    }
    for kind in [VehicleKind::Multicopter, VehicleKind::Ugv] {
        let vs = of_kind(&s, kind);
        assert!(vs.iter().all(|v| v.radius == vs[0].radius && v.energy_per_m == vs[0].energy_per_m));
    }
    // to_toml writes the three valves back.
    assert_eq!(Scenario::parse(&s.to_toml(), "fleet_yard.toml").unwrap(), s);
}

#[test]
fn every_uav_reaches_every_grip_point() {
    let (s, w) = fleet_yard();
    for uav in of_kind(&s, VehicleKind::Multicopter) {
        for valve in &s.valves {
            let p = plan(&w, RobotKind::Uav, lifted(uav), valve.grip_point);
            assert_eq!(*p.waypoints.last().unwrap(), valve.grip_point, "{} -> {}", uav.name, valve.name);
        }
    }
}

#[test]
fn every_ugv_reaches_every_ugv_goal() {
    let (s, w) = fleet_yard();
    for ugv in of_kind(&s, VehicleKind::Ugv) {
        for valve in &s.valves {
            let p = plan(&w, RobotKind::Ugv, ugv.start, valve.ugv_goal);
            assert!(p.waypoints.iter().all(|q| q.z == 0.0), "{} -> {}", ugv.name, valve.name);
        }
    }
}

#[test]
fn the_valves_favour_different_ways_to_reach_them() {
    let (s, w) = fleet_yard();
    let ugv = s.vehicle("ugv1").unwrap();
    let uav = s.vehicle("uav1").unwrap();
    let valve = |name: &str| s.valve_named(name).unwrap();
    let ugv_path = |name: &str| plan(&w, RobotKind::Ugv, ugv.start, valve(name).ugv_goal);

    // east: beyond the pipeline; the UGV must go round its far end, more than
    // twice the straight line, while the UAV flies over it.
    let east = ugv_path("east");
    assert!(east.waypoints.iter().any(|q| q.y > 75.0), "round the pipeline's end");
    assert!(east.length_m > 2.0 * (valve("east").ugv_goal - ugv.start).norm(), "{}", east.length_m);
    let flown = plan(&w, RobotKind::Uav, lifted(uav), valve("east").grip_point);
    assert!(flown.length_m < 0.4 * east.length_m, "{} vs {}", flown.length_m, east.length_m);

    // field: far up the open west side, almost a straight drive.
    let field = ugv_path("field");
    assert!((valve("field").ugv_goal - ugv.start).norm() > 50.0);
    assert!(field.length_m < 1.05 * (valve("field").ugv_goal - ugv.start).norm(), "{}", field.length_m);

    // near: a short flight from the UAVs' start.
    assert!(plan(&w, RobotKind::Uav, lifted(uav), valve("near").grip_point).length_m < 12.0);
}
