//! A uniform grid over the plan (x, y) of axis-aligned boxes, for the 3D
//! visibility planner's two questions at scale: is a point strictly inside any
//! box, does a segment enter any box's open interior. A segment visits only the
//! cells its shadow crosses (a 2D digital differential analyser walk), so a
//! query costs the boxes along it, not every box of the yard.

use std::cell::Cell;

use nalgebra::{Vector2, Vector3};

const EPS: f64 = 1e-9;
/// Boxes are registered in every cell they come this close to, so rounding at a
/// cell boundary never hides one.
const REGISTER_PAD_M: f64 = 1e-3;

/// An axis-aligned box (a grown obstacle, a superset of it in configuration space).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Aabb3 {
    pub(crate) lo: Vector3<f64>,
    pub(crate) hi: Vector3<f64>,
}

impl Aabb3 {
    pub(crate) fn strictly_contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|i| p[i] > self.lo[i] + EPS && p[i] < self.hi[i] - EPS)
    }

    /// Euclidean distance from `p` (0 inside).
    pub(crate) fn distance(&self, p: &Vector3<f64>) -> f64 {
        Vector3::from_fn(|i, _| (self.lo[i] - p[i]).max(p[i] - self.hi[i]).max(0.0)).norm()
    }

    /// Whether the segment enters the box's open interior (slab test).
    pub(crate) fn blocks(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        let d = b - a;
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for i in 0..3 {
            let (l, h) = (self.lo[i] + EPS, self.hi[i] - EPS);
            if d[i].abs() < 1e-15 {
                if !(a[i] > l && a[i] < h) {
                    return false;
                }
            } else {
                let (mut ta, mut tb) = ((l - a[i]) / d[i], (h - a[i]) / d[i]);
                if ta > tb {
                    std::mem::swap(&mut ta, &mut tb);
                }
                t0 = t0.max(ta);
                t1 = t1.min(tb);
                if t0 >= t1 {
                    return false;
                }
            }
        }
        true
    }
}

/// The grid: box indices per cell, row-major.
pub(crate) struct BoxGrid<'a> {
    boxes: &'a [Aabb3],
    origin: Vector2<f64>,
    cell: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<u32>>,
    /// Per cell, the highest top of its boxes: a segment above it there skips them.
    tops: Vec<f64>,
    /// Per box, the last query that tested it (so a box in several cells is tested once).
    seen: Vec<Cell<u32>>,
    query: Cell<u32>,
}

impl<'a> BoxGrid<'a> {
    /// A grid of square cells about `cell_m` wide covering the boxes and `lo..hi`.
    pub(crate) fn new(boxes: &'a [Aabb3], lo: Vector3<f64>, hi: Vector3<f64>, cell_m: f64) -> BoxGrid<'a> {
        let (mut min, mut max) = (Vector2::new(lo.x, lo.y), Vector2::new(hi.x, hi.y));
        for b in boxes {
            min = min.inf(&Vector2::new(b.lo.x, b.lo.y));
            max = max.sup(&Vector2::new(b.hi.x, b.hi.y));
        }
        let origin = min - Vector2::repeat(1.0);
        let extent = max - origin + Vector2::repeat(1.0);
        // At most about 512 cells a side, however large the yard.
        let cell = cell_m.max(extent.x.max(extent.y) / 512.0).max(1e-3);
        let (nx, ny) = ((extent.x / cell).ceil().max(1.0) as usize, (extent.y / cell).ceil().max(1.0) as usize);
        let mut grid = BoxGrid { boxes, origin, cell, nx, ny, cells: vec![Vec::new(); nx * ny], tops: vec![f64::NEG_INFINITY; nx * ny], seen: boxes.iter().map(|_| Cell::new(0)).collect(), query: Cell::new(0) };
        for (k, b) in boxes.iter().enumerate() {
            let (i0, j0) = grid.cell_of(b.lo.x - REGISTER_PAD_M, b.lo.y - REGISTER_PAD_M);
            let (i1, j1) = grid.cell_of(b.hi.x + REGISTER_PAD_M, b.hi.y + REGISTER_PAD_M);
            for j in j0..=j1 {
                for i in i0..=i1 {
                    grid.cells[j * nx + i].push(k as u32);
                    grid.tops[j * nx + i] = grid.tops[j * nx + i].max(b.hi.z);
                }
            }
        }
        grid
    }

    fn coords(&self, x: f64, y: f64) -> (f64, f64) {
        ((x - self.origin.x) / self.cell, (y - self.origin.y) / self.cell)
    }

    fn cell_of(&self, x: f64, y: f64) -> (usize, usize) {
        let (fx, fy) = self.coords(x, y);
        (clamp_index(fx, self.nx), clamp_index(fy, self.ny))
    }

    fn next_query(&self) -> u32 {
        let q = self.query.get().wrapping_add(1);
        if q == 0 {
            self.seen.iter().for_each(|s| s.set(0));
            self.query.set(1);
            return 1;
        }
        self.query.set(q);
        q
    }

    /// Whether `p` lies strictly inside some box.
    pub(crate) fn contains_strictly(&self, p: &Vector3<f64>) -> bool {
        let (i, j) = self.cell_of(p.x, p.y);
        self.cells[j * self.nx + i].iter().any(|&k| self.boxes[k as usize].strictly_contains(p))
    }

    /// Whether the segment `a`–`b` enters some box's open interior.
    pub(crate) fn blocked(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        let q = self.next_query();
        let (fx0, fy0) = self.coords(a.x, a.y);
        let (fx1, fy1) = self.coords(b.x, b.y);
        // Outside the grid the walk is clamped and its parameters mean nothing.
        let on_grid = [fx0, fx1].iter().all(|f| (0.0..=self.nx as f64).contains(f)) && [fy0, fy1].iter().all(|f| (0.0..=self.ny as f64).contains(f));
        // The segment's lowest height within a cell it crosses between t0 and t1.
        let low = |t0: f64, t1: f64| (a.z + (b.z - a.z) * t0.clamp(0.0, 1.0)).min(a.z + (b.z - a.z) * t1.clamp(0.0, 1.0));
        let test_cell = |i: usize, j: usize, t0: f64, t1: f64| {
            let cell = j * self.nx + i;
            if on_grid && low(t0, t1) >= self.tops[cell] {
                return false;
            }
            self.cells[cell].iter().any(|&k| {
                let seen = &self.seen[k as usize];
                if seen.get() == q {
                    return false;
                }
                seen.set(q);
                self.boxes[k as usize].blocks(a, b)
            })
        };
        let (mut i, mut j) = (clamp_index(fx0, self.nx) as isize, clamp_index(fy0, self.ny) as isize);
        let (ie, je) = (clamp_index(fx1, self.nx) as isize, clamp_index(fy1, self.ny) as isize);
        let (dx, dy) = (fx1 - fx0, fy1 - fy0);
        let (sx, sy) = (if dx > 0.0 { 1 } else { -1 }, if dy > 0.0 { 1 } else { -1 });
        let delta = |d: f64| if d != 0.0 { 1.0 / d.abs() } else { f64::INFINITY };
        let first = |f: f64, cell: isize, d: f64| {
            if d > 0.0 {
                ((cell + 1) as f64 - f) / d
            } else if d < 0.0 {
                (f - cell as f64) / -d
            } else {
                f64::INFINITY
            }
        };
        let (tdx, tdy) = (delta(dx), delta(dy));
        let (mut tx, mut ty) = (first(fx0, i, dx), first(fy0, j, dy));
        let steps = (ie - i).abs() + (je - j).abs();
        // The walk's parameter where it enters the current cell (a little early,
        // against rounding: the height test must never skip a cell wrongly).
        let slack = 1e-6;
        let mut t_in = 0.0;
        for _ in 0..steps {
            // Step the axis whose boundary comes first, but never past the end cell.
            let step_x = if i == ie { false } else if j == je { true } else { tx < ty };
            let t_out = if step_x { tx } else { ty };
            if test_cell(i as usize, j as usize, t_in - slack, t_out + slack) {
                return true;
            }
            t_in = t_out;
            if step_x {
                i += sx;
                tx += tdx;
            } else {
                j += sy;
                ty += tdy;
            }
            i = i.clamp(0, self.nx as isize - 1);
            j = j.clamp(0, self.ny as isize - 1);
        }
        test_cell(i as usize, j as usize, t_in - slack, 1.0)
    }

    /// [`Self::blocked`] by testing every box (for the comparison test).
    #[cfg(test)]
    fn blocked_brute(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        self.boxes.iter().any(|o| o.blocks(a, b))
    }
}

fn clamp_index(f: f64, n: usize) -> usize {
    if f.is_nan() || f < 0.0 {
        0
    } else {
        (f.floor() as usize).min(n - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_grid_answers_as_every_box_would() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let boxes: Vec<Aabb3> = (0..400)
            .map(|_| {
                let lo = Vector3::new(rng.random_range(0.0..200.0), rng.random_range(0.0..200.0), -0.5);
                let size = Vector3::new(rng.random_range(0.5..9.0), rng.random_range(0.5..9.0), rng.random_range(1.0..12.0));
                Aabb3 { lo, hi: lo + size }
            })
            .collect();
        let grid = BoxGrid::new(&boxes, Vector3::zeros(), Vector3::new(200.0, 200.0, 30.0), 4.0);
        let point = |rng: &mut ChaCha8Rng| Vector3::new(rng.random_range(-5.0..205.0), rng.random_range(-5.0..205.0), rng.random_range(0.0..14.0));
        let (mut hits, mut axis_aligned) = (0, 0);
        for k in 0..20_000 {
            let mut a = point(&mut rng);
            let mut b = point(&mut rng);
            if k % 4 == 0 {
                // Along a grid line or an axis, where a walk can go wrong.
                b.x = a.x;
                axis_aligned += 1;
            }
            if k % 5 == 0 {
                // Exactly on a cell boundary (the grid starts 1 m below the boxes' 0).
                let line = 3.0 + 4.0 * rng.random_range(0..50) as f64;
                (a.y, b.y) = (line, line);
            }
            if k % 7 == 0 {
                b = a + (b - a) * 0.02;
            }
            let brute = grid.blocked_brute(&a, &b);
            assert_eq!(grid.blocked(&a, &b), brute, "{a:?} -> {b:?}");
            assert_eq!(grid.contains_strictly(&a), boxes.iter().any(|o| o.strictly_contains(&a)));
            hits += brute as usize;
        }
        assert!(hits > 2000 && axis_aligned > 1000, "{hits} blocked");
    }
}
