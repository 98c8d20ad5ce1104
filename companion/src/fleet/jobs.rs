//! The jobs of a fleet plan. A job reaches one valve, grips it and turns it, in
//! one of the paper's three ways: a UAV flies there alone, rides a UGV, or rides
//! one and lifts it over an obstacle. Its vehicles start wherever their last job
//! left them, and it is costed by the same behaviours as the paper's two-vehicle
//! mission (`mission::behaviour`), so the energies are the ones the vehicles'
//! agents would give.
//!
//! Where the vehicles transfer is chosen, not fixed: a ride meets where the UGV
//! stands (the paper's way), under the UAV, or on the UGV's way to the valve;
//! a lift takes the cheapest of the transfer candidates (`mission::transfer`).
//! A job's candidates differ only in those points, so the cheapest one is the
//! job's cost whatever comes before or after it.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use nalgebra::Vector3;
use world::collision::RobotKind;
use world::lift::carry_point_over;
use world::{PlanOptions, Scenario, Valve, Vehicle, VehicleKind, World};

use crate::mission::behaviour::{Behaviour, Coster, DriveLeg, UgvAt};
use crate::mission::geometry::{EXECUTION_CLEARANCE_M, HopCache, Lift, MissionGeometry};
use crate::mission::transfer::{self, Transfer};

/// Two meeting points closer than this are the same.
const SAME_M: f64 = 0.01;
/// Where along the UGV's way to the valve a ride may also meet (fractions of its length).
const MEETING_FRACTIONS: [f64; 3] = [0.25, 0.5, 0.75];

/// How a job reaches its valve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum WayKind {
    Alone,
    Ride,
    Lift,
}

impl WayKind {
    pub fn name(self) -> &'static str {
        match self {
            WayKind::Alone => "alone",
            WayKind::Ride => "ride",
            WayKind::Lift => "lift",
        }
    }
}

/// A way and its vehicles (indices into the scenario's vehicles).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Way {
    pub kind: WayKind,
    pub uav: usize,
    pub ugv: Option<usize>,
}

impl Way {
    /// Its vehicles: the UAV, then the UGV if it has one.
    pub fn vehicles(self) -> impl Iterator<Item = usize> {
        std::iter::once(self.uav).chain(self.ugv)
    }
}

/// Where a vehicle is between jobs: where it started, or at a valve its last job
/// reached (a UAV at the grip point, a UGV at the valve's `ugv_goal`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Place {
    Start,
    Valve(usize),
}

/// What a step contributes to its job's timing (see [`Timing`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// The vehicle's own way to where the job's vehicles meet, from when it is free.
    Approach,
    /// Both vehicles are needed (from the moment both have arrived).
    Together,
    /// The UAV alone at the valve, after the UGV is free again.
    AtValve,
}

/// One method of a job.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The method's label in the paper's mission (`companion/missions/valve.toml`).
    pub step: &'static str,
    /// Index of the vehicle that does it.
    pub vehicle: usize,
    pub behaviour: Behaviour,
    pub phase: Phase,
    pub energy: f64,
    pub duration_s: f64,
    /// The motion's waypoints (planning reference points), if it moves.
    pub waypoints: Vec<Vector3<f64>>,
}

/// One valve reached, gripped and turned, by given vehicles from given places.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    pub valve: usize,
    pub way: Way,
    /// Where the UAV and (in a ride or lift) the UGV start it.
    pub from: (Place, Option<Place>),
    /// The points the job's behaviours run on.
    pub geometry: MissionGeometry,
    pub steps: Vec<Step>,
    /// Hard relationships between steps (indices into `steps`): the first enables the second.
    pub enables: Vec<(usize, usize)>,
    pub energy: f64,
    /// A ride that meets under the UAV: the UGV drives there once the UAV is up.
    pub ugv_after_uav: bool,
}

/// When a job's vehicles are done with it, given when each is free to start it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Done {
    pub uav_s: f64,
    pub ugv_s: Option<f64>,
}

impl Job {
    fn phase_s(&self, phase: Phase, vehicle: Option<usize>) -> f64 {
        self.steps.iter().filter(|s| s.phase == phase && vehicle.is_none_or(|v| s.vehicle == v)).map(|s| s.duration_s).sum()
    }

    /// Each vehicle approaches from when it is free; the shared part starts when both
    /// have arrived; the UGV is free when the UAV has taken off its deck at the valve.
    pub fn done(&self, uav_free_s: f64, ugv_free_s: Option<f64>) -> Done {
        let uav_there = uav_free_s + self.phase_s(Phase::Approach, Some(self.way.uav));
        let meet = match (self.way.ugv, ugv_free_s) {
            (Some(g), Some(free)) if self.ugv_after_uav => uav_there.max(free) + self.phase_s(Phase::Approach, Some(g)),
            (Some(g), Some(free)) => uav_there.max(free + self.phase_s(Phase::Approach, Some(g))),
            _ => uav_there,
        };
        let parted = meet + self.phase_s(Phase::Together, None);
        Done { uav_s: parted + self.phase_s(Phase::AtValve, None), ugv_s: self.way.ugv.map(|_| parted) }
    }

    /// The planning reference point where the job leaves `vehicle`, if it moves it.
    pub fn end_point(&self, vehicle: usize) -> Option<Vector3<f64>> {
        self.steps.iter().rev().filter(|s| s.vehicle == vehicle).find_map(|s| s.waypoints.last().copied())
    }
}

/// Which of a way's transfer candidates to cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pick {
    /// The cheapest (rated in the order of their bounds, the rest pruned).
    Cheapest,
    /// The first that can be done: a real cost, not the least (for alternatives
    /// that a proven plan already beats).
    AnyFeasible,
    /// Every one.
    Every,
}

/// Why a fleet cannot be planned.
#[derive(Debug, thiserror::Error)]
pub enum FleetError {
    #[error("the scenario has no multicopter: nobody can grip a valve")]
    NoUav,
    #[error("the scenario has {0} valves; a fleet plan handles at most 64")]
    TooManyValves(usize),
    #[error("no plan turns every valve: {0}")]
    Unreachable(String),
    /// The planners model every vehicle of a kind with one body (the first one's).
    #[error("{vehicle}'s {what} ({theirs} m) differs from {first}'s ({ours} m): a fleet's vehicles of one kind must share their size, as the planners give them one body")]
    MixedBodies { vehicle: String, first: String, what: &'static str, theirs: f64, ours: f64 },
}

/// A fleet on a scenario: its vehicles, its valves, and every job costed so far.
pub struct Fleet {
    pub scenario: Scenario,
    pub world: World,
    pub options: PlanOptions,
    /// Indices of the multicopters and of the UGVs in the scenario's vehicles.
    pub uavs: Vec<usize>,
    pub ugvs: Vec<usize>,
    /// The cheapest job for each valve, way and starting places (none: it cannot be done).
    cheapest: Mutex<HashMap<JobKey, Option<Arc<Job>>>>,
    /// A job that can be done, for the keys where the cheapest was not needed.
    feasible: Mutex<HashMap<JobKey, Option<Arc<Job>>>>,
    /// The least a transfer could cost, per UGV, its place and valve (infinite: no lift).
    least_transfer: Mutex<HashMap<(usize, Place, usize), f64>>,
}

/// A job's valve, way and where its UAV and UGV start it.
pub type JobKey = (usize, Way, Place, Option<Place>);

impl Fleet {
    /// The fleet of `scenario`, planned on the map the vehicles start with.
    pub fn new(scenario: &Scenario, options: &PlanOptions) -> Result<Fleet, FleetError> {
        let scenario = scenario.known_map();
        let of = |kind: VehicleKind| scenario.vehicles.iter().enumerate().filter(|(_, v)| v.kind == kind).map(|(i, _)| i).collect::<Vec<_>>();
        let (uavs, ugvs) = (of(VehicleKind::Multicopter), of(VehicleKind::Ugv));
        if uavs.is_empty() {
            return Err(FleetError::NoUav);
        }
        if scenario.valves.len() > 64 {
            return Err(FleetError::TooManyValves(scenario.valves.len()));
        }
        same_bodies(&scenario)?;
        let world = World::new(&scenario);
        let (cheapest, least_transfer) = (Mutex::new(HashMap::new()), Mutex::new(HashMap::new()));
        let feasible = Mutex::new(HashMap::new());
        Ok(Fleet { scenario, world, options: options.clone(), uavs, ugvs, cheapest, feasible, least_transfer })
    }

    pub fn valves(&self) -> &[Valve] {
        &self.scenario.valves
    }

    pub fn vehicle(&self, i: usize) -> &Vehicle {
        &self.scenario.vehicles[i]
    }

    /// Every way any valve could be reached: each UAV alone, each UAV with each UGV.
    pub fn ways(&self) -> Vec<Way> {
        let mut out: Vec<Way> = self.uavs.iter().map(|&uav| Way { kind: WayKind::Alone, uav, ugv: None }).collect();
        for kind in [WayKind::Ride, WayKind::Lift] {
            for &uav in &self.uavs {
                out.extend(self.ugvs.iter().map(|&g| Way { kind, uav, ugv: Some(g) }));
            }
        }
        out
    }

    /// Where `vehicle` is at `place` (its planning reference point).
    pub fn point(&self, vehicle: usize, place: Place) -> Vector3<f64> {
        let v = self.vehicle(vehicle);
        match place {
            Place::Start => v.start,
            Place::Valve(k) if v.kind == VehicleKind::Ugv => self.valves()[k].ugv_goal,
            Place::Valve(k) => self.valves()[k].grip_point,
        }
    }

    /// The cheapest job of `way` at `valve` from the given places (costed once).
    pub fn cheapest(&self, valve: usize, way: Way, uav_at: Place, ugv_at: Option<Place>) -> Option<Arc<Job>> {
        let key = (valve, way, uav_at, ugv_at);
        if let Some(hit) = self.cheapest.lock().ok().and_then(|c| c.get(&key).cloned()) {
            return hit;
        }
        let best = self.candidates(valve, way, uav_at, ugv_at, Pick::Cheapest).into_iter().next().map(Arc::new);
        if let Ok(mut c) = self.cheapest.lock() {
            c.insert(key, best.clone());
        }
        best
    }

    /// A lower bound of any job of `way` at `valve` from the given places, from
    /// straight lines alone (no planning): the UAV's way to the grip point, or to
    /// the deck it lands on and from the deck at the valve; the UGV's way to the
    /// valve, driven or carried; the fixed costs.
    pub fn lower_bound(&self, valve: usize, way: Way, uav_at: Place, ugv_at: Option<Place>) -> f64 {
        let v = &self.valves()[valve];
        let uav = self.vehicle(way.uav);
        let pu = self.point(way.uav, uav_at);
        let m = &uav.manipulation;
        let at_valve = m.grip_cost + m.turn_cost;
        let Some(g) = way.ugv else { return at_valve + (pu - v.grip_point).norm() * uav.energy_per_m };
        let ugv = self.vehicle(g);
        let pg = self.point(g, ugv_at.unwrap_or(Place::Start));
        let deck = Vector3::new(0.0, 0.0, ugv.deck_height_m + uav.radius);
        let take_off = (v.ugv_goal + deck - v.grip_point).norm() * uav.energy_per_m;
        match way.kind {
            WayKind::Lift => {
                let approach = (pu - (pg + deck)).norm() * uav.energy_per_m;
                at_valve + take_off + approach + self.least_transfer(valve, way, ugv_at.unwrap_or(Place::Start))
            }
            _ => at_valve + take_off + (pg - v.ugv_goal).norm() * ugv.energy_per_m,
        }
    }

    /// The least any transfer of the UGV of `way` from `ugv_at` to `valve` could cost
    /// (straight lines through each candidate; infinite when there is none).
    fn least_transfer(&self, valve: usize, way: Way, ugv_at: Place) -> f64 {
        let Some(g) = way.ugv else { return f64::INFINITY };
        let key = (g, ugv_at, valve);
        if let Some(&hit) = self.least_transfer.lock().ok().and_then(|c| c.get(&key).copied()).as_ref() {
            return hit;
        }
        let mut ugv = self.vehicle(g).clone();
        ugv.start = self.point(g, ugv_at);
        let owned = self.transfer_problem(self.vehicle(way.uav), &ugv, &self.valves()[valve]);
        let least = match transfer::least_possible_cost(&owned.problem()) {
            Ok(Some(c)) => c,
            _ => f64::INFINITY,
        };
        if let Ok(mut c) = self.least_transfer.lock() {
            c.insert(key, least);
        }
        least
    }

    /// What a transfer is chosen for. It depends on the vehicles' figures and the
    /// UGV's place, not on their names or where the UAV comes from, so vehicles
    /// alike share one choice per UGV place and valve.
    fn transfer_problem<'a>(&'a self, uav: &Vehicle, ugv: &Vehicle, valve: &Valve) -> TransferFor<'a> {
        let anonymous = |v: &Vehicle, start: Vector3<f64>| Vehicle { name: String::new(), start, ..v.clone() };
        TransferFor { fleet: self, uav: anonymous(uav, Vector3::zeros()), ugv: anonymous(ugv, ugv.start), goal: valve.ugv_goal }
    }

    /// A job of `way` at `valve` from the given places that can be done: the
    /// cheapest if it is known or cheap to find (rides, flights), else a lift over
    /// the first feasible transfer; none if the way cannot be done.
    pub fn feasible(&self, valve: usize, way: Way, uav_at: Place, ugv_at: Option<Place>) -> Option<Arc<Job>> {
        let key = (valve, way, uav_at, ugv_at);
        if way.kind != WayKind::Lift {
            return self.cheapest(valve, way, uav_at, ugv_at);
        }
        for cache in [&self.cheapest, &self.feasible] {
            if let Some(hit) = cache.lock().ok().and_then(|c| c.get(&key).cloned()) {
                return hit;
            }
        }
        let job = self.candidates(valve, way, uav_at, ugv_at, Pick::AnyFeasible).into_iter().next().map(Arc::new);
        if let Ok(mut c) = self.feasible.lock() {
            c.insert(key, job.clone());
        }
        job
    }

    /// Costs a job of every key (the cheapest, or with `Pick::AnyFeasible` one that
    /// can be done), on as many threads as the machine has cores (each job plans its
    /// own paths; the caches are shared).
    pub fn cost_all(&self, keys: &[JobKey], pick: Pick) {
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(keys.len()).max(1);
        let next = std::sync::atomic::AtomicUsize::new(0);
        std::thread::scope(|scope| {
            for _ in 0..threads {
                scope.spawn(|| {
                    while let Some(&(valve, way, uav_at, ugv_at)) = keys.get(next.fetch_add(1, std::sync::atomic::Ordering::Relaxed)) {
                        if pick == Pick::AnyFeasible {
                            self.feasible(valve, way, uav_at, ugv_at);
                        } else {
                            self.cheapest(valve, way, uav_at, ugv_at);
                        }
                    }
                });
            }
        });
    }

    /// Feasible jobs of `way` at `valve` from the given places, one per transfer
    /// candidate `pick` asks for, cheapest first (ties: the paper's point first).
    pub fn candidates(&self, valve: usize, way: Way, uav_at: Place, ugv_at: Option<Place>, pick: Pick) -> Vec<Job> {
        let only_best = pick != Pick::Every;
        let valve_ref = &self.valves()[valve];
        let mut uav = self.vehicle(way.uav).clone();
        uav.start = self.point(way.uav, uav_at);
        let ugv = way.ugv.map(|g| {
            let mut v = self.vehicle(g).clone();
            v.start = self.point(g, ugv_at.unwrap_or(Place::Start));
            v
        });
        let from = (uav_at, ugv_at);
        let mut jobs: Vec<Job> = match (way.kind, ugv) {
            (WayKind::Alone, _) => self.alone(valve, way, from, uav, valve_ref).into_iter().collect(),
            (WayKind::Ride, Some(ugv)) => self.rides(valve, way, from, uav, ugv, valve_ref, only_best),
            (WayKind::Lift, Some(ugv)) => self.lifts(valve, way, from, uav, ugv, valve_ref, pick),
            _ => Vec::new(),
        };
        // Stable: equal energies keep the order found, the paper's point first.
        jobs.sort_by(|a, b| a.energy.total_cmp(&b.energy));
        if only_best {
            jobs.truncate(1);
        }
        jobs
    }

    /// The points of a job of `uav` (with `ugv`: the UAV itself when none takes part) at `valve`.
    pub fn geometry(&self, uav: Vehicle, ugv: Vehicle, valve: &Valve, lift: Option<Lift>) -> MissionGeometry {
        let deck_offset = Vector3::new(0.0, 0.0, ugv.deck_height_m + uav.radius);
        MissionGeometry { uav, ugv, deck_offset, grip_point: valve.grip_point, ugv_goal: valve.ugv_goal, lift }
    }

    fn alone(&self, valve: usize, way: Way, from: (Place, Option<Place>), uav: Vehicle, v: &Valve) -> Option<Job> {
        let start = uav.start;
        // No UGV takes part; the geometry's UGV is never used.
        let g = self.geometry(uav.clone(), uav, v, None);
        let plan = [("uav_fly_to_valve", way.uav, Behaviour::FlyToValve, Phase::Approach, start)];
        self.job(valve, way, from, g, &plan, &[])
    }

    #[allow(clippy::too_many_arguments)]
    fn rides(&self, valve: usize, way: Way, from: (Place, Option<Place>), uav: Vehicle, ugv: Vehicle, v: &Valve, only_best: bool) -> Vec<Job> {
        let Some(g_index) = way.ugv else { return Vec::new() };
        let (a, b) = (uav.start, ugv.start);
        let mut meetings = vec![b, Vector3::new(a.x, a.y, 0.0)];
        let coster = Coster { world: &self.world, geometry: &self.geometry(uav.clone(), ugv.clone(), v, None), options: self.options.clone() };
        if let Ok(way_there) = coster.plan(RobotKind::UgvWithRider, b, v.ugv_goal) {
            meetings.extend(MEETING_FRACTIONS.iter().filter_map(|&f| point_along(&way_there.waypoints, f)));
        }
        // Straight lines bound each meeting's cost; in that order (the paper's point
        // first at ties), a meeting that cannot beat the cheapest so far is not planned.
        let deck = Vector3::new(0.0, 0.0, ugv.deck_height_m + uav.radius);
        let at_valve = uav.manipulation.grip_cost + uav.manipulation.turn_cost + (v.ugv_goal + deck - v.grip_point).norm() * uav.energy_per_m;
        let bound = |m: &Vector3<f64>| at_valve + ((b - m).norm() + (m - v.ugv_goal).norm()) * ugv.energy_per_m + (a - (m + deck)).norm() * uav.energy_per_m;
        let mut seen: Vec<Vector3<f64>> = Vec::new();
        meetings.retain(|m| {
            let new = !seen.iter().any(|s| (s - m).norm() < SAME_M);
            seen.push(*m);
            new
        });
        meetings.sort_by(|p, q| bound(p).total_cmp(&bound(q)));
        let mut out: Vec<Job> = Vec::new();
        for m in meetings {
            if only_best && out.iter().any(|j| j.energy <= bound(&m)) {
                break;
            }
            let mut ugv_here = ugv.clone();
            ugv_here.start = m;
            let g = self.geometry(uav.clone(), ugv_here, v, None);
            let mut plan = Vec::new();
            if (m - b).norm() >= SAME_M {
                plan.push(("ride_ugv_drive_to_meeting", g_index, Behaviour::Drive(DriveLeg::ToMeeting), Phase::Approach, b));
            }
            plan.extend([
                ("ride_uav_position_above_ugv", way.uav, Behaviour::PositionAboveUgv(UgvAt::Start), Phase::Approach, a),
                ("ride_uav_land_on_ugv", way.uav, Behaviour::LandOnUgv(UgvAt::Start), Phase::Together, a),
                ("ride_ugv_drive_to_location", g_index, Behaviour::Drive(DriveLeg::ToGoal), Phase::Together, m),
                ("ride_uav_position_at_valve", way.uav, Behaviour::PositionAtValve, Phase::Together, a),
            ]);
            let n = plan.len();
            let mut enables = vec![(n - 3, n - 2), (n - 2, n - 1)];
            // Where the UAV stands on the floor, the UGV can only come once it is up.
            let under_uav = n == 5 && (Vector3::new(a.x, a.y, 0.0) - m).norm() < uav.radius + ugv.radius + EXECUTION_CLEARANCE_M;
            if n == 5 {
                enables.push((0, 2));
                if under_uav {
                    enables.push((1, 0));
                }
            }
            out.extend(self.job(valve, way, from, g, &plan, &enables).map(|j| Job { ugv_after_uav: under_uav, ..j }));
        }
        out
    }

    #[allow(clippy::too_many_arguments)]
    fn lifts(&self, valve: usize, way: Way, from: (Place, Option<Place>), uav: Vehicle, ugv: Vehicle, v: &Valve, pick: Pick) -> Vec<Job> {
        let Some(g_index) = way.ugv else { return Vec::new() };
        let owned = self.transfer_problem(&uav, &ugv, v);
        let problem = owned.problem();
        let rated: Vec<transfer::Rated> = match pick {
            Pick::Cheapest => transfer::choose_cached(&problem).ok().flatten().into_iter().collect(),
            Pick::AnyFeasible => transfer::first_feasible(&problem).ok().flatten().into_iter().collect(),
            Pick::Every => transfer::candidates(&problem).unwrap_or_default().iter().filter_map(|t| transfer::rate(&problem, t).ok()).collect(),
        };
        let (a, b) = (uav.start, ugv.start);
        let mut out = Vec::new();
        for r in rated {
            let Transfer { obstacle, pick_up, set_down } = r.transfer;
            let (Ok(carry_from), Ok(carry_to)) = (carry_point_over(&self.world, pick_up), carry_point_over(&self.world, set_down)) else { continue };
            let hops = HopCache::default();
            let _ = hops.get_or_plan(&self.options, || Ok::<_, world::PlanError>(r.hop.clone()));
            let lift = Lift { obstacle, pick_up, set_down, carry_from, carry_to, hops };
            let g = self.geometry(uav.clone(), ugv.clone(), v, Some(lift));
            let plan = [
                ("lift_uav_position_above_ugv", way.uav, Behaviour::PositionAboveUgv(UgvAt::Start), Phase::Approach, a),
                ("lift_uav_land_on_ugv", way.uav, Behaviour::LandOnUgv(UgvAt::Start), Phase::Together, a),
                ("lift_ugv_drive_to_position", g_index, Behaviour::Drive(DriveLeg::ToPickUp), Phase::Together, b),
                ("lift_uav_perch", way.uav, Behaviour::Perch, Phase::Together, a),
                ("lift_uav_carry_ugv", way.uav, Behaviour::Carry, Phase::Together, a),
                ("lift_uav_set_down_ugv", way.uav, Behaviour::SetDown, Phase::Together, a),
                ("lift_uav_release", way.uav, Behaviour::Release, Phase::Together, a),
                ("lift_ugv_drive_to_location", g_index, Behaviour::Drive(DriveLeg::FromSetDownToGoal), Phase::Together, b),
                ("lift_uav_position_at_valve", way.uav, Behaviour::PositionAtValve, Phase::Together, a),
            ];
            let enables = [(1, 2), (2, 3), (3, 4), (4, 5), (5, 6), (6, 7), (7, 8)];
            out.extend(self.job(valve, way, from, g, &plan, &enables));
        }
        out
    }

    /// Costs the steps (each `(label, vehicle, behaviour, phase, from)`) and the
    /// grip and turn after them; none if a step cannot be done.
    fn job(
        &self,
        valve: usize,
        way: Way,
        from: (Place, Option<Place>),
        geometry: MissionGeometry,
        plan: &[(&'static str, usize, Behaviour, Phase, Vector3<f64>)],
        enables: &[(usize, usize)],
    ) -> Option<Job> {
        let coster = Coster { world: &self.world, geometry: &geometry, options: self.options.clone() };
        let at_valve = [
            ("uav_grip_valve", way.uav, Behaviour::GripValve, Phase::AtValve, geometry.grip_point),
            ("uav_turn_valve", way.uav, Behaviour::TurnValve, Phase::AtValve, geometry.grip_point),
        ];
        let mut steps = Vec::new();
        for &(step, vehicle, behaviour, phase, at) in plan.iter().chain(at_valve.iter()) {
            let c = coster.cost(behaviour, at).ok()?;
            let waypoints = c.motion.map(|m| m.waypoints).unwrap_or_default();
            steps.push(Step { step, vehicle, behaviour, phase, energy: c.energy, duration_s: c.duration_s, waypoints });
        }
        let n = plan.len();
        let mut enables = enables.to_vec();
        // The UAV grips and turns after its last step of the way.
        if n > 0 {
            enables.extend([(n - 1, n), (n, n + 1)]);
        }
        let energy = steps.iter().map(|s| s.energy).sum();
        Some(Job { valve, way, from, geometry, steps, enables, energy, ugv_after_uav: false })
    }
}

/// Refuses a fleet whose vehicles of one kind differ in size: the world's robots are made
/// from the first of each kind, so another size would be planned with the wrong body.
fn same_bodies(scenario: &Scenario) -> Result<(), FleetError> {
    for kind in [VehicleKind::Multicopter, VehicleKind::Ugv] {
        let mut of_kind = scenario.vehicles.iter().filter(|v| v.kind == kind);
        let Some(first) = of_kind.next() else { continue };
        for v in of_kind {
            let mut sizes = vec![("radius", v.radius, first.radius)];
            if kind == VehicleKind::Ugv {
                sizes.push(("deck height", v.deck_height_m, first.deck_height_m));
            }
            if let Some(&(what, theirs, ours)) = sizes.iter().find(|(_, a, b)| (a - b).abs() > 1e-9) {
                return Err(FleetError::MixedBodies { vehicle: v.name.clone(), first: first.name.clone(), what, theirs, ours });
            }
        }
    }
    Ok(())
}

/// A transfer problem's owned parts (see [`Fleet::transfer_problem`]).
struct TransferFor<'a> {
    fleet: &'a Fleet,
    uav: Vehicle,
    ugv: Vehicle,
    goal: Vector3<f64>,
}

impl TransferFor<'_> {
    fn problem(&self) -> transfer::Problem<'_> {
        transfer::Problem {
            world: &self.fleet.world,
            uav: &self.uav,
            ugv: &self.ugv,
            goal: self.goal,
            clearance_m: EXECUTION_CLEARANCE_M,
            standoff_m: EXECUTION_CLEARANCE_M + 0.1,
            options: &self.fleet.options,
        }
    }
}

/// The point `fraction` of the way along a polyline.
fn point_along(path: &[Vector3<f64>], fraction: f64) -> Option<Vector3<f64>> {
    let total: f64 = path.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let mut left = total * fraction;
    for w in path.windows(2) {
        let len = (w[1] - w[0]).norm();
        if len > 0.0 && left <= len {
            return Some(w[0] + (w[1] - w[0]) * (left / len));
        }
        left -= len;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_along_a_polyline_is_measured_by_length() {
        let path = [Vector3::zeros(), Vector3::new(2.0, 0.0, 0.0), Vector3::new(2.0, 2.0, 0.0)];
        assert!((point_along(&path, 0.5).unwrap() - Vector3::new(2.0, 0.0, 0.0)).norm() < 1e-9);
        assert!((point_along(&path, 0.75).unwrap() - Vector3::new(2.0, 1.0, 0.0)).norm() < 1e-9);
        assert!(point_along(&path[..1], 0.5).is_none());
    }
}
