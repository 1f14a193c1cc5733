//! The grid stencil force kernel: on `build_cloth`'s regular grid every spring family is a fixed
//! (column, row) step, so the cloth is streamed block of rows by block of rows through a window
//! that stays in L2, without index indirection.
//!
//! A block's window holds x, y, z copies of its rows' positions (and velocities, when springs are
//! damped or the integrator is symplectic Euler) and force sums, plus the two rows below it. Each
//! family then runs over the whole block in one vector loop: the springs whose `a` end lies in the
//! block (their `b` ends lie up to two rows lower) add their forces to both ends' sums as they are
//! computed. Every row whose springs are all in is finished at once: stored, or integrated
//! (symplectic Euler, Verlet) into the other state buffer, which the caller swaps in afterwards, so
//! the positions every block reads stay those of the start of the step. The two unfinished rows
//! slide, with their partial sums, to the bottom of the next block's window.
//!
//! Each point receives weight, then, block by block and family by family, its `a` slot's force
//! and minus its `b` slot's, then its wind shares. The blocks are a function of the grid alone;
//! threads take consecutive ranges of blocks, and a range ends with the two rows above it as an
//! extra block that only adds to the `b` ends it owns, by the same code from the same inputs. So
//! every point gets the same sums in the same order on any number of threads, and the bits never
//! depend on it. (They differ from the generic pass's, which sums in spring index order, in the
//! last bits.) Measured against a three-row ring in L1 (docs/speed.md): blocks win on small grids
//! (a loop call per family and block instead of per row), the ring by ~10 % at 256².

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use glam::DVec3;

use crate::sim::integrate::{symplectic_euler, verlet};
use crate::sim::kernels::integrate_rows::{store_row, symplectic_row, verlet_row, Line};
use crate::sim::kernels::spring_rows::{
    spring_block, spring_row, BEnds, Ends, FixedRun, Targets, STRIDE,
};
use crate::sim::kernels::{upto, vector::split_xyz, widest_simd};
use crate::sim::{par, SpringKind, Springs};

pub use crate::sim::grid::FAMILIES;
use crate::sim::grid::{FAMILY_KIND, FAMILY_STEP as STEP};

/// Zeros before a window's first row, so the `b` ends of the grid's first slots (up to two
/// columns off) are read without bounds tests; slots without a spring get a zero force. A whole
/// cache line, so that the rows after it start on lines too (see [`Lines`]).
const PAD: usize = 8;

/// Below this many points the kernel runs on the calling thread: a 32 × 32 step takes a few tens
/// of microseconds, the order of waking a sleeping rayon worker. With nothing but forces and
/// integration in the step (warp_bench), the worker is still spinning when the next step starts,
/// and two threads pay from 32² (quiet machine, 32²: 55,000 against 45,000 steps/s).
pub const PAR_MIN_POINTS: usize = 800;

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

/// The springs of a cloth laid out by family and slot; `None` from [`Stencil::of`] when the
/// springs are not exactly the grid pattern (the generic incidence pass handles those).
#[derive(Clone)]
pub struct Stencil {
    nx: usize,
    ny: usize,
    /// unique per built stencil (clones share it), so scratch derived from it can be reused
    id: u64,
    present: [bool; FAMILIES],
    /// per family, the spring index of each slot (`u32::MAX` where the family has no spring)
    spring_of: [Vec<u32>; FAMILIES],
    /// per family, the rest length of each slot's spring (0 where none)
    rest: [Vec<f64>; FAMILIES],
}

impl std::fmt::Debug for Stencil {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Stencil {{ {}×{}, families {:?} }}",
            self.nx, self.ny, self.present
        )
    }
}

/// Index offset from a family's `a` end to its `b` end (b = a − offset).
fn offset(nx: usize, f: usize) -> usize {
    let (dx, dy) = STEP[f];
    (dy * nx).wrapping_add_signed(dx)
}

/// Whether family `f` has a spring whose `a` end is (i, j).
fn has_a(nx: usize, f: usize, i: usize, j: usize) -> bool {
    let (dx, dy) = STEP[f];
    let b_col = i as isize - dx;
    j >= dy && b_col >= 0 && (b_col as usize) < nx
}

impl Stencil {
    /// The stencil of `s` on the grid it was built on ([`Stencil::of`]); `None` without one.
    pub fn of_springs(s: &Springs) -> Option<Stencil> {
        let (nx, ny) = s.grid()?;
        Stencil::of(s, nx, ny)
    }

    /// The stencil of `s` on an nx × ny grid, or `None` unless every spring is one of the six grid
    /// families (with its kind), at most one per slot, and every present family is complete.
    pub fn of(s: &Springs, nx: usize, ny: usize) -> Option<Stencil> {
        let n = nx * ny;
        if nx < 2 || ny < 2 {
            return None;
        }
        let mut spring_of: [Vec<u32>; FAMILIES] = std::array::from_fn(|_| vec![u32::MAX; n]);
        for k in upto(s.len()) {
            let (a, b) = (s.a()[k] as usize, s.b()[k] as usize);
            if a >= n || b >= n {
                return None;
            }
            let (i, j) = (a % nx, a / nx);
            let f = (0..FAMILIES).find(|&f| {
                FAMILY_KIND[f] == s.kind()[k] && has_a(nx, f, i, j) && b == a - offset(nx, f)
            })?;
            if spring_of[f][a] != u32::MAX {
                return None;
            }
            spring_of[f][a] = k as u32;
        }
        let present: [bool; FAMILIES] =
            std::array::from_fn(|f| spring_of[f].iter().any(|&k| k != u32::MAX));
        for f in (0..FAMILIES).filter(|&f| present[f]) {
            for (p, &k) in spring_of[f].iter().enumerate() {
                if has_a(nx, f, p % nx, p / nx) != (k != u32::MAX) {
                    return None;
                }
            }
        }
        let rest = std::array::from_fn(|f| {
            spring_of[f]
                .iter()
                .map(|&k| {
                    if k == u32::MAX {
                        0.0
                    } else {
                        s.rest()[k as usize]
                    }
                })
                .collect()
        });
        Some(Stencil {
            nx,
            ny,
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
            present,
            spring_of,
            rest,
        })
    }
}

/// One family's springs as the stencil lays them out, for passes over every spring that want
/// contiguous slots instead of gathers (`stats::measure`): slot `p` (from `first` on) joins
/// points `p` and `p − offset`, with the live rest length `rest_live[p]` (NaN: no live spring).
pub(crate) struct FamilySlots<'a> {
    pub kind: SpringKind,
    pub offset: usize,
    pub first: usize,
    pub rest_live: &'a [f64],
}

impl Stencil {
    /// The present families, in the kernel's order, with their live rest lengths from `live`
    /// (refreshed for this stencil).
    pub(crate) fn families<'a>(
        &'a self,
        live: &'a LiveRest,
    ) -> impl Iterator<Item = FamilySlots<'a>> {
        (0..FAMILIES).filter(|&f| self.present[f]).map(move |f| {
            let (dx, dy) = STEP[f];
            FamilySlots {
                kind: FAMILY_KIND[f],
                offset: offset(self.nx, f),
                first: dy * self.nx + dx.max(0) as usize,
                rest_live: live.family(self, f),
            }
        })
    }
}

/// The constants of the force model the kernel needs (per family stiffness, damping, weight),
/// and from how many points it splits the rows across threads.
#[derive(Clone, Copy, Debug)]
pub struct ForceModel {
    pub k: [f64; 3],
    pub kd: f64,
    pub weight: DVec3,
    /// [`PAR_MIN_POINTS`], or larger when the rest of the step is mostly serial (`forces::model`)
    pub parallel_from: usize,
}

/// What happens to each point's total force once summed.
#[derive(Clone, Copy, Debug)]
pub enum Finish {
    /// store it in the output buffer
    Store,
    /// symplectic Euler right away: new positions and velocities into the two output buffers
    SymplecticEuler(symplectic_euler::Coefficients),
    /// position Verlet right away: the output buffer holds the previous positions on entry and
    /// the new ones on return
    Verlet(verlet::Coefficients),
}

/// The state one [`run`] reads (the start of the step; never written during it) and the
/// per-point buffers it writes, as [`Finish`] says (unused ones may be empty).
pub struct Io<'a> {
    pub pos: &'a [DVec3],
    pub vel: &'a [DVec3],
    pub out: &'a mut [DVec3],
    pub out_vel: &'a mut [DVec3],
}

/// Points per row block (at most a quarter of the grid's rows, at least one row): a block's
/// window of state and sums stays in L2, and each family runs over a whole block in one call.
const BLOCK_POINTS: usize = 2048;

/// Rows per block of an nx × ny grid: a function of the grid alone, so the blocks, and with them
/// every point's order of additions, are the same on any number of threads.
///
/// A quarter of the rows rather than an eighth: fewer blocks, so less per-block work (window
/// slides, the family calls' set-up) on grids under 128 rows, and still four tasks for four
/// threads.
fn block_rows(nx: usize, ny: usize) -> usize {
    (BLOCK_POINTS / nx).min(ny.div_ceil(4)).max(1)
}

/// One task's window over the rows jb − 2 .. je of the block jb..je it works on, every array
/// indexed `PAD + (row − (jb − 2)) · nx + column` (see [`Window`]): positions (x, y, z) and
/// velocities (u, v, w), force sums, and one family's forces over the block.
///
/// The twelve arrays lie one after another in one allocation, [`STRIDE`] values apart where a
/// window fits in that: the AVX2 spring loop then reaches all six state arrays and the three
/// sums of an end from one pointer by constant offsets ([`spring_block_avx2`]; its damped loop
/// had 19 base pointers for 15 general registers, and reloaded 9 of them from the stack every 8
/// slots).
#[derive(Default)]
struct TaskBuffers {
    /// x, y, z, u, v, w, the three sums, the three forces, `stride` apart
    block: Lines,
    /// the values of each array in use
    len: usize,
    stride: usize,
}

/// The arrays of a task's window, as [`TaskBuffers::parts`] splits them.
struct Parts<'a> {
    state: [&'a mut [f64]; 6],
    sum: [&'a mut [f64]; 3],
    force: [&'a mut [f64]; 3],
}

/// A cache line of f64s.
#[repr(C, align(64))]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct CacheLine([f64; 8]);

/// f64s starting on a cache line: with [`PAD`] a whole line and rows a multiple of eight points
/// long, every row of a window starts on one, so no vector load or store of the `a` ends, the
/// sums or the window's fill straddles two lines.
#[derive(Default)]
struct Lines {
    lines: Vec<CacheLine>,
    len: usize,
}

impl Lines {
    /// `len` values: those kept keep their value, new ones are 0.
    fn resize(&mut self, len: usize) {
        let kept = self.len.min(len);
        self.lines.resize(len.div_ceil(8), CacheLine::default());
        self.len = len;
        self[kept..].fill(0.0);
    }
}

impl std::ops::Deref for Lines {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        &bytemuck::cast_slice(&self.lines)[..self.len]
    }
}

impl std::ops::DerefMut for Lines {
    fn deref_mut(&mut self) -> &mut [f64] {
        &mut bytemuck::cast_slice_mut(&mut self.lines)[..self.len]
    }
}

impl TaskBuffers {
    /// Room for windows of `block_rows` rows of `nx` points (zeros where the layout changed).
    fn fit(&mut self, nx: usize, block_rows: usize) {
        let len = PAD + (block_rows + 2) * nx;
        let stride = if len <= STRIDE {
            STRIDE
        } else {
            len.next_multiple_of(8) + 8
        };
        if (len, stride) != (self.len, self.stride) {
            self.block.resize(0);
            self.block.resize(12 * stride);
            (self.len, self.stride) = (len, stride);
        }
    }

    /// The whole block, when its arrays are [`STRIDE`] apart (for `spring_block`).
    fn at_fixed_stride(&mut self) -> Option<&mut [f64]> {
        (self.stride == STRIDE).then_some(&mut self.block[..])
    }

    /// The window's arrays, each `len` long.
    fn parts(&mut self) -> Parts<'_> {
        let len = self.len;
        let mut arrays = self
            .block
            .chunks_exact_mut(self.stride)
            .map(|a| &mut a[..len]);
        let mut next = || arrays.next().expect("fit made twelve arrays");
        Parts {
            state: std::array::from_fn(|_| next()),
            sum: std::array::from_fn(|_| next()),
            force: std::array::from_fn(|_| next()),
        }
    }
}

/// Where rows sit in a task's window while it holds the block starting at row `jb`.
#[derive(Clone, Copy)]
struct Window {
    nx: usize,
    jb: usize,
}

impl Window {
    /// Index of row `r`'s first point (r ≥ jb − 2).
    #[inline(always)]
    fn at(self, r: usize) -> usize {
        PAD + (r + 2 - self.jb) * self.nx
    }
}

/// Per family, each slot's rest length where its spring is alive and NaN elsewhere, for the
/// springs' flags it was last refreshed from (known by their `alive_revision`): the spring loop
/// streams one array a slot for both (a separate live mask was half that stream), and the
/// statistics read it instead of gathering `alive` through `spring_of` (most of their cost per
/// spring). On cache lines, as the kernel's window is.
#[derive(Default)]
pub struct LiveRest {
    rest_live: [Lines; FAMILIES],
    /// the springs' `alive_revision` and the stencil `rest_live` was derived from
    revision_seen: u64,
    live_of: u64,
}

impl LiveRest {
    /// Refreshes the live rest lengths from the springs' flags (nothing to do when none changed
    /// since the last call).
    pub fn refresh(&mut self, st: &Stencil, springs: &Springs) {
        if self.live_of == st.id && self.revision_seen == springs.alive_revision() {
            return;
        }
        let alive = springs.alive();
        for f in upto(FAMILIES) {
            let live = &mut self.rest_live[f];
            live.resize(st.rest[f].len());
            for ((l, &k), &r) in live.iter_mut().zip(&st.spring_of[f]).zip(&st.rest[f]) {
                *l = if k != u32::MAX && alive[k as usize] {
                    r
                } else {
                    f64::NAN
                };
            }
        }
        self.revision_seen = springs.alive_revision();
        self.live_of = st.id;
    }

    /// Family `f`'s live rest lengths by slot (as [`Stencil::families`] numbers them), as last
    /// refreshed for `st`.
    pub(crate) fn family(&self, st: &Stencil, f: usize) -> &[f64] {
        assert!(self.live_of == st.id, "refresh before reading");
        &self.rest_live[f]
    }
}

/// Buffers the kernel reuses from step to step (kept by the caller, e.g. the `Stepper`).
#[derive(Default)]
pub struct Scratch {
    /// the stencil of the springs last seen, with their `topology`
    layout: Option<(u64, Option<Arc<Stencil>>)>,
    pub live: LiveRest,
    tasks: Vec<TaskBuffers>,
    /// the other velocity buffer of symplectic Euler (the caller swaps it with the cloth's)
    pub vel_next: Vec<DVec3>,
}

impl Scratch {
    /// The stencil of `springs`, built the first time their topology is seen; `None` unless they
    /// are `build_cloth`'s pattern on the grid they were built on.
    pub fn stencil(&mut self, springs: &Springs) -> Option<Arc<Stencil>> {
        match &self.layout {
            Some((topology, st)) if *topology == springs.topology() => st.clone(),
            _ => {
                let st = Stencil::of_springs(springs).map(Arc::new);
                self.layout = Some((springs.topology(), st.clone()));
                st
            }
        }
    }

    /// Refreshes the live rest lengths from the springs' flags (nothing to do when none changed
    /// since the last call).
    pub fn refresh_live(&mut self, st: &Stencil, springs: &Springs) {
        self.live.refresh(st, springs);
    }
}

/// How many tasks (consecutive ranges of blocks) the kernel splits an nx × ny cloth into.
fn task_count(nx: usize, ny: usize, parallel_from: usize) -> usize {
    if nx * ny >= parallel_from {
        let blocks = ny.div_ceil(block_rows(nx, ny));
        rayon::current_num_threads().clamp(1, blocks)
    } else {
        1
    }
}

/// Total spring + weight (+ wind) force on every point of `io.pos`, then `finish` for each point
/// into `io`'s outputs; the rows split into one consecutive range per thread (halved recursively
/// with `par::join`, so nothing is allocated). [`Scratch::refresh_live`] must have seen the
/// springs' current `alive`.
pub fn run(
    st: &Stencil,
    scratch: &mut Scratch,
    model: &ForceModel,
    wind_share: Option<&[DVec3]>,
    finish: Finish,
    pinned: &[bool],
    io: Io,
) {
    let n = st.nx * st.ny;
    assert!(io.pos.len() == n && io.vel.len() == n && pinned.len() == n);
    let outputs = match finish {
        Finish::Store | Finish::Verlet(_) => (n, 0),
        Finish::SymplecticEuler(_) => (n, n),
    };
    assert_eq!((io.out.len(), io.out_vel.len()), outputs);
    assert!(scratch.live.live_of == st.id, "refresh_live before run");
    let tasks = task_count(st.nx, st.ny, model.parallel_from);
    if scratch.tasks.len() < tasks {
        scratch.tasks.resize_with(tasks, TaskBuffers::default);
    }
    let ctx = Kernel {
        st,
        rest_live: &scratch.live.rest_live,
        model,
        wind_share,
        finish,
        pinned,
        pos: io.pos,
        vel: io.vel,
    };
    let rows = Outputs {
        out: io.out,
        vel: io.out_vel,
    };
    let blocks = st.ny.div_ceil(block_rows(st.nx, st.ny));
    run_blocks(&ctx, rows, 0, blocks, tasks, &mut scratch.tasks[..tasks]);
}

/// What every task of one [`run`] shares.
struct Kernel<'a> {
    st: &'a Stencil,
    rest_live: &'a [Lines; FAMILIES],
    model: &'a ForceModel,
    wind_share: Option<&'a [DVec3]>,
    finish: Finish,
    pinned: &'a [bool],
    pos: &'a [DVec3],
    vel: &'a [DVec3],
}

/// A task's share of the outputs: the points of its rows.
struct Outputs<'a> {
    out: &'a mut [DVec3],
    vel: &'a mut [DVec3],
}

/// The first `len` elements of `s`, leaving the rest in `s` (empty slices stay empty).
fn take_front<'a>(s: &mut &'a mut [DVec3], len: usize) -> &'a mut [DVec3] {
    let whole = std::mem::take(s);
    let (head, tail) = whole.split_at_mut(len.min(whole.len()));
    *s = tail;
    head
}

impl<'a> Outputs<'a> {
    /// The first `len` points of each output, and the rest.
    fn split_at(self, len: usize) -> (Outputs<'a>, Outputs<'a>) {
        let (mut out, mut vel) = (self.out, self.vel);
        let head = Outputs {
            out: take_front(&mut out, len),
            vel: take_front(&mut vel, len),
        };
        (head, Outputs { out, vel })
    }
}

/// Blocks `b0..b1` (whose rows' outputs `rows` holds) on `tasks` threads, each with its own
/// buffers; the task boundaries fall on block boundaries.
fn run_blocks(
    k: &Kernel,
    rows: Outputs,
    b0: usize,
    b1: usize,
    tasks: usize,
    bufs: &mut [TaskBuffers],
) {
    let (nx, ny) = (k.st.nx, k.st.ny);
    let br = block_rows(nx, ny);
    let row = |b: usize| (b * br).min(ny);
    if tasks > 1 {
        let left = tasks / 2;
        let mid = b0 + (b1 - b0) * left / tasks;
        let (lrows, rrows) = rows.split_at((row(mid) - row(b0)) * nx);
        let (lbuf, rbuf) = bufs.split_at_mut(left);
        par::join(
            || run_blocks(k, lrows, b0, mid, left, lbuf),
            || run_blocks(k, rrows, mid, b1, tasks - left, rbuf),
        );
        return;
    }
    task(k, row(b0), row(b1), &mut bufs[0], rows);
}

widest_simd! {
    /// Rows `r0..r1`, block by block, then the (up to) two rows above them as a last block that
    /// only adds to the `b` ends in the range (its own points are another task's); each row is
    /// finished once the springs of the two rows above it are in.
    fn task(k: &Kernel, r0: usize, r1: usize, buf: &mut TaskBuffers, rows: Outputs) {
        let mut rows = rows;
        let (nx, ny) = (k.st.nx, k.st.ny);
        let br = block_rows(nx, ny);
        buf.fit(nx, br.max(2));
        let mut prev = None;
        let mut jb = r0;
        while jb < r1 || (jb == r1 && r1 < ny && prev.is_some()) {
            let je = if jb < r1 {
                (jb + br).min(r1)
            } else {
                (r1 + 2).min(ny)
            };
            let w = Window { nx, jb };
            load_window(k, w, je, prev, buf);
            for f in (0..FAMILIES).filter(|&f| k.st.present[f]) {
                // in the last block only the springs reaching back into the task's rows: a rows
                // below r1 + dy (none of a horizontal family); the rest would add to sums of rows
                // another task finishes (at 32² on two threads, 7 of the first task's 108 rows of
                // a family)
                let a_end = if jb >= r1 { je.min(r1 + STEP[f].1) } else { je };
                family(k, f, w, a_end, buf);
            }
            // rows below jb − 2 were finished before; the top two wait for the next block
            // unless none comes
            let complete = if je == ny { je } else { je.saturating_sub(2) };
            let (q0, q1) = (jb.saturating_sub(2).max(r0), complete.min(r1));
            if q0 < q1 {
                finish_rows(k, q0..q1, r0, w, buf, &mut rows);
            }
            prev = Some(jb);
            if jb >= r1 {
                break;
            }
            jb = je;
        }
    }
}

/// Fills the window for the block `w.jb .. je`: the two rows below it slid down from the
/// previous block `prev` (their partial sums included), or loaded fresh; the block's rows
/// loaded, and their sums started at the weight (by the first family, when there is one).
#[inline(always)]
fn load_window(k: &Kernel, w: Window, je: usize, prev: Option<usize>, buf: &mut TaskBuffers) {
    let nx = w.nx;
    // symplectic Euler reads each point's velocity from the window too
    let with_vel = k.model.kd != 0.0 || matches!(k.finish, Finish::SymplecticEuler(_));
    let arrays = if with_vel { 6 } else { 3 };
    let Parts {
        mut state, mut sum, ..
    } = buf.parts();
    let first = match prev {
        Some(pjb) => {
            // rows jb − 2 and jb − 1 (some maybe below the grid) in the previous window
            let from = PAD + (w.jb - pjb) * nx;
            for v in state[..arrays].iter_mut().chain(sum.iter_mut()) {
                v.copy_within(from..from + 2 * nx, PAD);
            }
            w.jb
        }
        None => {
            // rows below the grid: zeros, read only by slots without a spring
            let below = 2usize.saturating_sub(w.jb) * nx;
            for v in state.iter_mut() {
                v[PAD..PAD + below].fill(0.0);
            }
            w.jb.saturating_sub(2)
        }
    };
    // the window's rows are contiguous, as are the cloth's
    let (at, from) = (w.at(first)..w.at(je), first * nx..je * nx);
    let [x, y, z, u, v, wv] = state;
    let m = at.clone();
    split_xyz(
        &k.pos[from.clone()],
        &mut x[m.clone()],
        &mut y[m.clone()],
        &mut z[m],
    );
    if with_vel {
        split_xyz(
            &k.vel[from],
            &mut u[at.clone()],
            &mut v[at.clone()],
            &mut wv[at],
        );
    }
    // the first family starts the block's sums at the weight itself (`Targets::start`)
    if !k.st.present[0] {
        let block = w.at(w.jb)..w.at(je);
        for (c, s) in sum.iter_mut().enumerate() {
            s[block.clone()].fill(k.model.weight[c]);
        }
    }
}

/// Family `f`'s springs with their `a` ends in rows `w.jb .. je`: forces added to both ends'
/// sums (those outside the task's rows land in rows it never finishes).
#[inline(always)]
fn family(k: &Kernel, f: usize, w: Window, je: usize, buf: &mut TaskBuffers) {
    let nx = w.nx;
    let (dx, dy) = STEP[f];
    let j0 = w.jb.max(dy);
    if j0 >= je {
        return;
    }
    let (ia, m) = (w.at(j0), (je - j0) * nx);
    let ib = ia - offset(nx, f);
    let rest = &k.rest_live[f][j0 * nx..je * nx];
    let (spring_k, kd) = (k.model.k[FAMILY_KIND[f] as usize], k.model.kd);
    let damped = kd != 0.0;
    // the b end of slot t is point t − dx of the same row, or a point of a row below
    let b_ends = if dy == 0 {
        BEnds::SameRow(dx as usize)
    } else {
        BEnds::Row(ib)
    };
    let start = (f == 0).then_some(k.model.weight);
    if let Some(block) = buf.at_fixed_stride() {
        let run = FixedRun {
            a: ia,
            b: ib,
            rest,
            k: spring_k,
            kd,
            b_ends,
            start,
        };
        if spring_block(block, &run, damped) {
            return;
        }
    }
    let Parts { state, sum, force } = buf.parts();
    let ends = Ends {
        a: six(&state, ia..ia + m),
        b: six(&state, ib..ib + m),
        rest,
        k: spring_k,
        kd,
    };
    let [fx, fy, fz] = force;
    let force = [&mut fx[..m], &mut fy[..m], &mut fz[..m]];
    let [sx, sy, sz] = sum;
    let targets = Targets {
        sum: [&mut sx[..], &mut sy[..], &mut sz[..]],
        a: ia,
        b: b_ends,
        start,
    };
    spring_row(&ends, damped, targets, force);
}

/// The window's six state arrays over `r`, listed rather than built by `array::from_fn`, whose
/// out-of-line build and copy stalled on store forwarding (6 % of a 32² run: this runs twice
/// per family and block).
#[inline(always)]
fn six<'a>(state: &'a [&mut [f64]; 6], r: std::ops::Range<usize>) -> [&'a [f64]; 6] {
    let [x, y, z, u, v, w] = state;
    [
        &x[r.clone()],
        &y[r.clone()],
        &z[r.clone()],
        &u[r.clone()],
        &v[r.clone()],
        &w[r],
    ]
}

/// Rows `qs` have all their springs: add wind, then store or integrate each point into the
/// task's outputs (whose rows start at `r0`).
#[inline(always)]
fn finish_rows(
    k: &Kernel,
    qs: std::ops::Range<usize>,
    r0: usize,
    w: Window,
    buf: &mut TaskBuffers,
    rows: &mut Outputs,
) {
    let (nx, ny) = (k.st.nx, k.st.ny);
    let points = qs.start * nx..qs.end * nx;
    let at = w.at(qs.start)..w.at(qs.end);
    let Parts { sum, state, .. } = buf.parts();
    let [sx, sy, sz] = sum.map(|c| &mut c[at.clone()]);
    if let Some(w) = k.wind_share {
        for q in qs.clone() {
            let row = (q - qs.start) * nx;
            crate::sim::grid::wind_along_row(nx, ny, w, q, |i, f| {
                sx[row + i] += f.x;
                sy[row + i] += f.y;
                sz[row + i] += f.z;
            });
        }
    }
    let line = Line {
        force: [sx, sy, sz],
        pinned: &k.pinned[points],
        x: std::array::from_fn(|c| &state[c][at.clone()]),
        v: std::array::from_fn(|c| &state[3 + c][at.clone()]),
    };
    let l = (qs.start - r0) * nx..(qs.end - r0) * nx;
    match k.finish {
        Finish::Store => store_row(&line, &mut rows.out[l]),
        Finish::Verlet(c) => verlet_row(&line, c, &mut rows.out[l]),
        Finish::SymplecticEuler(c) => {
            symplectic_row(&line, c, &mut rows.out[l.clone()], &mut rows.vel[l])
        }
    }
}

#[cfg(test)]
mod tests;
