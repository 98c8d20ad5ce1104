//! Quality accumulation functions: how a task's quality follows from its children's.

use crate::distribution::Distribution;

/// The ten classic QAFs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Qaf {
    /// Minimum; an unexecuted child counts 0, so this is AND.
    Min,
    /// Maximum: OR.
    Max,
    /// Sum of whatever children ran.
    Sum,
    /// Sum, but 0 unless every child finished.
    SumAll,
    /// The single non-zero child's quality; 0 if none or several are non-zero.
    ExactlyOne,
    /// Quality of the child that finished last.
    Last,
    /// Min, 0 unless all children ran in listed order.
    SeqMin,
    /// Max, 0 unless all children ran in listed order.
    SeqMax,
    /// Sum, 0 unless all children ran in listed order.
    SeqSum,
    /// Last child's quality, 0 unless all children ran in listed order.
    SeqLast,
}

/// How alternatives of a task are formed from its children's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Choice {
    /// Every child is needed (cartesian product of alternatives).
    All,
    /// Exactly one child (union of alternatives).
    One,
    /// Any non-empty subset of children.
    Subset,
}

/// What happened to one child, for [`Qaf::accumulate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChildOutcome {
    /// Quality achieved (0 if not executed).
    pub quality: f64,
    /// Start time, if it started.
    pub start_s: Option<f64>,
    /// Finish time, if it finished.
    pub finish_s: Option<f64>,
    /// Weighting factor of the child.
    pub weight: f64,
}

impl Qaf {
    /// Every QAF.
    pub const ALL: [Qaf; 10] = [
        Qaf::Min,
        Qaf::Max,
        Qaf::Sum,
        Qaf::SumAll,
        Qaf::ExactlyOne,
        Qaf::Last,
        Qaf::SeqMin,
        Qaf::SeqMax,
        Qaf::SeqSum,
        Qaf::SeqLast,
    ];

    /// The keyword in files.
    pub fn name(self) -> &'static str {
        match self {
            Qaf::Min => "q_min",
            Qaf::Max => "q_max",
            Qaf::Sum => "q_sum",
            Qaf::SumAll => "q_sum_all",
            Qaf::ExactlyOne => "q_exactly_one",
            Qaf::Last => "q_last",
            Qaf::SeqMin => "q_seq_min",
            Qaf::SeqMax => "q_seq_max",
            Qaf::SeqSum => "q_seq_sum",
            Qaf::SeqLast => "q_seq_last",
        }
    }

    /// Parses a keyword (also the C-TÆMS spellings `min`, `max`, `sum`, `sum_and`).
    pub fn parse(s: &str) -> Option<Qaf> {
        let q = match s {
            "min" | "q_and" => Qaf::Min,
            "max" | "q_or" => Qaf::Max,
            "sum" => Qaf::Sum,
            "sum_and" | "q_sum_and" => Qaf::SumAll,
            other => return Qaf::ALL.into_iter().find(|q| q.name() == other),
        };
        Some(q)
    }

    /// Whether the children must run in listed order.
    pub fn sequenced(self) -> bool {
        matches!(self, Qaf::SeqMin | Qaf::SeqMax | Qaf::SeqSum | Qaf::SeqLast)
    }

    /// How alternatives combine.
    pub fn choice(self) -> Choice {
        match self {
            Qaf::Max | Qaf::ExactlyOne | Qaf::Last => Choice::One,
            Qaf::Sum => Choice::Subset,
            Qaf::Min | Qaf::SumAll | Qaf::SeqMin | Qaf::SeqMax | Qaf::SeqSum | Qaf::SeqLast => {
                Choice::All
            }
        }
    }

    /// Quality of a task from what happened to each of its children (in listed order).
    pub fn accumulate(self, children: &[ChildOutcome]) -> f64 {
        let finished = |c: &ChildOutcome| c.finish_s.is_some();
        let weighted = |c: &ChildOutcome| if finished(c) { c.quality * c.weight } else { 0.0 };
        if children.is_empty() {
            return 0.0;
        }
        if self.sequenced() {
            let mut previous_finish = f64::NEG_INFINITY;
            for c in children {
                let (Some(start), Some(finish)) = (c.start_s, c.finish_s) else { return 0.0 };
                if start < previous_finish {
                    return 0.0;
                }
                previous_finish = finish;
            }
        }
        let values = children.iter().map(weighted);
        match self {
            Qaf::Min | Qaf::SeqMin => values.fold(f64::INFINITY, f64::min),
            Qaf::Max | Qaf::SeqMax => values.fold(0.0, f64::max),
            Qaf::Sum | Qaf::SeqSum => values.sum(),
            Qaf::SumAll => {
                if children.iter().all(finished) {
                    values.sum()
                } else {
                    0.0
                }
            }
            Qaf::ExactlyOne => {
                let nonzero: Vec<f64> = values.filter(|q| *q > 0.0).collect();
                if nonzero.len() == 1 { nonzero[0] } else { 0.0 }
            }
            Qaf::Last => children
                .iter()
                .filter(|c| finished(c))
                .max_by(|a, b| a.finish_s.unwrap_or(0.0).total_cmp(&b.finish_s.unwrap_or(0.0)))
                .map(weighted)
                .unwrap_or(0.0),
            Qaf::SeqLast => children.last().map(weighted).unwrap_or(0.0),
        }
    }

    /// Expected-value quality of a task from the chosen children's qualities, already
    /// weighted, in listed order (unchosen children are absent). `0` when a needed child
    /// has quality 0: an AND with a failed child achieves nothing.
    pub fn combine_expected(self, chosen: &[f64]) -> f64 {
        if chosen.is_empty() {
            return 0.0;
        }
        match self {
            Qaf::Min | Qaf::SeqMin => chosen.iter().copied().fold(f64::INFINITY, f64::min),
            Qaf::Max | Qaf::SeqMax => chosen.iter().copied().fold(0.0, f64::max),
            Qaf::Sum => chosen.iter().sum(),
            Qaf::SumAll | Qaf::SeqSum => {
                if chosen.iter().any(|q| *q <= 0.0) { 0.0 } else { chosen.iter().sum() }
            }
            Qaf::ExactlyOne | Qaf::Last => chosen.iter().copied().fold(0.0, f64::max),
            Qaf::SeqLast => {
                if chosen.iter().any(|q| *q <= 0.0) { 0.0 } else { chosen[chosen.len() - 1] }
            }
        }
    }

    /// Like [`Qaf::combine_expected`] on whole distributions (independent children).
    pub fn combine_distributions(self, chosen: &[Distribution]) -> Distribution {
        if chosen.is_empty() {
            return Distribution::point(0.0);
        }
        let all_positive = |d: &Distribution| d.min_value() > 0.0;
        match self {
            Qaf::Min | Qaf::SeqMin => Distribution::min_of(chosen),
            Qaf::Max | Qaf::SeqMax | Qaf::ExactlyOne | Qaf::Last => Distribution::max_of(chosen),
            Qaf::Sum => Distribution::sum_of(chosen),
            Qaf::SumAll | Qaf::SeqSum => {
                // Zero when any child ends with zero quality.
                let s = Distribution::sum_of(chosen);
                if chosen.iter().all(all_positive) {
                    s
                } else {
                    zero_unless_all_positive(chosen, |ds| Distribution::sum_of(ds))
                }
            }
            Qaf::SeqLast => zero_unless_all_positive(chosen, |ds| ds[ds.len() - 1].clone()),
        }
    }
}

/// Distribution of `f(children)` when every child is positive, else 0: conditions each
/// child on being positive and puts the remaining mass on 0.
fn zero_unless_all_positive(
    chosen: &[Distribution],
    f: impl Fn(&[Distribution]) -> Distribution,
) -> Distribution {
    let mut p_all = 1.0;
    let mut conditioned = Vec::with_capacity(chosen.len());
    for d in chosen {
        let p = d.prob_greater(0.0);
        if p <= 0.0 {
            return Distribution::point(0.0);
        }
        p_all *= p;
        let kept: Vec<(f64, f64)> =
            d.points().iter().filter(|(v, _)| *v > 0.0).map(|&(v, q)| (v, q / p)).collect();
        conditioned.push(Distribution::new(kept).unwrap_or_else(|_| Distribution::point(0.0)));
    }
    let ok = f(&conditioned);
    let zero = Distribution::point(0.0);
    Distribution::mixture(&[(p_all, &ok), (1.0 - p_all, &zero)])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn done(q: f64, start: f64, finish: f64) -> ChildOutcome {
        ChildOutcome { quality: q, start_s: Some(start), finish_s: Some(finish), weight: 1.0 }
    }
    fn not_run() -> ChildOutcome {
        ChildOutcome { quality: 0.0, start_s: None, finish_s: None, weight: 1.0 }
    }

    #[test]
    fn names_round_trip() {
        for q in Qaf::ALL {
            assert_eq!(Qaf::parse(q.name()), Some(q));
        }
        assert_eq!(Qaf::parse("sum_and"), Some(Qaf::SumAll));
        assert_eq!(Qaf::parse("q_sigmoid"), None);
    }

    #[test]
    fn min_is_and_an_unexecuted_child_zeroes_it() {
        assert_eq!(Qaf::Min.accumulate(&[done(3.0, 0.0, 1.0), done(5.0, 1.0, 2.0)]), 3.0);
        assert_eq!(Qaf::Min.accumulate(&[done(3.0, 0.0, 1.0), not_run()]), 0.0);
        assert_eq!(Qaf::Min.accumulate(&[]), 0.0);
    }

    #[test]
    fn max_is_or() {
        assert_eq!(Qaf::Max.accumulate(&[not_run(), done(4.0, 0.0, 1.0)]), 4.0);
        assert_eq!(Qaf::Max.accumulate(&[not_run(), not_run()]), 0.0);
    }

    #[test]
    fn sum_counts_any_subset_sum_all_needs_all() {
        let kids = [done(2.0, 0.0, 1.0), not_run(), done(3.0, 1.0, 2.0)];
        assert_eq!(Qaf::Sum.accumulate(&kids), 5.0);
        assert_eq!(Qaf::SumAll.accumulate(&kids), 0.0);
        assert_eq!(Qaf::SumAll.accumulate(&[done(2.0, 0.0, 1.0), done(3.0, 0.0, 1.0)]), 5.0);
    }

    #[test]
    fn exactly_one() {
        assert_eq!(Qaf::ExactlyOne.accumulate(&[done(2.0, 0.0, 1.0), not_run()]), 2.0);
        assert_eq!(Qaf::ExactlyOne.accumulate(&[done(2.0, 0.0, 1.0), done(1.0, 0.0, 1.0)]), 0.0);
        assert_eq!(Qaf::ExactlyOne.accumulate(&[not_run(), not_run()]), 0.0);
        // A child that ran with zero quality does not count as non-zero.
        assert_eq!(Qaf::ExactlyOne.accumulate(&[done(0.0, 0.0, 1.0), done(7.0, 0.0, 1.0)]), 7.0);
    }

    #[test]
    fn last_takes_the_latest_finisher() {
        assert_eq!(Qaf::Last.accumulate(&[done(2.0, 0.0, 5.0), done(9.0, 0.0, 1.0)]), 2.0);
        assert_eq!(Qaf::Last.accumulate(&[done(2.0, 0.0, 5.0), not_run()]), 2.0);
    }

    #[test]
    fn seq_needs_listed_order_and_all_children() {
        let in_order = [done(2.0, 0.0, 1.0), done(5.0, 1.0, 3.0)];
        let overlapping = [done(2.0, 0.0, 2.0), done(5.0, 1.0, 3.0)];
        let reversed = [done(2.0, 3.0, 4.0), done(5.0, 0.0, 3.0)];
        assert_eq!(Qaf::SeqMin.accumulate(&in_order), 2.0);
        assert_eq!(Qaf::SeqMax.accumulate(&in_order), 5.0);
        assert_eq!(Qaf::SeqSum.accumulate(&in_order), 7.0);
        assert_eq!(Qaf::SeqLast.accumulate(&in_order), 5.0);
        for q in [Qaf::SeqMin, Qaf::SeqMax, Qaf::SeqSum, Qaf::SeqLast] {
            assert_eq!(q.accumulate(&overlapping), 0.0, "{q:?} overlapping");
            assert_eq!(q.accumulate(&reversed), 0.0, "{q:?} reversed");
            assert_eq!(q.accumulate(&[done(2.0, 0.0, 1.0), not_run()]), 0.0, "{q:?} missing");
        }
    }

    #[test]
    fn weights_scale_children() {
        let mut a = done(2.0, 0.0, 1.0);
        a.weight = 3.0;
        assert_eq!(Qaf::Sum.accumulate(&[a, done(1.0, 0.0, 1.0)]), 7.0);
        assert_eq!(Qaf::Max.accumulate(&[a, done(1.0, 0.0, 1.0)]), 6.0);
    }

    #[test]
    fn expected_and_zero_check_fires() {
        // The AND zero check must fire (a pitfall in earlier code).
        assert_eq!(Qaf::SumAll.combine_expected(&[3.0, 0.0]), 0.0);
        assert_eq!(Qaf::Min.combine_expected(&[3.0, 0.0]), 0.0);
        assert_eq!(Qaf::Sum.combine_expected(&[3.0, 0.0, 2.0]), 5.0);
        assert_eq!(Qaf::SeqLast.combine_expected(&[3.0, 4.0]), 4.0);
    }

    #[test]
    fn distributions_zero_unless_all_positive() {
        let a = Distribution::new(vec![(0.0, 0.5), (4.0, 0.5)]).unwrap();
        let b = Distribution::point(2.0);
        let s = Qaf::SumAll.combine_distributions(&[a.clone(), b.clone()]);
        assert_eq!(s.points(), &[(0.0, 0.5), (6.0, 0.5)]);
        let m = Qaf::Min.combine_distributions(&[a, b]);
        assert_eq!(m.points(), &[(0.0, 0.5), (2.0, 0.5)]);
    }
}
