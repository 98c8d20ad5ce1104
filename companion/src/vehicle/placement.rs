//! Where a vehicle's local frame stands in the scenario's world.
//!
//! An ArduPilot's LOCAL_POSITION_NED starts at its EKF origin, the point of its
//! first good GPS fix (where it booted), not at the scenario's origin, and every
//! vehicle has its own. GPS_GLOBAL_ORIGIN (message 49) names that point; the core
//! asks for it (MAV_CMD_REQUEST_MESSAGE) until it comes. HOME_POSITION and
//! GLOBAL_POSITION_INT, which each give one point both as latitude/longitude and
//! in the local frame, cross-check it: a disagreement of more than a few metres
//! is logged as a warning.

use std::time::Duration;

use mavlink::dialects::ardupilotmega::MavMessage;
use nalgebra::Vector3;
use world::frame::{GeoOrigin, Geodetic, LocalFrame};

use super::telemetry::Telemetry;

/// MAVLink's id of GPS_GLOBAL_ORIGIN.
pub(crate) const GPS_GLOBAL_ORIGIN_ID: u32 = 49;
/// Ask again for the origin this often while it is unknown.
pub(crate) const ORIGIN_REQUEST_PERIOD: Duration = Duration::from_secs(1);
/// The geodetic and the local view of one point may differ by this much before we warn.
pub(crate) const CROSS_CHECK_M: f64 = 3.0;
/// GLOBAL_POSITION_INT is compared with a LOCAL_POSITION_NED at most this far apart in time.
const CROSS_CHECK_SKEW_MS: u32 = 150;
/// A GPS_GLOBAL_ORIGIN that moves the frame less than this is the same origin.
const SAME_ORIGIN_M: f64 = 0.01;

/// The cross-checks of the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Check {
    Home,
    Global,
}

/// Learns one vehicle's [`LocalFrame`] and cross-checks it.
#[derive(Debug)]
pub(crate) struct Placement {
    world: GeoOrigin,
    /// Whether each cross-check disagrees now: a warning goes out once per episode.
    home_off: bool,
    global_off: bool,
    /// Cross-check warnings so far.
    pub(crate) warnings: u32,
}

/// A MAVLink position in degE7 and millimetres; `None` for lat = lon = 0 (no fix).
fn geodetic(lat_e7: i32, lon_e7: i32, alt_mm: i32) -> Option<Geodetic> {
    (lat_e7 != 0 || lon_e7 != 0).then(|| Geodetic {
        lat_deg: lat_e7 as f64 * 1e-7,
        lon_deg: lon_e7 as f64 * 1e-7,
        alt_m: alt_mm as f64 / 1000.0,
    })
}

fn fmt_point(p: Vector3<f64>) -> String {
    format!("({:.2}, {:.2}, {:.2})", p.x, p.y, p.z)
}

impl Placement {
    pub(crate) fn new(world: GeoOrigin) -> Placement {
        Placement { world, home_off: false, global_off: false, warnings: 0 }
    }

    /// Folds in one autopilot message, after the telemetry has taken it; returns
    /// the frame when GPS_GLOBAL_ORIGIN gave a new (or moved) one.
    pub(crate) fn handle(&mut self, msg: &MavMessage, telemetry: &Telemetry) -> Option<LocalFrame> {
        match msg {
            MavMessage::GPS_GLOBAL_ORIGIN(o) => self.learn(geodetic(o.latitude, o.longitude, o.altitude)?, telemetry.frame),
            MavMessage::HOME_POSITION(h) => {
                let geo = geodetic(h.latitude, h.longitude, h.altitude)?;
                let local = telemetry.local_ned_to_world([h.x, h.y, h.z])?;
                self.check(Check::Home, local, self.world.geodetic_to_enu(geo));
                None
            }
            MavMessage::GLOBAL_POSITION_INT(g) => {
                let geo = geodetic(g.lat, g.lon, g.alt)?;
                let local = telemetry.local.filter(|l| l.time_boot_ms.abs_diff(g.time_boot_ms) <= CROSS_CHECK_SKEW_MS)?;
                self.check(Check::Global, local.position_m, self.world.geodetic_to_enu(geo));
                None
            }
            _ => None,
        }
    }

    fn learn(&mut self, origin: Geodetic, current: Option<LocalFrame>) -> Option<LocalFrame> {
        let frame = LocalFrame::from_geodetic(&self.world, origin);
        match current {
            Some(old) if (old.origin_enu - frame.origin_enu).norm() < SAME_ORIGIN_M => return None,
            Some(old) => tracing::warn!(
                moved_m = (old.origin_enu - frame.origin_enu).norm(),
                "the autopilot's EKF origin moved (did it reboot?): its local (0, 0, 0) is now the scenario's {}",
                fmt_point(frame.origin_enu)
            ),
            None => tracing::info!(
                lat = origin.lat_deg,
                lon = origin.lon_deg,
                alt_m = origin.alt_m,
                "EKF origin known: the autopilot's local (0, 0, 0) is the scenario's {}",
                fmt_point(frame.origin_enu)
            ),
        }
        Some(frame)
    }

    /// Compares one point as the local frame places it with where its latitude/longitude put it.
    fn check(&mut self, which: Check, local: Vector3<f64>, global: Vector3<f64>) {
        let off_m = (local - global).norm();
        let (flag, what) = match which {
            Check::Home => (&mut self.home_off, "HOME_POSITION"),
            Check::Global => (&mut self.global_off, "GLOBAL_POSITION_INT"),
        };
        let off = off_m > CROSS_CHECK_M;
        if off && !*flag {
            self.warnings += 1;
            tracing::warn!(
                off_m,
                "{what} disagrees with the local frame: its latitude/longitude put it at {}, its local position at {} \
                 (scenario coordinates); is the scenario's origin right?",
                fmt_point(global),
                fmt_point(local)
            );
        }
        *flag = off;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use std::time::Instant;

    use mavlink::dialects::ardupilotmega as apm;
    use mavlink::dialects::ardupilotmega::MavCmd;

    use super::*;
    use crate::vehicle::vehicle_core::tests::{ap_heartbeat, drain, hdr, run_clock};
    use crate::vehicle::{CoreConfig, Setpoint, VehicleCore};

    /// GPS_GLOBAL_ORIGIN for an EKF origin at `enu` in the world anchored at `world`.
    pub(crate) fn origin_at(world: &GeoOrigin, enu: Vector3<f64>) -> MavMessage {
        let g = world.enu_to_geodetic(enu);
        MavMessage::GPS_GLOBAL_ORIGIN(apm::GPS_GLOBAL_ORIGIN_DATA {
            latitude: (g.lat_deg * 1e7).round() as i32,
            longitude: (g.lon_deg * 1e7).round() as i32,
            altitude: (g.alt_m * 1000.0).round() as i32,
            time_usec: 0,
        })
    }

    fn local_ned(time_boot_ms: u32, x: f32, y: f32, z: f32) -> MavMessage {
        MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA { time_boot_ms, x, y, z, ..Default::default() })
    }

    fn origin_requests(tx: &[MavMessage]) -> usize {
        tx.iter()
            .filter(|m| matches!(m, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_REQUEST_MESSAGE && c.param1 == 49.0))
            .count()
    }

    fn targets(tx: &[MavMessage]) -> Vec<[f32; 3]> {
        tx.iter()
            .filter_map(|m| if let MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) = m { Some([s.x, s.y, s.z]) } else { None })
            .collect()
    }

    /// Within a centimetre: GPS_GLOBAL_ORIGIN's degE7 resolves about that.
    fn close(a: [f32; 3], b: [f32; 3]) -> bool {
        a.iter().zip(b).all(|(a, b)| (a - b).abs() < 0.01)
    }

    /// A core for the UAV of a world at the default origin, its autopilot found (GUIDED, armed).
    fn core_with_autopilot(t0: Instant) -> VehicleCore {
        let mut core = VehicleCore::new(CoreConfig { system_id: Some(1), ..CoreConfig::default() }, t0);
        core.handle_message(t0, hdr(1, 1), &ap_heartbeat(4, true));
        core
    }

    fn ack(result: apm::MavResult) -> MavMessage {
        MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA { command: MavCmd::MAV_CMD_REQUEST_MESSAGE, result, ..Default::default() })
    }

    #[test]
    fn the_position_is_unknown_until_the_ekf_origin_comes_and_the_origin_is_asked_for_every_second() {
        let t0 = Instant::now();
        let world = GeoOrigin::default();
        let mut core = core_with_autopilot(t0);
        core.handle_timeout(t0);
        let (tx, _) = drain(&mut core);
        assert_eq!(origin_requests(&tx), 1, "asked for GPS_GLOBAL_ORIGIN at once: {tx:?}");
        core.handle_message(t0, hdr(1, 1), &local_ned(100, 0.0, 0.0, 0.0));
        assert_eq!(core.telemetry().position_m(), None, "local (0, 0, 0) is not a place until the origin is known");
        assert!(core.telemetry().local_ned.is_some());
        // The autopilot has no origin yet and says so; the next request goes out a second after the first.
        core.handle_message(t0, hdr(1, 1), &ack(apm::MavResult::MAV_RESULT_FAILED));
        let mut asked = 0;
        let now = t0 + Duration::from_millis(2_950);
        run_clock(&mut core, t0, now, |core, now, tx| {
            if origin_requests(tx) > 0 {
                asked += origin_requests(tx);
                core.handle_message(now, hdr(1, 1), &ack(apm::MavResult::MAV_RESULT_ACCEPTED));
            }
        });
        assert_eq!(asked, 2, "asked again at 1 s and 2 s");
        let boot = Vector3::new(3.0, 5.5, 0.0);
        core.handle_message(now, hdr(1, 1), &origin_at(&world, boot));
        let p = core.telemetry().position_m().expect("placed once the origin is known");
        assert!((p - boot).norm() < 0.01, "{p:?}");
        core.handle_message(now, hdr(1, 1), &local_ned(200, 2.0, 1.0, -3.0));
        let p = core.telemetry().position_m().unwrap();
        assert!((p - Vector3::new(4.0, 7.5, 3.0)).norm() < 0.01, "{p:?}");
        core.handle_timeout(now + Duration::from_secs(3));
        let (tx, _) = drain(&mut core);
        assert_eq!(origin_requests(&tx), 0, "no more requests once known");
    }

    #[test]
    fn position_targets_go_through_the_frame_and_velocities_only_swap_axes() {
        let t0 = Instant::now();
        let mut core = core_with_autopilot(t0);
        drain(&mut core);
        core.set_setpoint(t0, Some(Setpoint::Position { position_m: Vector3::new(10.0, 5.5, 3.0) })).unwrap();
        let (tx, _) = drain(&mut core);
        assert!(targets(&tx).is_empty(), "no position target while the frame is unknown");
        core.set_setpoint(t0, Some(Setpoint::Velocity { velocity_m_s: Vector3::new(1.0, 2.0, 3.0) })).unwrap();
        let (tx, _) = drain(&mut core);
        let v = tx.iter().find_map(|m| if let MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) = m { Some([s.vx, s.vy, s.vz]) } else { None });
        assert_eq!(v, Some([2.0, 1.0, -3.0]), "a velocity needs no frame");
        core.handle_message(t0, hdr(1, 1), &origin_at(&GeoOrigin::default(), Vector3::new(3.0, 5.5, 0.0)));
        core.set_setpoint(t0, Some(Setpoint::Position { position_m: Vector3::new(10.0, 5.5, 3.0) })).unwrap();
        let (tx, _) = drain(&mut core);
        let sent = targets(&tx);
        assert!(sent.len() == 1 && close(sent[0], [0.0, 7.0, -3.0]), "scenario (10, 5.5, 3) is local NED (0, 7, -3): {sent:?}");
    }

    #[test]
    fn hold_here_targets_wherever_the_vehicle_is_when_each_target_goes_out() {
        let t0 = Instant::now();
        let mut core = VehicleCore::new(CoreConfig { system_id: Some(2), ..CoreConfig::default() }, t0);
        core.handle_message(t0, hdr(2, 1), &ap_heartbeat(15, true));
        core.handle_message(t0, hdr(2, 1), &origin_at(&GeoOrigin::default(), Vector3::new(3.0, 3.0, 0.0)));
        core.set_setpoint(t0, Some(Setpoint::HoldHere)).unwrap();
        assert!(targets(&drain(&mut core).0).is_empty(), "no position yet: nothing to hold");
        let mut now = t0;
        for (north, east) in [(3.0f32, 13.8f32), (3.0, 16.2)] {
            // Carried elsewhere: the next target is the new place, in the autopilot's own frame.
            core.handle_message(now, hdr(2, 1), &local_ned(0, north, east, 0.0));
            now += Duration::from_millis(150);
            core.handle_timeout(now);
            let last = *targets(&drain(&mut core).0).last().expect("a target");
            assert!(close(last, [north, east, 0.0]), "{last:?}");
        }
    }

    #[test]
    fn home_and_global_position_cross_check_the_frame() {
        let t0 = Instant::now();
        let world = GeoOrigin::default();
        let mut core = core_with_autopilot(t0);
        let boot = Vector3::new(3.0, 5.5, 0.0);
        core.handle_message(t0, hdr(1, 1), &origin_at(&world, boot));
        core.handle_message(t0, hdr(1, 1), &local_ned(1000, 0.0, 0.0, 0.0));
        let geo = |enu: Vector3<f64>| {
            let g = world.enu_to_geodetic(enu);
            ((g.lat_deg * 1e7).round() as i32, (g.lon_deg * 1e7).round() as i32, (g.alt_m * 1000.0).round() as i32)
        };
        let home = |enu| {
            let (latitude, longitude, altitude) = geo(enu);
            MavMessage::HOME_POSITION(apm::HOME_POSITION_DATA { latitude, longitude, altitude, ..Default::default() })
        };
        let global = |enu, time_boot_ms| {
            let (lat, lon, alt) = geo(enu);
            MavMessage::GLOBAL_POSITION_INT(apm::GLOBAL_POSITION_INT_DATA { lat, lon, alt, time_boot_ms, ..Default::default() })
        };
        core.handle_message(t0, hdr(1, 1), &home(boot));
        core.handle_message(t0, hdr(1, 1), &global(boot + Vector3::new(0.5, 0.0, 0.0), 1000));
        core.handle_message(t0, hdr(1, 1), &global(Vector3::zeros(), 5000));
        core.handle_message(t0, hdr(1, 1), &MavMessage::GLOBAL_POSITION_INT(apm::GLOBAL_POSITION_INT_DATA { time_boot_ms: 1000, ..Default::default() }));
        assert_eq!(core.frame_warnings(), 0, "agreeing, too far apart in time, or no fix");
        core.handle_message(t0, hdr(1, 1), &home(boot + Vector3::new(10.0, 0.0, 0.0)));
        core.handle_message(t0, hdr(1, 1), &global(Vector3::zeros(), 1000));
        core.handle_message(t0, hdr(1, 1), &global(Vector3::zeros(), 1000));
        assert_eq!(core.frame_warnings(), 2, "one warning per disagreement, not per message");
    }

    #[test]
    fn a_moved_origin_moves_the_frame() {
        let t0 = Instant::now();
        let world = GeoOrigin::default();
        let mut core = core_with_autopilot(t0);
        core.handle_message(t0, hdr(1, 1), &local_ned(0, 1.0, 0.0, 0.0));
        core.handle_message(t0, hdr(1, 1), &origin_at(&world, Vector3::new(3.0, 5.5, 0.0)));
        assert!((core.telemetry().position_m().unwrap() - Vector3::new(3.0, 6.5, 0.0)).norm() < 0.01);
        core.handle_message(t0, hdr(1, 1), &origin_at(&world, Vector3::new(20.0, 5.5, 0.0)));
        assert!((core.telemetry().position_m().unwrap() - Vector3::new(20.0, 6.5, 0.0)).norm() < 0.01);
        let no_fix = MavMessage::GPS_GLOBAL_ORIGIN(apm::GPS_GLOBAL_ORIGIN_DATA::default());
        core.handle_message(t0, hdr(1, 1), &no_fix);
        assert!(core.telemetry().frame.is_some(), "an origin of zeros is ignored");
    }
}
