//! When a planner stops: a value the caller composes (deadline, iteration
//! count, cost reached, cost converged), checked by the planner once per iteration.

use std::time::{Duration, Instant};

/// What a planner reports to its termination condition each iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    pub iterations: u64,
    /// Length of the best path so far (infinite before the first).
    pub best_cost: f64,
    /// Iterations since the best cost last fell by more than the converged threshold.
    pub iterations_since_improvement: u64,
}

/// A stopping rule. Combine with [`Termination::or`] / [`Termination::and`].
#[derive(Debug, Clone, PartialEq)]
pub enum Termination {
    /// Stop at this instant.
    Deadline(Instant),
    /// Stop after this many iterations.
    Iterations(u64),
    /// Stop as soon as a path of at most this length is known.
    CostBelow(f64),
    /// Stop when a path exists and its length has not fallen by more than
    /// `relative` (e.g. 1e-4) during `patience` iterations.
    Converged { relative: f64, patience: u64 },
    Any(Vec<Termination>),
    All(Vec<Termination>),
}

impl Termination {
    /// A deadline `budget` from now.
    pub fn budget(budget: Duration) -> Termination {
        Termination::Deadline(Instant::now() + budget)
    }

    /// Stop when either condition holds.
    pub fn or(self, other: Termination) -> Termination {
        match self {
            Termination::Any(mut v) => {
                v.push(other);
                Termination::Any(v)
            }
            s => Termination::Any(vec![s, other]),
        }
    }

    /// Stop when both conditions hold.
    pub fn and(self, other: Termination) -> Termination {
        Termination::All(vec![self, other])
    }

    /// Whether the planner must stop now.
    pub fn should_stop(&self, progress: &Progress) -> bool {
        match self {
            Termination::Deadline(t) => Instant::now() >= *t,
            Termination::Iterations(n) => progress.iterations >= *n,
            Termination::CostBelow(c) => progress.best_cost <= *c,
            Termination::Converged { patience, .. } => {
                progress.best_cost.is_finite() && progress.iterations_since_improvement >= *patience
            }
            Termination::Any(v) => v.iter().any(|t| t.should_stop(progress)),
            Termination::All(v) => !v.is_empty() && v.iter().all(|t| t.should_stop(progress)),
        }
    }

    /// The relative improvement that counts as progress for [`Termination::Converged`]
    /// (the smallest one named anywhere in the condition; 0 when none).
    pub fn convergence_threshold(&self) -> f64 {
        match self {
            Termination::Converged { relative, .. } => *relative,
            Termination::Any(v) | Termination::All(v) => {
                v.iter().map(|t| t.convergence_threshold()).filter(|r| *r > 0.0).fold(0.0, |a: f64, b| if a == 0.0 { b } else { a.min(b) })
            }
            _ => 0.0,
        }
    }

    /// The earliest deadline named in the condition.
    pub fn deadline(&self) -> Option<Instant> {
        match self {
            Termination::Deadline(t) => Some(*t),
            Termination::Any(v) | Termination::All(v) => v.iter().filter_map(|t| t.deadline()).min(),
            _ => None,
        }
    }
}

/// Tracks [`Progress`] for a planner loop.
#[derive(Debug, Clone)]
pub(crate) struct Tracker {
    pub(crate) progress: Progress,
    threshold: f64,
    reference_cost: f64,
}

impl Tracker {
    pub(crate) fn new(termination: &Termination) -> Tracker {
        Tracker {
            progress: Progress { iterations: 0, best_cost: f64::INFINITY, iterations_since_improvement: 0 },
            threshold: termination.convergence_threshold(),
            reference_cost: f64::INFINITY,
        }
    }

    /// Records one finished iteration with the best cost after it.
    pub(crate) fn iteration(&mut self, best_cost: f64) {
        self.progress.iterations += 1;
        self.progress.best_cost = best_cost;
        if best_cost < self.reference_cost * (1.0 - self.threshold) || (!self.reference_cost.is_finite() && best_cost.is_finite()) {
            self.reference_cost = best_cost;
            self.progress.iterations_since_improvement = 0;
        } else {
            self.progress.iterations_since_improvement += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(iterations: u64, best_cost: f64, since: u64) -> Progress {
        Progress { iterations, best_cost, iterations_since_improvement: since }
    }

    #[test]
    fn conditions_compose() {
        let t = Termination::Iterations(10).or(Termination::CostBelow(5.0));
        assert!(!t.should_stop(&at(3, 6.0, 0)));
        assert!(t.should_stop(&at(10, 6.0, 0)));
        assert!(t.should_stop(&at(3, 4.0, 0)));
        let both = Termination::Iterations(10).and(Termination::CostBelow(5.0));
        assert!(!both.should_stop(&at(10, 6.0, 0)));
        assert!(both.should_stop(&at(10, 5.0, 0)));
        assert!(Termination::budget(Duration::ZERO).should_stop(&at(0, f64::INFINITY, 0)));
    }

    #[test]
    fn converged_needs_a_path_and_patience() {
        let t = Termination::Converged { relative: 1e-3, patience: 5 };
        let mut tr = Tracker::new(&t);
        for _ in 0..10 {
            tr.iteration(f64::INFINITY);
        }
        assert!(!t.should_stop(&tr.progress));
        tr.iteration(10.0);
        for _ in 0..4 {
            tr.iteration(9.9999);
        }
        assert!(!t.should_stop(&tr.progress));
        tr.iteration(9.9999);
        assert!(t.should_stop(&tr.progress));
        tr.iteration(9.0);
        assert!(!t.should_stop(&tr.progress));
    }
}
