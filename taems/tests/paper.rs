//! The paper's worked example (section 4) must come out tuple for tuple, in both
//! formats, over a clean bus and over a lossy, reordering one.

use std::collections::BTreeMap;
use taems::dtc::Criteria;
use taems::format::{parse_textual, parse_toml, to_toml};
use taems::sim::{coordinate, BusConfig, Report};

const TOML: &str = include_str!("../examples/paper_section4.toml");
const TEXTUAL: &str = include_str!("../examples/paper_section4.taems");

const UAV_INITIAL: &[(&str, f64, f64)] = &[
    ("Position above UGV", 0.0, 0.0),
    ("Land on UGV", 0.0, 2.0),
    ("UAV stand still", 2.0, 2.0),
    ("Perch", 2.0, 3.0),
    ("Position above UGV", 3.0, 4.0),
    ("Land on UGV", 4.0, 6.0),
    ("Release", 6.0, 7.0),
    ("UAV stand still", 7.0, 7.0),
    ("Position above UGV", 7.0, 8.0),
    ("Grip valve", 8.0, 18.0),
    ("Turn left", 18.0, 33.0),
];

const UAV_FINAL: &[(&str, f64, f64)] = &[
    ("Position above UGV", 0.0, 0.0),
    ("Land on UGV", 0.0, 2.0),
    ("UAV stand still", 2.0, 2.0),
    ("slack", 2.0, 17.0),
    ("Perch", 17.0, 18.0),
    ("Position above UGV", 18.0, 19.0),
    ("Land on UGV", 19.0, 21.0),
    ("Release", 21.0, 22.0),
    ("UAV stand still", 22.0, 22.0),
    ("Position above UGV", 22.0, 23.0),
    ("Grip valve", 23.0, 33.0),
    ("Turn left", 33.0, 48.0),
];

const UGV_FINAL: &[(&str, f64, f64)] = &[
    ("UGV stand still", 0.0, 0.0),
    ("slack", 0.0, 2.0),
    ("UGV drive to position", 2.0, 17.0),
    ("UGV stand still", 17.0, 17.0),
    ("slack", 17.0, 22.0),
    ("UGV drive to location", 22.0, 23.0),
];

fn tuples(report: &Report, which: &str, agent: &str) -> Vec<(String, f64, f64)> {
    let map = if which == "initial" { &report.initial } else { &report.final_ };
    map[agent].iter().map(|e| (e.name.clone(), e.start_s, e.end_s)).collect()
}

fn expect(v: &[(&str, f64, f64)]) -> Vec<(String, f64, f64)> {
    v.iter().map(|(n, s, e)| (n.to_string(), *s, *e)).collect()
}

fn check(report: &Report) {
    assert_eq!(tuples(report, "initial", "uav"), expect(UAV_INITIAL));
    assert_eq!(tuples(report, "final", "uav"), expect(UAV_FINAL));
    assert_eq!(tuples(report, "final", "ugv"), expect(UGV_FINAL));
    assert_eq!(report.alternative.get("close_valve").map(String::as_str), Some("cooperative"));
    assert_eq!(report.duration, 48.0);
    for entries in report.final_.values() {
        for e in entries.iter().filter(|e| e.label == "slack") {
            assert_eq!(e.name, "slack");
        }
    }
}

#[test]
fn paper_example_native() {
    let tree = parse_toml("paper_section4.toml", TOML).unwrap();
    let report = coordinate(&tree, &Criteria::default(), BTreeMap::new(), BusConfig::default()).unwrap();
    check(&report);
}

#[test]
fn paper_example_textual_is_the_same_mission() {
    let a = parse_toml("paper_section4.toml", TOML).unwrap();
    let b = parse_textual("paper_section4.taems", TEXTUAL).unwrap();
    assert_eq!(a.nodes, b.nodes);
    assert_eq!(a.nles, b.nles);
    assert_eq!(a.agents, b.agents);
    let report = coordinate(&b, &Criteria::default(), BTreeMap::new(), BusConfig::default()).unwrap();
    check(&report);
}

#[test]
fn round_trips_through_toml() {
    let a = parse_toml("paper_section4.toml", TOML).unwrap();
    let written = to_toml(&a);
    let b = parse_toml("written.toml", &written).unwrap();
    assert_eq!(a, b);
    let c = parse_textual("paper_section4.taems", TEXTUAL).unwrap();
    let d = parse_toml("written.toml", &to_toml(&c)).unwrap();
    assert_eq!(c.nodes, d.nodes);
    assert_eq!(c.nles, d.nles);
}

#[test]
fn same_result_with_loss_and_reordering_for_100_seeds() {
    let tree = parse_toml("paper_section4.toml", TOML).unwrap();
    for seed in 0..100 {
        let bus = BusConfig { seed, loss: 0.3, delay_s: (0.001, 0.2), reorder: true, duplicate: 0.05 };
        let report = coordinate(&tree, &Criteria::default(), BTreeMap::new(), bus)
            .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        check(&report);
    }
}

#[test]
fn json_shape_is_the_contract() {
    let tree = parse_toml("paper_section4.toml", TOML).unwrap();
    let report = coordinate(&tree, &Criteria::default(), BTreeMap::new(), BusConfig::default()).unwrap();
    let v: serde_json::Value = serde_json::to_value(&report).unwrap();
    let first = &v["final"]["ugv"][1];
    assert_eq!(first["label"], "slack");
    assert_eq!(first["start"], 0.0);
    assert_eq!(first["end"], 2.0);
    assert_eq!(v["initial"]["uav"][0]["label"], "uav_position_above_1");
    assert_eq!(v["initial"]["uav"][0]["name"], "Position above UGV");
    assert!(v["quality"].is_number() && v["cost"].is_number() && v["duration"].is_number());
    assert!(v.get("alternatives").is_none());
    let keys: Vec<&String> = v.as_object().unwrap().keys().collect();
    assert_eq!(keys, ["alternative", "cost", "duration", "final", "initial", "quality"]);
}
