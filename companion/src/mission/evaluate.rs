//! Each vehicle's agent answers for its own methods: it plans the motion from
//! its vehicle's state and returns path length × energy per metre (plus fixed
//! manipulation costs) and the trajectory's duration.

use std::collections::HashMap;
use std::sync::Arc;

use nalgebra::Vector3;
use taems::gpgp::{Estimate, Evaluator};
use taems::{NodeId, Tree};

use super::behaviour::{Behaviour, Coster, Costing};
use super::geometry::MissionGeometry;
use super::situation::{PlanningContext, Situation};
use world::{PlanOptions, World};

/// The evaluator of one vehicle's agent.
pub struct VehicleEvaluator {
    vehicle: String,
    world: Arc<World>,
    geometry: MissionGeometry,
    options: PlanOptions,
    /// Where the vehicle is now (its planning reference point).
    position: Vector3<f64>,
    /// Its motions cost this many times what its energy figures say (a battery that
    /// drains faster than planned).
    cost_factor: f64,
    /// Where a replan learns the team's state now; none: every epoch plans from the start.
    situation: Option<Arc<Situation>>,
    /// Costings by label, so repeated questions plan once; the reason when a
    /// method cannot be done.
    cache: HashMap<String, Result<Costing, String>>,
}

impl VehicleEvaluator {
    pub fn new(vehicle: &str, world: World, geometry: MissionGeometry, options: PlanOptions, position: Vector3<f64>) -> VehicleEvaluator {
        VehicleEvaluator { vehicle: vehicle.to_string(), world: Arc::new(world), geometry, options, position, cost_factor: 1.0, situation: None, cache: HashMap::new() }
    }

    /// An evaluator that plans on `situation`'s current context, and on a fresh one at
    /// every replanning epoch.
    pub fn live(vehicle: &str, options: PlanOptions, situation: Arc<Situation>) -> VehicleEvaluator {
        let ctx = situation.current();
        VehicleEvaluator {
            vehicle: vehicle.to_string(),
            world: ctx.world.clone(),
            geometry: ctx.geometry.clone(),
            options,
            position: ctx.position,
            cost_factor: ctx.cost_factor,
            situation: Some(situation),
            cache: HashMap::new(),
        }
    }

    /// Plans on the situation's current context (the one the agent's evaluator made at
    /// the start of the epoch), without making a new one.
    pub fn adopt_current(&mut self) {
        let Some(situation) = &self.situation else { return };
        let ctx = situation.current();
        self.adopt(&ctx);
    }

    /// Plans on `ctx` from now on, forgetting what was costed before.
    fn adopt(&mut self, ctx: &PlanningContext) {
        self.world = ctx.world.clone();
        self.geometry = ctx.geometry.clone();
        self.position = ctx.position;
        self.cost_factor = ctx.cost_factor;
        self.cache.clear();
    }

    /// The costing of a method by label (planned on first use).
    pub fn costing(&mut self, label: &str) -> Option<&Costing> {
        if !self.cache.contains_key(label) {
            let c = match Behaviour::of_label(label) {
                None => Err("no behaviour of that name".to_string()),
                Some(b) => {
                    let coster = Coster { world: &self.world, geometry: &self.geometry, options: self.options.clone() };
                    let factor = self.cost_factor;
                    coster.cost(b, self.position).map(|c| Costing { energy: c.energy * factor, ..c }).map_err(|e| {
                        tracing::info!(vehicle = %self.vehicle, method = label, "cannot do this method: {e}");
                        e.to_string()
                    })
                }
            };
            self.cache.insert(label.to_string(), c);
        }
        self.cache.get(label).and_then(|c| c.as_ref().ok())
    }

    /// Why the method `label` cannot be done, if it cannot.
    pub fn why_not(&mut self, label: &str) -> Option<String> {
        self.costing(label);
        self.cache.get(label).and_then(|c| c.as_ref().err().cloned())
    }
}

impl Evaluator for VehicleEvaluator {
    fn evaluate(&mut self, tree: &Tree, method: NodeId) -> Option<Estimate> {
        let m = tree.method(method)?;
        if !m.agents.iter().any(|a| *a == self.vehicle) {
            return None;
        }
        let label = tree.node(method).label.clone();
        let quality = m.global_outcome().0.expected();
        let c = self.costing(&label)?;
        Some(Estimate { quality, cost: c.energy, duration_s: c.duration_s })
    }

    fn begin_epoch(&mut self, epoch: u32, excluded: &std::collections::BTreeSet<String>) {
        let Some(situation) = &self.situation else { return };
        // A lift with any of its steps excluded cannot be done: its points are not looked for.
        let lift_possible = !excluded.iter().any(|l| Behaviour::of_label(l).is_some_and(Behaviour::needs_lift));
        let ctx = situation.refresh(lift_possible);
        tracing::info!(vehicle = %self.vehicle, epoch, position = ?ctx.position, cost_factor = ctx.cost_factor, "replanning from where the team stands");
        self.adopt(&ctx);
    }
}
