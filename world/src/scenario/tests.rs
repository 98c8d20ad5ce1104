//! The scenario module's unit tests: parsing, validation and `--set` overrides.

use nalgebra::Vector3;

use super::*;

fn err(text: &str) -> String {
    Scenario::parse(text, "t.toml").unwrap_err().to_string()
}

#[test]
fn builtin_yard_parses_with_its_vehicles_in_order() {
    let s = Scenario::builtin();
    assert_eq!(s.name, "valve_yard");
    assert_eq!(s.obstacles.len(), 7);
    assert_eq!(s.vehicles[0].name, "uav");
    assert_eq!(s.vehicles[0].kind, VehicleKind::Multicopter);
    assert_eq!(s.vehicles[1].kind, VehicleKind::Ugv);
    assert_eq!(s.vehicles[1].deck_height_m, 0.35);
    assert_eq!(s.vehicles[0].manipulation.turn_duration_s, 15.0);
    assert_eq!(s.valve().ugv_goal, Vector3::new(26.5, 3.0, 0.0));
}

#[test]
fn unknown_key_points_at_its_line() {
    let text = VALVE_YARD_TOML.replace("max_speed = 1.0", "max_sped = 1.0");
    let e = err(&text);
    let line = VALVE_YARD_TOML.lines().position(|l| l.starts_with("max_speed = 1.0")).unwrap() + 1;
    assert!(e.starts_with(&format!("t.toml:{line}:")), "{e}");
    assert!(e.contains("max_sped"), "{e}");
}

#[test]
fn obstacle_outside_bounds_is_refused() {
    let e = err(&VALVE_YARD_TOML.replace("max = [28.5, 8.0, 4.0]", "max = [31.0, 8.0, 4.0]"));
    assert!(e.contains("valve_wall") && e.contains("outside the bounds"), "{e}");
}

#[test]
fn start_inside_obstacle_is_refused_with_position() {
    let e = err(&VALVE_YARD_TOML.replace("start = [3.0, 3.0, 0.0]", "start = [7.0, 10.0, 0.0]"));
    assert!(e.contains("inside obstacle `crates_a`"), "{e}");
    assert!(e.starts_with("t.toml:"), "{e}");
}

#[test]
fn non_positive_radius_and_speed_are_refused() {
    assert!(err(&VALVE_YARD_TOML.replace("radius = 0.4", "radius = 0.0")).contains("radius must be positive"));
    assert!(err(&VALVE_YARD_TOML.replace("max_speed = 2.0", "max_speed = -2.0")).contains("max_speed must be positive"));
}

#[test]
fn two_vehicles_with_one_name_are_refused() {
    let e = err(&VALVE_YARD_TOML.replace("name = \"ugv\"", "name = \"uav\""));
    assert!(e.contains("two vehicles are called `uav`"), "{e}");
}

#[test]
fn goal_inside_obstacle_is_refused() {
    let e = err(&VALVE_YARD_TOML.replace("ugv_goal = [26.5, 3.0, 0.0]", "ugv_goal = [28.2, 3.0, 0.0]"));
    assert!(e.contains("ugv_goal") && e.contains("valve_wall"), "{e}");
}

#[test]
fn truncated_file_gives_a_line_and_column() {
    let cut = &VALVE_YARD_TOML[..VALVE_YARD_TOML.find("radius = 0.3").unwrap() + 8];
    let e = err(cut);
    assert!(e.starts_with("t.toml:"), "{e}");
}

#[test]
fn overrides_change_a_vehicle_key_and_refuse_unknown_ones() {
    let o: Override = "uav.energy_per_m_carrying=20".parse().unwrap();
    let s = Scenario::parse_with(VALVE_YARD_TOML, "t", &[o]).unwrap();
    assert_eq!(s.vehicle("uav").unwrap().energy_per_m_carrying, 20.0);
    let o: Override = "valve.grip_point=[26.0, 3.0, 1.5]".parse().unwrap();
    let s = Scenario::parse_with(VALVE_YARD_TOML, "t", &[o]).unwrap();
    assert_eq!(s.valve().grip_point, Vector3::new(26.0, 3.0, 1.5));
    for bad in ["uav.energy=3", "boat.radius=1", "speed=2", "valve.knob=1"] {
        let o: Override = bad.parse().unwrap();
        let e = Scenario::parse_with(VALVE_YARD_TOML, "t", &[o]).unwrap_err();
        assert!(matches!(e, ScenarioError::Override { .. }), "{bad}: {e}");
    }
    assert!("novalue".parse::<Override>().is_err());
}

#[test]
fn bad_override_value_type_is_a_clear_error() {
    let o: Override = "ugv.radius=wide".parse().unwrap();
    let e = Scenario::parse_with(VALVE_YARD_TOML, "t", &[o]).unwrap_err().to_string();
    assert!(e.starts_with("--set ugv.radius=wide:") && e.contains("expected f64"), "{e}");
}

#[test]
fn cylinder_aabb_and_distance() {
    let c = Shape::Cylinder { from: Vector3::new(15.0, 0.0, 0.5), to: Vector3::new(15.0, 75.0, 0.5), radius: 0.3 };
    let (lo, hi) = c.aabb();
    assert!((lo - Vector3::new(14.7, 0.0, 0.2)).norm() < 1e-9);
    assert!((hi - Vector3::new(15.3, 75.0, 0.8)).norm() < 1e-9);
    assert!((c.distance(Vector3::new(16.0, 10.0, 0.5)) - 0.7).abs() < 1e-9);
    assert_eq!(c.distance(Vector3::new(15.1, 10.0, 0.5)), 0.0);
    assert!((c.distance(Vector3::new(15.0, 76.0, 0.5)) - 1.0).abs() < 1e-9);
}

#[test]
fn line_column_counts_from_one() {
    assert_eq!(line_column("ab\ncd", 0), (1, 1));
    assert_eq!(line_column("ab\ncd", 4), (2, 2));
}

/// valve_yard with its `[valve]` table replaced by `valves`.
fn with_valves(valves: &str) -> String {
    let start = VALVE_YARD_TOML.find("[valve]").unwrap();
    let end = VALVE_YARD_TOML.find("[[vehicle]]").unwrap();
    format!("{}{valves}\n{}", &VALVE_YARD_TOML[..start], &VALVE_YARD_TOML[end..])
}

const THREE_VALVES: &str = r#"
[[valve]]
name = "wall"
handle = [27.9, 3.0, 1.8]
grip_point = [27.0, 3.0, 1.8]
ugv_goal = [26.5, 3.0, 0.0]

[[valve]]
name = "west"
handle = [1.0, 40.0, 1.5]
grip_point = [2.0, 40.0, 1.5]
ugv_goal = [2.5, 40.0, 0.0]

[[valve]]
name = "north"
handle = [25.0, 79.0, 1.0]
grip_point = [25.0, 78.0, 1.0]
ugv_goal = [25.0, 77.0, 0.0]
"#;

fn set(text: &str, overrides: &[&str]) -> Result<Scenario, ScenarioError> {
    let o: Vec<Override> = overrides.iter().map(|s| s.parse().unwrap()).collect();
    Scenario::parse_with(text, "t.toml", &o)
}

#[test]
fn valve_tables_parse_in_file_order() {
    let s = Scenario::parse(&with_valves(THREE_VALVES), "t.toml").unwrap();
    assert_eq!(s.valve_names(), vec!["wall", "west", "north"]);
    assert_eq!(s.valve().name, "wall", "the first valve is the mission's");
    assert_eq!(s.valve_named("west").unwrap().grip_point, Vector3::new(2.0, 40.0, 1.5));
    assert_eq!(s.valve_named("north").unwrap().ugv_goal, Vector3::new(25.0, 77.0, 0.0));
    assert!(s.valve_named("east").is_none());
}

#[test]
fn the_single_valve_table_is_one_valve_named_valve_unless_it_says() {
    let s = Scenario::builtin();
    assert_eq!(s.valves.len(), 1);
    assert_eq!(s.valve().name, DEFAULT_VALVE_NAME);
    assert_eq!(s.valve_named("valve"), Some(s.valve()));
    let named = VALVE_YARD_TOML.replace("[valve]\n", "[valve]\nname = \"wall\"\n");
    let s = Scenario::parse(&named, "t.toml").unwrap();
    assert_eq!(s.valve_names(), vec!["wall"]);
    // One `[[valve]]` is the same valve.
    let one = with_valves("[[valve]]\nname = \"wall\"\nhandle = [27.9, 3.0, 1.8]\ngrip_point = [27.0, 3.0, 1.8]\nugv_goal = [26.5, 3.0, 0.0]\n");
    assert_eq!(Scenario::parse(&one, "t.toml").unwrap(), s);
}

#[test]
fn two_valves_with_one_name_are_refused_at_the_second() {
    let text = with_valves(&THREE_VALVES.replace("name = \"north\"", "name = \"west\""));
    let e = err(&text);
    let line = text.lines().collect::<Vec<_>>().iter().rposition(|l| *l == "name = \"west\"").unwrap() + 1;
    assert!(e.starts_with(&format!("t.toml:{line}:")), "{e}");
    assert!(e.contains("two valves are called `west`"), "{e}");
}

#[test]
fn a_valve_entry_without_a_name_is_refused_with_line_and_column() {
    let text = with_valves(&THREE_VALVES.replace("name = \"west\"\n", ""));
    let e = Scenario::parse(&text, "t.toml").unwrap_err();
    let ScenarioError::Invalid { line, column, message, .. } = &e else { panic!("{e}") };
    assert!(message.contains("[[valve]] number 2") && message.contains("needs a `name`"), "{e}");
    // It points at the entry: its header or its first key.
    let header = text.match_indices("[[valve]]").nth(1).map(|(i, _)| line_column(&text, i)).unwrap();
    assert!(*line == header.0 || *line == header.0 + 1, "{e} (entry at line {})", header.0);
    assert!(*column >= 1);
}

#[test]
fn each_valve_is_validated_and_named_in_the_error() {
    let e = err(&with_valves(&THREE_VALVES.replace("grip_point = [2.0, 40.0, 1.5]", "grip_point = [9.0, 35.0, 1.5]")));
    assert!(e.starts_with("t.toml:") && e.contains("valve `west`: grip_point") && e.contains("container_c"), "{e}");
    let e = err(&with_valves(&THREE_VALVES.replace("handle = [25.0, 79.0, 1.0]", "handle = [25.0, 81.0, 1.0]")));
    assert!(e.contains("valve `north`: handle is outside the bounds"), "{e}");
    let e = err(&with_valves(&THREE_VALVES.replace("name = \"west\"", "name = \"we st\"")));
    assert!(e.contains("valve name `we st`"), "{e}");
}

#[test]
fn a_scenario_without_a_valve_is_refused() {
    let empty_array = with_valves("").replacen("name = \"valve_yard\"\n", "name = \"valve_yard\"\nvalve = []\n", 1);
    for text in [with_valves(""), empty_array] {
        let e = err(&text);
        assert!(e.starts_with("t.toml:") && e.contains("no valve") && e.contains("[[valve]]"), "{e}");
    }
}

#[test]
fn overrides_set_a_named_valve_key() {
    let text = with_valves(THREE_VALVES);
    let s = set(&text, &["valve.west.grip_point=[3, 40, 1.8]", "valve.north.name=gate"]).unwrap();
    assert_eq!(s.valve_named("west").unwrap().grip_point, Vector3::new(3.0, 40.0, 1.8));
    assert_eq!(s.valve_names(), vec!["wall", "west", "gate"]);
    assert_eq!(s.valve_named("wall"), Scenario::parse(&text, "t.toml").unwrap().valve_named("wall"), "the others stay");
    // Unknown valves and keys, and `valve.<key>` with several valves, name what there is.
    let e = set(&text, &["valve.east.grip_point=[3, 40, 1.8]"]).unwrap_err().to_string();
    assert!(e.starts_with("--set valve.east.grip_point:") && e.contains("no valve is called `east`"), "{e}");
    assert!(e.contains("wall, west, north") && e.contains("grip_point, ugv_goal"), "{e}");
    let e = set(&text, &["valve.west.knob=1"]).unwrap_err().to_string();
    assert!(e.contains("a valve has no key `knob`") && e.contains("handle, grip_point"), "{e}");
    let e = set(&text, &["valve.grip_point=[3, 40, 1.8]"]).unwrap_err().to_string();
    assert!(e.contains("3 valves (wall, west, north)") && e.contains("valve.<name>.<key>"), "{e}");
    // A renamed valve that clashes is refused by validation.
    let e = set(&text, &["valve.north.name=west"]).unwrap_err().to_string();
    assert!(e.contains("two valves are called `west`"), "{e}");
}

#[test]
fn the_single_table_keeps_its_override_and_answers_to_its_name() {
    let s = set(VALVE_YARD_TOML, &["valve.grip_point=[26.0, 3.0, 1.5]"]).unwrap();
    assert_eq!(s.valve().grip_point, Vector3::new(26.0, 3.0, 1.5));
    let s = set(VALVE_YARD_TOML, &["valve.valve.ugv_goal=[26.0, 3.0, 0.0]"]).unwrap();
    assert_eq!(s.valve().ugv_goal, Vector3::new(26.0, 3.0, 0.0));
    let e = set(VALVE_YARD_TOML, &["valve.east.ugv_goal=[26.0, 3.0, 0.0]"]).unwrap_err().to_string();
    assert!(e.contains("no valve is called `east` (valves: valve;"), "{e}");
    // One [[valve]] takes `valve.<key>` too.
    let one = with_valves("[[valve]]\nname = \"wall\"\nhandle = [27.9, 3.0, 1.8]\ngrip_point = [27.0, 3.0, 1.8]\nugv_goal = [26.5, 3.0, 0.0]\n");
    let s = set(&one, &["valve.grip_point=[26.0, 3.0, 1.5]"]).unwrap();
    assert_eq!(s.valve_named("wall").unwrap().grip_point, Vector3::new(26.0, 3.0, 1.5));
}

#[test]
fn the_fleet_yard_parses_with_its_valves_and_vehicles() {
    let s = Scenario::parse(FLEET_YARD_TOML, "fleet_yard.toml").unwrap();
    assert_eq!(s.name, "fleet_yard");
    assert_eq!(s.valves.len(), 3);
    let names: Vec<&str> = s.vehicles.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, vec!["uav1", "ugv1", "uav2", "ugv2"]);
}
