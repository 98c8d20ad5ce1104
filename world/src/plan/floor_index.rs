//! The floor planner's view of one world for one robot radius: footprints in a
//! uniform grid (so a point or segment query looks only at the footprints near
//! it), the circles a disc robot's shortest paths wrap around, and a small
//! thread-safe cache so many queries in one world share one index.

use std::hash::{Hash, Hasher};
use std::sync::{Arc, Mutex};

use super::footprint::{Footprint, P2};
pub(crate) use super::footprint::{Circle, EPS};

/// The output pieces of an arc stay within this many radii of the centre
/// (circumscribed pieces of at most `footprint::ARC_PIECE_RAD`: 1/cos(π/64) ≈ 1.0012).
pub(crate) const ARC_REACH: f64 = 1.02;

/// Per-query scratch space (so the index itself is shared read-only).
#[derive(Debug, Default)]
pub(crate) struct Scratch {
    stamp: Vec<u32>,
    epoch: u32,
}

impl Scratch {
    /// Starts a new round of "seen" marks.
    pub(crate) fn next_round(&mut self, n: usize) {
        if self.stamp.len() != n {
            self.stamp = vec![0; n];
            self.epoch = 0;
        }
        self.epoch = self.epoch.wrapping_add(1);
        if self.epoch == 0 {
            self.stamp.fill(0);
            self.epoch = 1;
        }
    }

    /// Marks footprint `i`; false if it was already marked this round.
    pub(crate) fn first_visit(&mut self, i: u32) -> bool {
        let s = &mut self.stamp[i as usize];
        if *s == self.epoch {
            return false;
        }
        *s = self.epoch;
        true
    }
}

/// From this many circles on, the index is built on two threads.
const PARALLEL_CIRCLES: usize = 2000;

/// What `merge_range` found for some circles: for each, its index, its blocked
/// directions (in `blocked`), whether it is buried and whether it is lonely.
struct Merged {
    circles: Vec<(usize, (u32, u32), bool, bool)>,
    blocked: Vec<(P2, P2)>,
}

/// Footprints, circles and a grid over the robot's box.
#[derive(Debug)]
pub(crate) struct FloorIndex {
    pub(crate) footprints: Vec<Footprint>,
    /// Distance the robot's centre keeps from every footprint.
    pub(crate) radius: f64,
    pub(crate) lo: P2,
    pub(crate) hi: P2,
    pub(crate) circles: Vec<Circle>,
    /// Each footprint's circles: `circles[first[i]..first[i + 1]]`.
    pub(crate) first: Vec<u32>,
    /// Each footprint's axis-aligned box, grown by the radius.
    grown: Vec<(P2, P2)>,
    pub(crate) origin: P2,
    pub(crate) cell: f64,
    pub(crate) nx: usize,
    pub(crate) ny: usize,
    /// Footprints overlapping cell `c` (grown): `items[offsets[c]..offsets[c + 1]]`.
    offsets: Vec<u32>,
    items: Vec<u32>,
    /// The circles' blocked directions, as direction pairs (`free_arcs::as_directions`).
    blocked: Vec<(P2, P2)>,
    /// Like `offsets`/`items`, only the footprints with a circle not buried.
    exposed_offsets: Vec<u32>,
    exposed_items: Vec<u32>,
}

fn bbox(f: &Footprint) -> (P2, P2) {
    match f {
        Footprint::Disc { centre, radius } => (centre - P2::repeat(*radius), centre + P2::repeat(*radius)),
        Footprint::Polygon(v) => v.iter().fold((P2::repeat(f64::INFINITY), P2::repeat(f64::NEG_INFINITY)), |(a, b), p| (a.inf(p), b.sup(p))),
    }
}

fn circles_of(f: &Footprint, owner: u32, radius: f64, out: &mut Vec<Circle>) {
    match f {
        Footprint::Disc { centre, radius: r } => out.push(Circle::round(*centre, r + radius, owner)),
        Footprint::Polygon(v) if v.len() < 3 => out.extend(v.iter().map(|&c| Circle::round(c, radius, owner))),
        Footprint::Polygon(v) => {
            let n = v.len();
            // Outward unit normal of edge i (v[i] → v[i + 1]; counter-clockwise polygon).
            let normal = |i: usize| {
                let d = (v[(i + 1) % n] - v[i]).normalize();
                P2::new(d.y, -d.x)
            };
            for (i, &centre) in v.iter().enumerate() {
                let (cone_from, cone_to) = (normal((i + n - 1) % n), normal(i));
                let width = (cone_from.x * cone_to.y - cone_from.y * cone_to.x).atan2(cone_from.dot(&cone_to));
                out.push(Circle { centre, radius, owner, cone_from, cone_to, full: false, width, blocked: (0, 0), buried: false, lonely: false });
            }
        }
    }
}

impl FloorIndex {
    /// Builds the index (see [`FloorIndex::shared`] for the cached one).
    pub(crate) fn new(footprints: Vec<Footprint>, radius: f64, lo: P2, hi: P2) -> FloorIndex {
        let n = footprints.len();
        let mut circles = Vec::with_capacity(n * 4);
        let mut first = Vec::with_capacity(n + 1);
        for (i, f) in footprints.iter().enumerate() {
            first.push(circles.len() as u32);
            circles_of(f, i as u32, radius, &mut circles);
        }
        first.push(circles.len() as u32);
        let pad = P2::repeat(radius + 1e-6);
        let grown: Vec<(P2, P2)> = footprints.iter().map(bbox).map(|(a, b)| (a - pad, b + pad)).collect();
        let (origin, span) = (lo - P2::repeat(1e-6), (hi - lo) + P2::repeat(2e-6));
        // Cells 1.5 times the side of one footprint's share of the area (measured on
        // random yards of 1,000 and 3,000 obstacles: 0.7 to 2.5 times are within 15 %
        // of one another, 1.5 the fastest); never so fine that the grid gets large.
        let area = (span.x * span.y).max(1e-6);
        let cell = 1.5 * (area / (n.max(1) as f64)).sqrt().max(span.x.max(span.y) / 1024.0).max(1e-3);
        let nx = ((span.x / cell).ceil() as usize).max(1);
        let ny = ((span.y / cell).ceil() as usize).max(1);
        let mut index = FloorIndex { footprints, radius, lo, hi, circles, first, grown, origin, cell, nx, ny, offsets: Vec::new(), items: Vec::new(), blocked: Vec::new(), exposed_offsets: Vec::new(), exposed_items: Vec::new() };
        let mut count = vec![0u32; nx * ny + 1];
        for pass in 0..2 {
            for i in 0..n {
                let Some((x0, y0, x1, y1)) = index.cell_range(index.grown[i].0, index.grown[i].1) else { continue };
                for iy in y0..=y1 {
                    for ix in x0..=x1 {
                        let c = iy * nx + ix;
                        if pass == 0 {
                            count[c + 1] += 1;
                        } else {
                            index.items[count[c] as usize] = i as u32;
                            count[c] += 1;
                        }
                    }
                }
            }
            if pass == 0 {
                for c in 0..nx * ny {
                    count[c + 1] += count[c];
                }
                index.offsets = count.clone();
                index.items = vec![0; count[nx * ny] as usize];
            }
        }
        index.merge_footprints();
        let exposed: Vec<bool> = (0..n).map(|i| index.circles[index.first[i] as usize..index.first[i + 1] as usize].iter().any(|c| !c.buried)).collect();
        index.exposed_offsets.push(0);
        for c in 0..nx * ny {
            let cell = &index.items[index.offsets[c] as usize..index.offsets[c + 1] as usize];
            index.exposed_items.extend(cell.iter().filter(|&&i| exposed[i as usize]));
            index.exposed_offsets.push(index.exposed_items.len() as u32);
        }
        index
    }

    /// Footprints registered in cell (column, row) that have a circle not buried.
    pub(crate) fn exposed_cell_items(&self, ix: usize, iy: usize) -> &[u32] {
        let c = iy * self.nx + ix;
        &self.exposed_items[self.exposed_offsets[c] as usize..self.exposed_offsets[c + 1] as usize]
    }

    /// Marks each circle's directions inside the union of the other grown
    /// footprints (`free_arcs`), so touching and overlapping footprints act as one.
    fn merge_footprints(&mut self) {
        // The circles in two halves on two threads when there are many (the build is
        // part of a world's first query); each half's blocked directions are then
        // appended in order.
        let n = self.circles.len();
        let this = &*self;
        let halves: Vec<Merged> = if n >= PARALLEL_CIRCLES {
            std::thread::scope(|s| {
                let second = s.spawn(move || this.merge_range(n / 2..n));
                let first = this.merge_range(0..n / 2);
                // A panic on the other thread is re-raised here, as it would have been on this one.
                let second = second.join().unwrap_or_else(|e| std::panic::resume_unwind(e));
                vec![first, second]
            })
        } else {
            vec![this.merge_range(0..n)]
        };
        for half in halves {
            let base = self.blocked.len() as u32;
            self.blocked.extend_from_slice(&half.blocked);
            for (k, blocked, buried, lonely) in half.circles {
                let c = &mut self.circles[k];
                c.blocked = (blocked.0 + base, blocked.1 + base);
                c.buried = buried;
                c.lonely = lonely;
            }
        }
    }

    /// `merge_footprints` for the circles `range`.
    fn merge_range(&self, range: std::ops::Range<usize>) -> Merged {
        let mut out = Merged { circles: Vec::with_capacity(range.len()), blocked: Vec::new() };
        let mut scratch = Scratch::default();
        let mut near: Vec<u32> = Vec::new();
        let mut near_d: Vec<f64> = Vec::new();
        let mut fps: Vec<&Footprint> = Vec::new();
        for k in range {
            let c = self.circles[k];
            let (a, b) = (c.centre - P2::repeat(c.radius), c.centre + P2::repeat(c.radius));
            // Gathered over the arcs' reach, then kept to the circle's own box.
            let (wa, wb) = (c.centre - P2::repeat(ARC_REACH * c.radius), c.centre + P2::repeat(ARC_REACH * c.radius));
            near.clear();
            scratch.next_round(self.footprints.len());
            if let Some((x0, y0, x1, y1)) = self.cell_range(wa, wb) {
                for iy in y0..=y1 {
                    for ix in x0..=x1 {
                        for &i in self.cell_items(ix, iy) {
                            let (ga, gb) = self.grown[i as usize];
                            if scratch.first_visit(i) && i != c.owner && !(wb.x < ga.x || wa.x > gb.x || wb.y < ga.y || wa.y > gb.y) {
                                near.push(i);
                            }
                        }
                    }
                }
            }
            // Each footprint's distance from the centre: one at least the circle's radius
            // plus the robot's away leaves every point of the circle clear, one farther
            // than the arcs' reach plus the robot's radius every arc piece.
            near_d.clear();
            near_d.extend(near.iter().map(|&i| self.footprints[i as usize].point_distance(c.centre)));
            let inside = |p: P2| p.x > self.lo.x && p.y > self.lo.y && p.x < self.hi.x && p.y < self.hi.y;
            let lonely = inside(wa) && inside(wb) && near_d.iter().all(|&d| d > ARC_REACH * c.radius + self.radius + 1e-6);
            fps.clear();
            fps.extend(near.iter().zip(&near_d).filter(|(_, d)| **d < c.radius + self.radius + 1e-6).map(|(&i, _)| &self.footprints[i as usize]));
            let outside_box = a.x < self.lo.x || a.y < self.lo.y || b.x > self.hi.x || b.y > self.hi.y;
            if fps.is_empty() && !outside_box {
                out.circles.push((k, (0, 0), false, lonely));
                continue;
            }
            let (angles, buried) = super::free_arcs::blocked_angles(&c, &fps, self.radius, self.lo, self.hi);
            let start = out.blocked.len() as u32;
            super::free_arcs::as_directions(&angles, &mut out.blocked);
            out.circles.push((k, (start, out.blocked.len() as u32), buried, lonely));
        }
        out
    }

    /// Whether unit direction `n` from circle `c`'s centre is proven blocked.
    #[inline]
    pub(crate) fn blocked_towards(&self, c: &Circle, n: P2) -> bool {
        c.blocked.0 != c.blocked.1 && super::free_arcs::is_blocked(&self.blocked[c.blocked.0 as usize..c.blocked.1 as usize], n)
    }

    /// The index for these footprints and radius, shared with earlier queries of the same world.
    pub(crate) fn shared(footprints: Vec<Footprint>, radius: f64, lo: P2, hi: P2) -> Arc<FloorIndex> {
        static CACHE: Mutex<Vec<(u64, Arc<FloorIndex>)>> = Mutex::new(Vec::new());
        const KEEP: usize = 4;
        let key = fingerprint(&footprints, radius, lo, hi);
        if let Ok(cache) = CACHE.lock()
            && let Some((_, hit)) = cache.iter().find(|(k, i)| *k == key && i.footprints == footprints && i.radius == radius && i.lo == lo && i.hi == hi)
        {
            return hit.clone();
        }
        let built = Arc::new(FloorIndex::new(footprints, radius, lo, hi));
        if let Ok(mut cache) = CACHE.lock() {
            if cache.len() >= KEEP {
                cache.remove(0);
            }
            cache.push((key, built.clone()));
        }
        built
    }

    fn col(&self, x: f64) -> isize {
        floor_to_int((x - self.origin.x) / self.cell)
    }

    fn row(&self, y: f64) -> isize {
        floor_to_int((y - self.origin.y) / self.cell)
    }

    /// The cells a box overlaps (clamped), or `None` if it misses the grid.
    fn cell_range(&self, a: P2, b: P2) -> Option<(usize, usize, usize, usize)> {
        let (x0, x1, y0, y1) = (self.col(a.x), self.col(b.x), self.row(a.y), self.row(b.y));
        let (mx, my) = (self.nx as isize - 1, self.ny as isize - 1);
        if x1 < 0 || y1 < 0 || x0 > mx || y0 > my {
            return None;
        }
        Some((x0.clamp(0, mx) as usize, y0.clamp(0, my) as usize, x1.clamp(0, mx) as usize, y1.clamp(0, my) as usize))
    }

    /// Footprint `i`'s axis-aligned box grown by the radius.
    pub(crate) fn grown_box(&self, i: u32) -> (P2, P2) {
        self.grown[i as usize]
    }

    /// The cell (column, row) holding `p`, clamped to the grid.
    pub(crate) fn cell_of(&self, p: P2) -> (usize, usize) {
        (self.col(p.x).clamp(0, self.nx as isize - 1) as usize, self.row(p.y).clamp(0, self.ny as isize - 1) as usize)
    }

    /// Footprints registered in cell (column, row).
    pub(crate) fn cell_items(&self, ix: usize, iy: usize) -> &[u32] {
        let c = iy * self.nx + ix;
        &self.items[self.offsets[c] as usize..self.offsets[c + 1] as usize]
    }

    pub(crate) fn in_box(&self, p: P2) -> bool {
        p.x >= self.lo.x - EPS && p.x <= self.hi.x + EPS && p.y >= self.lo.y - EPS && p.y <= self.hi.y + EPS
    }

    /// Whether every footprint near `p` is at least `clear` away.
    pub(crate) fn point_clear(&self, p: P2, clear: f64) -> bool {
        let (ix, iy) = self.cell_of(p);
        self.cell_items(ix, iy).iter().all(|&i| {
            let (a, b) = self.grown[i as usize];
            p.x < a.x || p.x > b.x || p.y < a.y || p.y > b.y || self.footprints[i as usize].point_distance(p) >= clear
        })
    }

    /// The robot's centre may be at `p`.
    pub(crate) fn point_free(&self, p: P2) -> bool {
        self.in_box(p) && self.point_clear(p, self.radius - EPS)
    }

    /// The robot's centre may follow the arc of circle `c` from angle `from` turning by
    /// `sweep`, as its output pieces (`footprint::arc_vertex_iter`), ignoring the circle's
    /// own footprint: as `segment_free` on every piece, with the footprints near the
    /// circle gathered once (`near` is scratch space).
    pub(crate) fn arc_free(&self, c: &Circle, from: f64, sweep: f64, scratch: &mut Scratch, near: &mut Vec<u32>) -> bool {
        if c.lonely {
            return true;
        }
        let (wa, wb) = (c.centre - P2::repeat(ARC_REACH * c.radius), c.centre + P2::repeat(ARC_REACH * c.radius));
        near.clear();
        scratch.next_round(self.footprints.len());
        if let Some((x0, y0, x1, y1)) = self.cell_range(wa, wb) {
            for iy in y0..=y1 {
                for ix in x0..=x1 {
                    for &i in self.cell_items(ix, iy) {
                        let (ga, gb) = self.grown[i as usize];
                        if i != c.owner && scratch.first_visit(i) && !(wb.x < ga.x || wa.x > gb.x || wb.y < ga.y || wa.y > gb.y) {
                            near.push(i);
                        }
                    }
                }
            }
        }
        let mut prev = c.centre + P2::new(from.cos(), from.sin()) * c.radius;
        let end = from + sweep;
        let last = c.centre + P2::new(end.cos(), end.sin()) * c.radius;
        for p in super::footprint::arc_vertex_iter(c.centre, c.radius, from, sweep).chain([last]) {
            if !self.in_box(prev) || !self.in_box(p) {
                return false;
            }
            let (sa, sb) = (prev.inf(&p), prev.sup(&p));
            for &i in near.iter() {
                let (ga, gb) = self.grown[i as usize];
                if sb.x < ga.x || sa.x > gb.x || sb.y < ga.y || sa.y > gb.y {
                    continue;
                }
                if self.footprints[i as usize].segment_distance(prev, p) < self.radius - EPS {
                    return false;
                }
            }
            prev = p;
        }
        true
    }

    /// The robot's centre may move straight from `a` to `b` (ignoring footprint `skip`).
    pub(crate) fn segment_free(&self, a: P2, b: P2, skip: Option<u32>, scratch: &mut Scratch) -> bool {
        if !self.in_box(a) || !self.in_box(b) {
            return false;
        }
        scratch.next_round(self.footprints.len());
        let (sa, sb) = (a.inf(&b), a.sup(&b));
        let Some((x0, _, x1, _)) = self.cell_range(sa, sb) else { return true };
        let d = b - a;
        for ix in x0..=x1 {
            // The part of the segment over this column of cells.
            let cx0 = self.origin.x + ix as f64 * self.cell;
            let (xa, xb) = (sa.x.max(cx0), sb.x.min(cx0 + self.cell));
            let (ya, yb) = if d.x.abs() < 1e-12 {
                (sa.y, sb.y)
            } else {
                let y_at = |x: f64| a.y + d.y * ((x - a.x) / d.x).clamp(0.0, 1.0);
                (y_at(xa).min(y_at(xb)), y_at(xa).max(y_at(xb)))
            };
            let Some((_, y0, _, y1)) = self.cell_range(P2::new(xa, ya - 1e-9), P2::new(xb, yb + 1e-9)) else { continue };
            for iy in y0..=y1 {
                for &i in self.cell_items(ix, iy) {
                    if Some(i) == skip || !scratch.first_visit(i) {
                        continue;
                    }
                    let (ga, gb) = self.grown[i as usize];
                    if sb.x < ga.x || sa.x > gb.x || sb.y < ga.y || sa.y > gb.y {
                        continue;
                    }
                    if segment_meets_box(a, d, ga, gb) && self.footprints[i as usize].segment_distance(a, b) < self.radius - EPS {
                        return false;
                    }
                }
            }
        }
        true
    }
}

/// Whether the segment from `a` along `d` (to `a + d`) meets the box `lo..hi`
/// (closed; the slab test). A footprint's box grown by more than the radius holds
/// every point nearer to it than the radius, so a segment that misses it is clear of it.
#[inline]
fn segment_meets_box(a: P2, d: P2, lo: P2, hi: P2) -> bool {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..2 {
        if d[k].abs() < 1e-300 {
            if a[k] < lo[k] || a[k] > hi[k] {
                return false;
            }
            continue;
        }
        let (u, v) = ((lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]);
        let (u, v) = if u <= v { (u, v) } else { (v, u) };
        t0 = t0.max(u);
        t1 = t1.min(v);
        if t0 > t1 {
            return false;
        }
    }
    true
}

/// `t.floor() as isize` by a cast (a floor call is a library routine on the
/// baseline x86-64 target, and this is on every grid lookup).
#[inline]
fn floor_to_int(t: f64) -> isize {
    let i = t as isize;
    if (i as f64) > t { i - 1 } else { i }
}

fn fingerprint(footprints: &[Footprint], radius: f64, lo: P2, hi: P2) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    let mut put = |x: f64| x.to_bits().hash(&mut h);
    put(radius);
    for v in [lo, hi] {
        put(v.x);
        put(v.y);
    }
    for f in footprints {
        match f {
            Footprint::Disc { centre, radius } => [centre.x, centre.y, *radius].into_iter().for_each(&mut put),
            Footprint::Polygon(v) => v.iter().for_each(|p| {
                put(p.x);
                put(p.y)
            }),
        }
    }
    h.finish()
}

/// Merging touching footprints (`free_arcs`), seen through the index.
#[cfg(test)]
mod merging_tests {
    use super::*;

    fn square(x: f64, y: f64, side: f64) -> Footprint {
        Footprint::Polygon(vec![P2::new(x, y), P2::new(x + side, y), P2::new(x + side, y + side), P2::new(x, y + side)])
    }

    #[test]
    fn touching_and_overlapping_boxes_merge() {
        // Two squares side by side, touching along x = 2, and a third overlapping the second.
        let fps = vec![square(0.0, 0.0, 2.0), square(2.0, 0.0, 2.0), square(3.0, 1.0, 2.0)];
        let index = FloorIndex::new(fps, 0.4, P2::new(-10.0, -10.0), P2::new(10.0, 10.0));
        let corner = |owner: u32, at: P2| index.circles.iter().find(|c| c.owner == owner && (c.centre - at).norm() < 1e-12).copied();
        // The shared corners are exposed only straight up or down, along the merged edge:
        // a tangent between the two boxes is never proposed.
        let c = corner(0, P2::new(2.0, 2.0)).unwrap();
        assert!(!c.buried);
        assert!(index.blocked_towards(&c, P2::new(1.0, 1.0).normalize()));
        assert!(index.blocked_towards(&c, P2::new(1.0, 0.05).normalize()));
        assert!(!index.blocked_towards(&c, P2::new(0.0, 1.0)));
        // A corner inside another box is buried.
        assert!(corner(1, P2::new(4.0, 2.0)).unwrap().buried);
        assert!(corner(2, P2::new(3.0, 1.0)).unwrap().buried);
        // A free corner is blocked nowhere.
        let free = corner(0, P2::new(0.0, 0.0)).unwrap();
        assert!(!free.buried && free.blocked.0 == free.blocked.1);
    }
}
