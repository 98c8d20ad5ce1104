//! Lazy A* over the tangent graph of a disc robot among footprints: the exact
//! shortest path, found without building the graph.
//!
//! A search state is a tangent point: the robot arrives on a circle (a grown
//! corner or disc) along a tangent and goes on round it in one sense. Expanding
//! a state generates the tangents that leave its circle in that sense towards
//! the circles near it, skipping the ones a nearer footprint provably hides
//! (seen from a corner, a footprint nearer than a tangent point whose angular
//! extent covers the tangent's direction blocks it); edges are collision-checked
//! only when popped. The heuristic is the straight distance to the goal. A first
//! search with the heuristic weighted finds a path fast; its length bounds the
//! exact search that follows (nothing that cannot beat it is generated: whole
//! blocks of the grid are skipped), which stops when the queue's least f reaches
//! the best length: that path is the optimum. If the deadline comes first, the
//! best path so far is returned, marked not proven optimal.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashSet};
use std::f64::consts::TAU;
use std::hash::{BuildHasherDefault, Hasher};
use std::time::Instant;

use super::floor_index::{Circle, FloorIndex, Scratch, EPS};
use super::footprint::{Footprint, P2};

/// Angular slack of the cone prefilter (the exact point test decides).
const CONE_TOL: f64 = 1e-3;
/// Occluders' angular extents are shrunk by this, so "hidden" is strict.
const SHRINK: f64 = 1e-7;

/// A multiplicative hash for the search's integer keys.
#[derive(Default)]
struct KeyHasher(u64);
impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, _: &[u8]) {
        unreachable!("only u64 keys")
    }
    fn write_u64(&mut self, k: u64) {
        self.0 = (k ^ (k >> 29)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}
type Build = BuildHasherDefault<KeyHasher>;

/// How a search ended.
#[derive(Debug, Clone)]
pub(crate) struct Found {
    /// The path's points (arcs as circumscribed pieces), start to goal.
    pub(crate) points: Vec<P2>,
    /// Its exact length (arcs as arcs).
    pub(crate) cost: f64,
    /// No shorter path exists.
    pub(crate) optimal: bool,
}

#[derive(Debug, Clone)]
pub(crate) struct Outcome {
    pub(crate) found: Option<Found>,
    /// The deadline ended the search.
    pub(crate) timed_out: bool,
    pub(crate) expansions: usize,
}

/// A closed state: the robot is at `point` on circle `circle`, going round it in sense `sense`.
#[derive(Debug, Clone, Copy)]
struct Node {
    circle: u32,
    sense: f64,
    point: P2,
    angle: f64,
    g: f64,
    parent: u32,
    /// The arc on the parent's circle before the tangent: start angle, signed sweep, end point.
    arc_from: f64,
    arc_sweep: f64,
    depart: P2,
}

/// The tangent from circle (a, ra) left in sense `sa` to circle (b, rb) reached in sense `sb`:
/// the unit normal `w` (the departure point is `a + ra·sa·w`, the arrival `b + rb·sb·w`).
fn tangent(a: P2, ra: f64, sa: f64, b: P2, rb: f64, sb: f64) -> Option<P2> {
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

fn angle_of(v: P2) -> f64 {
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
        self.union.splice(i..j, [(a, b)]);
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
        let from = from.rem_euclid(TURN);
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

/// The first search's heuristic weight: measured on random 1,000- and 3,000-obstacle
/// yards, 1.2–1.4 gives the tightest bound for its cost (3 is twice as slow overall).
const GREEDY_WEIGHT: f64 = 1.3;

/// The shortest path from `start` to `goal`: a greedy search first (A* with the
/// heuristic weighted), whose path bounds the exact search that follows.
pub(crate) fn shortest(index: &FloorIndex, start: P2, goal: P2, deadline: Option<Instant>) -> Outcome {
    let mut greedy = Search::new(index, start, goal);
    greedy.weight = GREEDY_WEIGHT;
    let first = greedy.run(deadline);
    let Some(path) = first.found.clone() else { return first };
    if first.timed_out {
        return Outcome { found: Some(path), ..first };
    }
    let mut exact = Search::new(index, start, goal);
    exact.bound = path.cost;
    let second = exact.run(deadline);
    let expansions = first.expansions + second.expansions;
    match second.found {
        Some(better) if better.cost < path.cost => Outcome { found: Some(better), expansions, ..second },
        _ => Outcome { found: Some(Found { optimal: !second.timed_out, ..path }), expansions, ..second },
    }
}

/// The search of one query.
struct Search<'a> {
    index: &'a FloorIndex,
    start: P2,
    goal: P2,
    scratch: Scratch,
    seen: Scratch,
    nodes: Vec<Node>,
    /// Unchecked edges by (f, g, slot in `waiting`), least first; f and g are never
    /// negative, so their bit patterns sort as they do.
    heap: BinaryHeap<Reverse<(u64, u64, u32)>>,
    waiting: Vec<(u64, Node)>,
    closed: HashSet<u64, Build>,
    shadows: Shadows,
    incumbent: Option<(f64, Node)>,
    /// The queue is ordered by g + weight·h; above 1 the search stops at its first path.
    weight: f64,
    /// A known path's length: nothing as long is worth looking at.
    bound: f64,
    list: Vec<u32>,
    found: Vec<Node>,
}

const START: u32 = u32::MAX - 1;
const GOAL: u32 = u32::MAX;

impl<'a> Search<'a> {
    fn new(index: &'a FloorIndex, start: P2, goal: P2) -> Search<'a> {
        Search {
            index,
            start,
            goal,
            scratch: Scratch::default(),
            seen: Scratch::default(),
            nodes: Vec::new(),
            heap: BinaryHeap::new(),
            waiting: Vec::new(),
            closed: HashSet::default(),
            shadows: Shadows::default(),
            incumbent: None,
            weight: 1.0,
            bound: f64::INFINITY,
            list: Vec::new(),
            found: Vec::new(),
        }
    }

    fn circle(&self, id: u32) -> Circle {
        match id {
            START => Circle::round(self.start, 0.0, u32::MAX),
            GOAL => Circle::round(self.goal, 0.0, u32::MAX),
            i => self.index.circles[i as usize],
        }
    }

    /// The length a new path must beat.
    fn limit(&self) -> f64 {
        self.incumbent.map_or(self.bound, |(c, _)| c.min(self.bound))
    }

    /// Runs until the optimum is proven (or, weighted, a path is found), the graph
    /// is exhausted or `deadline` passes.
    fn run(mut self, deadline: Option<Instant>) -> Outcome {
        let start = Node { circle: START, sense: 1.0, point: self.start, angle: 0.0, g: 0.0, parent: u32::MAX, arc_from: 0.0, arc_sweep: 0.0, depart: self.start };
        self.nodes.push(start);
        self.expand(0);
        let mut pops = 0usize;
        let mut timed_out = false;
        while let Some(Reverse((f_bits, _, slot))) = self.heap.pop() {
            if self.weight > 1.0 && self.incumbent.is_some() {
                break;
            }
            if self.weight == 1.0 && f64::from_bits(f_bits) >= self.limit() - 1e-12 {
                break;
            }
            pops += 1;
            if pops.is_multiple_of(16) && deadline.is_some_and(|d| Instant::now() >= d) {
                timed_out = true;
                break;
            }
            let (key, node) = self.waiting[slot as usize];
            if node.g + (self.goal - node.point).norm() >= self.limit() || self.closed.contains(&key) || !self.edge_valid(&node) {
                continue;
            }
            self.closed.insert(key);
            self.nodes.push(node);
            self.expand(self.nodes.len() - 1);
        }
        let expansions = self.nodes.len();
        let optimal = !timed_out && self.weight == 1.0;
        let found = self.incumbent.map(|(cost, last)| Found { points: self.route(&last), cost, optimal });
        Outcome { found, timed_out, expansions }
    }

    /// Checks the edge into `n` from its parent: the arc, the departure point, the tangent, the arrival.
    fn edge_valid(&mut self, n: &Node) -> bool {
        let idx = self.index;
        if n.circle != GOAL && !idx.point_free(n.point) {
            return false;
        }
        let parent = self.nodes[n.parent as usize];
        if n.arc_sweep != 0.0 && !idx.point_free(n.depart) {
            return false;
        }
        if !idx.segment_free(n.depart, n.point, None, &mut self.scratch) {
            return false;
        }
        n.arc_sweep == 0.0 || self.arc_free(&self.circle(parent.circle), n.arc_from, n.arc_sweep)
    }

    fn arc_free(&mut self, c: &Circle, from: f64, sweep: f64) -> bool {
        let idx = self.index;
        let mid = from + sweep / 2.0;
        let mid_point = c.centre + P2::new(mid.cos(), mid.sin()) * c.radius;
        if idx.footprints[c.owner as usize].point_distance(mid_point) < idx.radius - EPS {
            return false;
        }
        let mut prev = c.centre + P2::new(from.cos(), from.sin()) * c.radius;
        let end = from + sweep;
        let last = c.centre + P2::new(end.cos(), end.sin()) * c.radius;
        for p in super::footprint::arc_vertices(c.centre, c.radius, from, sweep).into_iter().chain([last]) {
            if !idx.segment_free(prev, p, Some(c.owner), &mut self.scratch) {
                return false;
            }
            prev = p;
        }
        true
    }

    /// The path's points up to the goal, entering it by `last`.
    fn route(&self, last: &Node) -> Vec<P2> {
        let mut chain = vec![*last];
        let mut at = last.parent;
        while at != u32::MAX {
            let n = self.nodes[at as usize];
            chain.push(n);
            at = n.parent;
        }
        chain.reverse();
        let mut out = vec![self.start];
        let push = |p: P2, out: &mut Vec<P2>| {
            if (p - out[out.len() - 1]).norm() > 1e-9 {
                out.push(p);
            }
        };
        for w in chain.windows(2) {
            let (parent, n) = (w[0], w[1]);
            if n.arc_sweep != 0.0 {
                let c = self.circle(parent.circle);
                for p in super::footprint::arc_vertices(c.centre, c.radius, n.arc_from, n.arc_sweep) {
                    push(p, &mut out);
                }
                push(n.depart, &mut out);
            }
            push(n.point, &mut out);
        }
        out
    }

    /// A candidate edge from node `from` (on circle `a`) to circle `b_id` in sense `sb`,
    /// unless a cone or `hidden` (given the arrival point) rules it out.
    #[allow(clippy::too_many_arguments)]
    fn candidate(&self, parent: u32, from: &Node, a: &Circle, b_id: u32, b: &Circle, sb: f64, hidden: impl Fn(P2) -> bool) -> Option<Node> {
        let w = tangent(a.centre, a.radius, from.sense, b.centre, b.radius, sb)?;
        let (na, nb) = (w * from.sense, w * sb);
        if (a.radius > 0.0 && !a.in_cone(na, CONE_TOL)) || (b.radius > 0.0 && !b.in_cone(nb, CONE_TOL)) {
            return None;
        }
        let arrive = b.centre + nb * b.radius;
        if from.g + (arrive - from.point).norm() + (self.goal - arrive).norm() >= self.limit() || hidden(arrive) {
            return None;
        }
        let (mut arc_from, mut arc_sweep, mut depart) = (0.0, 0.0, from.point);
        let mut len = 0.0;
        if a.radius > 0.0 {
            let mut sweep = from.sense * (angle_of(na) - from.angle);
            if sweep < 0.0 {
                sweep += TAU;
            }
            if !(1e-12..=TAU - 1e-12).contains(&sweep) {
                sweep = 0.0;
            }
            if sweep > 0.0 {
                arc_from = from.angle;
                arc_sweep = sweep * from.sense;
                depart = a.centre + na * a.radius;
                len = a.radius * sweep;
            }
        }
        // The arrival angle is worked out only if the node is expanded.
        let angle = f64::NAN;
        len += (arrive - depart).norm();
        Some(Node { circle: b_id, sense: sb, point: arrive, angle, g: from.g + len, parent, arc_from, arc_sweep, depart })
    }

    fn key(from: &Node, to: &Node) -> u64 {
        let bit = |s: f64| (s < 0.0) as u64;
        ((from.circle as u64) << 33) ^ ((to.circle as u64) << 2) ^ (bit(from.sense) << 1) ^ bit(to.sense)
    }

    fn offer(&mut self, n: Node, from: &Node) {
        let h = (self.goal - n.point).norm();
        if n.g + h >= self.limit() {
            return;
        }
        let f = n.g + self.weight * h;
        let key = Self::key(from, &n);
        // No "best g per state" pruning here: two edges into one state differ in the arc
        // before them, so the cheaper may turn out blocked when checked.
        if self.closed.contains(&key) {
            return;
        }
        self.heap.push(Reverse((f.to_bits(), n.g.to_bits(), self.waiting.len() as u32)));
        self.waiting.push((key, n));
    }

    /// Generates the tangents leaving node `i` (the last node pushed).
    fn expand(&mut self, i: usize) {
        let a = self.circle(self.nodes[i].circle);
        if a.radius > 0.0 {
            self.nodes[i].angle = angle_of(self.nodes[i].point - a.centre);
        }
        let from = self.nodes[i];
        let idx = self.index;
        // The goal, checked at once: a valid path to it is the incumbent.
        let goal_circle = self.circle(GOAL);
        if let Some(n) = self.candidate(i as u32, &from, &a, GOAL, &goal_circle, 1.0, |_| false)
            && self.incumbent.is_none_or(|(c, _)| n.g < c)
            && self.edge_valid(&n)
        {
            self.incumbent = Some((n.g, n));
        }
        // Seen from the circle's centre, nearer footprints hide farther tangent points: the
        // departure point is within `a.radius` of the centre, so an occluder counts only
        // where it is deeper than `a.radius - radius` (eroded by that much).
        let erode = (a.radius - idx.radius).max(0.0);
        let limit = self.limit();
        let view = a.centre;
        let max_far = (idx.hi - idx.lo).norm() + 1.0;
        self.shadows.clear((0.25 * idx.radius / max_far).min(5e-7));
        self.seen.next_round(idx.footprints.len());
        let (cx, cy) = idx.cell_of(view);
        let rings = idx.nx.max(idx.ny);
        for k in 0..=rings {
            let reach = (k as f64 - 1.0) * idx.cell - 1e-6;
            self.shadows.promote(reach);
            // Every point of this ring and beyond is too far: |q - x| + |q - goal| >= 2 |q - x| - |x - goal|.
            let ring_near = (k as f64 - 1.0) * idx.cell - a.radius;
            if self.shadows.covers_all() || 2.0 * ring_near - (self.goal - from.point).norm() >= limit - from.g {
                break;
            }
            self.list.clear();
            let (seen, list, shadows) = (&mut self.seen, &mut self.list, &self.shadows);
            // A tangent point q costs at least g + |q - x| + |q - goal|: blocks that cannot beat the limit are skipped.
            let (x, goal, slack) = (from.point, self.goal, limit - from.g);
            let skip = |lo: P2, hi: P2| box_distance(x, lo, hi) + box_distance(goal, lo, hi) >= slack || block_hidden(shadows, view, lo, hi);
            ring_cells(cx, cy, k, idx.nx, idx.ny, &mut |x0, y0, x1, y1| {
                visit_cells(idx, &skip, (x0, y0, x1, y1), &mut |ix, iy| {
                    for &f in idx.cell_items(ix, iy) {
                        if seen.first_visit(f) {
                            list.push(f);
                        }
                    }
                })
            });
            if self.list.is_empty() {
                continue;
            }
            let list = std::mem::take(&mut self.list);
            let mut found = std::mem::take(&mut self.found);
            for &f in &list {
                let fp = &idx.footprints[f as usize];
                let (glo, ghi) = idx.grown_box(f);
                if box_distance(from.point, glo, ghi) + box_distance(self.goal, glo, ghi) >= limit - from.g {
                    continue;
                }
                let seen_as = extent(fp, view, 0.0);
                if let Some((from, width, _, near)) = seen_as {
                    // Wholly behind nearer footprints, grown by the radius: none of its
                    // tangents is clear (a disc of the radius at distance d spans at most
                    // asin(radius / d) either side; pseudo-angles change no faster than radians).
                    if near > idx.radius * 1.01 {
                        let grow = (idx.radius / near).asin() + 1e-9;
                        if self.shadows.hides_all(from - grow, width + 2.0 * grow) {
                            continue;
                        }
                    }
                }
                if let Some((from, width, far, _)) = if erode > 0.0 { extent(fp, view, erode) } else { seen_as } {
                    self.shadows.pending.push((from, width, far));
                }
                let shadows = &self.shadows;
                let hidden = |p: P2| shadows.hides(pseudo(p - view)) && (p - view).norm() > reach;
                found.clear();
                for b_id in idx.first[f as usize]..idx.first[f as usize + 1] {
                    if b_id == from.circle {
                        continue;
                    }
                    let b = idx.circles[b_id as usize];
                    for sb in [1.0, -1.0] {
                        found.extend(self.candidate(i as u32, &from, &a, b_id, &b, sb, hidden));
                    }
                }
                for &n in &found {
                    self.offer(n, &from);
                }
            }
            self.found = found;
            self.list = list;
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
fn box_distance(p: P2, lo: P2, hi: P2) -> f64 {
    (lo - p).sup(&(p - hi)).sup(&P2::zeros()).norm()
}

/// Whether the block `lo..hi` is wholly hidden seen from `view`.
fn block_hidden(shadows: &Shadows, view: P2, lo: P2, hi: P2) -> bool {
    if shadows.union.is_empty() {
        return false;
    }
    let corners = [lo, P2::new(hi.x, lo.y), hi, P2::new(lo.x, hi.y)];
    span(&corners, view).is_some_and(|(from, width)| shadows.hides_all(from, width))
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
fn extent(f: &Footprint, v: P2, erode: f64) -> Option<(f64, f64, f64, f64)> {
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
            Some((lo, (hi - lo).rem_euclid(TURN), d + r, d - r))
        }
        Footprint::Polygon(p) if p.len() >= 3 => {
            let eroded;
            let p: &[P2] = if erode > 0.0 {
                eroded = erode_polygon(p, erode)?;
                &eroded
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
fn erode_polygon(p: &[P2], e: f64) -> Option<Vec<P2>> {
    let n = p.len();
    let inward = |i: usize| {
        let d = (p[(i + 1) % n] - p[i]).normalize();
        P2::new(-d.y, d.x)
    };
    let out: Vec<P2> = (0..n)
        .map(|i| {
            let (a, b) = (inward((i + n - 1) % n), inward(i));
            p[i] + (a + b) * (e / (1.0 + a.dot(&b)).max(1e-12))
        })
        .collect();
    let keeps = (0..n).all(|i| (out[(i + 1) % n] - out[i]).dot(&(p[(i + 1) % n] - p[i])) > 1e-12);
    keeps.then_some(out)
}
