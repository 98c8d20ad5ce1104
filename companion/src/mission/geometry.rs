//! Where the valve mission's motions start and end, from the scenario alone, so
//! that every agent computes the same points without asking the others; and the
//! clearance every motion keeps.
//!
//! Points are the planners' reference points (local ENU): the UAV's centre, the
//! UGV's footprint centre on the floor.

use nalgebra::Vector3;
use world::lift::carry_point_over;
use world::{PlanError, PlanOptions, Scenario, Vehicle, VehicleKind, World};

use super::transfer::{self, Transfer};
use crate::primitives::LINE_UP_ABOVE_DECK_M;

/// Distance the mission keeps from obstacles beyond the bodies themselves, so
/// that the vehicles' tracking errors never touch them.
pub const EXECUTION_CLEARANCE_M: f64 = 0.3;

/// The planning options the agents use: the default (best) planner, seeded,
/// with the mission's clearance.
pub fn default_plan_options() -> PlanOptions {
    PlanOptions { clearance_m: EXECUTION_CLEARANCE_M, ..PlanOptions::default() }
}

/// Height of the UAV's first climb from the ground before it moves sideways.
pub const TAKE_OFF_HEIGHT_M: f64 = 1.0;

/// The mission's fixed points.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionGeometry {
    pub uav: Vehicle,
    pub ugv: Vehicle,
    /// The UAV's centre when it stands on the UGV's deck, relative to the UGV's floor point.
    pub deck_offset: Vector3<f64>,
    pub grip_point: Vector3<f64>,
    pub ugv_goal: Vector3<f64>,
    /// Where the UGV is lifted over an obstacle, if its straight way to its goal is blocked.
    pub lift: Option<Lift>,
}

/// The ride-and-lift manoeuvre's points: the cheapest feasible transfer among
/// bounded candidates, the paper's rule (in front of the first obstacle on the
/// UGV's straight way) being one and winning ties (see [`transfer`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Lift {
    pub obstacle: String,
    /// The UGV's floor point in front of the obstacle, where it is picked up.
    pub pick_up: Vector3<f64>,
    /// The UGV's floor point beyond it, where it is set down.
    pub set_down: Vector3<f64>,
    /// The UAV's centre over `pick_up` and `set_down` with the UGV's wheels on the floor.
    pub carry_from: Vector3<f64>,
    pub carry_to: Vector3<f64>,
    /// Carried hops already planned (the carry and the set-down both need it,
    /// and every alternative is costed more than once).
    pub hops: HopCache,
}

/// Planned hops by the options they were planned with, shared by every clone
/// of the geometry (each agent's evaluator and runner holds one). Not part of
/// what a lift is: two lifts with the same points are equal whatever is cached.
#[derive(Debug, Default, Clone)]
pub struct HopCache(std::sync::Arc<std::sync::Mutex<Vec<(world::PlanOptions, Vec<Vector3<f64>>)>>>);

impl PartialEq for HopCache {
    fn eq(&self, _: &HopCache) -> bool {
        true
    }
}

impl HopCache {
    /// The hop planned with `options`, planning it with `plan` the first time.
    pub fn get_or_plan<E>(&self, options: &world::PlanOptions, plan: impl FnOnce() -> Result<Vec<Vector3<f64>>, E>) -> Result<Vec<Vector3<f64>>, E> {
        if let Some((_, hop)) = self.entries().iter().find(|(o, _)| o == options) {
            return Ok(hop.clone());
        }
        let hop = plan()?;
        self.entries().push((options.clone(), hop.clone()));
        Ok(hop)
    }

    /// The entries; a panic elsewhere while holding the lock leaves them usable.
    fn entries(&self) -> std::sync::MutexGuard<'_, Vec<(world::PlanOptions, Vec<Vector3<f64>>)>> {
        self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum GeometryError {
    #[error("the valve mission needs a {0} in the scenario")]
    Missing(VehicleKind),
    #[error(transparent)]
    Plan(#[from] PlanError),
}

impl MissionGeometry {
    pub fn new(scenario: &Scenario, world: &World) -> Result<MissionGeometry, GeometryError> {
        let mut geometry = Self::without_lift(scenario)?;
        let options = default_plan_options();
        let problem = transfer::Problem {
            world,
            uav: &geometry.uav,
            ugv: &geometry.ugv,
            goal: scenario.valve().ugv_goal,
            clearance_m: EXECUTION_CLEARANCE_M,
            standoff_m: EXECUTION_CLEARANCE_M + 0.1,
            options: &options,
        };
        // The cheapest feasible transfer; if none is, the paper's point, so that
        // the costing says why the lift cannot be done there.
        let hops = HopCache::default();
        let chosen = match transfer::choose_cached(&problem)? {
            Some(r) => {
                hops.get_or_plan(&options, || Ok::<_, PlanError>(r.hop))?;
                Some(r.transfer)
            }
            None => transfer::candidates(&problem)?.into_iter().next(),
        };
        let lift = match chosen {
            None => None,
            Some(Transfer { obstacle, pick_up, set_down }) => {
                Some(Lift { carry_from: carry_point_over(world, pick_up)?, carry_to: carry_point_over(world, set_down)?, obstacle, hops, pick_up, set_down })
            }
        };
        geometry.lift = lift;
        Ok(geometry)
    }

    /// The points without a lift (when none can be done any more: no candidates are searched).
    pub fn without_lift(scenario: &Scenario) -> Result<MissionGeometry, GeometryError> {
        let uav = scenario.first_of_kind(VehicleKind::Multicopter).ok_or(GeometryError::Missing(VehicleKind::Multicopter))?.clone();
        let ugv = scenario.first_of_kind(VehicleKind::Ugv).ok_or(GeometryError::Missing(VehicleKind::Ugv))?.clone();
        let deck_offset = Vector3::new(0.0, 0.0, ugv.deck_height_m + uav.radius);
        Ok(MissionGeometry { uav, ugv, deck_offset, grip_point: scenario.valve().grip_point, ugv_goal: scenario.valve().ugv_goal, lift: None })
    }

    /// The UAV's centre standing on the deck of a UGV whose floor point is `ugv`.
    pub fn on_deck(&self, ugv: Vector3<f64>) -> Vector3<f64> {
        Vector3::new(ugv.x, ugv.y, 0.0) + self.deck_offset
    }

    /// Where the UAV hovers before landing on the deck of a UGV at `ugv`.
    pub fn above_deck(&self, ugv: Vector3<f64>) -> Vector3<f64> {
        self.on_deck(ugv) + Vector3::new(0.0, 0.0, LINE_UP_ABOVE_DECK_M)
    }

    /// The UAV's centre standing on the floor at `p`.
    pub fn on_floor(&self, p: Vector3<f64>) -> Vector3<f64> {
        Vector3::new(p.x, p.y, self.uav.radius)
    }
}
