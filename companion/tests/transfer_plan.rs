//! `companion plan`'s coordination with the lift's transfer point chosen for the
//! least cost: on valve_yard the paper's three outcomes stay and ride-and-lift
//! costs no more than with the paper's fixed point; on a yard where a crate
//! stands right in front of the pipeline's crossing point (so the paper's
//! pick-up is too close to it), ride-and-lift is still possible and chosen.

use companion::mission::geometry::default_plan_options;
use companion::mission::plan::{plan, MissionPlan};
use companion::mission::{load_criteria, load_mission};
use world::scenario::{Override, VALVE_YARD_TOML};
use world::Scenario;

/// Today's (paper's fixed point) ride_and_lift cost on valve_yard with
/// `uav.energy_per_m_carrying=20`, as `companion plan --format json` gave it.
const PAPERS_RIDE_AND_LIFT_COST: f64 = 216.957_050_449_423;

fn planned(text: &str, sets: &[&str]) -> MissionPlan {
    let overrides: Vec<Override> = sets.iter().map(|s| s.parse().unwrap()).collect();
    let scenario = Scenario::parse_with(text, "t.toml", &overrides).unwrap();
    plan(&scenario, &load_mission(None).unwrap(), &load_criteria(None).unwrap(), &default_plan_options()).unwrap()
}

fn chosen(p: &MissionPlan) -> &str {
    p.report.alternative.get("reach_valve").map(String::as_str).unwrap_or_default()
}

#[test]
fn valve_yard_keeps_the_three_outcomes_and_the_lift_is_no_dearer() {
    assert_eq!(chosen(&planned(VALVE_YARD_TOML, &[])), "ride_all_the_way");
    assert_eq!(chosen(&planned(VALVE_YARD_TOML, &["uav.energy_per_m=1"])), "fly_alone");
    let p = planned(VALVE_YARD_TOML, &["uav.energy_per_m_carrying=20"]);
    assert_eq!(chosen(&p), "ride_and_lift");
    assert!(p.report.cost <= PAPERS_RIDE_AND_LIFT_COST + 1e-6, "{} > {PAPERS_RIDE_AND_LIFT_COST}", p.report.cost);
}

#[test]
fn a_crate_in_front_of_the_crossing_leaves_ride_and_lift_possible() {
    let text = format!(
        "{VALVE_YARD_TOML}\n[[obstacle]]\nname = \"crate_near_pickup\"\nshape = \"box\"\nmin = [13.0, 3.7, 0.0]\nmax = [14.0, 5.0, 3.0]\n"
    );
    let p = planned(&text, &["uav.energy_per_m_carrying=20"]);
    assert!(p.impossible.iter().all(|i| i.alternative != "ride_and_lift"), "{:?}", p.impossible);
    assert_eq!(chosen(&p), "ride_and_lift");
    assert_eq!(p.report.alternatives.as_ref().map(Vec::len), Some(3));
}
