//! The demo's replay page (`replay.html`) in a real browser: built from a small
//! hand-made mission through the library, opened in headless Chromium at a given
//! mission time (`#t=…`), and checked on the DOM the page's script leaves behind.
//! The page draws the yard in metres with (x, y) at SVG (x, -y).

use companion::mission::plots::{Mark, Phase, Track};
use companion::mission::replay::{Replay, colour_of, replay_html};
use mission_tests::browser::{assert_no_errors, attr, dump_dom, marker_at, tag, temp_dir, text_of};
use nalgebra::Vector3;
use world::{Obstacle, Scenario, Shape};

/// A vehicle whose name would end the data's `<script>` if it were not escaped.
const NASTY: &str = "</script><p id=\"injected\">x";

/// The hand-made mission: a UAV flying a line and climbing, a UGV driving, a
/// third vehicle with a hostile name; a hidden box and a slanted cylinder.
struct Mission {
    scenario: Scenario,
    tracks: Vec<Track>,
    phases: Vec<Phase>,
    marks: Vec<Mark>,
    planned: Vec<(String, Vec<Vec<[f64; 3]>>)>,
}

fn uav_at(t: f64) -> [f64; 3] {
    [2.0 + 0.5 * t, 3.0 + 0.25 * t, (0.2 * t).min(4.0)]
}

fn mission() -> Mission {
    let mut scenario = Scenario::builtin();
    scenario.name = "hand-made yard".into();
    scenario.bounds.min = Vector3::new(0.0, 0.0, 0.0);
    scenario.bounds.max = Vector3::new(40.0, 20.0, 10.0);
    scenario.obstacles = vec![
        Obstacle { name: "crate".into(), shape: Shape::Box { min: Vector3::new(10.0, 10.0, 0.0), max: Vector3::new(12.0, 14.0, 2.0) }, hidden: false },
        Obstacle { name: "fallen crate".into(), shape: Shape::Box { min: Vector3::new(20.0, 2.0, 0.0), max: Vector3::new(22.0, 4.0, 1.0) }, hidden: true },
        Obstacle { name: "pipe".into(), shape: Shape::Cylinder { from: Vector3::new(25.0, 0.0, 0.5), to: Vector3::new(30.0, 18.0, 0.5), radius: 0.3 }, hidden: false },
        Obstacle { name: "tank".into(), shape: Shape::Cylinder { from: Vector3::new(5.0, 15.0, 0.0), to: Vector3::new(5.0, 15.0, 3.0), radius: 1.5 }, hidden: false },
    ];
    scenario.valves[0].grip_point = Vector3::new(35.0, 5.0, 1.8);
    assert_eq!(scenario.vehicles.iter().map(|v| v.name.as_str()).collect::<Vec<_>>(), ["uav", "ugv"]);
    let times = || (0..=40).map(f64::from);
    let tracks = vec![
        Track { vehicle: "uav".into(), samples: times().map(|t| (t, uav_at(t))).collect() },
        Track { vehicle: "ugv".into(), samples: times().map(|t| (t, [3.0 + 0.3 * t, 2.0, 0.0])).collect() },
        Track { vehicle: NASTY.into(), samples: times().map(|t| (t, [30.0, 15.0 - 0.1 * t, 0.0])).collect() },
    ];
    let phase = |vehicle: &str, label: &str, start_s: f64, end_s: f64| Phase { vehicle: vehicle.into(), label: label.into(), start_s, end_s };
    let phases = vec![phase("uav", "take-off", 0.0, 20.0), phase("uav", "fly to valve", 20.0, 38.0), phase("ugv", "drive", 5.0, 30.0)];
    let marks = vec![Mark { time_s: 20.0, text: "fault ugv: drive blocked".into() }, Mark { time_s: 31.5, text: "replan 1: fly alone".into() }];
    let planned = vec![("uav".to_string(), vec![vec![[2.0, 3.0, 0.0], [22.0, 13.0, 4.0]], vec![[22.0, 13.0, 4.0], [35.0, 5.0, 1.8]]])];
    Mission { scenario, tracks, phases, marks, planned }
}

#[test]
fn the_replay_page_runs_in_chromium_and_places_every_vehicle() {
    let work = temp_dir("page");
    let m = mission();
    let page_text = replay_html(&Replay { scenario: &m.scenario, tracks: &m.tracks, phases: &m.phases, marks: &m.marks, planned: &m.planned, duration_s: None }).expect("the page");
    let page = work.join("replay.html");
    std::fs::write(&page, &page_text).expect("the page written");

    let dom = dump_dom(&page, "#t=12.5", &work);
    assert_no_errors(&dom);
    assert!(!dom.contains("<p id=\"injected\""), "a vehicle's name broke out of the page's data");

    // One marker, trail and legend entry per vehicle, in the scenario's colours.
    let nasty_id = "__script__p_id__injected__x";
    assert_eq!(dom.matches("class=\"marker\"").count(), 3, "markers");
    for (i, (id, name)) in [("uav", "uav"), ("ugv", "ugv"), (nasty_id, "&lt;/script&gt;&lt;p id=\"injected\"&gt;x")].iter().enumerate() {
        let marker = tag(&dom, &format!("marker-{id}")).unwrap_or_else(|| panic!("no marker for {id}"));
        assert!(tag(&dom, &format!("trail-{id}")).is_some(), "no trail for {id}");
        let legend = text_of(&dom, &format!("legend-{id}"), "li");
        assert!(legend.contains(name), "legend of {id}: {legend}");
        let entry = &dom[dom.find(&format!("id=\"legend-{id}\"")).expect("legend")..];
        let entry = &entry[..entry.find("</li>").unwrap_or(entry.len())];
        assert!(entry.contains(&format!("background:{}", colour_of(i))), "legend colour of {id}: {entry}");
        assert!(attr(marker, "data-vehicle").is_some(), "{marker}");
    }

    // The slider spans the mission: 40 s (the last samples).
    let slider = tag(&dom, "slider").expect("the slider");
    let max: f64 = attr(slider, "max").expect("slider max").parse().expect("a number");
    assert!((max - 40.0).abs() < 1e-9, "slider max {max}");

    // At 12.5 s each marker sits where its track is then, between two samples.
    let p = uav_at(12.5);
    let (x, y) = marker_at(&dom, "marker-uav");
    assert!((x - p[0]).abs() < 0.01 && (y + p[1]).abs() < 0.01, "uav marker at ({x}, {y}), track at ({}, {})", p[0], -p[1]);
    let (x, y) = marker_at(&dom, "marker-ugv");
    assert!((x - 6.75).abs() < 0.01 && (y + 2.0).abs() < 0.01, "ugv marker at ({x}, {y})");
    let (x, y) = marker_at(&dom, &format!("marker-{nasty_id}"));
    assert!((x - 30.0).abs() < 0.01 && (y + 13.75).abs() < 0.01, "third marker at ({x}, {y})");
    let uav = tag(&dom, "marker-uav").unwrap_or_default();
    assert_eq!(attr(uav, "data-phase"), Some("take-off"));
    assert_eq!(attr(tag(&dom, "marker-ugv").unwrap_or_default(), "data-phase"), Some("drive"));
    let label = text_of(&dom, "marker-uav", "g");
    assert!(label.contains("uav") && label.contains("take-off") && label.contains("z 2.5 m"), "uav's label: {label}");
    let trail = attr(tag(&dom, "trail-uav").unwrap_or_default(), "points").unwrap_or_default().to_string();
    assert_eq!(trail.split(' ').count(), 14, "the trail up to 12.5 s: 13 samples and where it is now: {trail}");

    // The map: bounds, obstacles (the hidden one dashed), the valve, the planned legs.
    assert_eq!(dom.matches("class=\"obstacle ").count(), 4);
    let hidden = &dom[dom.find("class=\"obstacle box hidden\"").expect("the hidden crate")..];
    assert!(hidden[..400].contains("stroke-dasharray"), "the hidden crate is not dashed");
    assert!(dom.contains("class=\"obstacle cylinder\" data-name=\"tank\""), "the tank");
    assert!(tag(&dom, "valve-grip").is_some_and(|v| attr(v, "cx") == Some("35") && attr(v, "cy") == Some("-5")), "the valve");
    assert_eq!(dom.matches("class=\"planned\"").count(), 2, "the uav's two planned legs");

    // Faults and replans: ticks on the slider, listed, none passed yet at 12.5 s.
    assert_eq!(dom.matches("class=\"tick fault\"").count() + dom.matches("class=\"tick replan\"").count(), 2);
    assert!(dom.contains("fault ugv: drive blocked") && dom.contains("replan 1: fly alone"));
    assert_eq!(dom.matches("class=\"mark fault\"").count() + dom.matches("class=\"mark replan\"").count(), 2, "no mark passed at 12.5 s");

    // At 35 s both are passed, the replan the latest.
    let dom = dump_dom(&page, "#t=35", &work);
    assert_no_errors(&dom);
    assert!(dom.contains("class=\"mark fault passed\""), "the fault is not highlighted at 35 s");
    assert!(dom.contains("class=\"mark replan passed latest\""), "the replan is not the latest at 35 s");
    assert_eq!(attr(tag(&dom, "marker-ugv").unwrap_or_default(), "data-phase"), Some("done"));
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn a_page_with_a_script_error_reports_it_in_the_errors_element() {
    // The check above means something only if a broken page does show its error.
    let work = temp_dir("broken");
    let m = mission();
    let good = replay_html(&Replay { scenario: &m.scenario, tracks: &[], phases: &[], marks: &[], planned: &[], duration_s: None }).expect("the page");
    let broken = good.replacen("'use strict';", "'use strict'; nosuchfunction();", 1);
    assert_ne!(broken, good, "the page's main script starts with 'use strict'");
    let page = work.join("replay.html");
    std::fs::write(&page, broken).expect("the page written");
    let dom = dump_dom(&page, "", &work);
    let errors = text_of(&dom, "errors", "pre");
    assert!(errors.contains("nosuchfunction"), "errors: {errors:?}");
    let _ = std::fs::remove_dir_all(&work);
}
