//! Discrete probability distributions: the one numeric type behind qualities, costs,
//! durations, powers and delays.

use serde::{Deserialize, Serialize};

/// Values closer than this are merged into one support point.
const MERGE_EPS: f64 = 1e-9;
/// Tolerance when checking that probabilities sum to one.
pub const PROBABILITY_TOLERANCE: f64 = 1e-6;

/// A discrete distribution: support points `(value, probability)` sorted by value,
/// distinct values, probabilities summing to one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<(f64, f64)>", into = "Vec<(f64, f64)>")]
pub struct Distribution {
    points: Vec<(f64, f64)>,
}

/// Why a list of value/probability pairs is not a distribution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DistributionError {
    /// No support point at all.
    #[error("distribution is empty")]
    Empty,
    /// A value or probability is NaN or infinite, or a probability is negative.
    #[error("distribution has an invalid pair ({0}, {1})")]
    InvalidPair(f64, f64),
    /// Probabilities do not add up to one.
    #[error("distribution probabilities sum to {0}, not 1")]
    NotNormalised(f64),
}

impl TryFrom<Vec<(f64, f64)>> for Distribution {
    type Error = DistributionError;
    fn try_from(pairs: Vec<(f64, f64)>) -> Result<Self, Self::Error> {
        Distribution::new(pairs)
    }
}

impl From<Distribution> for Vec<(f64, f64)> {
    fn from(d: Distribution) -> Self {
        d.points
    }
}

impl Default for Distribution {
    fn default() -> Self {
        Distribution::point(0.0)
    }
}

impl Distribution {
    /// Builds a distribution from value/probability pairs, checking they sum to one.
    pub fn new(pairs: Vec<(f64, f64)>) -> Result<Self, DistributionError> {
        if pairs.is_empty() {
            return Err(DistributionError::Empty);
        }
        for &(v, p) in &pairs {
            if !v.is_finite() || !p.is_finite() || p < 0.0 {
                return Err(DistributionError::InvalidPair(v, p));
            }
        }
        let total: f64 = pairs.iter().map(|p| p.1).sum();
        if (total - 1.0).abs() > PROBABILITY_TOLERANCE {
            return Err(DistributionError::NotNormalised(total));
        }
        Ok(Self::compact(pairs))
    }

    /// The distribution that is `value` with probability one.
    pub fn point(value: f64) -> Self {
        Self { points: vec![(value, 1.0)] }
    }

    /// Sorts, merges equal values and drops zero-probability points (keeping at least one).
    fn compact(mut pairs: Vec<(f64, f64)>) -> Self {
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut points: Vec<(f64, f64)> = Vec::with_capacity(pairs.len());
        for (v, p) in pairs {
            match points.last_mut() {
                Some(last) if (last.0 - v).abs() <= MERGE_EPS => last.1 += p,
                _ => points.push((v, p)),
            }
        }
        if points.len() > 1 {
            points.retain(|&(_, p)| p > 0.0);
        }
        if points.is_empty() {
            points.push((0.0, 1.0));
        }
        Self { points }
    }

    /// Support points, sorted by value.
    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }

    /// Expected value.
    pub fn expected(&self) -> f64 {
        self.points.iter().map(|(v, p)| v * p).sum()
    }

    /// Smallest value with non-zero probability.
    pub fn min_value(&self) -> f64 {
        self.points[0].0
    }

    /// Largest value with non-zero probability.
    pub fn max_value(&self) -> f64 {
        self.points[self.points.len() - 1].0
    }

    /// P(X > v).
    pub fn prob_greater(&self, v: f64) -> f64 {
        self.points.iter().filter(|(x, _)| *x > v + MERGE_EPS).map(|p| p.1).sum()
    }

    /// P(X < v).
    pub fn prob_less(&self, v: f64) -> f64 {
        self.points.iter().filter(|(x, _)| *x < v - MERGE_EPS).map(|p| p.1).sum()
    }

    /// P(X >= v).
    pub fn prob_at_least(&self, v: f64) -> f64 {
        1.0 - self.prob_less(v)
    }

    /// P(X <= v).
    pub fn prob_at_most(&self, v: f64) -> f64 {
        1.0 - self.prob_greater(v)
    }

    /// Every value multiplied by `factor`.
    pub fn scale(&self, factor: f64) -> Self {
        self.map(|v| v * factor)
    }

    /// Every value mapped through `f` (probabilities kept, equal results merged).
    pub fn map(&self, f: impl Fn(f64) -> f64) -> Self {
        Self::compact(self.points.iter().map(|&(v, p)| (f(v), p)).collect())
    }

    /// Joint combination of two independent distributions through `op`.
    pub fn combine(&self, other: &Self, op: impl Fn(f64, f64) -> f64) -> Self {
        let mut pairs = Vec::with_capacity(self.points.len() * other.points.len());
        for &(a, pa) in &self.points {
            for &(b, pb) in &other.points {
                pairs.push((op(a, b), pa * pb));
            }
        }
        Self::compact(pairs)
    }

    /// Distribution of the sum of independent variables (0 for none).
    pub fn sum_of<'a>(items: impl IntoIterator<Item = &'a Distribution>) -> Self {
        Self::fold(items, 0.0, |a, b| a + b)
    }

    /// Distribution of the minimum of independent variables (0 for none).
    pub fn min_of<'a>(items: impl IntoIterator<Item = &'a Distribution>) -> Self {
        let mut it = items.into_iter();
        match it.next() {
            None => Self::point(0.0),
            Some(first) => it.fold(first.clone(), |acc, d| acc.combine(d, f64::min)),
        }
    }

    /// Distribution of the maximum of independent variables (0 for none).
    pub fn max_of<'a>(items: impl IntoIterator<Item = &'a Distribution>) -> Self {
        let mut it = items.into_iter();
        match it.next() {
            None => Self::point(0.0),
            Some(first) => it.fold(first.clone(), |acc, d| acc.combine(d, f64::max)),
        }
    }

    fn fold<'a>(
        items: impl IntoIterator<Item = &'a Distribution>,
        start: f64,
        op: impl Fn(f64, f64) -> f64 + Copy,
    ) -> Self {
        items
            .into_iter()
            .fold(Self::point(start), |acc, d| acc.combine(d, op))
    }

    /// Mixture: distribution `i` happens with probability `weights[i]` (weights sum to 1).
    pub fn mixture(parts: &[(f64, &Distribution)]) -> Self {
        let mut pairs = Vec::new();
        for &(w, d) in parts {
            pairs.extend(d.points.iter().map(|&(v, p)| (v, p * w)));
        }
        Self::compact(pairs)
    }

    /// Approximates the distribution with at most `n` support points (n >= 1): keeps the
    /// minimum, the maximum and the most probable points, and moves the mass of every
    /// other point to the nearest kept one. The expected value changes little; the
    /// support stays small when many distributions are combined.
    pub fn cluster(&self, n: usize) -> Self {
        let n = n.max(1);
        if self.points.len() <= n {
            return self.clone();
        }
        let last = self.points.len() - 1;
        let mut keep: Vec<usize> = Vec::with_capacity(n);
        if n >= 2 {
            keep.push(0);
            keep.push(last);
        }
        let mut by_prob: Vec<usize> = (0..self.points.len()).collect();
        by_prob.sort_by(|&a, &b| self.points[b].1.total_cmp(&self.points[a].1).then(a.cmp(&b)));
        for i in by_prob {
            if keep.len() >= n {
                break;
            }
            if !keep.contains(&i) {
                keep.push(i);
            }
        }
        keep.sort_unstable();
        let mut pairs: Vec<(f64, f64)> = keep.iter().map(|&i| (self.points[i].0, 0.0)).collect();
        for &(v, p) in &self.points {
            let nearest = pairs
                .iter()
                .enumerate()
                .min_by(|a, b| (a.1.0 - v).abs().total_cmp(&(b.1.0 - v).abs()))
                .map(|(i, _)| i)
                .unwrap_or(0);
            pairs[nearest].1 += p;
        }
        Self::compact(pairs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn d(pairs: &[(f64, f64)]) -> Distribution {
        Distribution::new(pairs.to_vec()).unwrap()
    }

    #[test]
    fn rejects_bad_probabilities() {
        assert!(matches!(
            Distribution::new(vec![(1.0, 0.5), (2.0, 0.4)]),
            Err(DistributionError::NotNormalised(_))
        ));
        assert_eq!(Distribution::new(vec![]), Err(DistributionError::Empty));
        assert!(Distribution::new(vec![(1.0, -0.5), (2.0, 1.5)]).is_err());
        assert!(Distribution::new(vec![(f64::NAN, 1.0)]).is_err());
    }

    #[test]
    fn joint_sum_min_max() {
        let a = d(&[(1.0, 0.5), (3.0, 0.5)]);
        let b = d(&[(2.0, 1.0)]);
        assert_eq!(Distribution::sum_of([&a, &b]).points(), &[(3.0, 0.5), (5.0, 0.5)]);
        assert_eq!(Distribution::min_of([&a, &b]).points(), &[(1.0, 0.5), (2.0, 0.5)]);
        assert_eq!(Distribution::max_of([&a, &b]).points(), &[(2.0, 0.5), (3.0, 0.5)]);
        assert!((Distribution::sum_of([&a, &b]).expected() - 4.0).abs() < 1e-12);
        assert_eq!(Distribution::sum_of([]).points(), &[(0.0, 1.0)]);
    }

    #[test]
    fn tails_and_scale() {
        let a = d(&[(1.0, 0.25), (2.0, 0.25), (3.0, 0.5)]);
        assert!((a.prob_greater(2.0) - 0.5).abs() < 1e-12);
        assert!((a.prob_less(2.0) - 0.25).abs() < 1e-12);
        assert!((a.prob_at_least(2.0) - 0.75).abs() < 1e-12);
        assert_eq!(a.scale(2.0).points(), &[(2.0, 0.25), (4.0, 0.25), (6.0, 0.5)]);
    }

    #[test]
    fn merges_equal_values() {
        let a = d(&[(1.0, 0.5), (1.0, 0.5)]);
        assert_eq!(a.points(), &[(1.0, 1.0)]);
    }

    #[test]
    fn cluster_keeps_extremes_and_mass() {
        let a = d(&[(0.0, 0.1), (1.0, 0.4), (1.1, 0.1), (5.0, 0.1), (10.0, 0.3)]);
        let c = a.cluster(3);
        assert_eq!(c.points().len(), 3);
        assert_eq!(c.min_value(), 0.0);
        assert_eq!(c.max_value(), 10.0);
        let total: f64 = c.points().iter().map(|p| p.1).sum();
        assert!((total - 1.0).abs() < 1e-12);
        // 1.1 joins 1.0; 5.0 is nearer 1.0 than 10.0.
        assert!((c.points()[1].1 - 0.6).abs() < 1e-12);
        assert_eq!(a.cluster(10), a);
    }

    #[test]
    fn mixture_weights_outcomes() {
        let a = d(&[(10.0, 1.0)]);
        let b = d(&[(0.0, 1.0)]);
        let m = Distribution::mixture(&[(0.8, &a), (0.2, &b)]);
        assert!((m.expected() - 8.0).abs() < 1e-12);
    }
}
