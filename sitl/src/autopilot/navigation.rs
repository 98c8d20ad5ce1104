//! The messages that depend on the navigation start-up (`ekf.rs`): positions,
//! targets, home and origin, and the texts ArduPilot prints on the way.

use mavlink::dialects::ardupilotmega::{MavMessage, MavSeverity};
use nalgebra::Vector3;
use rand::RngExt;
use world::frame::LocalFrame;

use super::ekf::{Ekf, EkfEvent, GpsReport};
use super::guided::Reference;
use super::machine::Autopilot;
use super::streams::id;
use super::telemetry::{self, GpsFix};
use super::transmit::Destination;
use crate::boot::BootTimes;
use crate::physics::{Kinematics, World};

impl Autopilot {
    /// The vehicle's local NED frame, placed in the scenario.
    pub fn local_frame(&self) -> LocalFrame {
        self.ekf.frame()
    }

    pub fn ekf(&self) -> &Ekf {
        &self.ekf
    }

    /// Restarts the navigation start-up on other timings (call before the first tick).
    pub fn set_boot_times(&mut self, times: BootTimes) {
        self.ekf = self.ekf.with_times(times);
    }

    /// What a GUIDED setpoint's frames refer to now.
    pub(super) fn guided_reference(&self, world: &World) -> Reference {
        Reference { pos_m: self.kin.pos_m, yaw_rad: self.kin.yaw_rad, home_m: self.home_m, frame: self.ekf.frame(), origin: world.scenario.origin }
    }

    /// The start-up's steps that are due at `now_us`, and HOME_POSITION when arming moves home.
    pub(super) fn update_ekf(&mut self, now_us: u64, world: &World) {
        let info = MavSeverity::MAV_SEVERITY_INFO;
        for event in self.ekf.update(now_us, self.armed, self.kin.pos_m) {
            match event {
                EkfEvent::OriginSet => {
                    self.say(info, "EKF3 IMU0 origin set");
                    self.announce_origin(now_us, world);
                }
                EkfEvent::RepeatOrigin => self.announce_origin(now_us, world),
                EkfEvent::UsingGps => self.say(info, "EKF3 IMU0 is using GPS"),
                EkfEvent::StoppedAiding => self.say(info, "EKF3 IMU0 stopped aiding"),
                EkfEvent::Armed => {
                    let home = telemetry::home_position(world, &self.ekf.frame(), self.home_m, now_us);
                    self.send(Destination::All, home);
                }
            }
        }
    }

    fn announce_origin(&mut self, now_us: u64, world: &World) {
        for msg in [id::GPS_GLOBAL_ORIGIN, id::HOME_POSITION] {
            if let Some(m) = self.navigation_message(msg, now_us, world) {
                self.send(Destination::All, m);
            }
        }
    }

    /// What the estimate says of the vehicle: where it is, or, once it has
    /// stopped aiding, the last horizontal position it knew, at rest (the height
    /// still follows, as a barometer keeps it).
    pub(super) fn estimate(&self) -> Kinematics {
        let k = self.kin;
        match self.ekf.frozen() {
            Some(p) => Kinematics { pos_m: Vector3::new(p.x, p.y, k.pos_m.z), vel_m_s: Vector3::new(0.0, 0.0, k.vel_m_s.z), ..k },
            None => k,
        }
    }

    /// The messages that depend on the navigation state; None while they do not exist yet.
    pub(super) fn navigation_message(&mut self, msg: u32, now_us: u64, world: &World) -> Option<MavMessage> {
        let est = self.estimate();
        let (k, frame, fix) = (&est, &self.ekf.frame(), self.ekf.had_fix());
        let origin = self.ekf.origin_set();
        Some(match msg {
            id::GPS_RAW_INT => {
                let noise = Vector3::new(self.rng.random_range(-0.02..0.02), self.rng.random_range(-0.02..0.02), self.rng.random_range(-0.03..0.03));
                match self.ekf.gps_report(now_us) {
                    GpsReport::NoFix => telemetry::gps_raw(&self.kin, world, noise, GpsFix::NoFix, now_us),
                    GpsReport::Fix => telemetry::gps_raw(&self.kin, world, noise, GpsFix::Fix3d, now_us),
                    GpsReport::Stale { pos_m, vel_m_s } => {
                        telemetry::gps_raw(&Kinematics { pos_m, vel_m_s, ..self.kin }, world, Vector3::zeros(), GpsFix::Fix3d, now_us)
                    }
                    GpsReport::NoGps => telemetry::gps_raw(&self.kin, world, noise, GpsFix::NoGps, now_us),
                }
            }
            id::GLOBAL_POSITION_INT => telemetry::global_position(k, world, self.home_m, fix, now_us),
            id::LOCAL_POSITION_NED if origin => telemetry::local_position(k, frame, now_us),
            id::POSITION_TARGET_LOCAL_NED => telemetry::position_target(&self.guided, frame, now_us),
            id::HOME_POSITION if origin => telemetry::home_position(world, frame, self.home_m, now_us),
            id::GPS_GLOBAL_ORIGIN if origin => telemetry::gps_global_origin(world, frame, now_us),
            _ => return None,
        })
    }
}
