//! MAVSDK (the `mavsdk` Python package, its native library in-process) flying the
//! SITL's UAV over loopback UDP: arm, take-off, goto_location (DO_REPOSITION), a
//! mission uploaded, read back and flown in AUTO, RTL and land, each checked from
//! the geodetic positions MAVSDK reads (tests/python/gcs_mavsdk.py).

use std::time::Duration;

use mission_tests::sitl::{Sitl, run_python};

#[test]
fn mavsdk_arms_takes_off_goes_to_flies_a_mission_returns_and_lands() {
    let sitl = Sitl::start(17160, 4.0, &[]);
    run_python("gcs_mavsdk.py", &sitl, &[], Duration::from_secs(240));
}
