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
    /// Costings by label, so repeated questions plan once.
    cache: HashMap<String, Option<Costing>>,
}

impl VehicleEvaluator {
    pub fn new(vehicle: &str, world: World, geometry: MissionGeometry, options: PlanOptions, position: Vector3<f64>) -> VehicleEvaluator {
        VehicleEvaluator { vehicle: vehicle.to_string(), world, geometry, options, position, cache: HashMap::new() }
    }

    /// The costing of a method by label (planned on first use).
    pub fn costing(&mut self, label: &str) -> Option<&Costing> {
        if !self.cache.contains_key(label) {
            let c = Behaviour::of_label(label).and_then(|b| {
                let coster = Coster { world: &self.world, geometry: &self.geometry, options: self.options.clone() };
                match coster.cost(b, self.position) {
                    Ok(c) => Some(c),
                    Err(e) => {
                        tracing::info!(vehicle = %self.vehicle, method = label, "cannot do this method: {e}");
                        None
                    }
                }
            });
            self.cache.insert(label.to_string(), c);
        }
        self.cache.get(label).and_then(|c| c.as_ref())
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
