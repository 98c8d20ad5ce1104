//! The SITL as pymavlink sees it: heartbeats, streams, guided flight, the
//! holonomic UGV, parameters, unknown commands.

use std::time::Duration;

use mission_tests::sitl::{Sitl, run_python};

#[test]
fn sitl_heartbeats_modes_and_stream_rates() {
    let sitl = Sitl::start(16760, 20.0, &[]);
    run_python("sitl_heartbeats.py", &sitl, &[], Duration::from_secs(90));
}

#[test]
fn sitl_guided_takeoff_hold_goto_land_and_ugv_sideways() {
    let sitl = Sitl::start(16800, 5.0, &[]);
    run_python("sitl_flight.py", &sitl, &[], Duration::from_secs(120));
}

#[test]
fn sitl_params_ftp_missions_and_unknown_command() {
    let sitl = Sitl::start(16840, 20.0, &[]);
    run_python("sitl_params.py", &sitl, &[], Duration::from_secs(60));
}
