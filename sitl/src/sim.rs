//! A world and its autopilots, advanced together in simulated time.
//! Pacing (real time, speed-up, lockstep) belongs to the caller.

use serde::Serialize;
use std::collections::BTreeMap;
use world::Scenario;

use crate::autopilot::{Autopilot, PeerId, Transmit};
use crate::boot::BootTimes;
use crate::physics::{PhysicsEvent, PhysicsOptions, World, STEP_US};
use crate::serve::Inbound;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    pub seed: u64,
    pub physics: PhysicsOptions,
    /// Rate of every telemetry stream from boot, per vehicle kind: copters
    /// and rovers (ArduPilot: Copter 0 = heartbeat only, Rover about 1 Hz).
    pub copter_stream_hz: f64,
    pub rover_stream_hz: f64,
    /// When each vehicle's GPS gets its fix, its EKF its origin, arming its estimate.
    pub boot: BootTimes,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions { seed: 0, physics: PhysicsOptions::default(), copter_stream_hz: 0.0, rover_stream_hz: 1.0, boot: BootTimes::default() }
    }
}

#[derive(Debug, Clone)]
pub struct Simulation {
    pub world: World,
    pub autopilots: Vec<Autopilot>,
}

/// The run's summary, as `--summary FILE` writes it.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    pub sim_time_s: f64,
    pub vehicles: BTreeMap<String, VehicleSummary>,
    pub collisions: u32,
    pub valve_deg: f64,
    pub valve_turned: bool,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct VehicleSummary {
    pub energy: f64,
    pub distance_m: f64,
    pub crashed: bool,
    /// The scenario's ENU metres (not the vehicle's local frame).
    pub position: [f64; 3],
}

impl Simulation {
    pub fn new(scenario: Scenario, options: SimOptions) -> Simulation {
        let world = World::new(scenario, options.physics);
        let autopilots = world
            .scenario
            .vehicles
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let hz = match v.kind {
                    world::VehicleKind::Multicopter => options.copter_stream_hz,
                    world::VehicleKind::Ugv => options.rover_stream_hz,
                };
                let mut ap = Autopilot::new(i, v, options.seed, hz, &world);
                ap.set_boot_times(options.boot);
                ap
            })
            .collect();
        Simulation { world, autopilots }
    }

    pub fn now_us(&self) -> u64 {
        self.world.now_us
    }

    /// A frame that arrived for vehicle `vehicle` from `from`.
    pub fn handle_inbound(&mut self, vehicle: usize, from: PeerId, inbound: Inbound) {
        let now = self.world.now_us;
        if let Some(ap) = self.autopilots.get_mut(vehicle) {
            ap.handle_inbound(now, from, inbound, &mut self.world);
        }
    }

    pub fn handle_new_peer(&mut self, vehicle: usize, peer: PeerId) {
        if let Some(ap) = self.autopilots.get_mut(vehicle) {
            ap.handle_new_peer(peer);
        }
    }

    /// One physics step (2.5 ms): autopilots decide, bodies move, events go
    /// to the autopilots they concern.
    pub fn step(&mut self) {
        let now = self.world.now_us;
        for ap in &mut self.autopilots {
            ap.tick(now, &mut self.world);
        }
        self.world.step();
        while let Some(e) = self.world.poll_event() {
            let vehicle = match &e {
                PhysicsEvent::Crashed { vehicle, .. }
                | PhysicsEvent::Gripped { vehicle, .. }
                | PhysicsEvent::Released { vehicle, .. }
                | PhysicsEvent::GripLost { vehicle, .. }
                | PhysicsEvent::ValveTurned { vehicle, .. } => *vehicle,
            };
            if let Some(ap) = self.autopilots.get_mut(vehicle) {
                ap.handle_event(&e);
            }
        }
    }

    /// Steps until simulated time reaches `until_us`.
    pub fn run_until(&mut self, until_us: u64) {
        while self.world.now_us + STEP_US <= until_us {
            self.step();
        }
    }

    /// The next output of any vehicle, with its vehicle index.
    pub fn poll_transmit(&mut self) -> Option<(usize, Transmit)> {
        self.autopilots.iter_mut().enumerate().find_map(|(i, ap)| ap.poll_transmit().map(|t| (i, t)))
    }

    pub fn summary(&self) -> Summary {
        let vehicles = self
            .world
            .vehicles
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let p = self.world.kinematics(i).pos_m;
                let s = VehicleSummary { energy: v.energy, distance_m: v.distance_m, crashed: v.crashed.is_some(), position: [p.x, p.y, p.z] };
                (v.spec.name.clone(), s)
            })
            .collect();
        Summary {
            sim_time_s: self.world.now_us as f64 * 1e-6,
            vehicles,
            collisions: self.world.collisions,
            valve_deg: self.world.valve.angle_deg,
            valve_turned: self.world.valve.turned,
        }
    }
}
