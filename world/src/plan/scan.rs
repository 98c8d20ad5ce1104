//! What a circle of the tangent graph sees: the tangents that leave it towards
//! the circles around it, found by walking the floor index's grid in rings
//! outwards from its centre and skipping what nearer footprints provably hide
//! (seen from the centre, a footprint nearer than a tangent point whose angular
//! extent covers the tangent's direction blocks it), what cannot beat a length
//! bound, and what arrives or leaves where footprints merge (`free_arcs`).
//! Besides the footprints, three things hide directions: a corner's own footprint
//! (no tangent leaves into it), the robot box's walls (beyond them nothing counts)
//! and the reach ellipse (beyond it nothing can beat the bound), so a scan ends as
//! soon as every direction is hidden. A ring's occluders are all found before its
//! tangents are generated, and each tangent point is tested against them one by
//! one as well as against the merged shadows of the nearer rings.
//! Edges are not collision-checked here: the search checks them when it pops them.

use super::floor_index::{Circle, FloorIndex, Scratch};
use super::footprint::{Footprint, P2};

/// Angular slack of the cone prefilter (the exact point test decides).
pub(crate) const CONE_TOL: f64 = 1e-3;
/// Occluders' angular extents are shrunk by this, so "hidden" is strict.
const SHRINK: f64 = 1e-7;

/// A tangent leaving a circle in sense `sa` for circle `to`, reached in sense `sb`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Succ {
    pub(crate) to: u32,
    pub(crate) sa: f64,
    pub(crate) sb: f64,
    /// The tangent's unit normal (see [`tangent`]).
    pub(crate) w: P2,
    /// The angle of the departure point on the circle it leaves.
    pub(crate) depart_angle: f64,
}

/// Which tangent points are worth generating: those `q` with
/// `|q - x| + |q - goal| < slack` (a path through `q` could beat the bound).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Reach {
    pub(crate) x: P2,
    pub(crate) goal: P2,
    pub(crate) slack: f64,
}

/// Scratch space of the scans of one search.
#[derive(Default)]
pub(crate) struct Scanner {
    shadows: Shadows,
    seen: Scratch,
    list: Vec<u32>,
    /// The footprints of the ring whose tangents are generated.
    keep: Vec<u32>,
    eroded: Vec<P2>,
}

impl Scanner {
    /// Appends to `out` the tangents that leave circle `a_id` (`a`) in the senses
    /// `senses` and arrive, in either sense, on the circles the scan finds, unless a
    /// cone, a merged footprint, a nearer footprint or `reach` rules them out.
    pub(crate) fn scan(&mut self, idx: &FloorIndex, a_id: u32, a: &Circle, senses: &[f64], reach: &Reach, out: &mut Vec<Succ>) {
        // Seen from the circle's centre, nearer footprints hide farther tangent points: the
        // departure point is within `a.radius` of the centre, so an occluder counts only
        // where it is deeper than `a.radius - radius` (eroded by that much).
        let erode = (a.radius - idx.radius).max(0.0);
        let view = a.centre;
        let max_far = (idx.hi - idx.lo).norm() + 1.0;
        self.shadows.clear((0.25 * idx.radius / max_far).min(5e-7));
        self.seen.next_round(idx.footprints.len());
        if !a.full {
            self.shadows.seed_own_wedge(a);
        }
        let (cx, cy) = idx.cell_of(view);
        let rings = idx.nx.max(idx.ny);
        let Reach { x, goal, slack } = *reach;
        let x_goal = (goal - x).norm();
        for k in 0..=rings {
            let ring_reach = (k as f64 - 1.0) * idx.cell - 1e-6;
            self.shadows.promote(ring_reach);
            self.shadows.walls(view, idx.lo, idx.hi, ring_reach);
            if x == view {
                self.shadows.out_of_reach(view, goal, slack, ring_reach);
            }
            // Every point of this ring and beyond is too far: |q - x| + |q - goal| >= 2 |q - x| - |x - goal|,
            // and |q - x| >= (k - 1)·cell - |x - view|.
            let ring_near = (k as f64 - 1.0) * idx.cell - (x - view).norm();
            if self.shadows.covers_all() || 2.0 * ring_near - x_goal >= slack {
                break;
            }
            self.list.clear();
            let (seen, list, shadows) = (&mut self.seen, &mut self.list, &self.shadows);
            let skip = |lo: P2, hi: P2| box_distance(x, lo, hi) + box_distance(goal, lo, hi) >= slack || block_hidden(shadows, view, lo, hi);
            ring_cells(cx, cy, k, idx.nx, idx.ny, &mut |x0, y0, x1, y1| {
                visit_cells(idx, &skip, (x0, y0, x1, y1), &mut |ix, iy| {
                    for &f in idx.exposed_cell_items(ix, iy) {
                        if seen.first_visit(f) {
                            list.push(f);
                        }
                    }
                })
            });
            // First the ring's occluders (so each tangent point below is tested against all
            // of them), then its tangents.
            self.keep.clear();
            for &f in &self.list {
                let fp = &idx.footprints[f as usize];
                let (glo, ghi) = idx.grown_box(f);
                if box_distance(x, glo, ghi) + box_distance(goal, glo, ghi) >= slack {
                    continue;
                }
                let seen_as = extent(fp, view, 0.0, &mut self.eroded);
                if let Some((from, width, _, near)) = seen_as {
                    // Wholly behind nearer footprints, grown by the radius: none of its
                    // tangents is clear (a disc of the radius at distance d spans at most
                    // asin(radius / d) either side; pseudo-angles change no faster than radians).
                    if near > idx.radius * 1.01 && !self.shadows.union.is_empty() {
                        let grow = (idx.radius / near).asin() + 1e-9;
                        if self.shadows.hides_all(from - grow, width + 2.0 * grow) {
                            continue;
                        }
                    }
                }
                if let Some((from, width, far)) = if erode > 0.0 { extent(fp, view, erode, &mut self.eroded) } else { seen_as }.map(|e| (e.0, e.1, e.2)) {
                    self.shadows.pending.push((from, width, far));
                }
                self.keep.push(f);
            }
            let shadows = &self.shadows;
            for &f in &self.keep {
                for b_id in idx.first[f as usize]..idx.first[f as usize + 1] {
                    let b = &idx.circles[b_id as usize];
                    if b_id == a_id || b.buried {
                        continue;
                    }
                    // `tangent` for the four senses, sharing the centres' distance.
                    let d = b.centre - a.centre;
                    let dist = d.norm();
                    if dist < 1e-12 {
                        continue;
                    }
                    let u = d / dist;
                    let perp = P2::new(-u.y, u.x);
                    for &sa in senses {
                        for sb in [1.0, -1.0] {
                            let k = (a.radius * sa - b.radius * sb) / dist;
                            if k.abs() > 1.0 {
                                continue;
                            }
                            let w = u * k - perp * (1.0 - k * k).max(0.0).sqrt();
                            let (na, nb) = (w * sa, w * sb);
                            if (a.radius > 0.0 && !a.in_cone(na, CONE_TOL)) || !b.in_cone(nb, CONE_TOL) {
                                continue;
                            }
                            // Arriving or leaving where another grown footprint covers the circle.
                            if idx.blocked_towards(b, nb) || (a.radius > 0.0 && idx.blocked_towards(a, na)) {
                                continue;
                            }
                            let q = b.centre + nb * b.radius;
                            if (q - x).norm() + (goal - q).norm() >= slack {
                                continue;
                            }
                            let d = q - view;
                            let (dir, dist) = (pseudo(d), d.norm());
                            if (shadows.hides(dir) && dist > ring_reach) || shadows.pending_hides(dir, dist) {
                                continue;
                            }
                            let depart_angle = if a.radius > 0.0 { angle_of(na) } else { 0.0 };
                            out.push(Succ { to: b_id, sa, sb, w, depart_angle });
                        }
                    }
                }
            }
        }
    }
}

/// The tangent from circle (a, ra) left in sense `sa` to circle (b, rb) reached in sense `sb`:
/// the unit normal `w` (the departure point is `a + ra·sa·w`, the arrival `b + rb·sb·w`).
pub(crate) fn tangent(a: P2, ra: f64, sa: f64, b: P2, rb: f64, sb: f64) -> Option<P2> {
    let d = b - a;
    let dist = d.norm();
    if dist < 1e-12 {
        return None;
    }
    let k = (ra * sa - rb * sb) / dist;
    if k.abs() > 1.0 {
        return None;
    }
    let h = (1.0 - k * k).max(0.0).sqrt();
    let u = d / dist;
    let perp = P2::new(-u.y, u.x);
    Some(u * k - perp * h)
}

pub(crate) fn angle_of(v: P2) -> f64 {
    v.y.atan2(v.x)
}


/// A pseudo-angle of direction `v` in [0, 4): monotone in the true angle, a
/// quarter turn per unit, at most twice as steep as radians (so slacks in
/// radians are kept by halving them).
fn pseudo(v: P2) -> f64 {
    let s = v.x.abs() + v.y.abs();
    if s == 0.0 {
        return 0.0;
    }
    let t = v.y / s;
    if v.x >= 0.0 {
        if t >= 0.0 { t } else { 4.0 + t }
    } else {
        2.0 - t
    }
}

const TURN: f64 = 4.0;

/// `a` taken into [0, TURN) (`rem_euclid` without the division, for values within a turn or two of it).
#[inline]
fn wrap(mut a: f64) -> f64 {
    if a.is_nan() || a.abs() >= 16.0 * TURN {
        return a.rem_euclid(TURN);
    }
    while a >= TURN {
        a -= TURN;
    }
    while a < 0.0 {
        a += TURN;
    }
    a
}
/// How much the own footprint's wedge is shrunk (pseudo-angle; a pseudo-angle turns
/// at most one unit per radian, so this is at least as many radians): well over the
/// cone's tolerance.
const WEDGE_SLACK: f64 = 4.0 * CONE_TOL;

/// Directions (pseudo-angles) that nearer footprints hide, merged; and the
/// occluders not yet counted, with the distance beyond which they hide.
#[derive(Default)]
struct Shadows {
    /// (from, width, far).
    pending: Vec<(f64, f64, f64)>,
    /// Disjoint, sorted, within [0, TURN].
    union: Vec<(f64, f64)>,
    /// The gap below which two shadows count as one (a ray through it grazes a corner).
    gap: f64,
}

impl Shadows {
    fn clear(&mut self, gap: f64) {
        self.pending.clear();
        self.union.clear();
        self.gap = gap;
    }

    fn insert(&mut self, mut a: f64, mut b: f64) {
        // Intervals [a, b] that overlap or nearly touch the new one are merged into it.
        let i = self.union.partition_point(|s| s.1 + self.gap < a);
        let mut j = i;
        while j < self.union.len() && self.union[j].0 <= b + self.gap {
            a = a.min(self.union[j].0);
            b = b.max(self.union[j].1);
            j += 1;
        }
        if j == i {
            self.union.insert(i, (a, b));
        } else {
            self.union[i] = (a, b);
            self.union.drain(i + 1..j);
        }
    }

    /// Hides the directions into the circle's own footprint (seen from its corner),
    /// shrunk by [`WEDGE_SLACK`] on either side. No tangent leaving the circle ends
    /// there: its departure normal `n` is in the corner's cone (up to [`CONE_TOL`]), so
    /// a tangent point `q` has `(q - centre)·n = radius > 0`, while every direction of
    /// the wedge has a negative dot product with `n`.
    fn seed_own_wedge(&mut self, a: &Circle) {
        // The edges leaving the corner: along the next edge (the cone's end normal turned
        // a quarter left) and back along the previous one (its start normal turned right).
        let from = pseudo(P2::new(-a.cone_to.y, a.cone_to.x)) + WEDGE_SLACK;
        let to = pseudo(P2::new(a.cone_from.y, -a.cone_from.x)) - WEDGE_SLACK;
        let width = wrap(to - from);
        if width <= 0.0 || width >= 2.0 {
            return;
        }
        let from = wrap(from);
        if from + width <= TURN {
            self.insert(from, from + width);
        } else {
            self.insert(from, TURN);
            self.insert(0.0, from + width - TURN);
        }
    }

    /// Hides the directions in which a ray from `view` has left the box `lo..hi`
    /// (grown by a micrometre) within `reach`: beyond `reach` they are outside it for
    /// good, and no tangent point is outside the box.
    fn walls(&mut self, view: P2, lo: P2, hi: P2, reach: f64) {
        if reach <= 0.0 {
            return;
        }
        let (lo, hi) = (lo - P2::repeat(1e-6), hi + P2::repeat(1e-6));
        let walls = [(hi.x - view.x, P2::x()), (view.x - lo.x, -P2::x()), (hi.y - view.y, P2::y()), (view.y - lo.y, -P2::y())];
        for (d, n) in walls {
            if d <= 0.0 || d >= reach {
                continue;
            }
            // The directions u with u·n > d / reach.
            let (c, s) = (d / reach, (1.0 - (d / reach).powi(2)).sqrt());
            let perp = P2::new(-n.y, n.x);
            let from = pseudo(n * c - perp * s) + 2.0 * self.gap;
            let width = wrap(pseudo(n * c + perp * s) - from) - 2.0 * self.gap;
            if width <= 0.0 || width >= 2.0 {
                continue;
            }
            self.insert_wrapped(from, width);
        }
    }

    /// Hides the directions in which every point beyond `reach` from `view` is out of
    /// the reach ellipse `|q - view| + |q - goal| < slack`: at angle θ from the goal's
    /// direction the ellipse ends at distance (s² - h²) / (2 (s - h cos θ)) (h the
    /// distance to the goal), so beyond `reach` the directions with
    /// cos θ <= (s - (s² - h²) / (2 reach)) / h are out of reach: an interval round
    /// the direction away from the goal.
    fn out_of_reach(&mut self, view: P2, goal: P2, slack: f64, reach: f64) {
        let to_goal = goal - view;
        let h = to_goal.norm();
        // A hair more slack, so rounding never hides a point in reach.
        let s = slack * (1.0 + 1e-9) + 1e-6;
        if reach <= 0.0 || h < 1e-6 || !s.is_finite() || s <= h {
            return;
        }
        let c0 = (s - (s * s - h * h) / (2.0 * reach)) / h;
        if c0 <= -1.0 {
            return;
        }
        let c0 = c0.min(1.0);
        let u = to_goal / h;
        let perp = P2::new(-u.y, u.x);
        let sin0 = (1.0 - c0 * c0).max(0.0).sqrt();
        // Counter-clockwise from angle acos(c0) through the backward direction to -acos(c0),
        // in two halves (each less than half a turn).
        let (first, back, last) = (u * c0 + perp * sin0, -u, u * c0 - perp * sin0);
        for (a, b) in [(first, back), (back, last)] {
            let from = pseudo(a) + 2.0 * self.gap;
            let width = wrap(pseudo(b) - pseudo(a)) - 4.0 * self.gap;
            if width > 0.0 && width < 2.0 + 1e-9 {
                self.insert_wrapped(from, width);
            }
        }
    }

    /// Adds (from, width) to the union, split where it wraps past a full turn.
    fn insert_wrapped(&mut self, from: f64, width: f64) {
        let from = wrap(from);
        if from + width <= TURN {
            self.insert(from, from + width);
        } else {
            self.insert(from, TURN);
            self.insert(0.0, from + width - TURN);
        }
    }

    /// Counts the occluders nearer than `reach`.
    fn promote(&mut self, reach: f64) {
        let mut k = 0;
        while k < self.pending.len() {
            let (from, width, far) = self.pending[k];
            if far >= reach {
                k += 1;
                continue;
            }
            self.pending.swap_remove(k);
            let (from, width) = (from + SHRINK, width - 2.0 * SHRINK);
            if width <= 0.0 {
                continue;
            }
            let from = if from >= TURN { from - TURN } else { from };
            if from + width <= TURN {
                self.insert(from, from + width);
            } else {
                self.insert(from, TURN);
                self.insert(0.0, from + width - TURN);
            }
        }
    }

    fn covers_all(&self) -> bool {
        self.union.len() == 1 && self.union[0].0 <= self.gap && self.union[0].1 >= TURN - self.gap
    }

    /// Whether a point at pseudo-angle `a` and distance `dist` is behind an occluder
    /// not yet counted in the union: farther than its far point and strictly inside
    /// its angular extent (shrunk as the union's are), as the union's test.
    fn pending_hides(&self, a: f64, dist: f64) -> bool {
        self.pending.iter().any(|&(from, width, far)| {
            dist > far && width > 2.0 * SHRINK && {
                let rel = wrap(a - from - SHRINK);
                rel > 0.0 && rel < width - 2.0 * SHRINK
            }
        })
    }

    /// Whether pseudo-angle `a` is strictly inside the union.
    fn hides(&self, a: f64) -> bool {
        let i = self.union.partition_point(|s| s.0 <= a);
        i > 0 && a < self.union[i - 1].1
    }

    /// Whether the whole interval (from, width) is strictly inside the union.
    fn hides_all(&self, from: f64, width: f64) -> bool {
        if width >= TURN {
            return false;
        }
        let from = wrap(from);
        let covered = |a: f64, b: f64| {
            let i = self.union.partition_point(|s| s.0 < a);
            i > 0 && b < self.union[i - 1].1
        };
        if from + width <= TURN {
            covered(from, from + width)
        } else {
            covered(from, TURN - 1e-12) && self.union.first().is_some_and(|f| f.0 <= 0.0) && covered(1e-12, from + width - TURN)
        }
    }
}

/// Calls `f` with the rows and columns of cells (x0, y0, x1, y1) at Chebyshev
/// distance `k` from (cx, cy), clamped to the grid.
fn ring_cells(cx: usize, cy: usize, k: usize, nx: usize, ny: usize, f: &mut impl FnMut(usize, usize, usize, usize)) {
    let (cx, cy, k, nx, ny) = (cx as isize, cy as isize, k as isize, nx as isize, ny as isize);
    if k == 0 {
        f(cx as usize, cy as usize, cx as usize, cy as usize);
        return;
    }
    let (x0, x1) = ((cx - k).max(0), (cx + k).min(nx - 1));
    for y in [cy - k, cy + k] {
        if (0..ny).contains(&y) && x0 <= x1 {
            f(x0 as usize, y as usize, x1 as usize, y as usize);
        }
    }
    let (y0, y1) = ((cy - k + 1).max(0), (cy + k - 1).min(ny - 1));
    for x in [cx - k, cx + k] {
        if (0..nx).contains(&x) && y0 <= y1 {
            f(x as usize, y0 as usize, x as usize, y1 as usize);
        }
    }
}

/// Calls `f` for the cells of the block (x0, y0, x1, y1) that `skip` (given a
/// block's corners) does not rule out, halving the block until it is ruled out or one cell.
fn visit_cells(idx: &FloorIndex, skip: &impl Fn(P2, P2) -> bool, (x0, y0, x1, y1): (usize, usize, usize, usize), f: &mut impl FnMut(usize, usize)) {
    let lo = idx.origin + P2::new(x0 as f64, y0 as f64) * idx.cell;
    let hi = idx.origin + P2::new((x1 + 1) as f64, (y1 + 1) as f64) * idx.cell;
    if skip(lo, hi) {
        return;
    }
    if x0 == x1 && y0 == y1 {
        f(x0, y0);
    } else if x1 - x0 >= y1 - y0 {
        let m = (x0 + x1) / 2;
        visit_cells(idx, skip, (x0, y0, m, y1), f);
        visit_cells(idx, skip, (m + 1, y0, x1, y1), f);
    } else {
        let m = (y0 + y1) / 2;
        visit_cells(idx, skip, (x0, y0, x1, m), f);
        visit_cells(idx, skip, (x0, m + 1, x1, y1), f);
    }
}

/// Distance from `p` to the box `lo..hi` (0 inside).
pub(crate) fn box_distance(p: P2, lo: P2, hi: P2) -> f64 {
    (lo - p).sup(&(p - hi)).sup(&P2::zeros()).norm()
}

/// Whether the block `lo..hi` is wholly hidden seen from `view`.
fn block_hidden(shadows: &Shadows, view: P2, lo: P2, hi: P2) -> bool {
    if shadows.union.is_empty() {
        return false;
    }
    box_span(view, lo, hi).is_some_and(|(from, width)| shadows.hides_all(from, width))
}

/// The pseudo-angle interval (from, width) of the box `lo..hi` seen from `view`, by
/// its corners first and last counter-clockwise (found from where the box is: right
/// of, across or left of the view; above, across or below it). None if the view is
/// in the box or on its boundary.
fn box_span(view: P2, lo: P2, hi: P2) -> Option<(f64, f64)> {
    let (right, left, above, below) = (lo.x > view.x, hi.x < view.x, lo.y > view.y, hi.y < view.y);
    let (first, last) = match (right, left, above, below) {
        (true, _, true, _) => (P2::new(hi.x, lo.y), P2::new(lo.x, hi.y)),
        (true, _, _, true) => (lo, hi),
        (true, _, _, _) => (lo, P2::new(lo.x, hi.y)),
        (_, true, true, _) => (hi, lo),
        (_, true, _, true) => (P2::new(lo.x, hi.y), P2::new(hi.x, lo.y)),
        (_, true, _, _) => (hi, P2::new(hi.x, lo.y)),
        (_, _, true, _) => (P2::new(hi.x, lo.y), lo),
        (_, _, _, true) => (P2::new(lo.x, hi.y), hi),
        _ => return None,
    };
    let from = pseudo(first - view);
    let width = wrap(pseudo(last - view) - from);
    (width < 2.0 - 1e-9).then_some((from, width))
}

/// The pseudo-angle interval (from, width) of a convex point set seen from `v`
/// (none if it spans half a turn or more, e.g. when `v` is on it).
fn span(points: &[P2], v: P2) -> Option<(f64, f64)> {
    let base = pseudo(points[0] - v);
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for &q in points {
        if (q - v).norm_squared() < 1e-18 {
            return None;
        }
        let mut rel = pseudo(q - v) - base;
        if rel >= 2.0 {
            rel -= TURN;
        } else if rel < -2.0 {
            rel += TURN;
        }
        lo = lo.min(rel);
        hi = hi.max(rel);
    }
    if hi - lo >= 2.0 - 1e-9 {
        return None;
    }
    let from = base + lo;
    Some((if from < 0.0 { from + TURN } else { from }, hi - lo))
}

/// The directions (pseudo-angles from, width) in which footprint `f`, eroded by
/// `erode`, hides what lies beyond `far`, seen from `v`; and its nearest distance.
/// None when `v` is inside it or on its boundary, or nothing is left of it.
fn extent(f: &Footprint, v: P2, erode: f64, buf: &mut Vec<P2>) -> Option<(f64, f64, f64, f64)> {
    match f {
        Footprint::Disc { centre, radius } => {
            let r = radius - erode;
            let d = (centre - v).norm();
            if r <= 1e-9 || d <= r + 1e-9 {
                return None;
            }
            let u = (centre - v) / d;
            let (s, c) = (r / d, (1.0 - (r / d).powi(2)).sqrt());
            let perp = P2::new(-u.y, u.x);
            let (lo, hi) = (pseudo(u * c - perp * s), pseudo(u * c + perp * s));
            Some((lo, wrap(hi - lo), d + r, d - r))
        }
        // An axis-aligned box (as `Footprint::of` writes one), seen from outside.
        Footprint::Polygon(p) if erode == 0.0 && p.len() == 4 && p[0].y == p[1].y && p[1].x == p[2].x && p[2].y == p[3].y && p[3].x == p[0].x && p[0].x <= p[1].x && p[0].y <= p[3].y => {
            let (lo, hi) = (p[0], p[2]);
            if v.x >= lo.x - 1e-9 && v.x <= hi.x + 1e-9 && v.y >= lo.y - 1e-9 && v.y <= hi.y + 1e-9 {
                return None;
            }
            let (from, width) = box_span(v, lo, hi)?;
            let far = (v - lo).abs().sup(&(v - hi).abs()).norm();
            Some((from, width, far, box_distance(v, lo, hi)))
        }
        Footprint::Polygon(p) if p.len() >= 3 => {
            let p: &[P2] = if erode > 0.0 {
                if !erode_polygon(p, erode, buf) {
                    return None;
                }
                buf
            } else {
                p
            };
            let n = p.len();
            let cross = |a: P2, b: P2| a.x * b.y - a.y * b.x;
            let outside = (0..n).any(|i| cross(p[(i + 1) % n] - p[i], v - p[i]) < -1e-9 * (p[(i + 1) % n] - p[i]).norm());
            if !outside {
                return None;
            }
            let (from, width) = span(p, v)?;
            let far = p.iter().map(|q| (q - v).norm_squared()).fold(0.0, f64::max).sqrt();
            // A lower bound of the distance: to the bounding box.
            let (lo, hi) = p.iter().fold((p[0], p[0]), |(a, b), q| (a.inf(q), b.sup(q)));
            let near = box_distance(v, lo, hi);
            Some((from, width, far, near))
        }
        Footprint::Polygon(_) => None,
    }
}

/// A convex counter-clockwise polygon with every edge moved inwards by `e`, if no edge vanishes.
/// Written into `out`; false if an edge vanishes.
fn erode_polygon(p: &[P2], e: f64, out: &mut Vec<P2>) -> bool {
    let n = p.len();
    let inward = |i: usize| {
        let d = (p[(i + 1) % n] - p[i]).normalize();
        P2::new(-d.y, d.x)
    };
    out.clear();
    out.extend((0..n).map(|i| {
        let (a, b) = (inward((i + n - 1) % n), inward(i));
        p[i] + (a + b) * (e / (1.0 + a.dot(&b)).max(1e-12))
    }));
    (0..n).all(|i| (out[(i + 1) % n] - out[i]).dot(&(p[(i + 1) % n] - p[i])) > 1e-12)
}

