//! The physics of the yard: every vehicle's body and controllers, stepped at a
//! fixed 400 Hz in simulated time, with ground and deck contact, the gripper
//! and the couplings to the scenario's valves, collisions with the scenario's obstacles and
//! between vehicles, and the energy drawn. No I/O, no clock: [`World::step`] is the only way time passes.

pub mod contact;
pub mod coupling;
pub mod demand;
pub mod multicopter;
pub mod pid;
pub mod ugv;

use std::collections::VecDeque;

use nalgebra::{UnitQuaternion, Vector3};
use world::{RobotKind, Scenario, Vehicle, VehicleKind};

pub use coupling::{CouplingError, GripTarget, Gripper, Turn, ValveState};
pub use demand::{Demand, Motion, YawDemand};
use multicopter::{CopterParams, Multicopter, Support, GRAVITY_M_S2};
use ugv::{Ugv, UgvParams};

/// The fixed physics step: 400 Hz.
pub const STEP_US: u64 = 2_500;
const STEP_S: f64 = STEP_US as f64 * 1e-6;
/// How close to a valve's grip point the UAV must hover to grip it.
pub const VALVE_GRIP_RADIUS_M: f64 = 0.3;
/// Moving further than this from the grip point pulls the gripper off the valve.
const VALVE_HOLD_RADIUS_M: f64 = 0.6;

/// Options of the physics that are not part of the scenario.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhysicsOptions {
    /// Energy per second a multicopter draws while airborne, on top of the
    /// paper's per-metre model. Off (0) by default.
    pub hover_energy_per_s: f64,
}

#[derive(Debug, Clone)]
pub enum Body {
    Copter(Multicopter),
    Ugv(Ugv),
}

/// A UAV resting on a UGV's deck.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeckContact {
    pub ugv: usize,
}

/// One vehicle's body and the state the couplings add to it.
#[derive(Debug, Clone)]
pub struct VehicleSim {
    pub spec: Vehicle,
    pub body: Body,
    pub demand: Demand,
    /// Energy drawn so far, scenario units.
    pub energy: f64,
    /// Distance moved under the vehicle's own power.
    pub distance_m: f64,
    /// The obstacle it hit, once it has crashed.
    pub crashed: Option<String>,
    /// Copter: the deck it rests on.
    pub on_deck: Option<DeckContact>,
    pub gripper: Gripper,
    /// UGV: the copter holding it.
    pub carried_by: Option<usize>,
    /// Horizontal offset of a perched UAV from the UGV's centre.
    perch_offset_m: Vector3<f64>,
    /// UGV: the drive's output scale, 1 working, 0 dead (SIM_ENGINE_MUL on a failed drive).
    pub drive_scale: f64,
    /// Copter: the valve (index) it grips, or last gripped.
    pub last_valve: Option<usize>,
}

impl VehicleSim {
    /// Copter: the UGV (index) it holds in its gripper.
    fn carried_ugv(&self) -> Option<usize> {
        match self.gripper.holding() {
            Some(GripTarget::Ugv(u)) => Some(u),
            _ => None,
        }
    }
}

/// Snapshot of a body for telemetry (ENU; attitude of the FLU body).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    pub pos_m: Vector3<f64>,
    pub vel_m_s: Vector3<f64>,
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rad: f64,
    pub body_rate_rad_s: Vector3<f64>,
    /// Resting on the ground, a deck, or (carried) hanging from a UAV.
    pub in_contact: bool,
    /// Thrust (copter) or drive effort (UGV), 0..100.
    pub throttle_pct: f64,
}

/// Something a pilot should hear about.
#[derive(Debug, Clone, PartialEq)]
pub enum PhysicsEvent {
    Crashed { vehicle: usize, obstacle: String },
    Gripped { vehicle: usize, target: GripTarget },
    Released { vehicle: usize, target: GripTarget },
    GripLost { vehicle: usize, target: GripTarget },
    /// `valve` is the index in the scenario's `valves`.
    ValveTurned { vehicle: usize, valve: usize, angle_deg: f64 },
}

#[derive(Debug, Clone)]
pub struct World {
    pub scenario: Scenario,
    /// The obstacles and robot bodies the planners use, so what the SITL calls a
    /// collision is what they avoid.
    bodies: std::sync::Arc<world::World>,
    pub vehicles: Vec<VehicleSim>,
    /// One per scenario valve, in the scenario's order.
    pub valves: Vec<ValveState>,
    pub now_us: u64,
    /// Crashes so far.
    pub collisions: u32,
    options: PhysicsOptions,
    events: VecDeque<PhysicsEvent>,
}

impl World {
    pub fn new(scenario: Scenario, options: PhysicsOptions) -> World {
        let vehicles = scenario
            .vehicles
            .iter()
            .map(|spec| {
                let body = match spec.kind {
                    VehicleKind::Multicopter => {
                        Body::Copter(Multicopter::new(CopterParams::for_mass(spec.mass_kg, spec.max_accel_m_s2), spec.start, 0.0))
                    }
                    VehicleKind::Ugv => Body::Ugv(Ugv::new(
                        UgvParams { max_accel_m_s2: spec.max_accel_m_s2, max_yaw_rate_rad_s: 1.0 },
                        spec.start,
                        0.0,
                    )),
                };
                VehicleSim {
                    spec: spec.clone(),
                    body,
                    demand: Demand::idle(),
                    energy: 0.0,
                    distance_m: 0.0,
                    crashed: None,
                    on_deck: None,
                    gripper: Gripper::Open,
                    carried_by: None,
                    perch_offset_m: Vector3::zeros(),
                    drive_scale: 1.0,
                    last_valve: None,
                }
            })
            .collect();
        let bodies = std::sync::Arc::new(world::World::new(&scenario));
        let valves = vec![ValveState::default(); scenario.valves.len()];
        World { scenario, bodies, vehicles, valves, now_us: 0, collisions: 0, options, events: VecDeque::new() }
    }

    pub fn set_demand(&mut self, vehicle: usize, demand: Demand) {
        if let Some(v) = self.vehicles.get_mut(vehicle) {
            v.demand = demand;
        }
    }

    /// A UGV's drive output scale (1 = working, 0 = dead: it brakes and stays).
    pub fn set_drive_scale(&mut self, vehicle: usize, scale: f64) {
        if let Some(v) = self.vehicles.get_mut(vehicle) {
            v.drive_scale = if scale.is_finite() { scale.clamp(0.0, 1.0) } else { 1.0 };
        }
    }

    pub fn poll_event(&mut self) -> Option<PhysicsEvent> {
        self.events.pop_front()
    }

    /// One fixed step: UGVs first (decks move), then copters on their supports,
    /// then carried bodies, gripper and valve timers, energy, collisions with
    /// obstacles and between vehicles.
    pub fn step(&mut self) {
        self.now_us += STEP_US;
        let before: Vec<Vector3<f64>> = self.vehicles.iter().map(|v| position(&v.body)).collect();
        for i in 0..self.vehicles.len() {
            let v = &mut self.vehicles[i];
            let demand = if v.crashed.is_some() { Demand::idle() } else { v.demand };
            if let (Body::Ugv(u), None) = (&mut v.body, v.carried_by) {
                u.step(STEP_S, &demand, v.drive_scale);
            }
        }
        for i in 0..self.vehicles.len() {
            if matches!(self.vehicles[i].body, Body::Copter(_)) {
                self.step_copter(i);
            }
        }
        self.advance_gripper_and_valve();
        for i in 0..self.vehicles.len() {
            self.account_energy(i, before[i]);
        }
        self.check_collisions();
        self.check_vehicle_contacts();
    }

    fn step_copter(&mut self, i: usize) {
        let carrying = self.vehicles[i].carried_ugv();
        let payload_kg = carrying.map_or(0.0, |u| self.vehicles[u].spec.mass_kg);
        let (support, deck) = self.support_for(i, carrying);
        let v = &mut self.vehicles[i];
        let demand = if v.crashed.is_some() { Demand::idle() } else { v.demand };
        let Body::Copter(c) = &mut v.body else { return };
        c.step(STEP_S, &demand, payload_kg, support);
        v.on_deck = if c.in_contact { deck.map(|ugv| DeckContact { ugv }) } else { None };
        let (pos, vel) = (c.pos_m, c.vel_m_s);
        if let Some(u) = carrying {
            let offset = v.perch_offset_m;
            let deck_h = self.vehicles[u].spec.deck_height_m;
            if let Body::Ugv(ugv) = &mut self.vehicles[u].body {
                ugv.carried_to(pos - offset - Vector3::z() * deck_h, vel);
            }
        }
    }

    /// The surface under copter `i`: the ground under a carried UGV, a deck it
    /// is above, or the ground.
    fn support_for(&self, i: usize, carrying: Option<usize>) -> (Support, Option<usize>) {
        let ground = Support { z_m: 0.0, vel_m_s: Vector3::zeros() };
        let Body::Copter(c) = &self.vehicles[i].body else { return (ground, None) };
        if let Some(u) = carrying {
            return (Support { z_m: self.vehicles[u].spec.deck_height_m, vel_m_s: Vector3::zeros() }, Some(u));
        }
        for (j, other) in self.vehicles.iter().enumerate() {
            let Body::Ugv(u) = &other.body else { continue };
            let deck_z = u.pos_m.z + other.spec.deck_height_m;
            let dx = c.pos_m.x - u.pos_m.x;
            let dy = c.pos_m.y - u.pos_m.y;
            let above = c.pos_m.z >= deck_z - 0.02;
            if above && (dx * dx + dy * dy).sqrt() <= other.spec.radius {
                return (Support { z_m: deck_z, vel_m_s: u.vel_m_s }, Some(j));
            }
        }
        (ground, None)
    }

    fn advance_gripper_and_valve(&mut self) {
        let now = self.now_us;
        for i in 0..self.vehicles.len() {
            match self.vehicles[i].gripper {
                Gripper::Closing { target, done_us } if now >= done_us => {
                    let m = self.vehicles[i].spec.manipulation;
                    self.vehicles[i].gripper = Gripper::Holding(target);
                    match target {
                        GripTarget::Ugv(u) => {
                            self.vehicles[i].energy += m.perch_cost;
                            self.vehicles[u].carried_by = Some(i);
                            let (up, cp) = (position(&self.vehicles[u].body), position(&self.vehicles[i].body));
                            self.vehicles[i].perch_offset_m = Vector3::new(cp.x - up.x, cp.y - up.y, 0.0);
                        }
                        GripTarget::Valve(_) => self.vehicles[i].energy += m.grip_cost,
                    }
                    self.events.push_back(PhysicsEvent::Gripped { vehicle: i, target });
                }
                Gripper::Opening { target, done_us } if now >= done_us => {
                    self.vehicles[i].gripper = Gripper::Open;
                    if let GripTarget::Ugv(u) = target {
                        self.vehicles[i].energy += self.vehicles[i].spec.manipulation.release_cost;
                        self.vehicles[u].carried_by = None;
                        if let Body::Ugv(ugv) = &mut self.vehicles[u].body {
                            let p = ugv.pos_m;
                            ugv.carried_to(Vector3::new(p.x, p.y, 0.0), Vector3::zeros());
                        }
                    }
                    self.events.push_back(PhysicsEvent::Released { vehicle: i, target });
                }
                Gripper::Holding(GripTarget::Valve(k)) => {
                    let p = body_centre(&self.vehicles[i]);
                    let held = self.scenario.valves.get(k).is_some_and(|v| (p - v.grip_point).norm() <= VALVE_HOLD_RADIUS_M);
                    if !held {
                        self.vehicles[i].gripper = Gripper::Open;
                        // Its turn stops where it is (another gripper's turn goes on).
                        if let Some(valve) = self.valves.get_mut(k)
                            && valve.turn.is_some_and(|t| t.by_vehicle == i)
                        {
                            valve.turn = None;
                        }
                        self.events.push_back(PhysicsEvent::GripLost { vehicle: i, target: GripTarget::Valve(k) });
                    }
                }
                _ => {}
            }
        }
        for k in 0..self.valves.len() {
            let Some(turn) = self.valves[k].advance(now) else { continue };
            if let Some(v) = self.vehicles.get_mut(turn.by_vehicle) {
                v.energy += v.spec.manipulation.turn_cost;
            }
            self.events.push_back(PhysicsEvent::ValveTurned { vehicle: turn.by_vehicle, valve: k, angle_deg: turn.to_deg });
        }
    }

    /// The paper's model: energy per metre moved, by mode (flying, carrying,
    /// driving); a copter resting on a deck rides for free, a carried UGV too.
    fn account_energy(&mut self, i: usize, before: Vector3<f64>) {
        let hover = self.options.hover_energy_per_s;
        let v = &mut self.vehicles[i];
        let now = position(&v.body);
        let (moved_m, per_m, airborne) = match &v.body {
            Body::Copter(c) => {
                let carrying = matches!(v.gripper.holding(), Some(GripTarget::Ugv(_)));
                let per_m = if carrying { v.spec.energy_per_m_carrying } else { v.spec.energy_per_m };
                let own = if c.in_contact { 0.0 } else { (now - before).norm() };
                (own, per_m, !c.in_contact)
            }
            Body::Ugv(_) => {
                let d = if v.carried_by.is_some() { 0.0 } else { (now - before).xy().norm() };
                (d, v.spec.energy_per_m, false)
            }
        };
        v.distance_m += moved_m;
        v.energy += moved_m * per_m;
        if airborne {
            v.energy += hover * STEP_S;
        }
    }

    /// A vehicle crashes when its body touches an obstacle: the planners' robot
    /// bodies at [`body_centre`] (a copter's ball; a UGV's column; a copter with
    /// the UGV it carries as one body, and both crash). It stops and never
    /// crashes twice.
    fn check_collisions(&mut self) {
        for i in 0..self.vehicles.len() {
            let v = &self.vehicles[i];
            if v.crashed.is_some() || v.carried_by.is_some() {
                continue;
            }
            let carried = v.carried_ugv();
            let kind = match (&v.body, carried) {
                (Body::Copter(_), None) => RobotKind::Uav,
                (Body::Copter(_), Some(_)) => RobotKind::UavCarryingUgv,
                (Body::Ugv(_), _) => RobotKind::Ugv,
            };
            let reference = match &v.body {
                Body::Ugv(u) => u.pos_m,
                Body::Copter(_) => body_centre(v),
            };
            let Ok(robot) = self.bodies.robot(kind) else { continue };
            let Some(name) = self.bodies.collision_at(robot, reference, 0.0).map(str::to_owned) else { continue };
            for j in std::iter::once(i).chain(carried) {
                self.crash(j, &name);
            }
        }
    }

    /// Vehicle `k` hit `what`: it stops (a UGV where it is) and never crashes twice.
    fn crash(&mut self, k: usize, what: &str) {
        if self.vehicles[k].crashed.is_some() {
            return;
        }
        self.collisions += 1;
        self.vehicles[k].crashed = Some(what.to_owned());
        if let Body::Ugv(u) = &mut self.vehicles[k].body {
            let p = u.pos_m;
            u.carried_to(p, Vector3::zeros());
        }
        self.events.push_back(PhysicsEvent::Crashed { vehicle: k, obstacle: what.to_owned() });
    }

    /// Vehicles whose bodies touch crash, both of them (with what either carries
    /// or is carried by: they are one body). Each names the other as what it hit.
    fn check_vehicle_contacts(&mut self) {
        for (i, j) in contact::touching_pairs(&self.vehicles) {
            for (hit, by) in [(i, j), (j, i)] {
                let name = self.vehicles[by].spec.name.clone();
                let v = &self.vehicles[hit];
                let body: Vec<usize> = std::iter::once(hit).chain(v.carried_ugv()).chain(v.carried_by).collect();
                for k in body {
                    self.crash(k, &name);
                }
            }
        }
    }

    /// DO_GRIPPER grab: perch on the deck the UAV rests on, or grip the valve
    /// whose grip point it hovers at (the nearest, if several are in reach).
    /// Idempotent when already holding.
    pub fn grab(&mut self, i: usize) -> Result<GripTarget, CouplingError> {
        let now = self.now_us;
        let v = self.vehicles.get(i).ok_or(CouplingError::NoGripper)?;
        let Body::Copter(c) = &v.body else { return Err(CouplingError::NoGripper) };
        if v.crashed.is_some() {
            return Err(CouplingError::Crashed);
        }
        match v.gripper {
            Gripper::Holding(t) => return Ok(t),
            Gripper::Closing { target, .. } => return Ok(target),
            Gripper::Opening { .. } => return Err(CouplingError::Busy),
            Gripper::Open => {}
        }
        let m = v.spec.manipulation;
        let (target, duration_s) = match v.on_deck {
            Some(d) if c.in_contact => (GripTarget::Ugv(d.ugv), m.perch_duration_s),
            _ if !c.in_contact => match self.valve_in_reach(body_centre(v)) {
                Some(k) => (GripTarget::Valve(k), m.grip_duration_s),
                None => return Err(CouplingError::NothingToGrip(VALVE_GRIP_RADIUS_M)),
            },
            _ => return Err(CouplingError::NothingToGrip(VALVE_GRIP_RADIUS_M)),
        };
        self.vehicles[i].gripper = Gripper::Closing { target, done_us: now + secs_to_us(duration_s) };
        if let GripTarget::Valve(k) = target {
            self.vehicles[i].last_valve = Some(k);
        }
        Ok(target)
    }

    /// The valve whose grip point is nearest `centre` and within [`VALVE_GRIP_RADIUS_M`].
    pub fn valve_in_reach(&self, centre: Vector3<f64>) -> Option<usize> {
        self.scenario
            .valves
            .iter()
            .enumerate()
            .map(|(k, v)| (k, (centre - v.grip_point).norm()))
            .filter(|&(_, d)| d <= VALVE_GRIP_RADIUS_M)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| k)
    }

    /// The valve a copter reports (`valve_deg`): the one it grips or last
    /// gripped, else the scenario's first.
    pub fn valve_of(&self, i: usize) -> Option<(usize, &ValveState)> {
        let k = self.vehicles.get(i).and_then(|v| v.last_valve).unwrap_or(0);
        self.valves.get(k).map(|v| (k, v))
    }

    /// DO_GRIPPER release: let go of the UGV (only with its wheels on the
    /// ground) or the valve. Idempotent when open.
    pub fn release(&mut self, i: usize) -> Result<Option<GripTarget>, CouplingError> {
        let now = self.now_us;
        let v = self.vehicles.get(i).ok_or(CouplingError::NoGripper)?;
        let Body::Copter(c) = &v.body else { return Err(CouplingError::NoGripper) };
        let target = match v.gripper {
            Gripper::Open => return Ok(None),
            Gripper::Closing { .. } => {
                self.vehicles[i].gripper = Gripper::Open;
                return Ok(None);
            }
            Gripper::Opening { target, .. } => return Ok(Some(target)),
            Gripper::Holding(t) => t,
        };
        let duration_s = match target {
            GripTarget::Ugv(u) => {
                let ugv_z = position(&self.vehicles[u].body).z;
                if !(c.in_contact && ugv_z <= 1e-3) {
                    return Err(CouplingError::UgvNotOnGround);
                }
                v.spec.manipulation.release_duration_s
            }
            GripTarget::Valve(_) => 0.0,
        };
        self.vehicles[i].gripper = Gripper::Opening { target, done_us: now + secs_to_us(duration_s) };
        Ok(Some(target))
    }

    /// MAV_CMD_USER_1: turn the gripped valve by `deg` over `duration_s`
    /// (0 = the scenario's turn_duration). Returns the valve's index.
    pub fn turn_valve(&mut self, i: usize, deg: f64, duration_s: f64) -> Result<usize, CouplingError> {
        let v = self.vehicles.get(i).ok_or(CouplingError::NoGripper)?;
        let Gripper::Holding(GripTarget::Valve(k)) = v.gripper else { return Err(CouplingError::ValveNotGripped) };
        let duration_s = if duration_s > 0.0 && duration_s.is_finite() { duration_s } else { v.spec.manipulation.turn_duration_s };
        let (now, end_us) = (self.now_us, self.now_us + secs_to_us(duration_s));
        let valve = self.valves.get_mut(k).ok_or(CouplingError::ValveNotGripped)?;
        if valve.turn.is_some() {
            return Err(CouplingError::ValveTurning);
        }
        let from = valve.angle_deg;
        valve.turn = Some(Turn { by_vehicle: i, from_deg: from, to_deg: from + deg, start_us: now, end_us });
        Ok(k)
    }

    pub fn kinematics(&self, i: usize) -> Kinematics {
        match &self.vehicles[i].body {
            Body::Copter(c) => {
                let (roll, pitch, yaw) = c.attitude.euler_angles();
                let weight = c.params.mass_kg * GRAVITY_M_S2 * c.params.thrust_to_weight;
                Kinematics {
                    pos_m: c.pos_m,
                    vel_m_s: c.vel_m_s,
                    roll_rad: roll,
                    pitch_rad: pitch,
                    yaw_rad: yaw,
                    body_rate_rad_s: c.rate_rad_s,
                    in_contact: c.in_contact,
                    throttle_pct: (100.0 * c.thrust_n / weight).clamp(0.0, 100.0),
                }
            }
            Body::Ugv(u) => Kinematics {
                pos_m: u.pos_m,
                vel_m_s: u.vel_m_s,
                roll_rad: 0.0,
                pitch_rad: 0.0,
                yaw_rad: u.yaw_rad,
                body_rate_rad_s: Vector3::new(0.0, 0.0, u.yaw_rate_rad_s),
                in_contact: self.vehicles[i].carried_by.is_none() || u.pos_m.z <= 1e-3,
                throttle_pct: (100.0 * u.vel_m_s.norm() / self.vehicles[i].spec.max_speed_m_s).clamp(0.0, 100.0),
            },
        }
    }

    /// The attitude of vehicle `i` as a quaternion (for tools that want one).
    pub fn attitude(&self, i: usize) -> UnitQuaternion<f64> {
        match &self.vehicles[i].body {
            Body::Copter(c) => c.attitude,
            Body::Ugv(u) => UnitQuaternion::from_euler_angles(0.0, 0.0, u.yaw_rad),
        }
    }
}

/// The centre of a vehicle's body. A position is the point a vehicle stands on
/// (as an autopilot reports it: 0 m up on the ground), so a copter's ball of
/// its radius is centred one radius above it, and a UGV's half a deck height.
pub fn body_centre(v: &VehicleSim) -> Vector3<f64> {
    match &v.body {
        Body::Copter(c) => c.pos_m + Vector3::z() * v.spec.radius,
        Body::Ugv(u) => u.pos_m + Vector3::z() * (v.spec.deck_height_m * 0.5),
    }
}

fn position(body: &Body) -> Vector3<f64> {
    match body {
        Body::Copter(c) => c.pos_m,
        Body::Ugv(u) => u.pos_m,
    }
}

pub fn secs_to_us(s: f64) -> u64 {
    (s.max(0.0) * 1e6).round() as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fleet_world() -> World {
        let s = Scenario::parse(world::scenario::FLEET_YARD_TOML, "fleet_yard.toml").unwrap();
        World::new(s, PhysicsOptions::default())
    }

    #[test]
    fn every_valve_has_its_state_and_the_nearest_in_reach_is_gripped() {
        let w = fleet_world();
        assert_eq!(w.valves.len(), 3);
        assert!(w.valves.iter().all(|v| *v == ValveState::default()));
        for (k, v) in w.scenario.valves.iter().enumerate() {
            assert_eq!(w.valve_in_reach(v.grip_point), Some(k), "{}", v.name);
            assert_eq!(w.valve_in_reach(v.grip_point + Vector3::new(0.0, 0.0, 0.25)), Some(k));
            assert_eq!(w.valve_in_reach(v.grip_point + Vector3::new(0.0, 0.0, 0.5)), None);
        }
        // Before any grip a copter reports the first valve.
        assert_eq!(w.valve_of(0).map(|(k, _)| k), Some(0));
    }

    fn place(w: &mut World, i: usize, p: Vector3<f64>) {
        match &mut w.vehicles[i].body {
            Body::Copter(c) => c.pos_m = p,
            Body::Ugv(u) => u.pos_m = p,
        }
    }

    fn crashes(w: &mut World) -> Vec<(usize, String)> {
        std::iter::from_fn(|| w.poll_event())
            .filter_map(|e| match e {
                PhysicsEvent::Crashed { vehicle, obstacle } => Some((vehicle, obstacle)),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn vehicles_that_touch_both_crash_and_name_each_other() {
        let mut w = fleet_world();
        let index = |w: &World, name: &str| w.scenario.vehicle_index(name).unwrap();
        let (uav1, uav2, ugv1, ugv2) = (index(&w, "uav1"), index(&w, "uav2"), index(&w, "ugv1"), index(&w, "ugv2"));
        // Two UAVs hovering 0.6 m apart, centre to centre (their radii are 0.5 m).
        place(&mut w, uav1, Vector3::new(10.0, 20.0, 3.0));
        place(&mut w, uav2, Vector3::new(10.6, 20.0, 3.0));
        w.step();
        let mut got = crashes(&mut w);
        got.sort();
        let mut want = vec![(uav1, "uav2".to_string()), (uav2, "uav1".to_string())];
        want.sort();
        assert_eq!(got, want);
        assert_eq!(w.collisions, 2);
        // They never crash twice, and the two UGVs, apart, do not crash.
        w.step();
        assert!(crashes(&mut w).is_empty());
        // Two UGVs side by side crash.
        place(&mut w, ugv1, Vector3::new(24.0, 20.0, 0.0));
        place(&mut w, ugv2, Vector3::new(24.5, 20.0, 0.0));
        w.step();
        assert_eq!(crashes(&mut w).len(), 2);
        assert_eq!(w.collisions, 4);
    }

    #[test]
    fn a_uav_on_a_deck_or_above_it_is_no_contact_and_beside_it_low_is() {
        let mut w = fleet_world();
        let index = |w: &World, name: &str| w.scenario.vehicle_index(name).unwrap();
        let (uav1, ugv1) = (index(&w, "uav1"), index(&w, "ugv1"));
        let deck = w.vehicles[ugv1].spec.deck_height_m;
        let at = Vector3::new(40.0, 40.0, 0.0);
        place(&mut w, ugv1, at);
        // Standing on the deck, for a second of steps.
        place(&mut w, uav1, at + Vector3::z() * deck);
        for _ in 0..400 {
            w.step();
        }
        assert!(w.vehicles[uav1].on_deck.is_some());
        assert!(crashes(&mut w).is_empty(), "{:?}", w.vehicles[uav1].crashed);
        // Hovering just over it.
        place(&mut w, uav1, at + Vector3::z() * (deck + 0.3));
        w.step();
        assert!(crashes(&mut w).is_empty());
        // Low beside it, the propellers in the UGV's side.
        place(&mut w, uav1, at + Vector3::new(0.6, 0.0, 0.0));
        w.step();
        assert_eq!(crashes(&mut w).len(), 2);
    }

    #[test]
    fn a_turn_needs_the_valve_gripped_and_turns_only_that_valve() {
        let mut w = fleet_world();
        assert_eq!(w.turn_valve(0, 90.0, 1.0), Err(CouplingError::ValveNotGripped));
        w.vehicles[0].gripper = Gripper::Holding(GripTarget::Valve(2));
        w.vehicles[0].last_valve = Some(2);
        assert_eq!(w.turn_valve(0, 90.0, 1.0), Ok(2));
        assert_eq!(w.turn_valve(0, 90.0, 1.0), Err(CouplingError::ValveTurning));
        assert!(w.valves[2].turn.is_some() && w.valves[0].turn.is_none());
        assert_eq!(w.valve_of(0).map(|(k, _)| k), Some(2));
    }
}
