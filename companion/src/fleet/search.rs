//! The fleet's plan: which way reaches each valve, with which vehicles, in which
//! order. The criteria are the mission's: every valve turned, the least total
//! energy, then the shortest mission (makespan).
//!
//! A plan is a sequence of jobs; each vehicle does its jobs in that order, one at
//! a time, each from where its last one left it. [`solve`] finds the least-energy
//! plan by depth-first branch and bound: a partial plan is bounded below by its
//! energy plus, for each valve still to do, the least any job there could cost
//! from anywhere (straight-line motions at each vehicle's energy per metre, the
//! grip and the turn); partial plans that leave every vehicle in the same places
//! with the same valves done are compared, and the dearer one dropped. It stops
//! at a deadline with the best plan so far, and says whether it is proven.
//! [`exhaustive`] tries every order, way and transfer candidate (for tests on small
//! fleets); [`greedy`] is the baseline: each valve in turn to the nearest UAV,
//! flying alone.

use std::collections::{BinaryHeap, HashMap};
use std::sync::Arc;
use std::time::Instant;

use super::jobs::{Done, Fleet, FleetError, Job, Pick, Place, Way, WayKind};

/// Energies this close are equal (then the makespan decides).
const SAME_ENERGY: f64 = 1e-6;

/// A plan for the whole fleet.
#[derive(Debug, Clone)]
pub struct FleetPlan {
    /// The jobs in the order they are given out.
    pub jobs: Vec<Arc<Job>>,
    pub energy: f64,
    pub makespan_s: f64,
    /// Whether no plan can use less energy (the search ran to the end).
    pub proven: bool,
    /// Partial plans the search looked at.
    pub explored: usize,
}

/// A plan's job as it comes: where every vehicle is before it, which of the plan's
/// jobs left each there (none: its start), and when the job is done.
#[derive(Debug, Clone)]
pub struct JobInPlan {
    pub places: Vec<Place>,
    pub left_by: Vec<Option<usize>>,
    pub done: Done,
}

impl FleetPlan {
    /// The plan's jobs in order, each with the state it starts from.
    pub fn replay(&self, fleet: &Fleet) -> Vec<JobInPlan> {
        let mut state = State::new(fleet);
        let mut left_by = vec![None; state.places.len()];
        let mut out = Vec::with_capacity(self.jobs.len());
        for (k, job) in self.jobs.iter().enumerate() {
            out.push(JobInPlan { places: state.places.clone(), left_by: left_by.clone(), done: state.done_of(job) });
            for x in job.way.vehicles() {
                left_by[x] = Some(k);
            }
            state = state.then(job.clone());
        }
        out
    }
}

/// Where every vehicle is and when it is free, after some jobs.
#[derive(Debug, Clone)]
struct State {
    places: Vec<Place>,
    free_s: Vec<f64>,
    done: u64,
    energy: f64,
    jobs: Vec<Arc<Job>>,
}

impl State {
    fn new(fleet: &Fleet) -> State {
        let n = fleet.scenario.vehicles.len();
        State { places: vec![Place::Start; n], free_s: vec![0.0; n], done: 0, energy: 0.0, jobs: Vec::new() }
    }

    fn makespan_s(&self) -> f64 {
        self.free_s.iter().copied().fold(0.0, f64::max)
    }

    /// The cheapest job of `way` at `valve` from where its vehicles are now.
    fn job(&self, fleet: &Fleet, valve: usize, way: Way) -> Option<Arc<Job>> {
        fleet.cheapest(valve, way, self.places[way.uav], way.ugv.map(|g| self.places[g]))
    }

    /// When `job` would be done, started from here.
    fn done_of(&self, job: &Job) -> Done {
        job.done(self.free_s[job.way.uav], job.way.ugv.map(|g| self.free_s[g]))
    }

    fn then(&self, job: Arc<Job>) -> State {
        let mut next = self.clone();
        let done = self.done_of(&job);
        next.places[job.way.uav] = Place::Valve(job.valve);
        next.free_s[job.way.uav] = done.uav_s;
        if let (Some(g), Some(t)) = (job.way.ugv, done.ugv_s) {
            next.places[g] = Place::Valve(job.valve);
            next.free_s[g] = t;
        }
        next.done |= 1 << job.valve;
        next.energy += job.energy;
        next.jobs.push(job);
        next
    }

    fn into_plan(self, proven: bool, explored: usize) -> FleetPlan {
        let makespan_s = self.makespan_s();
        FleetPlan { jobs: self.jobs, energy: self.energy, makespan_s, proven, explored }
    }
}

/// Whether `(e, t)` is better than `(best_e, best_t)`: less energy, or as much and sooner.
fn better(e: f64, t: f64, best_e: f64, best_t: f64) -> bool {
    e < best_e - SAME_ENERGY || (e <= best_e + SAME_ENERGY && t < best_t - 1e-9)
}

/// The least-energy plan, searched until `deadline` (then the best so far, not proven).
pub fn solve(fleet: &Fleet, deadline: Instant) -> Result<FleetPlan, FleetError> {
    let n = fleet.valves().len();
    let mut search = Search {
        fleet,
        ways: fleet.ways(),
        least: (0..n).map(|v| least_job_energy(fleet, v)).collect(),
        best: greedy(fleet).map(|p| (p.energy, p.makespan_s, p.jobs)),
        seen: HashMap::new(),
        explored: 0,
        deadline,
        timed_out: false,
    };
    search.dive(State::new(fleet), (1u64 << n).wrapping_sub(1));
    let (explored, proven) = (search.explored, !search.timed_out);
    match search.best {
        Some((energy, makespan_s, jobs)) => Ok(FleetPlan { jobs, energy, makespan_s, proven, explored }),
        None => Err(FleetError::Unreachable(why_not(fleet))),
    }
}

struct Search<'a> {
    fleet: &'a Fleet,
    ways: Vec<Way>,
    /// Per valve, the least any job there can cost (see [`least_job_energy`]).
    least: Vec<f64>,
    best: Option<(f64, f64, Vec<Arc<Job>>)>,
    /// The best (energy, free times) seen per valves done and vehicles' places.
    seen: HashMap<(u64, Vec<Place>), (f64, Vec<f64>)>,
    explored: usize,
    deadline: Instant,
    timed_out: bool,
}

impl Search<'_> {
    fn dive(&mut self, state: State, all: u64) {
        self.explored += 1;
        if self.explored % 64 == 1 && Instant::now() >= self.deadline {
            self.timed_out = true;
        }
        if self.timed_out {
            return;
        }
        if state.done == all {
            let t = state.makespan_s();
            if self.best.as_ref().is_none_or(|(e, bt, _)| better(state.energy, t, *e, *bt)) {
                self.best = Some((state.energy, t, state.jobs));
            }
            return;
        }
        let left: f64 = (0..self.least.len()).filter(|v| state.done & (1 << v) == 0).map(|v| self.least[v]).sum();
        if let Some((e, _, _)) = &self.best {
            if state.energy + left > e + SAME_ENERGY {
                return;
            }
        }
        // A partial plan no better than one that left the vehicles alike is dropped.
        let key = (state.done, state.places.clone());
        if let Some((e, free)) = self.seen.get(&key) {
            let no_sooner = state.free_s.iter().zip(free).all(|(a, b)| a >= b);
            if state.energy > e + SAME_ENERGY || (state.energy >= e - SAME_ENERGY && no_sooner) {
                return;
            }
        }
        self.seen.insert(key, (state.energy, state.free_s.clone()));
        // Children in order of their cost over their valve's least, each costed only
        // when its straight-line bound comes first: most are never planned.
        let mut queue: BinaryHeap<Child> = BinaryHeap::new();
        for v in (0..self.least.len()).filter(|v| state.done & (1 << v) == 0) {
            for &way in &self.ways {
                let bound = self.fleet.lower_bound(v, way, state.places[way.uav], way.ugv.map(|g| state.places[g]));
                queue.push(Child { key: bound.max(self.least[v]) - self.least[v], valve: v, way, job: None });
            }
        }
        while let Some(child) = queue.pop() {
            if let Some((e, _, _)) = &self.best {
                if state.energy + left + child.key > e + SAME_ENERGY {
                    break;
                }
            }
            match child.job {
                Some(job) => self.dive(state.then(job), all),
                None => {
                    if let Some(job) = state.job(self.fleet, child.valve, child.way) {
                        let key = (job.energy - self.least[child.valve]).max(child.key);
                        queue.push(Child { key, job: Some(job), ..child });
                    }
                }
            }
            if self.timed_out {
                return;
            }
        }
    }
}

/// A way to go on from a partial plan, keyed by its job's cost (or, until it is
/// costed, its lower bound) over the least of its valve; the least key first.
struct Child {
    key: f64,
    valve: usize,
    way: Way,
    job: Option<Arc<Job>>,
}

impl PartialEq for Child {
    fn eq(&self, other: &Child) -> bool {
        self.cmp(other) == std::cmp::Ordering::Equal
    }
}

impl Eq for Child {}

impl PartialOrd for Child {
    fn partial_cmp(&self, other: &Child) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Child {
    /// Reversed (the heap pops the greatest); at equal keys a costed one first, then
    /// the earlier valve and way, so the search is the same on every run.
    fn cmp(&self, other: &Child) -> std::cmp::Ordering {
        other
            .key
            .total_cmp(&self.key)
            .then_with(|| self.job.is_some().cmp(&other.job.is_some()))
            .then_with(|| other.valve.cmp(&self.valve))
            .then_with(|| other.way.cmp(&self.way))
    }
}

/// A lower bound of any job at `valve`, from anywhere: the least of every way's
/// straight-line bound ([`Fleet::lower_bound`]) over every place its vehicles could
/// start from (their start, or another valve).
fn least_job_energy(fleet: &Fleet, valve: usize) -> f64 {
    let places: Vec<Place> = std::iter::once(Place::Start).chain((0..fleet.valves().len()).filter(|&k| k != valve).map(Place::Valve)).collect();
    let mut least = f64::INFINITY;
    for way in fleet.ways() {
        for &uav_at in &places {
            let ugv_places: Vec<Option<Place>> = if way.ugv.is_some() { places.iter().copied().map(Some).collect() } else { vec![None] };
            for ugv_at in ugv_places {
                least = least.min(fleet.lower_bound(valve, way, uav_at, ugv_at));
            }
        }
    }
    if least.is_finite() { least } else { 0.0 }
}

/// Every order of the valves, every way and every transfer candidate: the least
/// energy (then makespan) plan, or none. Exponential: for small fleets only.
pub fn exhaustive(fleet: &Fleet) -> Option<FleetPlan> {
    type Candidates = HashMap<(usize, Way, Place, Option<Place>), Vec<Arc<Job>>>;
    fn go(fleet: &Fleet, ways: &[Way], state: State, all: u64, best: &mut Option<State>, explored: &mut usize, known: &mut Candidates) {
        *explored += 1;
        if state.done == all {
            if best.as_ref().is_none_or(|b| better(state.energy, state.makespan_s(), b.energy, b.makespan_s())) {
                *best = Some(state);
            }
            return;
        }
        for v in (0..fleet.valves().len()).filter(|v| state.done & (1 << v) == 0) {
            for &way in ways {
                let key = (v, way, state.places[way.uav], way.ugv.map(|g| state.places[g]));
                let jobs = known
                    .entry(key)
                    .or_insert_with(|| fleet.candidates(v, way, key.2, key.3, Pick::Every).into_iter().map(Arc::new).collect())
                    .clone();
                for job in jobs {
                    go(fleet, ways, state.then(job), all, best, explored, known);
                }
            }
        }
    }
    let mut best = None;
    let mut explored = 0;
    let all = (1u64 << fleet.valves().len()).wrapping_sub(1);
    go(fleet, &fleet.ways(), State::new(fleet), all, &mut best, &mut explored, &mut HashMap::new());
    best.map(|s| s.into_plan(true, explored))
}

/// The baseline: the valves in the scenario's order, each to the UAV nearest to
/// it (straight line from where it is) that has no job yet in this round, flying
/// alone; when every UAV has one, a new round begins. None if some valve cannot
/// be reached that way.
pub fn greedy(fleet: &Fleet) -> Option<FleetPlan> {
    let mut state = State::new(fleet);
    let mut busy: Vec<usize> = Vec::new();
    for (v, valve) in fleet.valves().iter().enumerate() {
        if busy.len() == fleet.uavs.len() {
            busy.clear();
        }
        let mut free: Vec<usize> = fleet.uavs.iter().copied().filter(|u| !busy.contains(u)).collect();
        free.sort_by(|&a, &b| {
            let d = |u: usize| (fleet.point(u, state.places[u]) - valve.grip_point).norm();
            d(a).total_cmp(&d(b))
        });
        let (u, job) = free.into_iter().find_map(|u| state.job(fleet, v, Way { kind: WayKind::Alone, uav: u, ugv: None }).map(|j| (u, j)))?;
        busy.push(u);
        state = state.then(job);
    }
    Some(state.into_plan(false, 0))
}

/// Why no plan turns every valve: the valves no way can reach from the start.
fn why_not(fleet: &Fleet) -> String {
    let start = State::new(fleet);
    let ways = fleet.ways();
    let stuck: Vec<&str> = (0..fleet.valves().len())
        .filter(|&v| ways.iter().all(|&w| start.job(fleet, v, w).is_none()))
        .map(|v| fleet.valves()[v].name.as_str())
        .collect();
    if stuck.is_empty() {
        "the vehicles cannot share the valves out".into()
    } else {
        format!("no vehicle can reach valve {} from where it starts", stuck.join(", "))
    }
}
