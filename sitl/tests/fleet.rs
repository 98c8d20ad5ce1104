//! Several valves in one yard: each UAV grips the valve it hovers at and turns
//! that one; the summary keeps the first valve's fields and lists every valve.

mod harness;

use mavlink::dialects::ardupilotmega::*;
use nalgebra::Vector3;
use sitl::SimOptions;
use world::scenario::FLEET_YARD_TOML;
use world::Scenario;

use harness::Harness;

/// fleet_yard (uav1, ugv1, uav2, ugv2; valves east, field, near): uav1 starts near
/// `near`, uav2 near `field`.
fn fleet() -> Scenario {
    Scenario::parse(FLEET_YARD_TOML, "fleet_yard.toml").unwrap()
}

fn take_off(h: &mut Harness, uav: usize, alt: f32) {
    assert_eq!(h.command(uav, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0., 0., 0., 0., 0.]), 0);
    assert_eq!(h.command(uav, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0., 0., 0., 0., 0., 0.]), 0);
    assert_eq!(h.command(uav, MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., alt]), 0);
}

#[test]
fn two_uavs_turn_two_valves_and_the_summary_lists_every_valve() {
    let mut h = Harness::booted(fleet(), SimOptions::default());
    let index = |name: &str| h.sim.world.scenario.vehicle_index(name).unwrap();
    let (uav1, uav2) = (index("uav1"), index("uav2"));
    let valve_index = |h: &Harness, name: &str| h.sim.world.scenario.valves.iter().position(|v| v.name == name).unwrap();
    let (near, field) = (valve_index(&h, "near"), valve_index(&h, "field"));
    take_off(&mut h, uav1, 2.0);
    take_off(&mut h, uav2, 2.0);
    h.run_s(5.0);
    // Each UAV's centre to its valve's grip point (its position is one radius lower).
    for (uav, valve) in [(uav1, near), (uav2, field)] {
        let grip = h.sim.world.scenario.valves[valve].grip_point - Vector3::z() * h.sim.world.vehicles[uav].spec.radius;
        h.goto(uav, grip);
    }
    h.run_s(12.0);
    for uav in [uav1, uav2] {
        assert_eq!(h.command(uav, MavCmd::MAV_CMD_DO_GRIPPER, [0.0, 1.0, 0., 0., 0., 0., 0.]), 0, "{:?}", h.texts);
    }
    h.run_s(10.5);
    assert!(h.said("Gripper: grabbed valve near") && h.said("Gripper: grabbed valve field"), "{:?}", h.texts);
    assert_eq!(h.sim.world.vehicles[uav1].last_valve, Some(near));
    assert_eq!(h.sim.world.vehicles[uav2].last_valve, Some(field));
    assert_eq!(h.command(uav1, MavCmd::MAV_CMD_USER_1, [90.0, 2.0, 0., 0., 0., 0., 0.]), 0);
    assert_eq!(h.command(uav2, MavCmd::MAV_CMD_USER_1, [-45.0, 3.0, 0., 0., 0., 0., 0.]), 0);
    // A second turn of a valve already turning is refused; the other valve is another matter.
    assert_eq!(h.command(uav1, MavCmd::MAV_CMD_USER_1, [90.0, 2.0, 0., 0., 0., 0., 0.]), 4);
    h.run_s(4.0);
    assert!(h.said("Valve turned to 90 deg (near)") && h.said("Valve turned to -45 deg (field)"), "{:?}", h.texts);
    // Each UAV reports the valve it holds.
    let last_deg = |v: usize| h.named.iter().rev().find(|n| n.0 == v && n.1 == "valve_deg").unwrap().2;
    assert_eq!((last_deg(uav1), last_deg(uav2)), (90.0, -45.0));

    let s = h.sim.summary();
    assert_eq!(s.collisions, 0, "{:?}", h.texts);
    let names: Vec<&str> = s.valves.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["east", "field", "near"]);
    let by_name = |n: &str| s.valves.iter().find(|v| v.name == n).unwrap();
    assert!(!by_name("east").turned && by_name("east").turned_by.is_none() && by_name("east").angle_deg == 0.0);
    assert!(by_name("near").turned && by_name("near").angle_deg == 90.0);
    assert_eq!(by_name("near").turned_by.as_deref(), Some("uav1"));
    assert!(by_name("field").turned && by_name("field").angle_deg == -45.0);
    assert_eq!(by_name("field").turned_by.as_deref(), Some("uav2"));
    // The first valve's fields are the summary's old ones.
    assert!(!s.valve_turned && s.valve_deg == 0.0);
    let json = serde_json::to_value(&s).unwrap();
    assert_eq!(json["valves"][2]["turned_by"], "uav1");
    assert_eq!(json["valves"][0]["turned_by"], serde_json::Value::Null);
}

#[test]
fn the_single_valve_yard_lists_its_one_valve() {
    let h = Harness::new();
    let s = h.sim.summary();
    assert_eq!(s.valves.len(), 1);
    assert_eq!(s.valves[0].name, "valve");
    assert!(!s.valves[0].turned && s.valves[0].turned_by.is_none());
    assert_eq!((s.valve_deg, s.valve_turned), (0.0, false));
}
