//! Where the team stands now, for replanning: the map this vehicle knows (the scenario's
//! obstacles without the hidden ones, plus those its sensor has seen), every vehicle at
//! its current position (this one from its telemetry, the others from the states their
//! companions publish), and how much dearer than planned this vehicle's motions have
//! turned out (a battery that drains faster).
//!
//! A replan plans on [`Situation::now`] exactly as the first plan planned on the scenario:
//! the same mission geometry, rebuilt from the vehicles' current positions.

use std::collections::BTreeSet;
use std::sync::{Arc, Mutex, PoisonError};

use nalgebra::Vector3;
use tokio::sync::watch;
use world::collision::RobotKind;
use world::{Scenario, VehicleKind, World};

use super::geometry::{EXECUTION_CLEARANCE_M, GeometryError, Lift, MissionGeometry, default_plan_options};
use super::MissionError;
use crate::coordination::{PeerStates, STALE_AFTER};
use crate::vehicle::Telemetry;

/// A vehicle closer than this to where the current plan has it has not moved (telemetry noise).
const STILL_M: f64 = 0.3;

/// What one plan is made on.
#[derive(Debug, Clone)]
pub struct PlanningContext {
    /// The map with the vehicles where they were when it was made.
    pub scenario: Scenario,
    pub world: Arc<World>,
    pub geometry: MissionGeometry,
    /// This vehicle's planning reference point (the UAV's centre, the UGV's floor point).
    pub position: Vector3<f64>,
    /// This vehicle's motions cost this many times what the energy figures say.
    pub cost_factor: f64,
}

impl PlanningContext {
    /// The context of the first plan: the vehicles at their scenario starts, or `position`
    /// (autopilot point) for this vehicle.
    pub fn new(scenario: Scenario, vehicle: &str, position: Vector3<f64>, cost_factor: f64) -> Result<PlanningContext, MissionError> {
        Self::with_lift(scenario, vehicle, position, cost_factor, true)
    }

    /// As [`PlanningContext::new`]; without the lift's points (a search among candidates)
    /// when no lift can be done any more.
    pub fn with_lift(scenario: Scenario, vehicle: &str, position: Vector3<f64>, cost_factor: f64, lift: bool) -> Result<PlanningContext, MissionError> {
        let world = Arc::new(World::new(&scenario));
        let geometry = if lift { MissionGeometry::new(&scenario, &world)? } else { MissionGeometry::without_lift(&scenario)? };
        let position = reference_point(&scenario, vehicle, position);
        Ok(PlanningContext { scenario, world, geometry, position, cost_factor })
    }

    /// A context on given points (a fleet's methods carry their own: these only stand in).
    pub fn on_geometry(scenario: Scenario, vehicle: &str, position: Vector3<f64>, cost_factor: f64, geometry: MissionGeometry) -> PlanningContext {
        let world = Arc::new(World::new(&scenario));
        let position = reference_point(&scenario, vehicle, position);
        PlanningContext { scenario, world, geometry, position, cost_factor }
    }
}

/// The planners' reference point of `vehicle` standing at `at` (the point it stands on).
pub fn reference_point(scenario: &Scenario, vehicle: &str, at: Vector3<f64>) -> Vector3<f64> {
    match scenario.vehicle(vehicle).map(|v| (v.kind, v.radius)) {
        Some((VehicleKind::Multicopter, radius)) => at + Vector3::new(0.0, 0.0, radius),
        _ => Vector3::new(at.x, at.y, 0.0),
    }
}

/// The live sources a replan reads.
pub struct Situation {
    vehicle: String,
    /// The scenario as the companion was given it (hidden obstacles included: they stand
    /// for what the vehicle's obstacle sensor would find).
    full: Scenario,
    sensed: Mutex<BTreeSet<String>>,
    cost_factor: Mutex<f64>,
    telemetry: watch::Receiver<Telemetry>,
    peers: Option<watch::Receiver<PeerStates>>,
    current: Mutex<Arc<PlanningContext>>,
}

impl Situation {
    /// The situation of `vehicle`, whose first plan is `first`.
    pub fn new(vehicle: &str, full: Scenario, first: PlanningContext, telemetry: watch::Receiver<Telemetry>, peers: Option<watch::Receiver<PeerStates>>) -> Situation {
        Situation {
            vehicle: vehicle.to_string(),
            full,
            sensed: Mutex::new(BTreeSet::new()),
            cost_factor: Mutex::new(first.cost_factor),
            telemetry,
            peers,
            current: Mutex::new(Arc::new(first)),
        }
    }

    /// The context the current plan was made on.
    pub fn current(&self) -> Arc<PlanningContext> {
        self.current.lock().unwrap_or_else(PoisonError::into_inner).clone()
    }

    /// Makes a new context from where everyone stands now and keeps it as the current one;
    /// if that cannot be made (no position), the current one stays. `lift`: whether a lift
    /// can still be done (its points are looked for only then).
    pub fn refresh(&self, lift: bool) -> Arc<PlanningContext> {
        match self.now_with(lift) {
            Ok(ctx) => {
                let ctx = Arc::new(ctx);
                *self.current.lock().unwrap_or_else(PoisonError::into_inner) = ctx.clone();
                ctx
            }
            Err(e) => {
                tracing::warn!("replanning on the previous situation: {e}");
                self.current()
            }
        }
    }

    /// Records that this vehicle's motions cost `factor` times what was planned.
    pub fn set_cost_factor(&self, factor: f64) {
        *self.cost_factor.lock().unwrap_or_else(PoisonError::into_inner) = factor;
    }

    pub fn cost_factor(&self) -> f64 {
        *self.cost_factor.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Hidden obstacles within `range_m` of `at` not seen before; they join the map.
    pub fn sense(&self, at: Vector3<f64>, range_m: f64) -> Vec<String> {
        let mut sensed = self.sensed.lock().unwrap_or_else(PoisonError::into_inner);
        let new: Vec<String> = self
            .full
            .obstacles
            .iter()
            .filter(|o| self.full.is_hidden(&o.name) && !sensed.contains(&o.name) && o.shape.distance(at) <= range_m)
            .map(|o| o.name.clone())
            .collect();
        sensed.extend(new.iter().cloned());
        new
    }

    /// The obstacles sensed so far.
    pub fn sensed(&self) -> Vec<String> {
        self.sensed.lock().unwrap_or_else(PoisonError::into_inner).iter().cloned().collect()
    }

    /// The context of now: the known map and what was sensed, every vehicle where it is.
    pub fn now(&self) -> Result<PlanningContext, MissionError> {
        self.now_with(self.current().geometry.lift.is_some())
    }

    fn now_with(&self, lift: bool) -> Result<PlanningContext, MissionError> {
        let mut scenario = self.full.with_sensed(&self.sensed());
        let own = self.telemetry.borrow().position_m().ok_or_else(|| MissionError::Coordination("the vehicle's position is unknown".into()))?;
        let peers = self.peers.as_ref().map(|p| p.borrow().clone()).unwrap_or_default();
        let before = self.current();
        for v in &mut scenario.vehicles {
            let now = if v.name == self.vehicle {
                Some(own)
            } else {
                peers.get(&v.name).filter(|p| p.arrived.elapsed() <= STALE_AFTER * 4).and_then(|p| p.state.position_m)
            };
            let Some(now) = now else { continue };
            // A vehicle that has not really moved keeps its point, so what was planned
            // from it (the lift's points, the paths) is found again in the caches.
            let was = before.scenario.vehicle(&v.name).map(|b| b.start);
            v.start = match was {
                Some(was) if (was - now).norm() < STILL_M => was,
                _ => now,
            };
        }
        let at = scenario.vehicle(&self.vehicle).map_or(own, |v| v.start);
        // The lift already planned stays while it is still clear: its points do not depend
        // on where the vehicles stand, a lift half done goes on from them, and looking for
        // new ones (a search among candidates) would hold the replan up.
        if let (true, Some(old)) = (lift, before.geometry.lift.clone()) {
            let mut ctx = PlanningContext::with_lift(scenario.clone(), &self.vehicle, at, self.cost_factor(), false)?;
            if lift_still_clear(&ctx.world, &old) {
                ctx.geometry.lift = Some(old);
                return Ok(ctx);
            }
        }
        match PlanningContext::with_lift(scenario.clone(), &self.vehicle, at, self.cost_factor(), lift) {
            // A fleet without a UGV: its points stand in as before.
            Err(MissionError::Geometry(GeometryError::Missing(_))) if !lift => Ok(PlanningContext::on_geometry(scenario, &self.vehicle, at, self.cost_factor(), before.geometry.clone())),
            r => r,
        }
    }
}

/// Whether `lift`'s points and its carried hop (if planned) are still clear in `world`.
fn lift_still_clear(world: &World, lift: &Lift) -> bool {
    let clear = |kind: RobotKind, p: Vector3<f64>| world.robot(kind).ok().and_then(|r| world.clearance(r, p)).is_some_and(|(d, _)| d >= EXECUTION_CLEARANCE_M);
    let hop_clear = match lift.hops.get_or_plan(&default_plan_options(), || Err(())) {
        Ok(hop) => world.robot(RobotKind::UavCarryingUgv).is_ok_and(|r| world.path_valid(r, &hop, 0.0)),
        Err(()) => true,
    };
    clear(RobotKind::UgvWithRider, lift.pick_up) && clear(RobotKind::UgvWithRider, lift.set_down) && hop_clear
}
