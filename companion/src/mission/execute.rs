//! Runs one method of the valve mission on the vehicle: its behaviour becomes a
//! short sequence of behaviour primitives, planned from where the vehicle is now.

use nalgebra::Vector3;
use world::collision::RobotKind;
use world::{plan_path, PlanOptions, World};

use super::behaviour::{Behaviour, Coster, CostingError, DriveLeg, UgvAt};
use super::geometry::MissionGeometry;
use crate::primitives::{DeckSource, Executor, Primitive, PrimitiveError, Progress};

/// The valve is turned by this much (left), as in the paper.
pub const TURN_DEGREES: f64 = 90.0;
/// The carried UGV is flown to this height above its set-down point before the
/// final vertical descent.
const SET_DOWN_FROM_M: f64 = 0.3;
/// Extra vehicle seconds after a grip before turning: the autopilot reports the
/// grip closed only once its own grip time has passed.
const GRIP_MARGIN_S: f64 = 1.0;

#[derive(Debug, thiserror::Error)]
pub enum ExecuteError {
    #[error("planning: {0}")]
    Costing(#[from] CostingError),
    #[error("planning: {0}")]
    Plan(#[from] world::PlanError),
    #[error("{primitive}: {source}")]
    Primitive {
        primitive: &'static str,
        #[source]
        source: PrimitiveError,
    },
    #[error("the vehicle's position is unknown")]
    NoPosition,
}

/// What a running method reports: the primitive it is in and its percent.
pub type ProgressFn<'a> = &'a mut (dyn FnMut(&'static str, &Progress) + Send);

/// Runs behaviours on one vehicle. Positions are converted once, here, between
/// the planners' reference points (the UAV's centre) and the autopilot's (the
/// UAV's underside, which rests on the ground or the deck).
pub struct MethodRunner {
    pub world: std::sync::Arc<World>,
    pub geometry: MissionGeometry,
    pub options: PlanOptions,
    pub executor: Executor,
    /// Where the UGV's deck top is (for landing on it), if this vehicle is the UAV.
    pub deck: Option<DeckSource>,
}

impl MethodRunner {
    /// A runner planning on `ctx`'s map and points.
    pub fn on(ctx: &super::situation::PlanningContext, options: PlanOptions, executor: Executor, deck: Option<DeckSource>) -> MethodRunner {
        MethodRunner { world: ctx.world.clone(), geometry: ctx.geometry.clone(), options, executor, deck }
    }

    /// The same runner planning on `ctx`'s map and points (after a replan).
    pub fn with_context(&self, ctx: &super::situation::PlanningContext) -> MethodRunner {
        MethodRunner::on(ctx, self.options.clone(), self.executor.clone(), self.deck.clone())
    }

    /// From the autopilot's position of the UAV (the point it stands on, 0 m up
    /// on the ground, as ArduPilot and our SITL report it) to the planners'
    /// reference point, the centre of its ball.
    fn centre_offset(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, self.geometry.uav.radius)
    }

    /// The UAV's planning reference point from its autopilot position.
    fn uav_centre(&self, autopilot: Vector3<f64>) -> Vector3<f64> {
        autopilot + self.centre_offset()
    }

    /// Autopilot setpoints for a path of UAV centres.
    fn uav_setpoints(&self, centres: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        centres.iter().map(|p| p - self.centre_offset()).collect()
    }

    fn position(&self) -> Result<Vector3<f64>, ExecuteError> {
        self.executor.vehicle().snapshot().position_m().ok_or(ExecuteError::NoPosition)
    }

    /// Where the UGV is, for a behaviour that involves it: from the deck source
    /// when there is one and its deck covers where the plan has it, else where the
    /// plan says it stands (a UGV elsewhere is still on its way to meet).
    fn ugv_floor(&self, at: UgvAt) -> Vector3<f64> {
        let planned = match at {
            UgvAt::Start => self.geometry.ugv.start,
            UgvAt::Goal => self.geometry.ugv_goal,
        };
        match self.deck.as_ref().and_then(|d| *d.borrow()) {
            Some(top) if (top.xy() - planned.xy()).norm() <= self.geometry.ugv.radius => Vector3::new(top.x, top.y, 0.0),
            _ => planned,
        }
    }

    /// Whether the UAV stands on something (the floor or the deck): landed, or within
    /// 0.15 m of what is under it. A replan can find it anywhere between.
    fn standing(&self) -> bool {
        let t = self.executor.vehicle().snapshot();
        let Some(p) = t.position_m() else { return true };
        let deck = self.ugv_floor(UgvAt::Start);
        let under = if (p.xy() - deck.xy()).norm() < self.geometry.ugv.radius { deck.z + self.geometry.ugv.deck_height_m } else { 0.0 };
        t.landed == crate::vehicle::LandedState::OnGround || p.z - under < 0.15
    }

    /// Whether the UAV stands landed on the deck of a UGV whose floor point is `ugv`.
    fn stands_on_deck(&self, ugv: Vector3<f64>) -> bool {
        let t = self.executor.vehicle().snapshot();
        let Some(p) = t.position_m() else { return false };
        let deck_top = ugv.z + self.geometry.ugv.deck_height_m;
        t.landed == crate::vehicle::LandedState::OnGround && (p.xy() - ugv.xy()).norm() < self.geometry.ugv.radius && (p.z - deck_top).abs() < 0.15
    }

    fn coster(&self) -> Coster<'_> {
        Coster { world: &self.world, geometry: &self.geometry, options: self.options.clone() }
    }

    /// The primitives of `behaviour`, planned from the vehicle's current state.
    pub fn primitives(&self, behaviour: Behaviour) -> Result<Vec<Primitive>, ExecuteError> {
        use Behaviour::*;
        let g = &self.geometry;
        let take_off = |from_centre: Vector3<f64>, to: Vector3<f64>| -> Result<Vec<Primitive>, ExecuteError> {
            let path = self.coster().take_off_path(from_centre, to)?;
            // take_off_path starts with a vertical climb when the UAV is low; a take-off
            // command only when it also stands (a replan can find it low in the air).
            let climbs = path.len() >= 2 && (path[1].xy() - path[0].xy()).norm() < 1e-9 && path[1].z > path[0].z;
            if climbs && self.standing() {
                let altitude_m = path[1].z - self.centre_offset().z;
                Ok(vec![Primitive::TakeOff { altitude_m }, Primitive::FlyPath { path: self.uav_setpoints(&path[1..]) }])
            } else {
                Ok(vec![Primitive::FlyPath { path: self.uav_setpoints(&path) }])
            }
        };
        Ok(match behaviour {
            StandStill => vec![],
            FlyToValve => take_off(self.uav_centre(self.position()?), g.grip_point)?,
            PositionAboveUgv(at) => take_off(self.uav_centre(self.position()?), g.above_deck(self.ugv_floor(at)))?,
            // Already there (a failsafe landed it on the deck): nothing to do.
            LandOnUgv(at) if self.stands_on_deck(self.ugv_floor(at)) => vec![],
            LandOnUgv(at) => {
                let ugv = self.ugv_floor(at);
                let deck = match &self.deck {
                    Some(d) => d.clone(),
                    // No live deck position: land where the plan has the UGV.
                    None => tokio::sync::watch::channel(Some(ugv + Vector3::new(0.0, 0.0, g.ugv.deck_height_m))).1,
                };
                vec![Primitive::LandOnDeck { deck, ugv_radius_m: g.ugv.radius }]
            }
            Perch => vec![Primitive::Perch { settle_s: g.uav.manipulation.perch_duration_s }],
            Carry => {
                // The same hop the costing planned (so the flight is what was priced).
                let hop = self.coster().hop()?;
                let mut path = hop.clone();
                if let Some(last) = path.last_mut() {
                    *last += Vector3::new(0.0, 0.0, SET_DOWN_FROM_M);
                }
                let robot = self.world.robot(RobotKind::UavCarryingUgv).map_err(world::PlanError::from)?;
                if !self.world.path_valid(robot, &path, 0.0) {
                    path = hop;
                }
                vec![Primitive::Carry { path: self.uav_setpoints(&path) }]
            }
            SetDown => vec![Primitive::SetDownAndRelease { settle_s: g.uav.manipulation.release_duration_s }],
            // The set-down already opened the gripper; nothing is left to release.
            Release => vec![],
            PositionAtValve => {
                let here = self.uav_centre(self.position()?);
                let planned = plan_path(&self.world, RobotKind::Uav, here.sup(&g.on_deck(here)), g.grip_point, &self.options)?;
                let path = self.uav_setpoints(&planned.waypoints);
                let altitude = path.get(1).map_or(g.grip_point.z, |p| p.z).max(here.z - self.centre_offset().z + 0.5);
                vec![Primitive::TakeOffFromDeck { altitude_m: altitude }, Primitive::FlyPath { path }]
            }
            GripValve => vec![Primitive::GripValve { grip_point: g.grip_point - self.centre_offset(), settle_s: g.uav.manipulation.grip_duration_s + GRIP_MARGIN_S }],
            // Let go once it is turned: the UAV is free for what comes next.
            TurnValve => vec![Primitive::TurnValve { degrees: TURN_DEGREES, duration_s: g.uav.manipulation.turn_duration_s }, Primitive::Release],
            Drive(leg) => {
                let here = self.position()?;
                let to = match leg {
                    DriveLeg::ToGoal | DriveLeg::FromSetDownToGoal => g.ugv_goal,
                    DriveLeg::ToPickUp => g.lift.as_ref().ok_or(CostingError::NothingToLift)?.pick_up,
                    DriveLeg::ToMeeting => g.ugv.start,
                };
                let kind = if leg == DriveLeg::ToMeeting { RobotKind::Ugv } else { RobotKind::UgvWithRider };
                let path = plan_path(&self.world, kind, Vector3::new(here.x, here.y, 0.0), to, &self.options)?;
                vec![Primitive::DrivePath { path: path.waypoints }]
            }
        })
    }

    /// Runs `behaviour` to the end, reporting progress; stops (leaving the vehicle safe) when
    /// `stop` turns true.
    pub async fn run(&self, behaviour: Behaviour, progress: ProgressFn<'_>, mut stop: tokio::sync::watch::Receiver<bool>) -> Result<(), ExecuteError> {
        for p in self.primitives(behaviour)? {
            if *stop.borrow() {
                return Err(ExecuteError::Primitive { primitive: p.name(), source: PrimitiveError::Cancelled });
            }
            let name = p.name();
            let handle = self.executor.start(p);
            let mut rx = handle.progress();
            let cancel = handle.canceller();
            let finish = handle.finish();
            tokio::pin!(finish);
            loop {
                tokio::select! {
                    () = stopped(&mut stop) => {
                        cancel.cancel();
                        let r = (&mut finish).await;
                        r.map_err(|source| ExecuteError::Primitive { primitive: name, source })?;
                        return Err(ExecuteError::Primitive { primitive: name, source: PrimitiveError::Cancelled });
                    }
                    r = &mut finish => {
                        r.map_err(|source| ExecuteError::Primitive { primitive: name, source })?;
                        progress(name, &Progress { percent: 100.0, phase: "done" });
                        break;
                    }
                    changed = rx.changed() => {
                        if changed.is_ok() {
                            let p = rx.borrow_and_update().clone();
                            progress(name, &p);
                        } else {
                            // The primitive dropped its progress sender: only its result is left.
                            let r = (&mut finish).await;
                            r.map_err(|source| ExecuteError::Primitive { primitive: name, source })?;
                            break;
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// Resolves when `stop` turns true; never if its sender is gone without asking.
async fn stopped(stop: &mut tokio::sync::watch::Receiver<bool>) {
    if stop.wait_for(|s| *s).await.is_err() {
        std::future::pending::<()>().await;
    }
}
