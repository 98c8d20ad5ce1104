//! A world and its autopilots, advanced together in simulated time.
//! Pacing (real time, speed-up, lockstep) belongs to the caller.

use serde::Serialize;
use std::collections::BTreeMap;
use world::Scenario;

use crate::autopilot::{Autopilot, PeerId, Transmit};
use crate::boot::{BootTimes, ParamError, ParamSetting};
use crate::faults::{FaultRecord, FaultSchedule};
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
    /// The `--fault` timeline, applied as simulated time passes it.
    faults: FaultSchedule,
    /// Every fault that has started, with its end once it ended.
    fault_records: Vec<FaultRecord>,
}

/// The run's summary, as `--summary FILE` writes it.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    pub sim_time_s: f64,
    pub vehicles: BTreeMap<String, VehicleSummary>,
    pub collisions: u32,
    /// The scenario's first (or only) valve: its angle and whether it was turned.
    pub valve_deg: f64,
    pub valve_turned: bool,
    /// Every valve of the scenario, in its order (the first is the one above).
    pub valves: Vec<ValveSummary>,
    /// Each injected fault (by `--fault` or by parameter): kind, vehicle, start_s, end_s, value.
    pub faults: Vec<FaultRecord>,
}

/// One valve at the end of the run.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ValveSummary {
    pub name: String,
    /// Degrees, positive = turned left.
    pub angle_deg: f64,
    /// At least one turn was completed.
    pub turned: bool,
    /// The vehicle that completed the last turn.
    pub turned_by: Option<String>,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct VehicleSummary {
    pub energy: f64,
    pub distance_m: f64,
    pub crashed: bool,
    /// The scenario's ENU metres (not the vehicle's local frame).
    pub position: [f64; 3],
    /// Speed at the end, m/s (a vehicle left safe holds still).
    pub speed_m_s: f64,
    /// Resting on the ground, a deck or (carried) below a UAV at the end.
    pub in_contact: bool,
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
        Simulation { world, autopilots, faults: FaultSchedule::default(), fault_records: Vec::new() }
    }

    /// Injects the faults of `schedule` as simulated time reaches them.
    pub fn set_faults(&mut self, schedule: FaultSchedule) {
        self.faults = schedule;
    }

    /// `--param` settings, at boot: each sets its parameter on its vehicle, or on
    /// every vehicle that has it. Nothing is applied if any is refused.
    pub fn apply_params(&mut self, settings: &[ParamSetting]) -> Result<(), ParamError> {
        let names = || self.autopilots.iter().map(|a| a.name.as_str()).collect::<Vec<_>>().join(", ");
        let mut plan = Vec::new();
        for s in settings {
            let targets: Vec<usize> = match &s.vehicle {
                Some(v) => match self.autopilots.iter().position(|a| a.name == *v) {
                    Some(i) => vec![i],
                    None => return Err(ParamError::UnknownVehicle { text: s.text.clone(), vehicle: v.clone(), known: names() }),
                },
                None => (0..self.autopilots.len()).filter(|&i| self.autopilots[i].params().find(&s.name).is_some()).collect(),
            };
            if targets.is_empty() || targets.iter().any(|&i| self.autopilots[i].params().find(&s.name).is_none()) {
                let whose = s.vehicle.as_ref().map_or_else(|| "no vehicle has".to_string(), |v| format!("`{v}` has"));
                return Err(ParamError::Unknown { text: s.text.clone(), name: s.name.clone(), whose });
            }
            plan.extend(targets.into_iter().map(|i| (i, s)));
        }
        let now = self.world.now_us;
        for (i, s) in plan {
            self.autopilots[i].set_param(&s.name, s.value, now);
        }
        self.collect_fault_events();
        Ok(())
    }

    /// Whether vehicle `vehicle`'s link carries anything now (a link fault drops it).
    pub fn link_up(&self, vehicle: usize) -> bool {
        self.autopilots.get(vehicle).is_none_or(|a| a.link_up(self.world.now_us))
    }

    /// Faults that started or ended, into the records and the log.
    fn collect_fault_events(&mut self) {
        for ap in &mut self.autopilots {
            while let Some(e) = ap.poll_fault_event() {
                let at_s = e.at_us as f64 * 1e-6;
                let value = e.value.map_or("-".to_string(), |v| v.to_string());
                if e.started {
                    tracing::info!(vehicle = %ap.name, kind = %e.kind, value, "fault starts at {at_s:.3} s");
                    self.fault_records.push(FaultRecord { kind: e.kind.to_string(), vehicle: ap.name.clone(), start_s: at_s, end_s: None, value: e.value });
                } else {
                    tracing::info!(vehicle = %ap.name, kind = %e.kind, "fault ends at {at_s:.3} s");
                    let open = self.fault_records.iter_mut().rev().find(|r| r.vehicle == ap.name && r.kind == e.kind.name() && r.end_s.is_none());
                    if let Some(r) = open {
                        r.end_s = Some(at_s);
                    }
                }
            }
        }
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
        self.collect_fault_events();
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
        for c in self.faults.due(now) {
            if let Some(ap) = self.autopilots.get_mut(c.vehicle) {
                ap.set_param(c.name, c.value, now);
            }
        }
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
        self.collect_fault_events();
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
                let k = self.world.kinematics(i);
                let p = k.pos_m;
                let s = VehicleSummary {
                    energy: v.energy,
                    distance_m: v.distance_m,
                    crashed: v.crashed.is_some(),
                    position: [p.x, p.y, p.z],
                    speed_m_s: k.vel_m_s.norm(),
                    in_contact: k.in_contact,
                };
                (v.spec.name.clone(), s)
            })
            .collect();
        let valves: Vec<ValveSummary> = self
            .world
            .scenario
            .valves
            .iter()
            .zip(&self.world.valves)
            .map(|(spec, state)| ValveSummary {
                name: spec.name.clone(),
                angle_deg: state.angle_deg,
                turned: state.turned,
                turned_by: state.turned_by.and_then(|i| self.world.vehicles.get(i)).map(|v| v.spec.name.clone()),
            })
            .collect();
        Summary {
            sim_time_s: self.world.now_us as f64 * 1e-6,
            vehicles,
            collisions: self.world.collisions,
            valve_deg: valves.first().map_or(0.0, |v| v.angle_deg),
            valve_turned: valves.first().is_some_and(|v| v.turned),
            valves,
            faults: self.fault_records.clone(),
        }
    }
}
