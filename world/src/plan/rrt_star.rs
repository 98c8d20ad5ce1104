//! RRT* (Karaman & Frazzoli), in 3D or on a plane, with optional informed
//! sampling (Gammell et al.): once a path of length c is known, samples come
//! from the prolate ellipsoid of points that could lie on a shorter one.
//!
//! Seeded and deterministic: the same seed and iteration count give the same
//! path. The returned path is the shortest of the shortened snapshots taken as
//! the tree's best path improves, so more iterations never give a longer path.

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::problem::{path_length, Problem, Validity};
use super::simplify::shorten_until;
use super::status::PlannerStatus;
use super::termination::{Termination, Tracker};

/// Tuning of one RRT* run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RrtStarConfig {
    pub seed: u64,
    /// Sample within the informed ellipsoid once a path exists.
    pub informed: bool,
    /// Probability of sampling the goal itself.
    pub goal_bias: f64,
    /// Longest edge, metres; `None`: a fifth of the sampling box's diagonal (as OMPL).
    pub range_m: Option<f64>,
    /// Shorten snapshots of the best path (shortcuts and pulls).
    pub simplify: bool,
}

impl Default for RrtStarConfig {
    fn default() -> Self {
        RrtStarConfig { seed: 1, informed: false, goal_bias: 0.05, range_m: None, simplify: true }
    }
}

struct Tree {
    points: Vec<Vector3<f64>>,
    parent: Vec<usize>,
    cost: Vec<f64>,
    children: Vec<Vec<usize>>,
}

impl Tree {
    fn add(&mut self, p: Vector3<f64>, parent: usize, cost: f64) -> usize {
        let id = self.points.len();
        self.points.push(p);
        self.parent.push(parent);
        self.cost.push(cost);
        self.children.push(Vec::new());
        if parent != id {
            self.children[parent].push(id);
        }
        id
    }

    fn nearest(&self, p: &Vector3<f64>) -> usize {
        let mut best = (0, f64::INFINITY);
        for (i, q) in self.points.iter().enumerate() {
            let d = (q - p).norm_squared();
            if d < best.1 {
                best = (i, d);
            }
        }
        best.0
    }

    fn within(&self, p: &Vector3<f64>, radius: f64) -> Vec<usize> {
        let r2 = radius * radius;
        (0..self.points.len()).filter(|&i| (self.points[i] - p).norm_squared() <= r2).collect()
    }

    fn reparent(&mut self, node: usize, new_parent: usize, new_cost: f64) {
        let old = self.parent[node];
        self.children[old].retain(|&c| c != node);
        self.children[new_parent].push(node);
        self.parent[node] = new_parent;
        let delta = new_cost - self.cost[node];
        let mut stack = vec![node];
        while let Some(n) = stack.pop() {
            self.cost[n] += delta;
            stack.extend(self.children[n].iter().copied());
        }
    }

    fn path_to(&self, mut node: usize) -> Vec<Vector3<f64>> {
        let mut out = vec![self.points[node]];
        while self.parent[node] != node {
            node = self.parent[node];
            out.push(self.points[node]);
        }
        out.reverse();
        out
    }
}

/// Samples points of the problem's box, or of the informed ellipsoid inside it.
struct Sampler {
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    dim: usize,
    start: Vector3<f64>,
    goal: Vector3<f64>,
    axes: [Vector3<f64>; 3],
}

impl Sampler {
    fn new(problem: &Problem) -> Sampler {
        let dim = problem.dimension();
        let d = problem.goal - problem.start;
        let a1 = if d.norm() > 1e-12 { d.normalize() } else { Vector3::x() };
        let a2 = if dim == 2 {
            Vector3::new(-a1.y, a1.x, 0.0).normalize()
        } else {
            let helper = if a1.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
            a1.cross(&helper).normalize()
        };
        let a3 = a1.cross(&a2);
        Sampler { lo: problem.lo, hi: problem.hi, dim, start: problem.start, goal: problem.goal, axes: [a1, a2, a3] }
    }

    fn uniform(&self, rng: &mut ChaCha8Rng) -> Vector3<f64> {
        Vector3::from_fn(|i, _| if self.hi[i] > self.lo[i] { rng.random_range(self.lo[i]..self.hi[i]) } else { self.lo[i] })
    }

    fn inside(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.lo[i] && p[i] <= self.hi[i])
    }

    /// A sample that could lie on a path shorter than `best`.
    fn informed(&self, rng: &mut ChaCha8Rng, best: f64) -> Vector3<f64> {
        let c_min = (self.goal - self.start).norm();
        if !best.is_finite() || best <= c_min + 1e-9 {
            return self.uniform(rng);
        }
        let centre = (self.start + self.goal) / 2.0;
        let r1 = best / 2.0;
        let r2 = (best * best - c_min * c_min).sqrt() / 2.0;
        for _ in 0..64 {
            let u = loop {
                let u = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), if self.dim == 3 { rng.random_range(-1.0..1.0) } else { 0.0 });
                if u.norm_squared() <= 1.0 {
                    break u;
                }
            };
            let p = centre + self.axes[0] * (u.x * r1) + self.axes[1] * (u.y * r2) + self.axes[2] * (u.z * r2);
            if self.inside(&p) {
                return p;
            }
        }
        self.uniform(rng)
    }
}

/// Runs RRT* until `termination` says stop.
pub fn rrt_star(problem: &Problem, validity: &dyn Validity, termination: &Termination, config: &RrtStarConfig) -> PlannerStatus {
    if !validity.point_valid(problem.start) {
        return PlannerStatus::InvalidStart;
    }
    if !validity.point_valid(problem.goal) {
        return PlannerStatus::InvalidGoal;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let sampler = Sampler::new(problem);
    let dim = problem.dimension() as f64;
    let extent = problem.hi - problem.lo;
    let range = config.range_m.unwrap_or(0.2 * extent.norm()).max(1e-3);
    let volume: f64 = (0..problem.dimension()).map(|i| extent[i].max(1e-9)).product();
    let unit_ball = if problem.dimension() == 2 { std::f64::consts::PI } else { 4.0 / 3.0 * std::f64::consts::PI };
    let gamma = 1.1 * 2.0 * (1.0 + 1.0 / dim).powf(1.0 / dim) * (volume / unit_ball).powf(1.0 / dim);

    let mut tree = Tree { points: Vec::new(), parent: Vec::new(), cost: Vec::new(), children: Vec::new() };
    tree.add(problem.start, 0, 0.0);
    let mut goal_node: Option<usize> = None;
    let mut best: Option<Vec<Vector3<f64>>> = None;
    let mut best_len = f64::INFINITY;
    let mut snapshot_raw_cost = f64::INFINITY;
    let mut tracker = Tracker::new(termination);

    while !termination.should_stop(&tracker.progress) {
        let goal_cost = goal_node.map_or(f64::INFINITY, |g| tree.cost[g]);
        let sample = if rng.random_bool(config.goal_bias) {
            problem.goal
        } else if config.informed {
            sampler.informed(&mut rng, goal_cost.min(best_len))
        } else {
            sampler.uniform(&mut rng)
        };
        grow(&mut tree, &mut goal_node, problem, validity, sample, range, gamma, dim);

        let goal_cost = goal_node.map_or(f64::INFINITY, |g| tree.cost[g]);
        // Snapshot when the tree's path beats what we hold or improved by 1 % since the last one.
        if goal_cost < best_len - 1e-9 || goal_cost < snapshot_raw_cost * 0.99 {
            snapshot_raw_cost = goal_cost;
            let raw = tree.path_to(goal_node.unwrap_or(0));
            let short = if config.simplify { shorten_until(&raw, validity, 1, termination.deadline()) } else { raw };
            let len = path_length(&short);
            if len < best_len {
                best_len = len;
                best = Some(short);
            }
        }
        tracker.iteration(best_len);
    }

    match best {
        Some(path) => PlannerStatus::Exact(path),
        None => {
            let near = tree.nearest(&problem.goal);
            let gap_m = (tree.points[near] - problem.goal).norm();
            let raw = tree.path_to(near);
            PlannerStatus::Approximate { waypoints: raw, gap_m }
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn grow(
    tree: &mut Tree,
    goal_node: &mut Option<usize>,
    problem: &Problem,
    validity: &dyn Validity,
    sample: Vector3<f64>,
    range: f64,
    gamma: f64,
    dim: f64,
) {
    let nearest = tree.nearest(&sample);
    let from = tree.points[nearest];
    let d = (sample - from).norm();
    if d < 1e-9 {
        return;
    }
    let new = if d > range { from + (sample - from) * (range / d) } else { sample };
    if !validity.point_valid(new) || !validity.motion_valid(from, new) {
        return;
    }
    let n = tree.points.len() as f64 + 1.0;
    let radius = (gamma * (n.ln() / n).powf(1.0 / dim)).min(range);
    let mut near = tree.within(&new, radius);
    if !near.contains(&nearest) {
        near.push(nearest);
    }
    // Best parent first: sort by the cost through each neighbour.
    let mut through: Vec<(f64, usize)> = near.iter().map(|&i| (tree.cost[i] + (tree.points[i] - new).norm(), i)).collect();
    through.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut chosen = None;
    for &(c, i) in &through {
        if i == nearest || validity.motion_valid(tree.points[i], new) {
            chosen = Some((c, i));
            break;
        }
    }
    let Some((cost, parent)) = chosen else { return };
    let is_goal = (new - problem.goal).norm() < 1e-9;
    if is_goal {
        if let Some(g) = *goal_node {
            if cost < tree.cost[g] {
                tree.reparent(g, parent, cost);
            }
            return;
        }
    }
    let id = tree.add(new, parent, cost);
    if is_goal {
        *goal_node = Some(id);
    }
    for &(_, i) in &through {
        if i == parent {
            continue;
        }
        let c = cost + (tree.points[i] - new).norm();
        if c < tree.cost[i] - 1e-12 && validity.motion_valid(new, tree.points[i]) {
            tree.reparent(i, id, c);
        }
    }
}
