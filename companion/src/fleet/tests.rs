//! The fleet planner on the paper's yard and on small fleets made from it.

use std::time::{Duration, Instant};

use world::scenario::{Override, VALVE_YARD_TOML};
use world::Scenario;

use super::*;
use crate::mission::geometry::default_plan_options;

fn scenario(text: &str, sets: &[&str]) -> Scenario {
    let overrides: Vec<Override> = sets.iter().map(|s| s.parse().unwrap()).collect();
    Scenario::parse_with(text, "t.toml", &overrides).unwrap()
}

fn solved(s: &Scenario) -> (Fleet, FleetPlan) {
    let fleet = Fleet::new(s, &default_plan_options()).unwrap();
    let plan = solve(&fleet, Instant::now() + Duration::from_secs(60)).unwrap();
    (fleet, plan)
}

/// The paper's yard with a second valve on the near side of the pipeline and a
/// second UAV: a small fleet for the exhaustive check.
fn two_valves_two_uavs() -> String {
    let valve = VALVE_YARD_TOML.find("[valve]").unwrap();
    let mut text = VALVE_YARD_TOML.to_string();
    text.replace_range(valve..valve + "[valve]".len(), "[[valve]]\nname = \"wall\"");
    text.push_str(
        "\n[[valve]]\nname = \"crates\"\nhandle = [5.9, 20.0, 1.5]\ngrip_point = [5.0, 20.0, 1.5]\nugv_goal = [4.5, 20.0, 0.0]\n",
    );
    let uav = text.find("[[vehicle]]\nname = \"uav\"").unwrap();
    let end = text[uav + 1..].find("[[vehicle]]").map_or(text.len(), |i| uav + 1 + i);
    let second = text[uav..end].replace("name = \"uav\"", "name = \"uav2\"").replace("start = [3.0, 5.5, 0.0]", "start = [3.0, 30.0, 0.0]");
    text.push('\n');
    text.push_str(&second);
    text
}

#[test]
fn the_papers_yard_keeps_its_three_outcomes_and_no_plan_is_dearer() {
    let tree = crate::mission::load_mission(None).unwrap();
    let criteria = crate::mission::load_criteria(None).unwrap();
    for (sets, paper_choice, kind) in [
        (&[][..], "ride_all_the_way", WayKind::Ride),
        (&["uav.energy_per_m_carrying=20"][..], "ride_and_lift", WayKind::Lift),
        (&["uav.energy_per_m=1"][..], "fly_alone", WayKind::Alone),
    ] {
        let s = scenario(VALVE_YARD_TOML, sets);
        assert!(!is_fleet(&s));
        let paper = crate::mission::plan::plan(&s, &tree, &criteria, &default_plan_options()).unwrap();
        assert_eq!(paper.report.alternative["reach_valve"], paper_choice);
        let (_, plan) = solved(&s);
        assert!(plan.proven);
        assert_eq!(plan.jobs.len(), 1);
        assert_eq!(plan.jobs[0].way.kind, kind, "{sets:?}");
        assert!(plan.energy <= paper.report.cost + 1e-6, "{sets:?}: fleet {} > paper {}", plan.energy, paper.report.cost);
    }
}

#[test]
fn a_ride_meets_under_the_uav_when_that_is_cheaper_and_the_ugv_waits_for_it_to_be_up() {
    let (_, plan) = solved(&scenario(VALVE_YARD_TOML, &[]));
    let job = &plan.jobs[0];
    let meeting = job.geometry.ugv.start;
    let uav = world::Scenario::builtin().vehicle("uav").unwrap().start;
    assert!((meeting.xy() - uav.xy()).norm() < 1e-9, "{meeting:?}");
    assert!(job.ugv_after_uav);
    let step = |name: &str| job.steps.iter().position(|s| s.step == name).unwrap();
    assert!(job.enables.contains(&(step("ride_uav_position_above_ugv"), step("ride_ugv_drive_to_meeting"))));
    assert!(job.enables.contains(&(step("ride_ugv_drive_to_meeting"), step("ride_uav_land_on_ugv"))));
}

#[test]
fn the_search_finds_what_the_exhaustive_search_finds_on_a_small_fleet() {
    let s = scenario(&two_valves_two_uavs(), &[]);
    assert!(is_fleet(&s));
    let (fleet, plan) = solved(&s);
    let all = exhaustive(&fleet).unwrap();
    assert!((plan.energy - all.energy).abs() < 1e-6 * all.energy.max(1.0), "search {} exhaustive {}", plan.energy, all.energy);
    assert!(plan.makespan_s <= all.makespan_s + 1e-6);
    let baseline = greedy(&fleet).unwrap();
    assert!(plan.energy <= baseline.energy + 1e-9);
    assert!(all.explored > plan.explored, "the bound prunes nothing: {} vs {}", all.explored, plan.explored);
}

#[test]
fn the_generated_mission_parses_and_its_agents_agree_on_the_plan() {
    let s = scenario(&two_valves_two_uavs(), &[]);
    let (fleet, plan) = solved(&s);
    let text = tree::mission_toml(&fleet, &plan);
    let tree = taems::format::parse_toml("fleet.toml", &text).unwrap();
    assert_eq!(tree.agents, vec!["uav", "ugv", "uav2"]);
    assert!(text.contains("kind = \"consumes\"") && text.contains("kind = \"limits\""));
    let criteria = crate::mission::load_criteria(None).unwrap();
    let report = plan::plan_fleet(&s, &criteria, &default_plan_options(), Duration::from_secs(60)).unwrap();
    assert!((report.agreed.cost - plan.energy).abs() < 1e-6 * plan.energy, "agreed {} planned {}", report.agreed.cost, plan.energy);
    for job in &plan.jobs {
        let valve = &fleet.valves()[job.valve].name;
        assert_eq!(report.agreed.alternative[valve], format!("{valve}/{}", tree::way_label(&fleet, job.way)));
    }
    let per_vehicle: f64 = report.vehicles.values().map(|v| v.energy).sum();
    assert!((per_vehicle - plan.energy).abs() < 1e-6 * plan.energy);
    assert_eq!(report.valves.len(), 2);
    // Every method names a behaviour the companion knows.
    for id in tree.methods_in_order() {
        assert!(crate::mission::behaviour::Behaviour::of_label(tree.label(id)).is_some(), "{}", tree.label(id));
    }
}

#[test]
fn a_plan_cut_short_says_it_is_not_proven() {
    let s = scenario(&two_valves_two_uavs(), &[]);
    let fleet = Fleet::new(&s, &default_plan_options()).unwrap();
    let plan = solve(&fleet, Instant::now()).unwrap();
    assert!(!plan.proven);
    assert_eq!(plan.jobs.len(), 2);
}

#[test]
fn a_fleet_without_a_uav_is_refused() {
    let uav = VALVE_YARD_TOML.find("[[vehicle]]\nname = \"uav\"").unwrap();
    let ugv = VALVE_YARD_TOML.find("[[vehicle]]\nname = \"ugv\"").unwrap();
    let text = format!("{}{}", &VALVE_YARD_TOML[..uav], &VALVE_YARD_TOML[ugv..]);
    let s = Scenario::parse(&text, "t.toml").unwrap();
    assert!(matches!(Fleet::new(&s, &default_plan_options()), Err(FleetError::NoUav)));
}

#[test]
fn a_fleet_whose_vehicles_of_one_kind_differ_in_size_is_refused_by_name() {
    let text = two_valves_two_uavs();
    assert!(Fleet::new(&scenario(&text, &[]), &default_plan_options()).is_ok());
    let err = Fleet::new(&scenario(&text, &["uav2.radius=0.6"]), &default_plan_options()).err().expect("refused");
    assert!(matches!(&err, FleetError::MixedBodies { vehicle, first, what: "radius", .. } if vehicle == "uav2" && first == "uav"), "{err}");
    assert!(err.to_string().contains("uav2's radius (0.6 m) differs from uav's (0.5 m)"), "{err}");
}
