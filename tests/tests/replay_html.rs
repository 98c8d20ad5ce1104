//! The demo's replay page (`replay.html`) in a real browser: built from a small
//! hand-made mission through the library, opened in headless Chromium at a given
//! mission time (`#t=…`), and checked on the DOM the page's script leaves behind.
//! The page draws the yard in metres with (x, y) at SVG (x, -y).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use companion::mission::plots::{Mark, Phase, Track};
use companion::mission::replay::{Replay, colour_of, replay_html};
use nalgebra::Vector3;
use world::{Obstacle, Scenario, Shape};

/// How long one Chromium run may take before it is killed.
const CHROMIUM_TIMEOUT: Duration = Duration::from_secs(90);
/// A vehicle whose name would end the data's `<script>` if it were not escaped.
const NASTY: &str = "</script><p id=\"injected\">x";

/// Chromium: `$CHROMIUM`, or `chromium` on the PATH. Fails (never skips) without it.
fn chromium() -> PathBuf {
    if let Some(p) = std::env::var_os("CHROMIUM") {
        return PathBuf::from(p);
    }
    let found = std::env::var_os("PATH").and_then(|paths| std::env::split_paths(&paths).map(|d| d.join("chromium")).find(|p| p.is_file()));
    found.unwrap_or_else(|| {
        panic!(
            "chromium is not installed, and the replay page's test needs it: install it with \
             `sudo apt-get install -y --no-install-recommends chromium` (Debian; .ci/run does this), \
             or point $CHROMIUM at a Chromium binary"
        )
    })
}

/// A fresh temporary folder for this test.
fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("replay-html-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("a temporary folder");
    d
}

/// The DOM of `page` opened at `fragment` (e.g. `#t=12.5`), after its scripts ran.
fn dump_dom(page: &Path, fragment: &str, work: &Path) -> String {
    let profile = work.join(format!("profile-{}", fragment.trim_start_matches('#').replace(['=', '.'], "_")));
    std::fs::create_dir_all(&profile).expect("a Chromium profile folder");
    let (out, err) = (work.join("dom.html"), work.join("chromium.err"));
    let mut child = Command::new(chromium())
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run"])
        .args(["--disable-background-networking", "--disable-component-update", "--disable-sync"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--virtual-time-budget=3000")
        .arg("--dump-dom")
        .arg(format!("file://{}{fragment}", page.display()))
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out).expect("the DOM file"))
        .stderr(std::fs::File::create(&err).expect("chromium's log"))
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start chromium ({e}); install it with `sudo apt-get install -y chromium`"));
    let until = Instant::now() + CHROMIUM_TIMEOUT;
    let status = loop {
        if let Some(s) = child.try_wait().expect("chromium's status") {
            break s;
        }
        if Instant::now() > until {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium hung for {CHROMIUM_TIMEOUT:?} on {}: {}", page.display(), std::fs::read_to_string(&err).unwrap_or_default());
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let dom = std::fs::read_to_string(&out).expect("chromium's DOM dump");
    assert!(status.success() && dom.contains("</html>"), "chromium failed ({status}): {}", std::fs::read_to_string(&err).unwrap_or_default());
    let _ = std::fs::remove_dir_all(&profile);
    dom
}

/// The start tag of the element with `id`.
fn tag<'a>(dom: &'a str, id: &str) -> Option<&'a str> {
    let at = dom.find(&format!(" id=\"{id}\""))?;
    let start = dom[..at].rfind('<')?;
    let end = at + dom[at..].find('>')?;
    Some(&dom[start..=end])
}

/// The value of `name` in a start tag.
fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let at = tag.find(&format!(" {name}=\""))? + name.len() + 3;
    Some(&tag[at..at + tag[at..].find('"')?])
}

/// The text inside the element with `id` (tags stripped; up to its first `</name>`).
fn text_of(dom: &str, id: &str, name: &str) -> String {
    let open = tag(dom, id).unwrap_or_else(|| panic!("no element #{id}"));
    let from = dom.find(open).expect("the tag is in the DOM") + open.len();
    let inner = &dom[from..from + dom[from..].find(&format!("</{name}>")).unwrap_or(0)];
    let mut text = String::new();
    let mut in_tag = false;
    for c in inner.chars() {
        match c {
            '<' => in_tag = true,
            '>' => in_tag = false,
            c if !in_tag => text.push(c),
            _ => {}
        }
    }
    text
}

/// A marker's position from its `translate(x y)`.
fn marker_at(dom: &str, id: &str) -> (f64, f64) {
    let t = tag(dom, id).unwrap_or_else(|| panic!("no marker #{id}"));
    let tr = attr(t, "transform").unwrap_or_else(|| panic!("#{id} has no transform: {t}"));
    let nums: Vec<f64> = tr.trim_start_matches("translate(").trim_end_matches(')').split([' ', ',']).filter(|s| !s.is_empty()).map(|s| s.parse().expect("a number")).collect();
    assert_eq!(nums.len(), 2, "{tr}");
    (nums[0], nums[1])
}

/// Fails with the page's own error report, if it wrote one.
fn assert_no_errors(dom: &str) {
    let errors = text_of(dom, "errors", "pre");
    assert!(errors.trim().is_empty(), "the page reported errors:\n{errors}");
    let body = dom.find("<body").map(|b| &dom[b..b + dom[b..].find('>').unwrap_or(0) + 1]).unwrap_or_default();
    assert_eq!(attr(body, "data-ready"), Some("yes"), "the page's script did not finish: {body}");
}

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
