//! Lazy A* over the tangent graph of a disc robot among footprints: the exact
//! shortest path, found without building the graph.
//!
//! A search state is a tangent point: the robot arrives on a circle (a grown
//! corner or disc) along a tangent and goes on round it in one sense. Expanding
//! a state follows the tangents that leave its circle in that sense (found by
//! `scan` when the circle is first expanded, and kept for its later expansions:
//! they do not depend on where on the circle the robot arrived); edges are
//! collision-checked only when popped. Circles buried inside merged footprints
//! are never reached, and no tangent arrives or leaves where another grown
//! footprint covers its circle (`free_arcs`). The heuristic is the straight
//! distance to the goal. A first search with the heuristic weighted finds a
//! path fast; its length bounds the exact search that follows (nothing that
//! cannot beat it is generated: whole blocks of the grid are skipped), which
//! stops when the queue's least f reaches the best length: that path is the
//! optimum. If the deadline comes first, the best path so far is returned,
//! marked not proven optimal.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashSet};
use std::f64::consts::TAU;
use std::hash::{BuildHasherDefault, Hasher};
use std::time::Instant;

use super::floor_index::{Circle, FloorIndex, Scratch, EPS};
use super::footprint::P2;
use super::scan::{angle_of, tangent, Reach, Scanner, Succ, CONE_TOL};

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

/// The first search's heuristic weight. On random yards of 1,000 obstacles 1.1 is
/// the fastest overall: its path is within about 1 % of the optimum, and a tighter
/// bound narrows the exact search's scans more than the extra expansions cost.
const GREEDY_WEIGHT: f64 = 1.1;
/// The first search looks only for paths shorter than this many times the straight
/// line (plus a little), so its scans stay near the line; if it finds none, it is run again with no bound.
const GREEDY_GUESS: f64 = 1.2;

/// The shortest path from `start` to `goal`: a greedy search first (A* with the
/// heuristic weighted), whose path bounds the exact search that follows.
pub(crate) fn shortest(index: &FloorIndex, start: P2, goal: P2, deadline: Option<Instant>) -> Outcome {
    let mut greedy = Search::new(index, start, goal);
    greedy.weight = GREEDY_WEIGHT;
    greedy.bound = GREEDY_GUESS * (goal - start).norm() + 10.0 * index.radius;
    let mut first = greedy.run(deadline);
    if first.found.is_none() && !first.timed_out {
        // No path under the guess (or the weighted search missed it): no bound.
        let spent = first.expansions;
        greedy = Search::new(index, start, goal);
        greedy.weight = GREEDY_WEIGHT;
        first = greedy.run(deadline);
        first.expansions += spent;
    }
    let Some(path) = first.found.clone() else { return first };
    if first.timed_out {
        return Outcome { found: Some(path), ..first };
    }
    let mut exact = Search::new(index, start, goal);
    exact.bound = path.cost;
    // The first search scanned for any path shorter than its bound, which is at least
    // this one's: its tangents are valid here too (see `successors`).
    exact.succ_of = std::mem::take(&mut greedy.succ_of);
    exact.succ = std::mem::take(&mut greedy.succ);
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
    nodes: Vec<Node>,
    /// Unchecked edges by (f, g, slot in `waiting`), least first; f and g are never
    /// negative, so their bit patterns sort as they do.
    heap: BinaryHeap<Reverse<(u64, u64, u32)>>,
    waiting: Vec<(u64, Node)>,
    closed: HashSet<u64, Build>,
    incumbent: Option<(f64, Node)>,
    /// The queue is ordered by g + weight·h; above 1 the search stops at its first path.
    weight: f64,
    /// A known path's length: nothing as long is worth looking at.
    bound: f64,
    scanner: Scanner,
    /// Scratch space of the arc checks.
    near: Vec<u32>,
    /// The tangents of the circles expanded so far: `succ[succ_of[c].0..succ_of[c].1]`.
    succ_of: Vec<(u32, u32)>,
    succ: Vec<Succ>,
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
            nodes: Vec::new(),
            heap: BinaryHeap::new(),
            waiting: Vec::new(),
            closed: HashSet::default(),
            incumbent: None,
            weight: 1.0,
            bound: f64::INFINITY,
            scanner: Scanner::default(),
            near: Vec::new(),
            succ_of: vec![(u32::MAX, 0); index.circles.len()],
            succ: Vec::new(),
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
    fn run(&mut self, deadline: Option<Instant>) -> Outcome {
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
            if node.g + (self.goal - node.point).norm() >= self.limit() || self.closed.contains(&key) {
                continue;
            }
            if !self.edge_valid(&node) {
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
        if n.arc_sweep != 0.0 && (!idx.point_free(n.depart) || !self.arc_middle_free(&self.circle(parent.circle), n.arc_from, n.arc_sweep)) {
            return false;
        }
        if !idx.segment_free(n.depart, n.point, None, &mut self.scratch) {
            return false;
        }
        n.arc_sweep == 0.0 || self.arc_free(&self.circle(parent.circle), n.arc_from, n.arc_sweep)
    }

    /// The arc's middle is clear of its own footprint (an arc that turns past its
    /// corner's cone is not).
    fn arc_middle_free(&self, c: &Circle, from: f64, sweep: f64) -> bool {
        let mid = from + sweep / 2.0;
        let mid_point = c.centre + P2::new(mid.cos(), mid.sin()) * c.radius;
        self.index.footprints[c.owner as usize].point_distance(mid_point) >= self.index.radius - EPS
    }

    /// The arc (its middle checked already) is clear of every other footprint.
    fn arc_free(&mut self, c: &Circle, from: f64, sweep: f64) -> bool {
        self.index.arc_free(c, from, sweep, &mut self.scratch, &mut self.near)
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

    /// The edge from node `from` (on circle `a`, node `parent`) along tangent `t`:
    /// the arc round `a` to the departure point, then the tangent.
    /// None when the arc would turn past the end of a corner's cone: its middle is
    /// then inside the corner's own grown footprint, which the arc check rejects.
    fn follow(&self, parent: u32, from: &Node, a: &Circle, t: &Succ) -> Option<Node> {
        let b = self.circle(t.to);
        let arrive = b.centre + t.w * (t.sb * b.radius);
        let (mut arc_from, mut arc_sweep, mut depart) = (0.0, 0.0, from.point);
        let mut len = 0.0;
        if a.radius > 0.0 {
            let mut sweep = from.sense * (t.depart_angle - from.angle);
            if sweep < 0.0 {
                sweep += TAU;
            }
            if !(1e-12..=TAU - 1e-12).contains(&sweep) {
                sweep = 0.0;
            }
            if !a.full && sweep > a.width + 3.0 * CONE_TOL {
                return None;
            }
            if sweep > 0.0 {
                arc_from = from.angle;
                arc_sweep = sweep * from.sense;
                depart = a.centre + t.w * (t.sa * a.radius);
                len = a.radius * sweep;
            }
        }
        // The arrival angle is worked out only if the node is expanded.
        let angle = f64::NAN;
        len += (arrive - depart).norm();
        Some(Node { circle: t.to, sense: t.sb, point: arrive, angle, g: from.g + len, parent, arc_from, arc_sweep, depart })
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

    /// The tangents leaving circle `id` (`a`), scanned at its first expansion and kept for
    /// the others. At weight 1 the queue pops f = g + h in increasing order, so a later
    /// expansion of the circle, at a point x' within `a.radius` of its centre c, has
    /// g' >= g - 2·a.radius (h changes by at most |x - x'|) and a limit no larger:
    /// a tangent point q it could use has |q - c| + |q - goal| < limit - g + 3·a.radius,
    /// the scan's reach. A weighted search has no such order: it scans for what any
    /// search bounded by its own bound could use (with g >= |centre - start| - radius).
    fn successors(&mut self, id: u32, a: &Circle, from: &Node) -> (usize, usize) {
        let cached = id != START && (id as usize) < self.succ_of.len();
        if cached && self.succ_of[id as usize].0 != u32::MAX {
            let (s, e) = self.succ_of[id as usize];
            return (s as usize, e as usize);
        }
        let (x, slack) = match (id, self.weight == 1.0) {
            (START, _) => (from.point, self.limit() - from.g),
            (_, true) => (a.centre, self.limit() - from.g + 3.0 * a.radius + 1e-9),
            // Wide enough for any later search bounded by `bound`: its expansions here have
            // g >= |centre - start| - radius.
            (_, false) => (a.centre, self.bound - (a.centre - self.start).norm() + 4.0 * a.radius + 1e-9),
        };
        let reach = Reach { x, goal: self.goal, slack };
        let senses: &[f64] = if a.radius > 0.0 { &[1.0, -1.0] } else { &[1.0] };
        let start = self.succ.len();
        self.scanner.scan(self.index, id, a, senses, &reach, &mut self.succ);
        if cached {
            self.succ_of[id as usize] = (start as u32, self.succ.len() as u32);
        }
        (start, self.succ.len())
    }

    /// Generates the tangents leaving node `i` (the last node pushed).
    fn expand(&mut self, i: usize) {
        let a = self.circle(self.nodes[i].circle);
        if a.radius > 0.0 {
            self.nodes[i].angle = angle_of(self.nodes[i].point - a.centre);
        }
        let from = self.nodes[i];
        // The goal, checked at once: a valid path to it is the incumbent.
        if let Some(w) = tangent(a.centre, a.radius, from.sense, self.goal, 0.0, 1.0)
            && (a.radius == 0.0 || (a.in_cone(w * from.sense, CONE_TOL) && !self.index.blocked_towards(&a, w * from.sense)))
        {
            let t = Succ { to: GOAL, sa: from.sense, sb: 1.0, w, depart_angle: angle_of(w * from.sense) };
            if let Some(n) = self.follow(i as u32, &from, &a, &t)
                && n.g < self.limit() && self.incumbent.is_none_or(|(c, _)| n.g < c) && self.edge_valid(&n) {
                self.incumbent = Some((n.g, n));
            }
        }
        let (s, e) = self.successors(from.circle, &a, &from);
        for k in s..e {
            let t = self.succ[k];
            if t.sa != from.sense {
                continue;
            }
            if let Some(n) = self.follow(i as u32, &from, &a, &t) {
                self.offer(n, &from);
            }
        }
    }
}
