//! The Lagrangian bound of a partial assignment: prices on the makespan and on enables
//! between branches make values add up over the tree; subgradient steps tune them.

use super::problem::Problem;
use crate::qaf::{Choice, Qaf};

/// Most root maximisers tried as first alternatives.
const MAX_CANDIDATES: usize = 32;
/// Price updates without progress after which the prices are taken as found.
const STALL_STEPS: usize = 20;

/// The Lagrangian prices of a bound (see `Problem::dual_bound`); a branch starts
/// from its parent's best ones.
#[derive(Debug, Clone)]
pub(super) struct Prices {
    /// Weight of each agent's busy time.
    lambda: Vec<f64>,
    /// Price of each enables pair.
    mu: Vec<f64>,
}

impl Prices {
    pub(super) fn new(p: &Problem<'_>) -> Prices {
        Prices {
            lambda: vec![1.0 / p.n_agents as f64; p.n_agents],
            mu: vec![0.0; p.enable_pairs.len()],
        }
    }
}

/// How a node takes part in the maximiser of a Lagrangian pass.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    /// Not in the alternative.
    Out,
    /// In, with quality > 0 (its quality counts).
    Alive,
    /// In, with quality 0 (only its cost and time count).
    Dead,
}

/// Scratch of one Lagrangian bound.
pub(super) struct Dual {
    pub(super) prices: Prices,
    /// Highest relaxed value of each node when it achieves quality (−∞ if it cannot).
    pub(super) alive: Vec<f64>,
    /// Highest relaxed value of each node when its quality does not count.
    dead: Vec<f64>,
    /// Per parent-child edge: the child's mode in the maximiser of the parent
    /// alive, and of the parent dead.
    pick_alive: Vec<Mode>,
    pick_dead: Vec<Mode>,
    /// Most that each node's subtree's sources can earn.
    earn: Vec<f64>,
    /// Nodes whose value is their own bound (the maximiser inside is unknown).
    pub(super) capped: Vec<bool>,
    mode: Vec<Mode>,
}

impl Dual {
    pub(super) fn new(p: &Problem<'_>, prices: Prices) -> Dual {
        let n = p.tree.nodes.len();
        let edges = p.edge_start[n];
        Dual {
            prices,
            alive: vec![0.0; n],
            dead: vec![0.0; n],
            pick_alive: vec![Mode::Out; edges],
            pick_dead: vec![Mode::Out; edges],
            earn: vec![0.0; n],
            capped: vec![false; n],
            mode: vec![Mode::Out; n],
        }
    }
}

impl Problem<'_> {
    /// Least upper bound found of α·q − β·c − γ·makespan over the completions of a
    /// partial assignment, by Lagrangian relaxation of what couples the choices:
    /// - the makespan is at least Σ λ_a·d_a for any agent weights λ (λ ≥ 0, Σ λ = 1);
    /// - an enabled method counts its quality only if its enabler is in
    ///   (y ≤ reached(source)); relaxed with a price μ ≥ 0 that the method pays
    ///   for its quality and the source earns when it is in.
    ///
    /// Then every value adds up over the tree like quality and cost, and each
    /// (λ, μ) gives a valid bound; a few subgradient steps look for the tightest.
    pub(super) fn dual_bound(&self, values: &[u32], decided: usize, (q, c, d): (&[f64], &[f64], &[f64]), prices: &mut Prices, steps: usize, dual: &mut Dual) -> f64 {
        dual.prices.clone_from(prices);
        let mut best = f64::INFINITY;
        let mut stalled = 0;
        for step in 0..steps {
            let v = self.dual_pass(values, decided, (q, c, d), dual);
            if v < best - 1e-12 {
                stalled = 0;
            } else {
                stalled += 1;
                if stalled >= STALL_STEPS {
                    break;
                }
            }
            if v < best {
                best = v;
                prices.clone_from(&dual.prices);
            }
            if step + 1 == steps {
                break;
            }
            // Branches start from their parent's prices: smaller steps.
            let size = if decided == 0 { 1.0 } else { 0.3 } / (step as f64 + 1.0);
            let moved = self.dual_step(dual, d, size);
            if decided == 0 {
                self.keep_candidate(&dual.mode);
            }
            if !moved {
                break;
            }
        }
        best
    }

    /// Keeps the choices of a root maximiser (often a good alternative: the search
    /// starts with it as the one to beat).
    fn keep_candidate(&self, mode: &[Mode]) {
        let values: Vec<u32> = self
            .vars
            .iter()
            .map(|v| {
                let kids = self.tree.children(v.task);
                match v.child {
                    None => kids.iter().position(|c| mode[c.0] != Mode::Out).unwrap_or(0) as u32,
                    Some(k) => u32::from(mode[kids[k].0] != Mode::Out),
                }
            })
            .collect();
        let mut seen = self.candidates.borrow_mut();
        if !seen.contains(&values) && seen.len() < MAX_CANDIDATES {
            seen.push(values);
        }
    }

    /// One subgradient step on λ and μ from the last pass's maximiser; false when
    /// nothing is left to move (the bound is then the best these prices give).
    fn dual_step(&self, dual: &mut Dual, d: &[f64], shrink: f64) -> bool {
        let na = self.n_agents;
        // Trace the maximiser down from the root, parents before children.
        dual.mode.iter_mut().for_each(|m| *m = Mode::Out);
        dual.mode[self.tree.root.0] = Mode::Alive;
        let mut load = vec![0.0; na];
        for &id in self.dual_order.iter().rev() {
            let i = id.0;
            let picks = match dual.mode[i] {
                Mode::Out => continue,
                Mode::Alive => &dual.pick_alive,
                Mode::Dead => &dual.pick_dead,
            };
            let kids = self.tree.children(id);
            if kids.is_empty() || dual.capped[i] || self.plain_and[i] {
                load.iter_mut().zip(&d[i * na..(i + 1) * na]).for_each(|(l, x)| *l += x);
                continue;
            }
            for (k, c) in kids.iter().enumerate() {
                let m = picks[self.edge_start[i] + k];
                // A shared node takes the strongest mode any parent gives it.
                if m == Mode::Alive || dual.mode[c.0] == Mode::Out {
                    dual.mode[c.0] = m;
                }
            }
        }
        let mut moved = false;
        for (j, &(src, target)) in self.enable_pairs.iter().enumerate() {
            // +1: the source is in but the target gets nothing (lower the price);
            // −1: the target counts without its source (raise it).
            let slack = (dual.mode[src.0] != Mode::Out) as i8 - (dual.mode[target.0] == Mode::Alive) as i8;
            let mu = &mut dual.prices.mu[j];
            if slack == 0 || (slack > 0 && *mu == 0.0) {
                continue;
            }
            // A price may have to cover a whole branch's value, not just the
            // target's quality: the steps start at twice that.
            let step = 2.0 * self.alpha * self.q_hi[target.0] * shrink;
            *mu = (*mu - step * slack as f64).max(0.0);
            moved = true;
        }
        if na > 1 && self.gamma > 0.0 {
            let (mn, mx) = load.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
            if mx - mn > 1e-12 {
                // Weigh the busy agents more.
                let lambda = &mut dual.prices.lambda;
                for (l, &x) in lambda.iter_mut().zip(&load) {
                    *l *= (shrink * (x - mn) / (mx - mn)).exp();
                }
                let s: f64 = lambda.iter().sum();
                lambda.iter_mut().for_each(|l| *l /= s);
                moved = true;
            }
        }
        moved
    }

    /// One pass of [`Problem::dual_bound`] at the prices in `dual`: each node's
    /// highest relaxed value alive and dead, and the children's modes that reach
    /// them; returns the root's alive value (an alternative needs root quality).
    pub(super) fn dual_pass(&self, values: &[u32], decided: usize, (q, c, d): (&[f64], &[f64], &[f64]), dual: &mut Dual) -> f64 {
        let na = self.n_agents;
        let Dual { prices: Prices { lambda, mu, .. }, alive, dead, earn, pick_alive, pick_dead, capped, .. } = dual;
        for &id in &self.dual_order {
            let i = id.0;
            let weighted: f64 = d[i * na..(i + 1) * na].iter().zip(lambda.iter()).map(|(x, l)| x * l).sum();
            if self.plain_and[i] {
                // Its own values are exact (see `plain_and`).
                capped[i] = false;
                dead[i] = -self.beta * c[i] - self.gamma * weighted;
                alive[i] = if q[i] > 0.0 { dead[i] + self.alpha * q[i] } else { f64::NEG_INFINITY };
                earn[i] = 0.0;
                continue;
            }
            let earned: f64 = self.pairs_from[i].iter().map(|&j| mu[j]).sum();
            let kids = self.tree.children(id);
            earn[i] = earned + kids.iter().map(|k| earn[k.0]).sum::<f64>();
            // The node's own optimistic values, plus whatever its subtree's sources
            // can earn, bound both values.
            let own_dead = -self.beta * c[i] - self.gamma * weighted + earn[i];
            let own_alive = if q[i] > 0.0 { own_dead + self.alpha * q[i] } else { f64::NEG_INFINITY };
            capped[i] = true;
            alive[i] = own_alive;
            dead[i] = own_dead;
            let Some(qaf) = self.tree.qaf(id) else {
                capped[i] = false;
                let price: f64 = self.pairs_into[i].iter().map(|&j| mu[j]).sum();
                alive[i] = own_alive - price;
                continue;
            };
            if self.has_shared[i] || !kids.iter().all(|k| self.unit_weight(*k)) {
                continue;
            }
            let e0 = self.edge_start[i];
            let inc = |k: usize| match qaf.choice() {
                Choice::All => Some(true),
                _ => self.includes(values, decided, id, k),
            };
            let (mut a, mut z) = (0.0, 0.0);
            match qaf {
                // AND: alive when every child is.
                Qaf::SumAll | Qaf::SeqSum => {
                    for (k, ch) in kids.iter().enumerate() {
                        a += alive[ch.0];
                        z += dead[ch.0];
                        pick_alive[e0 + k] = Mode::Alive;
                        pick_dead[e0 + k] = Mode::Dead;
                    }
                    // (Dead with live children is below `z`: their quality is lost
                    // anyway, and `dead` bounds a child's value without quality.)
                }
                // One child, alive with it.
                Qaf::Max | Qaf::ExactlyOne | Qaf::Last => {
                    let (mut ka, mut kz) = (usize::MAX, usize::MAX);
                    for k in (0..kids.len()).filter(|&k| inc(k) != Some(false)) {
                        if ka == usize::MAX || alive[kids[k].0] > alive[kids[ka].0] {
                            ka = k;
                        }
                        if kz == usize::MAX || dead[kids[k].0] > dead[kids[kz].0] {
                            kz = k;
                        }
                    }
                    if ka == usize::MAX {
                        continue;
                    }
                    (a, z) = (alive[kids[ka].0], dead[kids[kz].0]);
                    for k in 0..kids.len() {
                        pick_alive[e0 + k] = if k == ka { Mode::Alive } else { Mode::Out };
                        pick_dead[e0 + k] = if k == kz { Mode::Dead } else { Mode::Out };
                    }
                }
                // A subset: each child in (alive or dead) or out, an upper bound
                // that forgets "at least one".
                Qaf::Sum => {
                    for (k, ch) in kids.iter().enumerate() {
                        let sure = inc(k) == Some(true);
                        let out = if sure { f64::NEG_INFINITY } else { 0.0 };
                        let (va, vz) = (alive[ch.0], dead[ch.0]);
                        let (best, m) = if va >= vz { (va, Mode::Alive) } else { (vz, Mode::Dead) };
                        if inc(k) == Some(false) {
                            pick_alive[e0 + k] = Mode::Out;
                            pick_dead[e0 + k] = Mode::Out;
                            continue;
                        }
                        if best >= out {
                            a += best;
                            pick_alive[e0 + k] = m;
                        } else {
                            pick_alive[e0 + k] = Mode::Out;
                        }
                        if vz >= out {
                            z += vz;
                            pick_dead[e0 + k] = Mode::Dead;
                        } else {
                            pick_dead[e0 + k] = Mode::Out;
                        }
                    }
                }
                _ => continue,
            }
            a += earned;
            z += earned;
            // The own bound binds only when it is below the children's (beyond
            // rounding: sums of the same numbers in another order).
            let tol = 1e-9 * (1.0 + own_dead.abs() + own_alive.abs().min(1e300));
            capped[i] = a > own_alive + tol || z > own_dead + tol;
            alive[i] = a.min(own_alive);
            dead[i] = z.min(own_dead);
        }
        alive[self.tree.root.0]
    }
}
