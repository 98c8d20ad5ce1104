//! Each vehicle's agent answers for its own methods: it plans the motion from
//! its vehicle's state and returns path length × energy per metre (plus fixed
//! manipulation costs) and the trajectory's duration.

use std::collections::HashMap;

use nalgebra::Vector3;
use taems::gpgp::{Estimate, Evaluator};
use taems::{NodeId, Tree};

use super::behaviour::{Behaviour, Coster, Costing};
use super::geometry::MissionGeometry;
use world::{PlanOptions, World};

/// The evaluator of one vehicle's agent.
pub struct VehicleEvaluator {
    vehicle: String,
    world: World,
    geometry: MissionGeometry,
    options: PlanOptions,
    /// Where the vehicle is now (its planning reference point).
    position: Vector3<f64>,
    /// Costings by label, so repeated questions plan once; the reason when a
    /// method cannot be done.
    cache: HashMap<String, Result<Costing, String>>,
}

impl VehicleEvaluator {
    pub fn new(vehicle: &str, world: World, geometry: MissionGeometry, options: PlanOptions, position: Vector3<f64>) -> VehicleEvaluator {
        VehicleEvaluator { vehicle: vehicle.to_string(), world, geometry, options, position, cache: HashMap::new() }
    }

    /// The costing of a method by label (planned on first use).
    pub fn costing(&mut self, label: &str) -> Option<&Costing> {
        if !self.cache.contains_key(label) {
            let c = match Behaviour::of_label(label) {
                None => Err("no behaviour of that name".to_string()),
                Some(b) => {
                    let coster = Coster { world: &self.world, geometry: &self.geometry, options: self.options.clone() };
                    coster.cost(b, self.position).map_err(|e| {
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
}
