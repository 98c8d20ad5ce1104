//! Where the ride-and-lift manoeuvre transfers the UGV: which obstacle the UAV
//! lifts it over, and the pick-up and set-down points, chosen for the least total
//! cost among a bounded set of candidates of which the paper's rule is one.
//!
//! The candidates ([`candidates`]), at most [`MAX_CANDIDATES`]:
//! - the paper's point: in front of the first obstacle on the UGV's straight way
//!   from its start to its goal, and set down just beyond it;
//! - for each of the first [`MAX_CROSSINGS`] obstacles that straight way crosses,
//!   the same construction on short ways parallel to it, shifted sideways by each
//!   of [`LATERAL_OFFSETS_M`] (pick-up points along the obstacle's face, set-down
//!   points across it; a shifted way may meet a neighbouring obstacle first, which
//!   is then the one lifted over).
//!
//! A candidate is feasible when the UGV (with the UAV on its deck) stands clear
//! by the mission's clearance at both points, the UGV can drive from its start to
//! the pick-up and from the set-down to its goal, and the carried hop can be
//! planned. Its total cost is the drive to the pick-up × E_UGV, the carried hop ×
//! E'_UAV, the perch and the release, and the drive from the set-down to the goal
//! × E_UGV (the UAV's approach to the UGV at its start is the same for all).
//! The least wins; a tie goes to the one found first, the paper's point first.
//! Candidates whose straight-line lower bound cannot beat the best so far are not
//! planned, and the choice is kept per world and vehicles for the process.
//!
//! The choice depends only on the scenario (world, vehicles, goal) and the
//! planning options: every planner is seeded and the floor planner is exact, so
//! every agent that computes it from the same scenario gets the same points.

use std::sync::Mutex;

use nalgebra::Vector3;
use world::collision::RobotKind;
use world::cost::{manipulation_cost, motion_cost, Manipulation, MotionMode};
use world::lift::{carry_hop, carry_point_over, first_obstacle_on_line, Blockage};
use world::plan::path_length;
use world::{plan_path, PlanError, PlanOptions, Vehicle, World};

/// The most candidates rated for one lift.
pub const MAX_CANDIDATES: usize = 24;
/// The most obstacles on the straight way around which candidates are sought.
pub const MAX_CROSSINGS: usize = 3;
/// Sideways shifts (metres, left of the straight way positive) of the ways
/// parallel to it on which the further candidates are sought, nearest first.
pub const LATERAL_OFFSETS_M: [f64; 8] = [-0.5, 0.5, -1.0, 1.0, -2.0, 2.0, -3.0, 3.0];
/// How far before an obstacle's crossing a shifted way starts.
const RUN_UP_M: f64 = 2.0;
/// Two candidates closer than this at both points are the same.
const SAME_M: f64 = 0.01;

/// One way to transfer the UGV over an obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct Transfer {
    pub obstacle: String,
    /// The UGV's floor point in front of the obstacle.
    pub pick_up: Vector3<f64>,
    /// The UGV's floor point beyond it.
    pub set_down: Vector3<f64>,
}

/// A feasible transfer with its total cost and its carried hop (UAV centre).
#[derive(Debug, Clone, PartialEq)]
pub struct Rated {
    pub transfer: Transfer,
    pub cost: f64,
    pub hop: Vec<Vector3<f64>>,
}

/// What a transfer is chosen for.
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a> {
    pub world: &'a World,
    pub uav: &'a Vehicle,
    pub ugv: &'a Vehicle,
    pub goal: Vector3<f64>,
    /// Clearance both points keep from obstacles.
    pub clearance_m: f64,
    /// Gap between the UGV's footprint and the obstacle at both points.
    pub standoff_m: f64,
    pub options: &'a PlanOptions,
}

/// The candidates, the paper's point first; empty when the straight way is clear.
pub fn candidates(p: &Problem) -> Result<Vec<Transfer>, PlanError> {
    let kind = RobotKind::UgvWithRider;
    let Some(first) = first_obstacle_on_line(p.world, kind, p.ugv.start, p.goal, p.standoff_m)? else {
        return Ok(Vec::new());
    };
    let of = |b: &Blockage| Transfer { obstacle: b.obstacle.clone(), pick_up: b.front_point, set_down: b.far_point };
    let mut out = vec![of(&first)];
    let flat = |v: Vector3<f64>| Vector3::new(v.x, v.y, 0.0);
    let way = flat(p.goal - p.ugv.start);
    if way.norm() < 1e-9 {
        return Ok(out);
    }
    let dir = way / way.norm();
    let left = Vector3::new(-dir.y, dir.x, 0.0);
    // The obstacles the straight way crosses, in order.
    let mut crossings = vec![first];
    while crossings.len() < MAX_CROSSINGS {
        let from = crossings[crossings.len() - 1].far_point;
        match first_obstacle_on_line(p.world, kind, from, p.goal, p.standoff_m) {
            Ok(Some(b)) if (b.front_point - from).norm() > SAME_M => crossings.push(b),
            _ => break,
        }
    }
    'all: for c in &crossings {
        for &o in &LATERAL_OFFSETS_M {
            if out.len() >= MAX_CANDIDATES {
                break 'all;
            }
            let from = c.front_point - dir * RUN_UP_M + left * o;
            // A shifted way that starts inside an obstacle, or passes it, gives nothing.
            if let Ok(Some(b)) = first_obstacle_on_line(p.world, kind, from, p.goal + left * o, p.standoff_m) {
                let t = of(&b);
                if !out.iter().any(|u| (u.pick_up - t.pick_up).norm() < SAME_M && (u.set_down - t.set_down).norm() < SAME_M) {
                    out.push(t);
                }
            }
        }
    }
    out.truncate(MAX_CANDIDATES);
    Ok(out)
}

/// The fixed part of every transfer: the perch and the release.
fn fixed_cost(p: &Problem) -> f64 {
    manipulation_cost(p.uav, Manipulation::Perch).energy + manipulation_cost(p.uav, Manipulation::Release).energy
}

/// No transfer for `p` can cost less than this (straight lines through every
/// candidate); none when there is nothing to lift the UGV over.
pub fn least_possible_cost(p: &Problem) -> Result<Option<f64>, PlanError> {
    Ok(candidates(p)?.iter().map(|t| lower_bound(p, t)).reduce(f64::min))
}

/// No plan of `t` can cost less than this (straight lines).
fn lower_bound(p: &Problem, t: &Transfer) -> f64 {
    let flat = |a: Vector3<f64>, b: Vector3<f64>| ((a - b).xy()).norm();
    motion_cost(p.ugv, flat(p.ugv.start, t.pick_up) + flat(t.set_down, p.goal), MotionMode::Alone)
        + motion_cost(p.uav, flat(t.pick_up, t.set_down), MotionMode::Carrying)
        + fixed_cost(p)
}

/// Whether both points of `t` leave the UGV, with the UAV on its deck, clear by the clearance.
pub fn points_clear(p: &Problem, t: &Transfer) -> bool {
    let Ok(robot) = p.world.robot(RobotKind::UgvWithRider) else { return false };
    [t.pick_up, t.set_down].iter().all(|&q| p.world.point_valid(robot, robot.canonical(q), p.clearance_m))
}

/// The total cost of `t` with its hop, or why it cannot be done.
pub fn rate(p: &Problem, t: &Transfer) -> Result<Rated, PlanError> {
    with_hop(p, t, drives(p, t)?)
}

/// The drives' energy of `t` and the fixed costs: everything but the carried hop
/// (the dearest part to plan).
fn drives(p: &Problem, t: &Transfer) -> Result<f64, PlanError> {
    let drive = |a, b| plan_path(p.world, RobotKind::UgvWithRider, a, b, p.options).map(|path| path_length(&path.waypoints));
    Ok(motion_cost(p.ugv, drive(p.ugv.start, t.pick_up)? + drive(t.set_down, p.goal)?, MotionMode::Alone) + fixed_cost(p))
}

/// `t` rated, its hop planned, given the rest of its cost.
fn with_hop(p: &Problem, t: &Transfer, driven: f64) -> Result<Rated, PlanError> {
    let hop = carry_hop(p.world, t.pick_up, t.set_down, p.options)?.waypoints;
    Ok(Rated { transfer: t.clone(), cost: driven + motion_cost(p.uav, path_length(&hop), MotionMode::Carrying), hop })
}

/// The cheapest feasible candidate, or `None` when none is (or the way is clear).
pub fn choose(p: &Problem) -> Result<Option<Rated>, PlanError> {
    let all = candidates(p)?;
    // Rated in the order of their straight-line bounds, so that the first good one
    // stops the rest; ties of the real cost still go to the earlier candidate.
    let mut order: Vec<(f64, usize)> = all.iter().enumerate().map(|(i, t)| (lower_bound(p, t), i)).collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best: Option<(Rated, usize)> = None;
    for (bound, i) in order {
        if best.as_ref().is_some_and(|(b, _)| bound > b.cost + 1e-9 * b.cost.abs().max(1.0)) {
            break;
        }
        let t = &all[i];
        if !points_clear(p, t) || carry_point_over(p.world, t.pick_up).is_err() {
            continue;
        }
        // The hop is planned only if the real drives and a straight hop can still win.
        let limit = best.as_ref().map_or(f64::INFINITY, |(b, _)| b.cost + 1e-9 * b.cost.abs().max(1.0));
        let Ok(driven) = drives(p, t) else { continue };
        if driven + motion_cost(p.uav, (t.pick_up - t.set_down).xy().norm(), MotionMode::Carrying) > limit {
            continue;
        }
        if let Ok(r) = with_hop(p, t, driven) {
            let tol = |c: f64| 1e-9 * c.abs().max(1.0);
            let wins = best.as_ref().is_none_or(|(b, j)| r.cost < b.cost - tol(b.cost) || (r.cost <= b.cost + tol(b.cost) && i < *j));
            if wins {
                best = Some((r, i));
            }
        }
    }
    Ok(best.map(|(r, _)| r))
}

/// A feasible candidate, not searched for the cheapest: the first, in the order of
/// the straight-line bounds, whose points are clear and whose drives and hop can be
/// planned (for alternatives that are known not to be chosen, yet must be costed).
pub fn first_feasible(p: &Problem) -> Result<Option<Rated>, PlanError> {
    let all = candidates(p)?;
    let mut order: Vec<(f64, usize)> = all.iter().enumerate().map(|(i, t)| (lower_bound(p, t), i)).collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let feasible = |t: &Transfer| -> Option<Rated> {
        let driven = drives(p, t).ok()?;
        // Any real hop will do here: the one straight over the top needs no planning.
        match hop_over_the_top(p, t) {
            Some(hop) => Some(Rated { transfer: t.clone(), cost: driven + motion_cost(p.uav, path_length(&hop), MotionMode::Carrying), hop }),
            None => with_hop(p, t, driven).ok(),
        }
    };
    Ok(order.into_iter().map(|(_, i)| &all[i]).filter(|t| points_clear(p, t) && carry_point_over(p.world, t.pick_up).is_ok()).find_map(feasible))
}

/// Heights a hop over the top tries, above the higher of its two ends.
const OVER_THE_TOP_STEP_M: f64 = 0.25;

/// A carried hop without a planner: straight up from over the pick-up point, across at
/// one height, straight down over the set-down point, at the lowest height (in steps of
/// [`OVER_THE_TOP_STEP_M`]) where the pair keeps the planner's clearance; none if no
/// height within reach does. A path the vehicles could fly, not the shortest.
fn hop_over_the_top(p: &Problem, t: &Transfer) -> Option<Vec<Vector3<f64>>> {
    let robot = p.world.robot(RobotKind::UavCarryingUgv).ok()?;
    let (a, b) = (carry_point_over(p.world, t.pick_up).ok()?, carry_point_over(p.world, t.set_down).ok()?);
    let top = robot.reach().1.z;
    let mut height = a.z.max(b.z);
    while height <= top {
        let mut path = vec![a, Vector3::new(a.x, a.y, height), Vector3::new(b.x, b.y, height), b];
        path.dedup_by(|q, r| (*q - *r).norm() < 1e-9);
        if p.world.path_valid(robot, &path, p.options.clearance_m) {
            return Some(path);
        }
        height += OVER_THE_TOP_STEP_M;
    }
    None
}

/// As [`choose`], kept per world, vehicles, goal and options for the process
/// (each agent's evaluator, the runner and the reports make the geometry again).
pub fn choose_cached(p: &Problem) -> Result<Option<Rated>, PlanError> {
    type Entry = (String, Option<Rated>);
    static CACHE: Mutex<Vec<Entry>> = Mutex::new(Vec::new());
    /// Choices kept before the cache starts afresh.
    const MOST: usize = 1024;
    let key = format!("{:x} {:?} {:?} {:?} {} {} {:?}", p.world.fingerprint(), p.uav, p.ugv, p.goal, p.clearance_m, p.standoff_m, p.options);
    let lock = || CACHE.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some((_, hit)) = lock().iter().find(|(k, _)| *k == key) {
        return Ok(hit.clone());
    }
    let chosen = choose(p)?;
    let mut cache = lock();
    if cache.len() >= MOST {
        cache.clear();
    }
    cache.push((key, chosen.clone()));
    Ok(chosen)
}

#[cfg(test)]
mod tests {
    use super::*;
    use world::scenario::{Override, VALVE_YARD_TOML};
    use world::{Scenario, VehicleKind};

    /// The mission's clearance (as the geometry uses it; this module imports nothing of the mission).
    const EXECUTION_CLEARANCE_M: f64 = 0.3;

    fn default_plan_options() -> PlanOptions {
        PlanOptions { clearance_m: EXECUTION_CLEARANCE_M, ..PlanOptions::default() }
    }

    /// A box `name` from `min` to `max` (x, y; 3 m high) added to valve_yard.
    fn with_box(name: &str, min: [f64; 2], max: [f64; 2]) -> String {
        format!("[[obstacle]]\nname = \"{name}\"\nshape = \"box\"\nmin = [{}, {}, 0.0]\nmax = [{}, {}, 3.0]\n", min[0], min[1], max[0], max[1])
    }

    fn scenario(extra: &str, sets: &[&str]) -> Scenario {
        let overrides: Vec<Override> = sets.iter().map(|s| s.parse().unwrap()).collect();
        Scenario::parse_with(&format!("{VALVE_YARD_TOML}\n{extra}"), "t.toml", &overrides).unwrap()
    }

    /// The chosen transfer and the paper's point (rated, when feasible) on `s`.
    fn chosen_and_paper(s: &Scenario) -> (Option<Rated>, Transfer, Option<Rated>, usize) {
        let world = World::new(s);
        let options = default_plan_options();
        let p = Problem {
            world: &world,
            uav: s.first_of_kind(VehicleKind::Multicopter).unwrap(),
            ugv: s.first_of_kind(VehicleKind::Ugv).unwrap(),
            goal: s.valve().ugv_goal,
            clearance_m: EXECUTION_CLEARANCE_M,
            standoff_m: EXECUTION_CLEARANCE_M + 0.1,
            options: &options,
        };
        let all = candidates(&p).unwrap();
        let paper = all[0].clone();
        let rated_paper = if points_clear(&p, &paper) { rate(&p, &paper).ok() } else { None };
        (choose(&p).unwrap(), paper, rated_paper, all.len())
    }

    #[test]
    fn the_papers_point_is_the_first_candidate_and_the_number_is_bounded() {
        let s = Scenario::builtin();
        let world = World::new(&s);
        let ugv = s.first_of_kind(VehicleKind::Ugv).unwrap();
        let b = first_obstacle_on_line(&world, RobotKind::UgvWithRider, ugv.start, s.valve().ugv_goal, EXECUTION_CLEARANCE_M + 0.1).unwrap().unwrap();
        let (chosen, paper, rated, n) = chosen_and_paper(&s);
        assert_eq!((paper.pick_up, paper.set_down, paper.obstacle.as_str()), (b.front_point, b.far_point, b.obstacle.as_str()));
        assert!(n > 1 && n <= MAX_CANDIDATES, "{n}");
        let (chosen, rated) = (chosen.unwrap(), rated.unwrap());
        assert!(chosen.cost <= rated.cost, "{} > {}", chosen.cost, rated.cost);
        assert!(chosen.transfer.obstacle.starts_with("pipeline"), "{:?}", chosen.transfer);
    }

    #[test]
    fn a_crate_in_front_of_the_crossing_moves_the_pick_up_aside() {
        // Beside the paper's pick-up point, within the mission's clearance of it.
        let s = scenario(&with_box("crate_near_pickup", [13.0, 3.7], [14.0, 5.0]), &["uav.energy_per_m_carrying=20"]);
        let (chosen, paper, rated, _) = chosen_and_paper(&s);
        assert!(rated.is_none(), "the paper's point should be infeasible: {paper:?}");
        let chosen = chosen.expect("another candidate works");
        assert_ne!(chosen.transfer, paper);
        assert!(chosen.transfer.pick_up.y < 3.0, "{:?}", chosen.transfer);
        assert!(chosen.hop.len() >= 2);
    }

    #[test]
    fn the_chosen_transfer_is_never_dearer_than_the_papers_point() {
        let yards = [
            (String::new(), vec![]),
            (String::new(), vec!["uav.energy_per_m_carrying=20"]),
            (String::new(), vec!["ugv.energy_per_m=20"]),
            (with_box("crate_aside", [12.0, 4.6], [13.5, 6.0]), vec!["uav.energy_per_m_carrying=20"]),
            (with_box("crate_on_the_way", [9.0, 2.0], [10.0, 4.0]), vec!["uav.energy_per_m_carrying=20"]),
            (with_box("crate_beyond", [16.0, 0.5], [17.0, 2.2]), vec!["uav.energy_per_m_carrying=20"]),
        ];
        for (extra, sets) in &yards {
            let (chosen, paper, rated, _) = chosen_and_paper(&scenario(extra, sets));
            if let Some(rated) = rated {
                let chosen = chosen.unwrap();
                assert!(chosen.cost <= rated.cost, "{extra} {sets:?}: {chosen:?} dearer than the paper's {paper:?} at {}", rated.cost);
            }
        }
    }

    #[test]
    fn the_first_feasible_transfer_hops_straight_over_the_top_and_costs_no_less_than_the_chosen() {
        let s = Scenario::builtin();
        let world = World::new(&s);
        let options = default_plan_options();
        let (uav, ugv) = (s.first_of_kind(VehicleKind::Multicopter).unwrap(), s.first_of_kind(VehicleKind::Ugv).unwrap());
        let p = Problem { world: &world, uav, ugv, goal: s.valve().ugv_goal, clearance_m: EXECUTION_CLEARANCE_M, standoff_m: EXECUTION_CLEARANCE_M + 0.1, options: &options };
        let first = first_feasible(&p).unwrap().expect("a lift over the pipeline");
        let hop = &first.hop;
        // Up, across at one height, down: no planner needed.
        assert_eq!(hop.len(), 4, "{hop:?}");
        assert!(hop[1].z > hop[0].z && (hop[1].z - hop[2].z).abs() < 1e-12 && hop[3].z < hop[2].z, "{hop:?}");
        let robot = world.robot(RobotKind::UavCarryingUgv).unwrap();
        assert!(world.path_valid(robot, hop, EXECUTION_CLEARANCE_M), "the hop keeps the planner's clearance");
        // Lower by a step, it would not.
        let lower: Vec<Vector3<f64>> = hop.iter().enumerate().map(|(i, q)| if i == 1 || i == 2 { q - Vector3::z() * OVER_THE_TOP_STEP_M } else { *q }).collect();
        assert!(lower[1].z <= hop[0].z.max(hop[3].z) || !world.path_valid(robot, &lower, EXECUTION_CLEARANCE_M));
        // A real cost, never below the cheapest transfer's.
        let chosen = choose(&p).unwrap().unwrap();
        assert!(first.cost >= chosen.cost - 1e-9, "{} < {}", first.cost, chosen.cost);
    }

    #[test]
    fn the_choice_repeats_exactly() {
        let s = scenario(&with_box("crate_near_pickup", [13.0, 3.7], [14.0, 5.0]), &[]);
        let (a, ..) = chosen_and_paper(&s);
        let (b, ..) = chosen_and_paper(&s);
        assert_eq!(a, b);
    }
}
