//! What the vehicles know of the yard: obstacles marked `hidden = true` are in
//! the world (the SITL collides with them) but not on the maps the companions
//! start from; a companion adds the ones its sensor has seen.

use crate::scenario::Scenario;

impl Scenario {
    /// Whether the obstacle called `name` is marked `hidden = true`.
    pub fn is_hidden(&self, name: &str) -> bool {
        self.obstacles.iter().any(|o| o.hidden && o.name == name)
    }

    /// The names of the hidden obstacles, in file order.
    pub fn hidden_obstacle_names(&self) -> Vec<&str> {
        self.obstacles.iter().filter(|o| o.hidden).map(|o| o.name.as_str()).collect()
    }

    /// The map a companion starts from: this scenario without its hidden
    /// obstacles. The copy has no hidden obstacles of its own.
    pub fn known_map(&self) -> Scenario {
        self.with_sensed(&[])
    }

    /// The known map plus the hidden obstacles called `names` (what the sensors
    /// have seen). Names that are not hidden obstacles change nothing. In the
    /// copy the sensed obstacles are known ones: it has no hidden obstacles.
    pub fn with_sensed(&self, names: &[String]) -> Scenario {
        let mut map = self.clone();
        map.obstacles.retain(|o| !o.hidden || names.contains(&o.name));
        for o in &mut map.obstacles {
            o.hidden = false;
        }
        map
    }
}

#[cfg(test)]
mod tests {
    use crate::scenario::{Override, Scenario, ScenarioError, VALVE_YARD_TOML};

    fn yard_with_hidden() -> Scenario {
        let text = VALVE_YARD_TOML.replace("name = \"crates_a\"\n", "name = \"crates_a\"\nhidden = true\n");
        Scenario::parse(&text, "t.toml").unwrap()
    }

    #[test]
    fn the_builtin_yard_hides_nothing_and_has_the_default_battery_and_sensor() {
        let s = Scenario::builtin();
        assert!(s.hidden_obstacle_names().is_empty());
        assert_eq!(s.known_map(), s);
        for v in &s.vehicles {
            assert_eq!(v.battery_energy, 2000.0);
            assert_eq!(v.sensing_range_m, 8.0);
        }
    }

    #[test]
    fn a_hidden_obstacle_is_left_off_the_known_map_until_sensed() {
        let s = yard_with_hidden();
        assert_eq!(s.obstacles.len(), 7, "the world keeps it");
        assert!(s.is_hidden("crates_a") && !s.is_hidden("tank_b"));
        assert_eq!(s.hidden_obstacle_names(), vec!["crates_a"]);
        let known = s.known_map();
        assert_eq!(known.obstacles.len(), 6);
        assert!(known.obstacles.iter().all(|o| o.name != "crates_a"));
        assert!(known.hidden_obstacle_names().is_empty());
        let sensed = s.with_sensed(&["crates_a".to_string(), "no_such".to_string()]);
        let solids = |sc: &Scenario| sc.obstacles.iter().map(|o| (o.name.clone(), o.shape)).collect::<Vec<_>>();
        assert_eq!(solids(&sensed), solids(&s), "every obstacle, the sensed one on the map");
        assert!(!sensed.is_hidden("crates_a"), "a sensed obstacle is a known one");
        assert_eq!(s.with_sensed(&["tank_b".to_string()]), known, "a known name adds nothing");
    }

    #[test]
    fn the_new_keys_parse_validate_and_take_overrides() {
        let o = |s: &str| -> Override { s.parse().unwrap() };
        let s = Scenario::parse_with(VALVE_YARD_TOML, "t", &[o("uav.battery_energy=500"), o("ugv.sensing_range_m=3.5"), o("obstacle.tank_b.hidden=true")]).unwrap();
        assert_eq!(s.vehicle("uav").unwrap().battery_energy, 500.0);
        assert_eq!(s.vehicle("ugv").unwrap().sensing_range_m, 3.5);
        assert_eq!(s.hidden_obstacle_names(), vec!["tank_b"]);
        for bad in ["obstacle.nothing.hidden=true", "obstacle.tank_b.colour=1", "obstacle.hidden=true"] {
            let e = Scenario::parse_with(VALVE_YARD_TOML, "t", &[o(bad)]).unwrap_err();
            assert!(matches!(e, ScenarioError::Override { .. }), "{bad}: {e}");
        }
        let e = Scenario::parse_with(VALVE_YARD_TOML, "t", &[o("uav.battery_energy=0")]).unwrap_err().to_string();
        assert!(e.contains("battery_energy must be positive"), "{e}");
        let e = Scenario::parse_with(VALVE_YARD_TOML, "t", &[o("obstacle.tank_b.hidden=3")]).unwrap_err().to_string();
        assert!(e.starts_with("--set obstacle.tank_b.hidden=3:"), "{e}");
    }

    #[test]
    fn bad_values_point_at_their_line() {
        let text = VALVE_YARD_TOML.replace("name = \"crates_a\"\n", "name = \"crates_a\"\nhidden = \"yes\"\n");
        let e = Scenario::parse(&text, "t.toml").unwrap_err().to_string();
        let line = text.lines().position(|l| l.starts_with("hidden = ")).unwrap() + 1;
        assert!(e.starts_with(&format!("t.toml:{line}:")), "{e}");
        let text = VALVE_YARD_TOML.replace("energy_per_m = 1.0", "energy_per_m = 1.0\nsensing_range_m = -1.0");
        let e = Scenario::parse(&text, "t.toml").unwrap_err().to_string();
        let line = text.lines().position(|l| l.starts_with("sensing_range_m")).unwrap() + 1;
        assert!(e.starts_with(&format!("t.toml:{line}:")) && e.contains("must not be negative"), "{e}");
    }
}
