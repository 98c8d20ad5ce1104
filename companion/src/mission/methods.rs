//! Where a vehicle's run gets its methods from: what each costs in the current plan
//! (the report, the battery check and the obstacle check need it) and the runner that
//! carries it out. The paper's mission plans both on the team's situation; a fleet's
//! methods come from their jobs (see the fleet module).

use std::sync::Arc;

use super::behaviour::Costing;
use super::evaluate::VehicleEvaluator;
use super::execute::MethodRunner;
use super::situation::PlanningContext;

/// The methods of one vehicle's part of a mission.
pub trait Methods: Send {
    /// What method `label` costs in the current plan; none if it cannot be done.
    fn costing(&mut self, label: &str) -> Option<Costing>;
    /// The runner that carries out method `label`, or why there is none.
    fn runner(&mut self, label: &str) -> Result<Arc<MethodRunner>, String>;
    /// A new plan was agreed on `ctx`: cost and run on it from now on.
    fn plan_adopted(&mut self, ctx: &PlanningContext);
    /// The map changed (an obstacle was sensed): run on `ctx`'s map; the plan's costs stand.
    fn map_changed(&mut self, ctx: &PlanningContext);
}

/// The paper's mission: every method costed and run on the situation's current context.
pub struct PlannedMethods {
    pub costs: VehicleEvaluator,
    pub runner: Arc<MethodRunner>,
}

impl Methods for PlannedMethods {
    fn costing(&mut self, label: &str) -> Option<Costing> {
        self.costs.costing(label).cloned()
    }

    fn runner(&mut self, _label: &str) -> Result<Arc<MethodRunner>, String> {
        Ok(self.runner.clone())
    }

    fn plan_adopted(&mut self, ctx: &PlanningContext) {
        self.costs.adopt_current();
        self.runner = Arc::new(self.runner.with_context(ctx));
    }

    fn map_changed(&mut self, ctx: &PlanningContext) {
        self.runner = Arc::new(self.runner.with_context(ctx));
    }
}
