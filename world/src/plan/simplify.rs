//! Path shortening that every planner can share: greedy shortcuts, then pulling
//! each bend toward the midpoint of its neighbours while the motions stay valid.
//! Both steps only ever shorten the path and are deterministic.

use std::time::Instant;

use nalgebra::Vector3;

use super::problem::{path_length, Validity};

/// Drops every waypoint that a straight valid motion can skip (greedy, farthest first).
pub fn shortcut(path: &[Vector3<f64>], validity: &dyn Validity) -> Vec<Vector3<f64>> {
    if path.len() < 3 {
        return path.to_vec();
    }
    let mut out = vec![path[0]];
    let mut i = 0;
    while i < path.len() - 1 {
        let mut j = path.len() - 1;
        while j > i + 1 && !validity.motion_valid(path[i], path[j]) {
            j -= 1;
        }
        out.push(path[j]);
        i = j;
    }
    out
}

/// Splits every segment longer than `max_len_m` into equal pieces (a segment whose
/// pieces the checker does not all accept, as an inexact one may not, stays whole).
fn subdivide(path: &[Vector3<f64>], max_len_m: f64, validity: &dyn Validity) -> Vec<Vector3<f64>> {
    let mut out = vec![path[0]];
    for w in path.windows(2) {
        let n = ((w[1] - w[0]).norm() / max_len_m).ceil().max(1.0) as usize;
        let pieces: Vec<Vector3<f64>> = (1..=n).map(|k| w[0] + (w[1] - w[0]) * (k as f64 / n as f64)).collect();
        let all_valid = n == 1 || std::iter::once(w[0]).chain(pieces.iter().copied()).collect::<Vec<_>>().windows(2).all(|s| validity.motion_valid(s[0], s[1]));
        if all_valid {
            out.extend(pieces);
        } else {
            out.push(w[1]);
        }
    }
    out
}

/// One sweep of midpoint pulls; returns how much shorter the path got.
fn pull_sweep(path: &mut [Vector3<f64>], validity: &dyn Validity) -> f64 {
    let mut gained = 0.0;
    for i in 1..path.len().saturating_sub(1) {
        let (a, p, b) = (path[i - 1], path[i], path[i + 1]);
        let before = (p - a).norm() + (b - p).norm();
        let target = (a + b) / 2.0;
        let mut step = 1.0;
        for _ in 0..6 {
            let q = p + (target - p) * step;
            let after = (q - a).norm() + (b - q).norm();
            if after < before - 1e-12 && validity.motion_valid(a, q) && validity.motion_valid(q, b) {
                path[i] = q;
                gained += before - after;
                break;
            }
            step *= 0.5;
        }
    }
    gained
}

/// One pattern-search sweep: each bend tries short moves along ±x, ±y, ±z (so it
/// can slide along an edge or face where the pull toward its neighbours is blocked).
fn pattern_sweep(path: &mut [Vector3<f64>], validity: &dyn Validity, step_m: f64) -> f64 {
    let mut gained = 0.0;
    for i in 1..path.len().saturating_sub(1) {
        let (a, b) = (path[i - 1], path[i + 1]);
        for axis in 0..3 {
            for sign in [1.0, -1.0] {
                let p = path[i];
                let mut q = p;
                q[axis] += sign * step_m;
                let before = (p - a).norm() + (b - p).norm();
                let after = (q - a).norm() + (b - q).norm();
                if after < before - 1e-12 && validity.motion_valid(a, q) && validity.motion_valid(q, b) {
                    path[i] = q;
                    gained += before - after;
                }
            }
        }
    }
    gained
}

/// Most waypoints corner cutting may grow a path to.
const MAX_CUT_WAYPOINTS: usize = 32;
/// Corner-cutting sweeps per shortening round.
const CUT_ROUNDS: usize = 12;

/// One sweep of corner cutting: each bend `p` between `a` and `b` is replaced by
/// the two points a fraction `t` of the way toward its neighbours, with the
/// largest of t = 1/2, 1/4, … 1/32 whose three motions are valid (the pieces
/// left of the old segments are checked too: near contact a checker need not
/// accept every piece of a motion it accepted). Repeated, this wraps the path around
/// a rounded obstacle, where moving single bends gets stuck: on a straight run no
/// single bend can move without lengthening it. Returns how much shorter the
/// path got.
fn cut_sweep(path: &mut Vec<Vector3<f64>>, validity: &dyn Validity, min_gain_m: f64) -> f64 {
    let mut gained = 0.0;
    let mut i = 1;
    while i + 1 < path.len() && path.len() < MAX_CUT_WAYPOINTS {
        let (a, p, b) = (path[i - 1], path[i], path[i + 1]);
        let mut t = 0.5;
        let mut cut = None;
        while t > 1.0 / 40.0 {
            let (q1, q2) = (p + (a - p) * t, p + (b - p) * t);
            let gain = (q1 - p).norm() + (q2 - p).norm() - (q2 - q1).norm();
            if gain < min_gain_m {
                break;
            }
            if validity.motion_valid(q1, q2) && validity.motion_valid(a, q1) && validity.motion_valid(q2, b) {
                cut = Some((q1, q2, gain));
                break;
            }
            t *= 0.5;
        }
        match cut {
            Some((q1, q2, gain)) => {
                path[i] = q1;
                path.insert(i + 1, q2);
                gained += gain;
                i += 2;
            }
            None => i += 1,
        }
    }
    gained
}

/// Shortens a valid path: shortcuts, then `rounds` of subdivision and midpoint pulls
/// (from the second round on also pattern moves), then shortcuts again. The result
/// is valid and never longer than the input.
pub fn shorten(path: &[Vector3<f64>], validity: &dyn Validity, rounds: usize) -> Vec<Vector3<f64>> {
    shorten_until(path, validity, rounds, None)
}

/// [`shorten`], stopping its pulls at `deadline` (so a planner keeps to its budget).
pub(crate) fn shorten_until(path: &[Vector3<f64>], validity: &dyn Validity, rounds: usize, deadline: Option<Instant>) -> Vec<Vector3<f64>> {
    let late = || deadline.is_some_and(|d| Instant::now() >= d);
    let mut best = shortcut(path, validity);
    if best.len() < 3 {
        return best;
    }
    let mut work = best.clone();
    for round in 0..rounds {
        let len = path_length(&work);
        let pieces = (work.len() * 2).min(32);
        work = subdivide(&work, len / pieces as f64, validity);
        for _ in 0..24 {
            if pull_sweep(&mut work, validity) < 1e-7 * len || late() {
                break;
            }
        }
        if round > 0 {
            let mut step = len / 40.0;
            while step > 2e-4 && !late() {
                for _ in 0..4 {
                    let gained = pattern_sweep(&mut work, validity, step) + pull_sweep(&mut work, validity);
                    if gained < 1e-9 * len {
                        break;
                    }
                }
                step /= 2.0;
            }
        }
        if round == 0 {
            // Wrap early: the pattern moves of the later rounds then have less to do.
            wrap(&mut work, validity, len, &late);
        }
        work = shortcut(&work, validity);
        if path_length(&work) < path_length(&best) {
            best = work.clone();
        }
        if work.len() < 3 || late() {
            break;
        }
    }
    // The last shortcuts leave free corners where they joined wrapped pieces:
    // wrap those too.
    let len = path_length(&best);
    let mut work = best.clone();
    wrap(&mut work, validity, len, &late);
    if path_length(&work) < path_length(&best) {
        best = work;
    }
    best
}

/// Corner-cutting sweeps, each followed by midpoint pulls, until they gain
/// little (relative to `len`) or time is up.
fn wrap(work: &mut Vec<Vector3<f64>>, validity: &dyn Validity, len: f64, late: &dyn Fn() -> bool) {
    for _ in 0..CUT_ROUNDS {
        if late() || cut_sweep(work, validity, 1e-6 * len) < 1e-6 * len {
            break;
        }
        for _ in 0..8 {
            if pull_sweep(work, validity) < 1e-7 * len || late() {
                break;
            }
        }
    }
}
