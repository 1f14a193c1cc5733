//! A spatial hash that finds exactly the point pairs closer than a radius, in O(n).
//!
//! Points are counting-sorted by cell into arrays reused from step to step (no map, no allocation
//! once warm), with their coordinates copied in that order as separate x, y and z arrays so the
//! candidates of a query are tested contiguously. When the points' bounding box holds few enough
//! cells (a cloth, a surface, always does unless it has blown up), the cells are a dense grid over
//! that box: neighbouring cells are found by index arithmetic, and the cells of one x-row are
//! adjacent in the sorted order, so a block of cells is a few contiguous runs. Otherwise (a
//! huge or non-finite box) cells go to hash buckets, and a query visits the buckets of the cells
//! covering its bounding box, each once even when two cells share a bucket. Either way every point
//! within the radius lies in the visited cells and exact distances are tested, so the pairs are
//! those of a brute-force O(n²) search; the course checked only the point's own cell and missed
//! pairs that straddle a cell boundary.
//!
//! [`SpatialHash::for_each_pair`], the search self-collision makes its Verlet list with
//! ([`super::NearList`]), finds each pair once: a point tests the later points (in the sorted
//! order) of the cells its own ball overlaps, one contiguous run per row of cells, 8 at a time
//! with AVX-512.

use std::sync::Mutex;

use glam::DVec3;
use rayon::prelude::*;

use crate::sim::kernels::hash::{with_scan, Coords, Scan64, ScanUser};

/// The dense grid is used while it has at most this many cells per point (plus
/// [`DENSE_MIN_CELLS`]): its cell table is cleared and prefix-summed every build, so it must stay
/// proportional to the points; a flat or crumpled cloth needs a few cells per point.
pub const DENSE_CELLS_PER_POINT: usize = 16;

/// Cells the dense grid may always use, however few the points.
pub const DENSE_MIN_CELLS: usize = 4096;

/// Sorted positions per task when [`SpatialHash::for_each_pair`] runs on several threads. Fixed,
/// and the tasks' pairs are reported in task order, so the order is that of one sequential scan
/// whatever the number of threads.
const PAIR_CHUNK: usize = 256;

/// How the cells are indexed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Layout {
    /// hash buckets (no points yet, or a bounding box too large or not finite for a grid)
    #[default]
    Hashed,
    /// a dense grid over the points' bounding box
    Dense,
}

/// A pair of points closer than the radius, reported once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NearPair {
    pub a: u32,
    pub b: u32,
    /// `pos[a] − pos[b]`
    pub d: DVec3,
    /// `d.length_squared()`
    pub d2: f64,
}

/// The dense layout's cells: cell (x, y, z) of the box starting at `origin` is number
/// `(z · dims[1] + y) · dims[0] + x`, with x = ⌊(p.x − origin.x) · inv_cell⌋ and so on.
#[derive(Clone, Copy, Debug, Default)]
struct Grid {
    origin: DVec3,
    inv_cell: f64,
    dims: [usize; 3],
    /// (|origin| + the box's largest side) · 1e-12: bounds `query_reach`'s widening beyond the
    /// radius anywhere in the box, and far exceeds the rounding of the cell mapping there
    margin: f64,
}

impl Grid {
    /// The grid coordinates of `p`, clamped into the box (the mapping is monotonic per axis).
    #[inline(always)]
    fn coords(&self, p: DVec3) -> [usize; 3] {
        let c = (p - self.origin) * self.inv_cell;
        // `as usize` truncates, which is the floor for c ≥ 0, and saturates below 0 and on NaN
        [
            (c.x as usize).min(self.dims[0] - 1),
            (c.y as usize).min(self.dims[1] - 1),
            (c.z as usize).min(self.dims[2] - 1),
        ]
    }

    /// The cell number of a point of the box the grid was made for (finite, between its
    /// corners), without `coords`' clamps: the mapping is monotonic, so each coordinate lies in
    /// [0, the box's far corner's], which is dims − 1 after truncation.
    #[inline(always)]
    fn cell_of_inside(&self, p: DVec3) -> usize {
        let c = (p - self.origin) * self.inv_cell;
        debug_assert!(
            (0..3).all(|a| c[a] >= 0.0 && (c[a] as usize) < self.dims[a]),
            "{p} is outside the grid's box"
        );
        // in range, so the saturating casts are exact truncations
        let [x, y, z] = [c.x as u32, c.y as u32, c.z as u32];
        self.index([x as usize, y as usize, z as usize])
    }

    /// How far past a point's cell, in cells, a pair closer than `radius` can reach on each
    /// axis: `query_reach` at the box's largest |coordinate|, plus as much again for the rounding
    /// of the point's offset in its cell and of the candidate's mapping (both a few ulps, far
    /// under `margin`).
    fn reach_in_cells(&self, radius: f64) -> f64 {
        (radius * (1.0 + 1e-12) + 2.0 * self.margin) * self.inv_cell
    }

    #[inline(always)]
    fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }
}

/// One task's working memory in [`SpatialHash::for_each_pair`]. Two cache lines apart, as
/// every push writes the vector's length and neighbouring tasks run on other threads.
#[derive(Clone, Debug, Default)]
#[repr(align(128))]
struct Task {
    pairs: Vec<NearPair>,
}

/// The tasks' buffers, kept from call to call (the search takes `&self`, so they sit behind a
/// lock taken once per call).
#[derive(Debug, Default)]
struct Tasks(Mutex<Vec<Task>>);

impl Clone for Tasks {
    /// A clone starts with empty buffers: they hold nothing between calls.
    fn clone(&self) -> Self {
        Self::default()
    }
}

/// Reusable sorted cell lists.
#[derive(Clone, Debug, Default)]
pub struct SpatialHash {
    cell: f64,
    layout: Layout,
    /// hashed layout: bucket = key & mask
    mask: u64,
    grid: Grid,
    /// cell (or bucket) c holds `sorted[starts[c]..starts[c + 1]]`, in ascending point order
    starts: Vec<u32>,
    sorted: Vec<u32>,
    /// `pos[sorted[k]]` split by axis: candidates are scanned contiguously
    xs: Vec<f64>,
    ys: Vec<f64>,
    zs: Vec<f64>,
    cell_of_point: Vec<u32>,
    tasks: Tasks,
}

/// `x.floor() as i64` without a libm call (baseline x86-64 has no rounding instruction): the same
/// value for every input, NaN and the saturated ends included.
#[inline(always)]
fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// The write-up's cell key (PHYSICS.md), finished with a 64-bit mix so the low bits used as the
/// bucket are well spread.
#[inline]
fn cell_key(c: [i64; 3]) -> u64 {
    let h = (c[0].wrapping_mul(92_837_111)
        ^ c[1].wrapping_mul(689_287_499)
        ^ c[2].wrapping_mul(283_923_481)) as u64;
    let mut z = h ^ (h >> 33);
    z = z.wrapping_mul(0xff51_afd7_ed55_8ccd);
    z ^= z >> 33;
    z = z.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    z ^ (z >> 33)
}

/// The half-width a point's query range of cells is computed for: the radius widened by far more
/// than the rounding of `x ± radius` and of the cell mapping, so a point whose computed distance
/// is under the radius is never in a cell outside the range (the mappings are monotonic; the extra
/// cells this rarely adds are tested like any other).
#[inline(always)]
fn query_reach(xi: DVec3, radius: f64) -> f64 {
    radius + (radius + xi.abs().max_element()) * 1e-12
}

/// The dense layout's pair search from sorted positions `k0..k1`, as [`with_scan`] runs it.
struct DensePairs<'h, 'f, F> {
    hash: &'h SpatialHash,
    k0: usize,
    k1: usize,
    radius: f64,
    f: &'f mut F,
}

impl<F: FnMut(&NearPair)> ScanUser for DensePairs<'_, '_, F> {
    type Out = ();
    #[inline(always)]
    fn run<S: Scan64>(self, scan: S) {
        self.hash
            .dense_pairs(scan, self.k0, self.k1, self.radius, self.f)
    }
}

impl SpatialHash {
    pub fn new() -> Self {
        Self::default()
    }

    /// Which cell indexing the last [`build`](Self::build) chose.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    #[inline]
    fn hashed_cell_of(&self, p: DVec3) -> [i64; 3] {
        let c = p / self.cell;
        // saturating, so even non-finite positions land in some cell
        [floor_i64(c.x), floor_i64(c.y), floor_i64(c.z)]
    }

    /// Sorts `pos` into cells of side `cell` (must be ≥ the radius later queried).
    pub fn build(&mut self, pos: &[DVec3], cell: f64) {
        self.cell = cell;
        if !self.try_dense(pos, cell) {
            self.build_hashed(pos);
        }
    }

    /// Sorts into the dense grid when the bounding box is finite and small enough; false otherwise.
    fn try_dense(&mut self, pos: &[DVec3], cell: f64) -> bool {
        let Some(&first) = pos.first() else {
            return false;
        };
        let (mut lo, mut hi) = (first, first);
        // p · 0 is 0 for a finite p and NaN otherwise: one sum instead of a branch per point
        let mut zero = DVec3::ZERO;
        for &p in pos {
            lo = lo.min(p);
            hi = hi.max(p);
            zero += p * 0.0;
        }
        let finite = zero == DVec3::ZERO;
        let inv_cell = 1.0 / cell;
        let extent = (hi - lo) * inv_cell;
        let limit = (DENSE_CELLS_PER_POINT * pos.len() + DENSE_MIN_CELLS) as f64;
        // the product in f64 first: a wide box must not overflow the integer cell count
        let cells_f =
            (extent.x.floor() + 1.0) * (extent.y.floor() + 1.0) * (extent.z.floor() + 1.0);
        if !(finite && inv_cell.is_finite() && cell > 0.0 && cells_f <= limit) {
            return false;
        }
        let dims = [
            extent.x as usize + 1,
            extent.y as usize + 1,
            extent.z as usize + 1,
        ];
        let grid = Grid {
            origin: lo,
            inv_cell,
            dims,
            margin: (lo.abs().max_element() + (hi - lo).max_element()) * 1e-12,
        };
        self.layout = Layout::Dense;
        self.grid = grid;
        let cells = dims[0] * dims[1] * dims[2];
        self.starts.clear();
        self.starts.resize(cells + 1, 0);
        // every slot is written below: only the length needs setting
        self.cell_of_point.resize(pos.len(), 0);
        // the cells and their counts in one pass
        for (c, &p) in self.cell_of_point.iter_mut().zip(pos) {
            let cell = grid.cell_of_inside(p);
            *c = cell as u32;
            self.starts[cell] += 1;
        }
        self.sort_by_cell(pos, cells);
        true
    }

    fn build_hashed(&mut self, pos: &[DVec3]) {
        let n = pos.len();
        let size = (2 * n).next_power_of_two().max(16);
        self.layout = Layout::Hashed;
        self.mask = size as u64 - 1;
        self.starts.clear();
        self.starts.resize(size + 1, 0);
        self.cell_of_point.clear();
        for &p in pos {
            let b = (cell_key(self.hashed_cell_of(p)) & self.mask) as u32;
            self.cell_of_point.push(b);
            self.starts[b as usize] += 1;
        }
        self.sort_by_cell(pos, size);
    }

    /// Counting sort of the points by `cell_of_point` into `cells` cells (`starts[c]` holding
    /// cell c's count), stable (each cell in ascending point order), with the coordinates copied
    /// in the sorted order.
    fn sort_by_cell(&mut self, pos: &[DVec3], cells: usize) {
        let n = pos.len();
        // inclusive prefix sums: starts[c] = the end of cell c
        let mut sum = 0;
        for s in &mut self.starts[..cells] {
            sum += *s;
            *s = sum;
        }
        self.starts[cells] = n as u32;
        // every slot is written below: only the length needs setting
        self.sorted.resize(n, 0);
        for v in [&mut self.xs, &mut self.ys, &mut self.zs] {
            v.resize(n, 0.0);
        }
        // fill each cell from its back so it ends up in ascending point order, and starts[c]
        // moves down to the start of cell c
        let (sorted, xs, ys, zs) = (
            &mut self.sorted[..n],
            &mut self.xs[..n],
            &mut self.ys[..n],
            &mut self.zs[..n],
        );
        for (i, (&c, &p)) in self.cell_of_point[..n].iter().zip(pos).enumerate().rev() {
            let start = &mut self.starts[c as usize];
            *start -= 1;
            let k = *start as usize;
            sorted[k] = i as u32;
            xs[k] = p.x;
            ys[k] = p.y;
            zs[k] = p.z;
        }
    }

    /// Calls `f(j, xi − pos[j], squared distance)` for the candidates j in `lo..hi` of the
    /// sorted order closer than `r2.sqrt()` to `xi`, in order.
    #[inline(always)]
    fn scan(&self, lo: usize, hi: usize, xi: DVec3, r2: f64, f: &mut impl FnMut(u32, DVec3, f64)) {
        let (xs, ys, zs, ids) = (
            &self.xs[lo..hi],
            &self.ys[lo..hi],
            &self.zs[lo..hi],
            &self.sorted[lo..hi],
        );
        for k in 0..ids.len() {
            let d = DVec3::new(xi.x - xs[k], xi.y - ys[k], xi.z - zs[k]);
            let d2 = d.length_squared();
            if d2 < r2 {
                f(ids[k], d, d2);
            }
        }
    }

    /// The point at sorted position k.
    #[inline(always)]
    fn sorted_point(&self, k: usize) -> DVec3 {
        DVec3::new(self.xs[k], self.ys[k], self.zs[k])
    }

    /// Calls `f(j, pos[i] − pos[j], squared distance)` for every j ≠ i closer than `radius` to
    /// point i, in a fixed order. `pos` must be the positions the hash was built over (the
    /// candidates' positions come from the hash's own sorted copy).
    ///
    /// The cells holding the ball's bounding box hold every neighbour: with cells at least
    /// 2·radius wide that is a 2 × 2 × 2 block (in the dense grid, 4 runs of 2 adjacent cells).
    #[inline]
    pub fn for_each_near(
        &self,
        pos: &[DVec3],
        i: usize,
        radius: f64,
        mut f: impl FnMut(usize, DVec3, f64),
    ) {
        let r2 = radius * radius;
        let xi = pos[i];
        let m = query_reach(xi, radius);
        let mut near = |j: u32, d: DVec3, d2: f64| {
            if j as usize != i {
                f(j as usize, d, d2);
            }
        };
        match self.layout {
            Layout::Dense => {
                let g = &self.grid;
                let lo = g.coords(xi - DVec3::splat(m));
                let hi = g.coords(xi + DVec3::splat(m));
                let [nx, ny, _] = g.dims;
                for z in lo[2]..=hi[2] {
                    for y in lo[1]..=hi[1] {
                        let row = (z * ny + y) * nx;
                        let a = self.starts[row + lo[0]] as usize;
                        let b = self.starts[row + hi[0] + 1] as usize;
                        self.scan(a, b, xi, r2, &mut near);
                    }
                }
            }
            Layout::Hashed => self.for_each_near_hashed(xi, m, r2, &mut near),
        }
    }

    /// The hashed layout's query: every candidate of the buckets covering the ball of half-width
    /// `m` around `xi`, the point itself included.
    fn for_each_near_hashed(
        &self,
        xi: DVec3,
        m: f64,
        r2: f64,
        f: &mut impl FnMut(u32, DVec3, f64),
    ) {
        // the cells of x − m and x + m bound the ball: with cells at least the radius wide, at
        // most 4 per axis (3 but for the widening margin)
        let lo = self.hashed_cell_of(xi - DVec3::splat(m));
        let hi = self.hashed_cell_of(xi + DVec3::splat(m));
        let span = [
            hi[0].wrapping_sub(lo[0]),
            hi[1].wrapping_sub(lo[1]),
            hi[2].wrapping_sub(lo[2]),
        ];
        // coordinates so large that x ± radius rounds across many cells (a blown-up cloth): the
        // 27 cells around the point's own, as far as such coordinates can be told apart
        let (lo, span) = if span.iter().all(|&s| (0..=3).contains(&s)) {
            (lo, span)
        } else {
            let c = self.hashed_cell_of(xi);
            (
                [
                    c[0].wrapping_sub(1),
                    c[1].wrapping_sub(1),
                    c[2].wrapping_sub(1),
                ],
                [2, 2, 2],
            )
        };
        let mut seen = [u32::MAX; 64];
        let mut n_seen = 0;
        for dx in 0..=span[0] {
            for dy in 0..=span[1] {
                for dz in 0..=span[2] {
                    let cell = [
                        lo[0].wrapping_add(dx),
                        lo[1].wrapping_add(dy),
                        lo[2].wrapping_add(dz),
                    ];
                    let b = (cell_key(cell) & self.mask) as u32;
                    if seen[..n_seen].contains(&b) {
                        continue;
                    }
                    seen[n_seen] = b;
                    n_seen += 1;
                    let (a, e) = (
                        self.starts[b as usize] as usize,
                        self.starts[b as usize + 1] as usize,
                    );
                    self.scan(a, e, xi, r2, f);
                }
            }
        }
    }

    /// Calls `f` once for every pair of points closer than `radius` (unordered: each pair once,
    /// with `d = pos[a] − pos[b]`), in an order fixed by the positions alone. From `par_min`
    /// points on, the search runs on all threads in fixed tasks whose pairs are then reported in
    /// task order: the same pairs in the same order on any number of threads. (`f` must not
    /// search this hash again: the tasks' buffers are held while it runs.)
    ///
    /// Half the distance tests of querying every point: in the dense grid, the point at sorted
    /// position k tests only later positions (the rest of its own cell, the later cells of its
    /// row, the later rows of its block), which finds each pair from its earlier end.
    pub fn for_each_pair(&self, radius: f64, par_min: usize, mut f: impl FnMut(&NearPair)) {
        let n = self.sorted.len();
        // a poisoned lock only means an earlier call panicked; the buffers are refilled anyway
        let mut tasks = self.tasks.0.lock().unwrap_or_else(|e| e.into_inner());
        let parallel = n >= par_min.max(2 * PAIR_CHUNK) && rayon::current_num_threads() > 1;
        let count = if parallel { n.div_ceil(PAIR_CHUNK) } else { 1 };
        if tasks.len() < count {
            tasks.resize_with(count, Task::default);
        }
        if !parallel {
            self.pairs_from(0, n, radius, &mut f);
            return;
        }
        tasks[..count]
            .par_iter_mut()
            .enumerate()
            .for_each(|(t, task)| {
                let Task { pairs } = task;
                pairs.clear();
                let k0 = t * PAIR_CHUNK;
                let k1 = (k0 + PAIR_CHUNK).min(n);
                self.pairs_from(k0, k1, radius, &mut |p| pairs.push(*p));
            });
        for task in &tasks[..count] {
            task.pairs.iter().for_each(&mut f);
        }
    }

    /// The pairs whose earlier end (in the sorted order) is at a sorted position in `k0..k1`.
    fn pairs_from(&self, k0: usize, k1: usize, radius: f64, f: &mut impl FnMut(&NearPair)) {
        match self.layout {
            Layout::Dense => with_scan(DensePairs {
                hash: self,
                k0,
                k1,
                radius,
                f,
            }),
            Layout::Hashed => {
                // buckets follow no spatial order: each pair is reported from its lower index
                let r2 = radius * radius;
                for k in k0..k1 {
                    let xi = self.sorted_point(k);
                    let a = self.sorted[k];
                    let m = query_reach(xi, radius);
                    self.for_each_near_hashed(xi, m, r2, &mut |b, d, d2| {
                        if a < b {
                            f(&NearPair { a, b, d, d2 });
                        }
                    });
                }
            }
        }
    }

    /// The dense grid's pair search. Each point tests the sorted positions after its own in the
    /// cells its ball can reach, one run per row of cells; rows before its own lie wholly before
    /// it in the sorted order, so it meets the later points of its cell, the later cells of its
    /// row and the later rows, never an earlier point, and each pair comes from its earlier end.
    ///
    /// Where cells are wider than the reach (self-collision's are twice it), the ball reaches at
    /// most one cell further on each axis, and only on the side the point is near: the rows and
    /// their cell boundaries are looked up once per cell, and each point picks 1 or 2 cells per
    /// axis by comparing its offset in the cell with the reach (1–5 runs, about a third of the
    /// candidates of the cell's 3 × 3 × 3 block). Finer grids take each point's range of cells
    /// ([`dense_pairs_by_point`](Self::dense_pairs_by_point)). Either way the hits come rows
    /// ascending, each ascending: the order depends on the positions alone.
    ///
    /// `scan` is the candidate scan of the process's level (`kernels::hash::with_scan`).
    #[inline(always)]
    fn dense_pairs<S: Scan64>(
        &self,
        scan: S,
        k0: usize,
        k1: usize,
        radius: f64,
        f: &mut impl FnMut(&NearPair),
    ) {
        let g = &self.grid;
        let reach = g.reach_in_cells(radius);
        if reach.is_nan() || reach >= 1.0 {
            return self.dense_pairs_by_point(scan, k0, k1, radius, f);
        }
        let [nx, ny, nz] = g.dims;
        let r2 = radius * radius;
        let reach = DVec3::splat(reach);
        let mut k = k0;
        while k < k1 {
            let cell = self.cell_of_point[self.sorted[k] as usize] as usize;
            let own = g.coords(self.sorted_point(self.starts[cell] as usize));
            let own_f = DVec3::new(own[0] as f64, own[1] as f64, own[2] as f64);
            // the rows of the cell's block from its own on, ascending (dz, dy = (0, 0), (0, 1),
            // (1, −1), (1, 0), (1, 1)), each as the sorted positions where its cells own.x − 1,
            // own.x, own.x + 1 and own.x + 2 begin (clamped to the row; none for a row off the
            // grid)
            let mut rows = [[0usize; 4]; 5];
            // bit i: row i is on the grid
            let mut present = 0u32;
            for (i, (dz, dy)) in [(0, 0), (0, 1), (1, -1), (1, 0), (1, 1)]
                .into_iter()
                .enumerate()
            {
                let (z, y) = (own[2] + dz, own[1].wrapping_add_signed(dy));
                if z < nz && y < ny {
                    let base = (z * ny + y) * nx;
                    let x = own[0];
                    rows[i] = [x.saturating_sub(1), x, x + 1, (x + 2).min(nx)]
                        .map(|c| self.starts[base + c] as usize);
                    present |= 1 << i;
                }
            }
            let stop = (self.starts[cell + 1] as usize).min(k1);
            for q in k..stop {
                let xi = self.sorted_point(q);
                // the cell mapping of `try_dense`, so the offset is in [0, 1) on each axis
                let offset = (xi - g.origin) * g.inv_cell - own_f;
                let near_lo = offset.cmplt(reach).bitmask();
                let near_hi = (DVec3::ONE - offset).cmple(reach).bitmask();
                let (x0, x1) = (1 - (near_lo & 1) as usize, 2 + (near_hi & 1) as usize);
                // bits as `rows`' (x, y, z = bits 0, 1, 2 of the masks)
                let (lo_y, hi_y, hi_z) = ((near_lo >> 1) & 1, (near_hi >> 1) & 1, near_hi >> 2);
                let wanted = 1 | hi_y << 1 | (hi_z & lo_y) << 2 | hi_z << 3 | (hi_z & hi_y) << 4;
                self.scan_run(scan, q, q + 1, rows[0][x1], r2, f);
                let mut todo = (wanted & present) >> 1;
                while todo != 0 {
                    let i = 1 + todo.trailing_zeros() as usize;
                    todo &= todo - 1;
                    self.scan_run(scan, q, rows[i][x0], rows[i][x1], r2, f);
                }
            }
            k = stop;
        }
    }

    /// [`dense_pairs`](Self::dense_pairs) on any grid: each point's range of cells from the
    /// cells of x ± its query reach.
    #[inline(always)]
    fn dense_pairs_by_point<S: Scan64>(
        &self,
        scan: S,
        k0: usize,
        k1: usize,
        radius: f64,
        f: &mut impl FnMut(&NearPair),
    ) {
        let g = &self.grid;
        let [nx, ny, _] = g.dims;
        let r2 = radius * radius;
        for q in k0..k1 {
            let xi = self.sorted_point(q);
            let m = query_reach(xi, radius);
            let (lo, hi) = (
                g.coords(xi - DVec3::splat(m)),
                g.coords(xi + DVec3::splat(m)),
            );
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    let row = (z * ny + y) * nx;
                    let first = (self.starts[row + lo[0]] as usize).max(q + 1);
                    let end = self.starts[row + hi[0] + 1] as usize;
                    self.scan_run(scan, q, first, end, r2, f);
                }
            }
        }
    }

    /// Reports the pairs of the point at sorted position `q` with the candidates `first..end`
    /// closer than `r2.sqrt()`, in order, 64 candidates at a time.
    #[inline(always)]
    fn scan_run<S: Scan64>(
        &self,
        scan: S,
        q: usize,
        first: usize,
        end: usize,
        r2: f64,
        f: &mut impl FnMut(&NearPair),
    ) {
        let c = Coords {
            xs: &self.xs,
            ys: &self.ys,
            zs: &self.zs,
        };
        let xi = self.sorted_point(q);
        let n = self.sorted.len();
        // the runs lie in the sorted arrays (their bounds come from `starts`)
        assert!(
            end <= n && self.xs.len() == n && self.ys.len() == n && self.zs.len() == n,
            "a run beyond the sorted points"
        );
        let a = self.sorted[q];
        let mut seg = first;
        while seg < end {
            let mut bits = scan.scan64(c, seg, end, xi, r2);
            while bits != 0 {
                let h = seg + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let (xh, b) = (
                    DVec3::new(self.xs[h], self.ys[h], self.zs[h]),
                    self.sorted[h],
                );
                let d = xi - xh;
                f(&NearPair {
                    a,
                    b,
                    d,
                    d2: d.length_squared(),
                });
            }
            seg += 64;
        }
    }

    /// Every unordered pair closer than `radius`, as (lower, higher) index, sorted; for tests and
    /// diagnostics (allocates). `pos` must be the positions the hash was built over.
    pub fn pairs(&self, pos: &[DVec3], radius: f64) -> Vec<(u32, u32)> {
        assert_eq!(
            pos.len(),
            self.sorted.len(),
            "the positions the hash was built over"
        );
        let mut out = Vec::new();
        self.for_each_pair(radius, usize::MAX, |p| {
            out.push((p.a.min(p.b), p.a.max(p.b)));
        });
        out.sort_unstable();
        out
    }
}

/// The brute-force O(n²) pair set the hash must reproduce.
pub fn brute_force_pairs(pos: &[DVec3], radius: f64) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            if pos[i].distance_squared(pos[j]) < radius * radius {
                out.push((i as u32, j as u32));
            }
        }
    }
    out
}

#[cfg(test)]
pub(crate) mod tests;
