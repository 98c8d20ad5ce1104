//! Client criteria ("sliders"): what a good alternative is.
//!
//! ```toml
//! [goodness]            # relative weights, normalised to sum 1
//! quality = 1.0
//! cost = 1.0
//! duration = 1.0
//! [threshold]           # hard-ish wishes; each met one adds its weight
//! quality_min = 5.0
//! duration_max = 60.0
//! [threshold.weights]
//! quality = 1.0
//! duration = 1.0
//! [certainty]           # weight of P(meeting the threshold, or the mean)
//! duration = 1.0
//! [meta]                # weights of the three groups, normalised
//! goodness = 1.0
//! threshold = 0.0
//! certainty = 0.0
//! ```

use crate::format::{ParseError, Pos};
use serde::{Deserialize, Serialize};

/// Weights for quality, cost and duration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sliders {
    /// Quality weight.
    pub quality: f64,
    /// Cost weight.
    pub cost: f64,
    /// Duration weight.
    pub duration: f64,
}

impl Default for Sliders {
    fn default() -> Self {
        Sliders { quality: 1.0, cost: 1.0, duration: 1.0 }
    }
}

impl Sliders {
    fn zero() -> Self {
        Sliders { quality: 0.0, cost: 0.0, duration: 0.0 }
    }

    /// The weights divided by their sum (all zero stays zero).
    pub fn normalised(self) -> Sliders {
        let s = self.quality + self.cost + self.duration;
        if s <= 0.0 {
            return Sliders::zero();
        }
        Sliders { quality: self.quality / s, cost: self.cost / s, duration: self.duration / s }
    }
}

/// Thresholds and limits with their weights.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Thresholds {
    /// Expected quality at least this.
    pub quality_min: Option<f64>,
    /// Expected cost at most this.
    pub cost_max: Option<f64>,
    /// Expected duration at most this, seconds.
    pub duration_max: Option<f64>,
    /// Weight of each condition.
    pub weights: Sliders,
}

/// Weights of the three groups.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Meta {
    /// Raw goodness group.
    pub goodness: f64,
    /// Thresholds and limits group.
    pub threshold: f64,
    /// Certainty group.
    pub certainty: f64,
}

impl Default for Meta {
    fn default() -> Self {
        Meta { goodness: 1.0, threshold: 0.0, certainty: 0.0 }
    }
}

/// The whole criteria set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Criteria {
    /// Goodness weights.
    pub goodness: Sliders,
    /// Thresholds and limits.
    pub threshold: Thresholds,
    /// Certainty weights.
    pub certainty: Sliders,
    /// Group weights.
    pub meta: Meta,
}

impl Default for Criteria {
    fn default() -> Self {
        Criteria { goodness: Sliders::default(), threshold: Thresholds::default(), certainty: Sliders::zero(), meta: Meta::default() }
    }
}

/// Ranges over the candidate set used to normalise quality, cost and duration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranges {
    /// (lowest, highest) expected quality.
    pub quality: (f64, f64),
    /// (lowest, highest) expected cost.
    pub cost: (f64, f64),
    /// (lowest, highest) expected duration.
    pub duration: (f64, f64),
}

fn up(x: f64, (lo, hi): (f64, f64)) -> f64 {
    if hi - lo <= 1e-12 { 1.0 } else { ((x - lo) / (hi - lo)).clamp(0.0, 1.0) }
}

fn down(x: f64, r: (f64, f64)) -> f64 {
    1.0 - up(x, r) + if r.1 - r.0 <= 1e-12 { 1.0 } else { 0.0 }
}

impl Criteria {
    /// Reads criteria from TOML; errors carry the line and column.
    pub fn from_toml(file: &str, src: &str) -> Result<Criteria, ParseError> {
        let c: Criteria = toml::from_str(src).map_err(|e| {
            let pos = e.span().map(|s| Pos::of_offset(src, s.start)).unwrap_or(Pos { line: 1, column: 1 });
            ParseError::new(file, pos, e.message(), None)
        })?;
        let nums = [
            c.goodness.quality, c.goodness.cost, c.goodness.duration,
            c.certainty.quality, c.certainty.cost, c.certainty.duration,
            c.threshold.weights.quality, c.threshold.weights.cost, c.threshold.weights.duration,
            c.meta.goodness, c.meta.threshold, c.meta.certainty,
        ];
        if nums.iter().any(|w| !w.is_finite() || *w < 0.0) {
            return Err(ParseError::new(file, Pos { line: 1, column: 1 }, "criteria weights must be non-negative numbers", None));
        }
        Ok(c)
    }

    /// Rating in [0, 1] of expected quality/cost/duration, given the candidate ranges
    /// and, when the certainty group has weight, the probabilities of meeting each
    /// threshold (or the mean). Increasing in quality, decreasing in cost and duration.
    pub fn rate(&self, q: f64, c: f64, d: f64, ranges: &Ranges, certainty: (f64, f64, f64)) -> f64 {
        let m = self.meta;
        let msum = m.goodness + m.threshold + m.certainty;
        if msum <= 0.0 {
            return 0.0;
        }
        let g = self.goodness.normalised();
        let goodness = g.quality * up(q, ranges.quality) + g.cost * down(c, ranges.cost) + g.duration * down(d, ranges.duration);
        let threshold = self.threshold_part(q, c, d);
        let cw = self.certainty.normalised();
        let certain = cw.quality * certainty.0 + cw.cost * certainty.1 + cw.duration * certainty.2;
        (m.goodness * goodness + m.threshold * threshold + m.certainty * certain) / msum
    }

    /// Within `ranges` (which hold every alternative's expected quality, cost and
    /// duration) goodness is linear in them: α·q − β·c − γ·d plus constants.
    /// These are α, β, γ.
    pub fn linear_weights(&self, ranges: &Ranges) -> (f64, f64, f64) {
        let g = self.goodness.normalised();
        let per = |w: f64, (lo, hi): (f64, f64)| if hi - lo <= 1e-12 { 0.0 } else { w / (hi - lo) };
        (per(g.quality, ranges.quality), per(g.cost, ranges.cost), per(g.duration, ranges.duration))
    }

    /// An upper bound of the rating of every alternative whose linear value (see
    /// [`Criteria::linear_weights`]) is at most `linear`, whose quality is at most
    /// `q`, cost at least `c`, duration at least `d`: a bound that, unlike
    /// [`Criteria::rate`] on optimistic values, does not take the best quality and
    /// the least cost of different choices at once. `linear` bounds α·q − β·c, or
    /// α·q − β·c − γ·d `with_duration`.
    pub fn rate_linear(&self, linear: f64, with_duration: bool, (q, c, d): (f64, f64, f64), ranges: &Ranges, certainty: (f64, f64, f64)) -> f64 {
        let m = self.meta;
        let msum = m.goodness + m.threshold + m.certainty;
        if msum <= 0.0 {
            return 0.0;
        }
        let g = self.goodness.normalised();
        let (alpha, beta, gamma) = self.linear_weights(ranges);
        let degenerate = |(lo, hi): (f64, f64)| hi - lo <= 1e-12;
        // up(x) = (x − lo)/span and down(x) = 1 − (x − lo)/span, or 1 on an empty span.
        let q_rest = if degenerate(ranges.quality) { g.quality } else { -alpha * ranges.quality.0 };
        let c_rest = if degenerate(ranges.cost) { g.cost } else { g.cost + beta * ranges.cost.0 };
        let d_part = if !with_duration {
            g.duration * down(d, ranges.duration)
        } else if degenerate(ranges.duration) {
            g.duration
        } else {
            g.duration + gamma * ranges.duration.0
        };
        let goodness = linear + q_rest + c_rest + d_part;
        let threshold = self.threshold_part(q, c, d);
        let cw = self.certainty.normalised();
        let certain = cw.quality * certainty.0 + cw.cost * certainty.1 + cw.duration * certainty.2;
        (m.goodness * goodness + m.threshold * threshold + m.certainty * certain) / msum
    }

    /// Fraction (by weight) of the thresholds and limits met; 1 when none are set.
    pub fn threshold_part(&self, q: f64, c: f64, d: f64) -> f64 {
        let t = &self.threshold;
        let mut total = 0.0;
        let mut met = 0.0;
        for (limit, weight, ok) in [
            (t.quality_min, t.weights.quality, t.quality_min.is_some_and(|v| q >= v)),
            (t.cost_max, t.weights.cost, t.cost_max.is_some_and(|v| c <= v)),
            (t.duration_max, t.weights.duration, t.duration_max.is_some_and(|v| d <= v)),
        ] {
            if limit.is_some() {
                total += weight;
                if ok {
                    met += weight;
                }
            }
        }
        if total <= 0.0 { 1.0 } else { met / total }
    }

    /// Whether the certainty group matters (so distributions must be combined).
    pub fn wants_certainty(&self) -> bool {
        self.meta.certainty > 0.0 && self.certainty.normalised() != Sliders::zero()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: Ranges = Ranges { quality: (0.0, 10.0), cost: (0.0, 10.0), duration: (0.0, 10.0) };

    #[test]
    fn weights_are_normalised() {
        let mut c = Criteria::default();
        c.goodness = Sliders { quality: 2.0, cost: 0.0, duration: 2.0 };
        assert!((c.rate(10.0, 10.0, 0.0, &R, (0.0, 0.0, 0.0)) - 1.0).abs() < 1e-12);
        assert!((c.rate(5.0, 0.0, 10.0, &R, (0.0, 0.0, 0.0)) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn thresholds_count_by_weight() {
        let mut c = Criteria::default();
        c.meta = Meta { goodness: 0.0, threshold: 1.0, certainty: 0.0 };
        c.threshold = Thresholds { quality_min: Some(5.0), cost_max: None, duration_max: Some(3.0), weights: Sliders { quality: 3.0, cost: 1.0, duration: 1.0 } };
        assert!((c.rate(6.0, 0.0, 4.0, &R, (0.0, 0.0, 0.0)) - 0.75).abs() < 1e-12);
        assert_eq!(c.rate(6.0, 0.0, 2.0, &R, (0.0, 0.0, 0.0)), 1.0);
    }

    #[test]
    fn parses_and_rejects() {
        let c = Criteria::from_toml("c.toml", "[goodness]\nquality = 3\n[meta]\ncertainty = 1\n").unwrap();
        assert_eq!(c.goodness.quality, 3.0);
        assert_eq!(c.goodness.cost, 1.0);
        let e = Criteria::from_toml("c.toml", "[goodness]\nqualty = 3\n").unwrap_err();
        assert_eq!(e.pos.line, 2);
        assert!(Criteria::from_toml("c.toml", "[meta]\ngoodness = -1\n").is_err());
    }
}
