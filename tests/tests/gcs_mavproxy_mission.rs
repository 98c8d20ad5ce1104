//! MAVProxy flying a mission file on the SITL's UAV from its console (pexpect):
//! `wp load` of a QGC WPL 110 file (tests/data/gcs_mission.waypoints: take-off,
//! three waypoints, RTL), `wp list`, `mode guided`, `arm throttle`, `mode auto`; a
//! pymavlink watcher checks each item is reached in order, where the file puts it
//! (tests/python/gcs_mavproxy_mission.py).

use std::time::Duration;

use mission_tests::sitl::{Sitl, run_python, scratch_dir};

#[test]
fn mavproxy_loads_a_waypoint_file_and_flies_it_in_auto() {
    let sitl = Sitl::start(17460, 4.0, &[]);
    let dir = scratch_dir("gcs-mavproxy-mission");
    run_python("gcs_mavproxy_mission.py", &sitl, &[dir.to_str().expect("utf-8 path")], Duration::from_secs(240));
}
