//! What each method of the valve mission does, and the motion it needs.
//!
//! A method's label names its behaviour (the table in [`Behaviour::of_label`]);
//! the motion is planned from where the vehicle is, so the cost a method is
//! given is the energy of the path the vehicle would really take.

use nalgebra::Vector3;
use world::collision::RobotKind;
use world::cost::{manipulation_cost, motion_cost, Manipulation, MotionMode};
use world::lift::carry_hop;
use world::trajectory::Trajectory;
use world::{plan_path, PlanOptions, PlannedPath, World};

use super::geometry::{MissionGeometry, TAKE_OFF_HEIGHT_M};

/// Where the UGV stands during a behaviour of the UAV's that involves it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UgvAt {
    Start,
    Goal,
}

/// One leg the UGV drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DriveLeg {
    /// From where it is to the valve's `ugv_goal`.
    ToGoal,
    /// From where it is to the pick-up point in front of the obstacle.
    ToPickUp,
    /// From the set-down point beyond the obstacle to `ugv_goal`.
    FromSetDownToGoal,
    /// Without its rider, from where it is to where the UAV lands on it (the
    /// geometry's UGV start: a fleet's ride may meet elsewhere than where the UGV stood).
    ToMeeting,
}

/// The behaviour primitive a method runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Behaviour {
    /// UAV: take off and fly to the valve's grip point.
    FlyToValve,
    /// UAV: take off and hover above the UGV's deck.
    PositionAboveUgv(UgvAt),
    /// UAV: descend onto the UGV's deck.
    LandOnUgv(UgvAt),
    /// Either vehicle: nothing (the other one is busy).
    StandStill,
    /// UAV on the deck: grip the UGV.
    Perch,
    /// UAV with the UGV below: fly over the obstacle to above the set-down point.
    Carry,
    /// UAV with the UGV below: descend until its wheels are on the floor.
    SetDown,
    /// UAV: let go of the UGV.
    Release,
    /// UAV on the deck at the valve: take off to the grip point.
    PositionAtValve,
    /// UAV at the grip point: grip the valve's handle.
    GripValve,
    /// UAV holding the handle: turn it.
    TurnValve,
    /// UGV: drive a leg.
    Drive(DriveLeg),
}

impl Behaviour {
    /// The behaviour of a method of `companion/missions/valve.toml`, by label; a
    /// fleet mission's labels (`VALVE/WAY/STEP`, see the fleet module) end with one.
    pub fn of_label(label: &str) -> Option<Behaviour> {
        use Behaviour::*;
        let step = label.rsplit('/').next().unwrap_or(label);
        Some(match step {
            "uav_fly_to_valve" => FlyToValve,
            "ride_uav_position_above_ugv" | "lift_uav_position_above_ugv" => PositionAboveUgv(UgvAt::Start),
            "ride_uav_land_on_ugv" | "lift_uav_land_on_ugv" => LandOnUgv(UgvAt::Start),
            "ride_uav_stand_still" | "ride_ugv_stand_still" | "lift_uav_stand_still" | "lift_uav_wait_on_ugv"
            | "lift_ugv_stand_still" | "lift_ugv_stand_still_carried" => StandStill,
            "lift_uav_perch" => Perch,
            "lift_uav_carry_ugv" => Carry,
            "lift_uav_set_down_ugv" => SetDown,
            "lift_uav_release" => Release,
            "ride_uav_position_at_valve" | "lift_uav_position_at_valve" => PositionAtValve,
            "uav_grip_valve" => GripValve,
            "uav_turn_valve" => TurnValve,
            "ride_ugv_drive_to_location" => Drive(DriveLeg::ToGoal),
            "lift_ugv_drive_to_position" => Drive(DriveLeg::ToPickUp),
            "lift_ugv_drive_to_location" => Drive(DriveLeg::FromSetDownToGoal),
            "ride_ugv_drive_to_meeting" => Drive(DriveLeg::ToMeeting),
            _ => return None,
        })
    }

    /// A short word for progress lines and plots.
    pub fn phase_name(self) -> &'static str {
        use Behaviour::*;
        match self {
            FlyToValve => "fly to valve",
            PositionAboveUgv(_) => "take-off",
            LandOnUgv(_) => "land on UGV",
            StandStill => "stand still",
            Perch => "perch",
            Carry => "lift",
            SetDown => "set down",
            Release => "release",
            PositionAtValve => "take-off to valve",
            GripValve => "grip",
            TurnValve => "turn",
            Drive(_) => "drive",
        }
    }

    /// Whether the behaviour is a step of a lift (and needs its points).
    pub fn needs_lift(self) -> bool {
        matches!(self, Behaviour::Carry | Behaviour::SetDown | Behaviour::Drive(DriveLeg::ToPickUp | DriveLeg::FromSetDownToGoal))
    }

    /// Whether the behaviour moves a vehicle (and so has a planned path).
    pub fn moves(self) -> bool {
        !matches!(self, Behaviour::StandStill | Behaviour::Perch | Behaviour::Release | Behaviour::GripValve | Behaviour::TurnValve)
    }
}

/// A planned motion: the path of the vehicle's reference point and how it flies it.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    pub waypoints: Vec<Vector3<f64>>,
    pub mode: MotionMode,
    pub length_m: f64,
    pub duration_s: f64,
}

/// What a behaviour costs, from where the vehicle is.
#[derive(Debug, Clone, PartialEq)]
pub struct Costing {
    pub motion: Option<Motion>,
    pub energy: f64,
    pub duration_s: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum CostingError {
    #[error("{0}")]
    Plan(#[from] world::PlanError),
    #[error("{0}")]
    Trajectory(#[from] world::trajectory::TrajectoryError),
    #[error("the UGV's straight way to the valve is not blocked: there is nothing to lift it over")]
    NothingToLift,
}

/// Plans and costs behaviours on one world.
pub struct Coster<'a> {
    pub world: &'a World,
    pub geometry: &'a MissionGeometry,
    pub options: PlanOptions,
}

impl Coster<'_> {
    /// The cost of `behaviour` for a vehicle whose reference point is at `from`
    /// (used for the first motion of a plan; later motions start where the
    /// mission's geometry says the previous one ended).
    pub fn cost(&self, behaviour: Behaviour, from: Vector3<f64>) -> Result<Costing, CostingError> {
        use Behaviour::*;
        let g = self.geometry;
        let fixed = |m: Manipulation| {
            let f = manipulation_cost(&g.uav, m);
            Ok(Costing { motion: None, energy: f.energy, duration_s: f.duration_s })
        };
        let ugv_point = |at: UgvAt| match at {
            UgvAt::Start => g.ugv.start,
            UgvAt::Goal => g.ugv_goal,
        };
        let lift = || g.lift.as_ref().ok_or(CostingError::NothingToLift);
        match behaviour {
            StandStill => Ok(Costing { motion: None, energy: 0.0, duration_s: 0.0 }),
            Perch => fixed(Manipulation::Perch),
            Release => fixed(Manipulation::Release),
            GripValve => fixed(Manipulation::Grip),
            TurnValve => fixed(Manipulation::Turn),
            FlyToValve => self.fly(self.take_off_path(from, g.grip_point)?),
            PositionAboveUgv(at) => self.fly(self.take_off_path(from, g.above_deck(ugv_point(at)))?),
            LandOnUgv(at) => {
                let on = g.on_deck(ugv_point(at));
                self.fly(vec![g.above_deck(ugv_point(at)), on])
            }
            PositionAtValve => {
                let path = self.plan(RobotKind::Uav, g.on_deck(g.ugv_goal), g.grip_point)?;
                self.fly(path.waypoints)
            }
            Carry => {
                let hop = self.hop()?;
                let keep = hop.len().saturating_sub(1).max(1);
                self.carry(hop[..keep].to_vec())
            }
            SetDown => {
                let hop = self.hop()?;
                let n = hop.len();
                self.carry(if n >= 2 { hop[n - 2..].to_vec() } else { hop })
            }
            Drive(leg) => {
                let (a, b) = match leg {
                    DriveLeg::ToGoal => (from, g.ugv_goal),
                    DriveLeg::ToPickUp => (from, lift()?.pick_up),
                    DriveLeg::FromSetDownToGoal => (lift()?.set_down, g.ugv_goal),
                    DriveLeg::ToMeeting => (from, g.ugv.start),
                };
                let kind = if leg == DriveLeg::ToMeeting { RobotKind::Ugv } else { RobotKind::UgvWithRider };
                let path = self.plan(kind, a, b)?;
                self.motion(path.waypoints, MotionMode::Alone, &g.ugv)
            }
        }
    }

    /// The carried hop's waypoints (UAV centre) over the lift's obstacle, planned
    /// once per geometry and options.
    pub fn hop(&self) -> Result<Vec<Vector3<f64>>, CostingError> {
        let lift = self.geometry.lift.as_ref().ok_or(CostingError::NothingToLift)?;
        lift.hops.get_or_plan(&self.options, || Ok(carry_hop(self.world, lift.pick_up, lift.set_down, &self.options)?.waypoints))
    }

    /// A climb from the floor (if the UAV is on it) and a planned path to `to`.
    pub fn take_off_path(&self, from: Vector3<f64>, to: Vector3<f64>) -> Result<Vec<Vector3<f64>>, CostingError> {
        let g = self.geometry;
        let mut path = vec![from];
        let mut start = from;
        if from.z < g.uav.radius + TAKE_OFF_HEIGHT_M - 0.05 {
            start = Vector3::new(from.x, from.y, from.z.max(0.0) + TAKE_OFF_HEIGHT_M);
            path.push(start);
        }
        let planned = self.plan(RobotKind::Uav, start, to)?;
        path.extend(planned.waypoints.into_iter().skip(1));
        Ok(path)
    }

    /// A planned path, from the process's cache when the same world, robot,
    /// points and options were planned before: the mission asks the same
    /// questions at every stage (coordination, ratings, reasons, the final legs)
    /// and from every agent's evaluator, and each plan may take its whole budget.
    pub fn plan(&self, kind: RobotKind, from: Vector3<f64>, to: Vector3<f64>) -> Result<PlannedPath, world::PlanError> {
        type Key = (u64, RobotKind, [u64; 6], String);
        static CACHE: std::sync::Mutex<Option<std::collections::HashMap<Key, Result<PlannedPath, world::PlanError>>>> = std::sync::Mutex::new(None);
        /// Plans kept before the cache starts afresh.
        const MOST: usize = 4096;
        let bits = [from.x, from.y, from.z, to.x, to.y, to.z].map(f64::to_bits);
        let key: Key = (self.world.fingerprint(), kind, bits, format!("{:?}", self.options));
        if let Some(hit) = CACHE.lock().ok().and_then(|c| c.as_ref().and_then(|m| m.get(&key).cloned())) {
            return hit;
        }
        let planned = plan_path(self.world, kind, from, to, &self.options);
        if let Ok(mut cache) = CACHE.lock() {
            let map = cache.get_or_insert_with(Default::default);
            if map.len() >= MOST {
                map.clear();
            }
            map.insert(key, planned.clone());
        }
        planned
    }

    fn fly(&self, waypoints: Vec<Vector3<f64>>) -> Result<Costing, CostingError> {
        self.motion(waypoints, MotionMode::Alone, &self.geometry.uav)
    }

    fn carry(&self, waypoints: Vec<Vector3<f64>>) -> Result<Costing, CostingError> {
        self.motion(waypoints, MotionMode::Carrying, &self.geometry.uav)
    }

    fn motion(&self, waypoints: Vec<Vector3<f64>>, mode: MotionMode, vehicle: &world::Vehicle) -> Result<Costing, CostingError> {
        let trajectory = Trajectory::new(&waypoints, vehicle.max_speed_m_s, vehicle.max_accel_m_s2)?;
        let length_m = trajectory.length_m();
        let duration_s = trajectory.duration_s();
        let energy = motion_cost(vehicle, length_m, mode);
        Ok(Costing { motion: Some(Motion { waypoints, mode, length_m, duration_s }), energy, duration_s })
    }
}
