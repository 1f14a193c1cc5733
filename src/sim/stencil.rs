//! The grid stencil force kernel: on `build_cloth`'s regular grid every spring family is a fixed
//! index offset, so spring forces are computed family by family over contiguous slots (no index
//! indirection, SIMD friendly), and each point then sums its up to 12 spring forces in exactly the
//! order of the generic pass (ascending spring index), so both give the same bits.
//!
//! A family's slot p holds the spring whose `a` end is point p; its `b` end is p − offset. The
//! cloth is cut into row blocks small enough that a block's family forces stay in cache; a block
//! computes the forces of its rows and the two rows after them (a point is the `b` end of springs
//! up to two rows further on), then sums and, for the explicit integrators, integrates each point
//! right away (symplectic Euler, Verlet). Threads take consecutive ranges of rows, in one parallel
//! region for the kernel (plus one for the x/y/z snapshot); every point is computed by the same
//! code from the same inputs, so the bits never depend on the number of threads.

use std::sync::atomic::{AtomicU64, Ordering};

use glam::DVec3;

use crate::sim::integrate::{symplectic_euler, verlet};
use crate::sim::{SpringKind, Springs};

/// Structural along x, structural along y, shear ↘ (to i−1, j−1), shear ↙ (to i+1, j−1), bending
/// along x, bending along y: the order of `build_cloth`'s colours.
pub const FAMILIES: usize = 6;

const FAMILY_KIND: [SpringKind; FAMILIES] = [
    SpringKind::Structural,
    SpringKind::Structural,
    SpringKind::Shearing,
    SpringKind::Shearing,
    SpringKind::Bending,
    SpringKind::Bending,
];

/// Points per row block: 18 force arrays of this many f64 (≈ 300 KB) stay in L2.
const BLOCK_POINTS: usize = 2048;

/// Below this many points the kernel runs on the calling thread: a 32 × 32 step takes tens of
/// microseconds, the order of two rayon wake-ups on a loaded 2-core machine. Not yet measured on a
/// quiet machine (docs/speed.md says so); `clothlab bench --sizes 32,48,64 --threads 1,2` does it.
pub const PAR_MIN_POINTS: usize = 3000;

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
    match f {
        0 => 1,
        1 => nx,
        2 => nx + 1,
        3 => nx - 1,
        4 => 2,
        _ => 2 * nx,
    }
}

/// Whether family `f` has a spring whose `a` end is (i, j).
#[inline(always)]
fn has_a(nx: usize, f: usize, i: usize, j: usize) -> bool {
    match f {
        0 => i >= 1,
        1 => j >= 1,
        2 => i >= 1 && j >= 1,
        3 => i + 1 < nx && j >= 1,
        4 => i >= 2,
        _ => j >= 2,
    }
}

/// Whether family `f` has a spring whose `b` end is (i, j) (its `a` end is (i, j) + offset).
#[inline(always)]
fn has_b(nx: usize, ny: usize, f: usize, i: usize, j: usize) -> bool {
    match f {
        0 => i + 1 < nx,
        1 => j + 1 < ny,
        2 => i + 1 < nx && j + 1 < ny,
        3 => i >= 1 && j + 1 < ny,
        4 => i + 2 < nx,
        _ => j + 2 < ny,
    }
}

/// Whether, at point (i, j), family `f`'s spring with its `a` end here comes before the one with
/// its `b` end here: `build_cloth` colours a family's springs by a parity bit of their `a` end and
/// colour 0 comes first.
#[inline(always)]
fn a_first(f: usize, i: usize, j: usize) -> bool {
    let bit = match f {
        0 | 2 | 3 => i,
        1 => j,
        4 => i / 2,
        _ => j / 2,
    };
    bit.is_multiple_of(2)
}

impl Stencil {
    /// The stencil of `s` on an nx × ny grid, or `None` unless every spring is one of the six grid
    /// families (with its kind), every present family is complete, and at every point the springs
    /// come in the order [`a_first`] and the family order give (so the sums match the generic
    /// pass to the bit). Needs `s`'s incidence lists.
    pub fn of(s: &Springs, nx: usize, ny: usize) -> Option<Stencil> {
        let n = nx * ny;
        if s.incidence_offsets.len() != n + 1 || nx < 2 || ny < 2 {
            return None;
        }
        let mut spring_of: [Vec<u32>; FAMILIES] = std::array::from_fn(|_| vec![u32::MAX; n]);
        let mut slot_family = vec![0u8; s.len()];
        for k in 0..s.len() {
            let (a, b) = (s.a[k] as usize, s.b[k] as usize);
            if a >= n || b >= n {
                return None;
            }
            let (i, j) = (a % nx, a / nx);
            let f = (0..FAMILIES).find(|&f| {
                FAMILY_KIND[f] == s.kind[k]
                    && has_a(nx, f, i, j)
                    && a >= offset(nx, f)
                    && b == a - offset(nx, f)
            })?;
            if spring_of[f][a] != u32::MAX {
                return None;
            }
            spring_of[f][a] = k as u32;
            slot_family[k] = f as u8;
        }
        let present: [bool; FAMILIES] =
            std::array::from_fn(|f| spring_of[f].iter().any(|&k| k != u32::MAX));
        for f in (0..FAMILIES).filter(|&f| present[f]) {
            for p in 0..n {
                if has_a(nx, f, p % nx, p / nx) != (spring_of[f][p] != u32::MAX) {
                    return None;
                }
            }
        }
        // the order at every point: families ascending, within a family as `a_first` says
        let (mut expected, mut actual) = (Vec::with_capacity(12), Vec::with_capacity(12));
        for p in 0..n {
            let (i, j) = (p % nx, p / nx);
            expected.clear();
            for f in (0..FAMILIES).filter(|&f| present[f]) {
                let a = has_a(nx, f, i, j).then(|| spring_of[f][p]);
                let b = has_b(nx, ny, f, i, j).then(|| spring_of[f][p + offset(nx, f)]);
                if a_first(f, i, j) {
                    expected.extend(a.into_iter().chain(b));
                } else {
                    expected.extend(b.into_iter().chain(a));
                }
            }
            actual.clear();
            actual.extend(s.incident(p).iter().map(|&e| e >> 1));
            if actual != expected {
                return None;
            }
        }
        let rest = std::array::from_fn(|f| {
            spring_of[f]
                .iter()
                .map(|&k| {
                    if k == u32::MAX {
                        0.0
                    } else {
                        s.rest[k as usize]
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

/// The constants of the force model the kernel needs (per family stiffness, damping, weight).
#[derive(Clone, Copy, Debug)]
pub struct ForceModel {
    pub k: [f64; 3],
    pub kd: f64,
    pub weight: DVec3,
}

/// What happens to each point's total force once summed.
#[derive(Clone, Copy, Debug)]
pub enum Finish {
    /// store it in the output buffer
    Store,
    /// symplectic Euler right away (the output buffer is left untouched)
    SymplecticEuler(symplectic_euler::Coefficients),
    /// position Verlet right away
    Verlet(verlet::Coefficients),
}

/// One task's family force buffers for a row block (x, y, z per family).
#[derive(Default)]
struct BlockForces {
    f: [[Vec<f64>; 3]; FAMILIES],
    /// one row's spring sums (x, y, z) from the vectorised interior gather
    row: [Vec<f64>; 3],
}

/// Buffers the kernel reuses from step to step (kept by the caller, e.g. the `Stepper`).
#[derive(Default)]
pub struct Scratch {
    /// positions and velocities as separate x, y, z arrays (contiguous loads in the kernel)
    soa: [Vec<f64>; 6],
    /// per family, 1 where the slot's spring is alive, 0 elsewhere
    live: [Vec<f64>; FAMILIES],
    /// `springs.alive` and the stencil `live` was derived from
    alive_seen: Vec<bool>,
    live_of: u64,
    blocks: Vec<BlockForces>,
}

impl Scratch {
    fn refresh_live(&mut self, st: &Stencil, alive: &[bool]) {
        if self.live_of == st.id && self.alive_seen == alive {
            return;
        }
        for f in 0..FAMILIES {
            self.live[f].clear();
            self.live[f].extend(st.spring_of[f].iter().map(|&k| {
                if k != u32::MAX && alive[k as usize] {
                    1.0
                } else {
                    0.0
                }
            }));
        }
        self.alive_seen.clear();
        self.alive_seen.extend_from_slice(alive);
        self.live_of = st.id;
    }
}

/// The per-point outputs [`run`] writes, each split into the tasks' rows (those `finish` does not
/// use may be empty).
pub struct Rows<'a> {
    pub out: &'a mut [DVec3],
    pub pos: &'a mut [DVec3],
    pub vel: &'a mut [DVec3],
    pub prev: &'a mut [DVec3],
}

/// The first `len` elements of `s`, leaving the rest in `s` (empty slices stay empty).
fn take_front<'a>(s: &mut &'a mut [DVec3], len: usize) -> &'a mut [DVec3] {
    let whole = std::mem::take(s);
    let (head, tail) = whole.split_at_mut(len.min(whole.len()));
    *s = tail;
    head
}

/// How many tasks (row ranges) the kernel splits an nx × ny cloth into.
fn task_count(nx: usize, ny: usize) -> usize {
    if nx * ny >= PAR_MIN_POINTS {
        rayon::current_num_threads().clamp(1, ny)
    } else {
        1
    }
}

impl Scratch {
    /// Snapshots positions and velocities as x, y, z arrays and refreshes the live masks: the
    /// kernel reads only this snapshot, so [`run`] may integrate `pos` in place.
    pub fn load(&mut self, st: &Stencil, pos: &[DVec3], vel: &[DVec3], alive: &[bool]) {
        let n = st.nx * st.ny;
        assert!(pos.len() == n && vel.len() == n);
        self.refresh_live(st, alive);
        let parallel = task_count(st.nx, st.ny) > 1;
        let [x, y, z, u, v, w] = &mut self.soa;
        for c in [&mut *x, &mut *y, &mut *z, &mut *u, &mut *v, &mut *w] {
            c.resize(n, 0.0);
        }
        split_xyz(pos, [x, y, z], parallel);
        split_xyz(vel, [u, v, w], parallel);
    }
}

/// Total spring + weight (+ wind) force on every point from the snapshot in `scratch` (taken by
/// [`Scratch::load`]), then `finish` for each point into `rows`; the rows split into one
/// consecutive range per thread (halved recursively with `rayon::join`, so nothing is allocated).
pub fn run(
    st: &Stencil,
    scratch: &mut Scratch,
    model: &ForceModel,
    wind_share: Option<&[DVec3]>,
    finish: Finish,
    pinned: &[bool],
    rows: Rows,
) {
    let tasks = task_count(st.nx, st.ny);
    if scratch.blocks.len() < tasks {
        scratch.blocks.resize_with(tasks, BlockForces::default);
    }
    let ctx = Kernel {
        st,
        soa: &scratch.soa,
        live: &scratch.live,
        model,
        wind_share,
        finish,
        pinned,
    };
    run_rows(&ctx, rows, 0, st.ny, tasks, &mut scratch.blocks[..tasks]);
}

/// What every task of one [`run`] shares.
struct Kernel<'a> {
    st: &'a Stencil,
    soa: &'a [Vec<f64>; 6],
    live: &'a [Vec<f64>; FAMILIES],
    model: &'a ForceModel,
    wind_share: Option<&'a [DVec3]>,
    finish: Finish,
    pinned: &'a [bool],
}

impl<'a> Rows<'a> {
    /// The first `len` points of each output, and the rest.
    fn split_at(self, len: usize) -> (Rows<'a>, Rows<'a>) {
        let (mut out, mut pos, mut vel, mut prev) = (self.out, self.pos, self.vel, self.prev);
        let head = Rows {
            out: take_front(&mut out, len),
            pos: take_front(&mut pos, len),
            vel: take_front(&mut vel, len),
            prev: take_front(&mut prev, len),
        };
        (
            head,
            Rows {
                out,
                pos,
                vel,
                prev,
            },
        )
    }
}

/// Rows `r0..r1` (whose outputs `rows` holds) on `tasks` threads, each with its own buffers.
fn run_rows(k: &Kernel, rows: Rows, r0: usize, r1: usize, tasks: usize, bufs: &mut [BlockForces]) {
    let nx = k.st.nx;
    if tasks > 1 {
        let left = tasks / 2;
        let mid = r0 + (r1 - r0) * left / tasks;
        let (lrows, rrows) = rows.split_at((mid - r0) * nx);
        let (lbuf, rbuf) = bufs.split_at_mut(left);
        rayon::join(
            || run_rows(k, lrows, r0, mid, left, lbuf),
            || run_rows(k, rrows, mid, r1, tasks - left, rbuf),
        );
        return;
    }
    let (mut rows, buf) = (rows, &mut bufs[0]);
    let block_rows = (BLOCK_POINTS / nx).max(4);
    let mut jb = r0;
    while jb < r1 {
        let je = (jb + block_rows).min(r1);
        block_forces(k.st, k.soa, k.live, k.model, jb, je, buf);
        let at = Block { jb, je, r0 };
        block_finish(k, at, buf, &mut rows);
        jb = je;
    }
}

/// A row block `jb..je` of a task whose rows start at `r0`.
#[derive(Clone, Copy)]
struct Block {
    jb: usize,
    je: usize,
    r0: usize,
}

/// `x[p], y[p], z[p] = src[p]`, in two halves on two threads when `parallel`.
fn split_xyz(src: &[DVec3], [x, y, z]: [&mut Vec<f64>; 3], parallel: bool) {
    if parallel {
        let half = src.len() / 2;
        let (s0, s1) = src.split_at(half);
        let (x0, x1) = x.split_at_mut(half);
        let (y0, y1) = y.split_at_mut(half);
        let (z0, z1) = z.split_at_mut(half);
        rayon::join(|| split(s0, x0, y0, z0), || split(s1, x1, y1, z1));
    } else {
        split(src, x, y, z);
    }
}

fn split(s: &[DVec3], x: &mut [f64], y: &mut [f64], z: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked above)
            return unsafe { split_avx512(s, x, y, z) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked above)
            return unsafe { split_avx2(s, x, y, z) };
        }
    }
    split_portable(s, x, y, z)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn split_avx512(s: &[DVec3], x: &mut [f64], y: &mut [f64], z: &mut [f64]) {
    split_portable(s, x, y, z)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn split_avx2(s: &[DVec3], x: &mut [f64], y: &mut [f64], z: &mut [f64]) {
    split_portable(s, x, y, z)
}

/// A plain copy, written as zipped iterators so it carries no bounds checks and vectorises.
#[inline(always)]
fn split_portable(s: &[DVec3], x: &mut [f64], y: &mut [f64], z: &mut [f64]) {
    for (((p, x), y), z) in s
        .iter()
        .zip(x.iter_mut())
        .zip(y.iter_mut())
        .zip(z.iter_mut())
    {
        *x = p.x;
        *y = p.y;
        *z = p.z;
    }
}

/// Family forces for the slots of rows `jb .. je + 2` (clamped to the grid) into `buf`, indexed
/// from the block's first point.
fn block_forces(
    st: &Stencil,
    soa: &[Vec<f64>; 6],
    live: &[Vec<f64>; FAMILIES],
    model: &ForceModel,
    jb: usize,
    je: usize,
    buf: &mut BlockForces,
) {
    let nx = st.nx;
    let base = jb * nx;
    let end = (je + 2).min(st.ny) * nx;
    for f in (0..FAMILIES).filter(|&f| st.present[f]) {
        let o = offset(nx, f);
        let lo = base.max(o);
        let [fx, fy, fz] = &mut buf.f[f];
        for v in [&mut *fx, &mut *fy, &mut *fz] {
            v.resize(end - base, 0.0);
        }
        let k = model.k[FAMILY_KIND[f] as usize];
        let args = FamilyArgs {
            pos: [&soa[0], &soa[1], &soa[2]],
            vel: [&soa[3], &soa[4], &soa[5]],
            rest: &st.rest[f],
            live: &live[f],
            lo,
            hi: end,
            o,
            k,
            kd: model.kd,
        };
        let out = [
            &mut fx[lo - base..],
            &mut fy[lo - base..],
            &mut fz[lo - base..],
        ];
        family_forces(&args, out);
    }
}

struct FamilyArgs<'a> {
    pos: [&'a [f64]; 3],
    vel: [&'a [f64]; 3],
    rest: &'a [f64],
    live: &'a [f64],
    lo: usize,
    hi: usize,
    o: usize,
    k: f64,
    kd: f64,
}

/// Runs the family loop with the widest vector unit the CPU has (the same IEEE operations, no
/// FMA, so every path gives the same bits).
fn family_forces(a: &FamilyArgs, out: [&mut [f64]; 3]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked above)
            return unsafe { family_forces_avx512(a, out) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked above)
            return unsafe { family_forces_avx2(a, out) };
        }
    }
    family_forces_portable(a, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn family_forces_avx512(a: &FamilyArgs, out: [&mut [f64]; 3]) {
    family_forces_portable(a, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn family_forces_avx2(a: &FamilyArgs, out: [&mut [f64]; 3]) {
    family_forces_portable(a, out)
}

/// The Hooke + damping force of each slot's spring on its `a` end, the formula of
/// `forces::spring_force` operation for operation (so the bits match).
#[inline(always)]
fn family_forces_portable(a: &FamilyArgs, out: [&mut [f64]; 3]) {
    let (lo, hi, o) = (a.lo, a.hi, a.o);
    let m = hi - lo;
    let [xa, ya, za] = a.pos.map(|c| &c[lo..hi]);
    let [xb, yb, zb] = a.pos.map(|c| &c[lo - o..hi - o]);
    let [ua, va, wa] = a.vel.map(|c| &c[lo..hi]);
    let [ub, vb, wb] = a.vel.map(|c| &c[lo - o..hi - o]);
    let (rest, live) = (&a.rest[lo..hi], &a.live[lo..hi]);
    let [fx, fy, fz] = out;
    let (fx, fy, fz) = (&mut fx[..m], &mut fy[..m], &mut fz[..m]);
    let (k, kd) = (a.k, a.kd);
    // equal lengths stated up front, so the loops carry no bounds checks and vectorise
    for c in [xa, ya, za, xb, yb, zb, ua, va, wa, ub, vb, wb, rest, live] {
        assert_eq!(c.len(), m);
    }
    assert!(fy.len() == m && fz.len() == m);
    if kd != 0.0 {
        for t in 0..m {
            let (dx, dy, dz) = (xb[t] - xa[t], yb[t] - ya[t], zb[t] - za[t]);
            let l = (dx * dx + dy * dy + dz * dz).sqrt();
            let inv_l = if l > 0.0 { 1.0 / l } else { 0.0 };
            let scale = if live[t] != 0.0 { inv_l } else { 0.0 };
            let dot = dx * (ub[t] - ua[t]) + dy * (vb[t] - va[t]) + dz * (wb[t] - wa[t]);
            let f = k * (l - rest[t]) + kd * dot * inv_l;
            let s = f * scale;
            fx[t] = dx * s;
            fy[t] = dy * s;
            fz[t] = dz * s;
        }
    } else {
        for t in 0..m {
            let (dx, dy, dz) = (xb[t] - xa[t], yb[t] - ya[t], zb[t] - za[t]);
            let l = (dx * dx + dy * dy + dz * dz).sqrt();
            let inv_l = if l > 0.0 { 1.0 / l } else { 0.0 };
            let scale = if live[t] != 0.0 { inv_l } else { 0.0 };
            let s = (k * (l - rest[t])) * scale;
            fx[t] = dx * s;
            fy[t] = dy * s;
            fz[t] = dz * s;
        }
    }
}

/// Sums each point of rows `jb..je` (weight, its springs in the generic order, its wind shares)
/// into a row buffer, then finishes the row.
fn block_finish(k: &Kernel, at: Block, buf: &mut BlockForces, rows: &mut Rows) {
    let Kernel {
        st,
        soa,
        model,
        wind_share,
        finish,
        pinned,
        ..
    } = *k;
    let (nx, ny) = (st.nx, st.ny);
    let Block { jb, je, r0 } = at;
    let base = jb * nx;
    let all = st.present.iter().all(|&p| p);
    let mut row = std::mem::take(&mut buf.row);
    for r in &mut row {
        r.resize(nx, 0.0);
    }
    for j in jb..je {
        let lp0 = j * nx - base;
        let interior_row = all && j >= 2 && j + 2 < ny && nx >= 5;
        if interior_row {
            gather_interior(st, model.weight, buf, lp0, j, &mut row);
        }
        for i in 0..nx {
            if !(interior_row && i >= 2 && i + 2 < nx) {
                let f = sum_point(st, model.weight, buf, lp0 + i, i, j);
                [row[0][i], row[1][i], row[2][i]] = f.to_array();
            }
        }
        if let Some(w) = wind_share {
            for i in 0..nx {
                let f = crate::sim::forces::wind_at_point(nx, ny, w, j * nx + i);
                row[0][i] += f.x;
                row[1][i] += f.y;
                row[2][i] += f.z;
            }
        }
        let (p0, q0) = (j * nx, (j - r0) * nx);
        let force = |i: usize| DVec3::new(row[0][i], row[1][i], row[2][i]);
        match finish {
            Finish::Store => {
                for (i, o) in rows.out[q0..q0 + nx].iter_mut().enumerate() {
                    *o = force(i);
                }
            }
            Finish::SymplecticEuler(c) => {
                let line = SymplecticRow {
                    c,
                    pinned: &pinned[p0..p0 + nx],
                    force: [&row[0][..], &row[1][..], &row[2][..]],
                    x: [0, 1, 2].map(|k| &soa[k][p0..p0 + nx]),
                    v: [3, 4, 5].map(|k| &soa[k][p0..p0 + nx]),
                };
                let q = q0..q0 + nx;
                symplectic_row(
                    &line,
                    &mut rows.pos[q.clone()],
                    &mut rows.vel[q.clone()],
                    &mut rows.prev[q],
                );
            }
            Finish::Verlet(c) => {
                for i in 0..nx {
                    let q = q0 + i;
                    let (x, prev) = (&mut rows.pos[q], &mut rows.prev[q]);
                    verlet::step_point(&c, pinned[p0 + i], force(i), x, prev)
                }
            }
        }
    }
    buf.row = row;
}

/// One row's inputs to symplectic Euler: its points' forces, and positions and velocities from the
/// snapshot (the same values `pos` and `vel` held when the step began).
struct SymplecticRow<'a> {
    c: symplectic_euler::Coefficients,
    pinned: &'a [bool],
    force: [&'a [f64]; 3],
    x: [&'a [f64]; 3],
    v: [&'a [f64]; 3],
}

fn symplectic_row(r: &SymplecticRow, pos: &mut [DVec3], vel: &mut [DVec3], prev: &mut [DVec3]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked above)
            return unsafe { symplectic_row_avx512(r, pos, vel, prev) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked above)
            return unsafe { symplectic_row_avx2(r, pos, vel, prev) };
        }
    }
    symplectic_row_portable(r, pos, vel, prev)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn symplectic_row_avx512(
    r: &SymplecticRow,
    pos: &mut [DVec3],
    vel: &mut [DVec3],
    prev: &mut [DVec3],
) {
    symplectic_row_portable(r, pos, vel, prev)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn symplectic_row_avx2(
    r: &SymplecticRow,
    pos: &mut [DVec3],
    vel: &mut [DVec3],
    prev: &mut [DVec3],
) {
    symplectic_row_portable(r, pos, vel, prev)
}

/// `symplectic_euler::step_point` for each point of the row (the one formula), laid out so the
/// loop vectorises.
#[inline(always)]
fn symplectic_row_portable(
    r: &SymplecticRow,
    pos: &mut [DVec3],
    vel: &mut [DVec3],
    prev: &mut [DVec3],
) {
    let m = pos.len();
    for c in r.force.iter().chain(&r.x).chain(&r.v) {
        assert!(c.len() >= m);
    }
    assert!(vel.len() == m && prev.len() == m && r.pinned.len() == m);
    for t in 0..m {
        let mut x = DVec3::new(r.x[0][t], r.x[1][t], r.x[2][t]);
        let mut v = DVec3::new(r.v[0][t], r.v[1][t], r.v[2][t]);
        prev[t] = x;
        let f = DVec3::new(r.force[0][t], r.force[1][t], r.force[2][t]);
        symplectic_euler::step_point(&r.c, r.pinned[t], f, &mut x, &mut v);
        pos[t] = x;
        vel[t] = v;
    }
}

/// The spring sums of the interior points i = 2 .. nx − 2 of row j (all six families present)
/// into `row` (x, y, z): component by component, each family's two springs in the order
/// [`a_first`] gives, as selects rather than branches so the loop vectorises.
fn gather_interior(
    st: &Stencil,
    weight: DVec3,
    buf: &BlockForces,
    lp0: usize,
    j: usize,
    row: &mut [Vec<f64>; 3],
) {
    let nx = st.nx;
    let offsets: [usize; FAMILIES] = std::array::from_fn(|f| offset(nx, f));
    for (c, out) in row.iter_mut().enumerate() {
        let fam: [&[f64]; FAMILIES] = std::array::from_fn(|f| &buf.f[f][c][..]);
        let args = RowArgs {
            fam,
            offsets,
            lp0,
            row_first: [j.is_multiple_of(2), (j / 2).is_multiple_of(2)],
            w: weight[c],
        };
        gather_row(&args, &mut out[..nx]);
    }
}

struct RowArgs<'a> {
    fam: [&'a [f64]; FAMILIES],
    offsets: [usize; FAMILIES],
    lp0: usize,
    /// `a_first` of the two y families (1 and 5), constant along a row
    row_first: [bool; 2],
    w: f64,
}

fn gather_row(a: &RowArgs, out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked above)
            return unsafe { gather_row_avx512(a, out) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked above)
            return unsafe { gather_row_avx2(a, out) };
        }
    }
    gather_row_portable(a, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn gather_row_avx512(a: &RowArgs, out: &mut [f64]) {
    gather_row_portable(a, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn gather_row_avx2(a: &RowArgs, out: &mut [f64]) {
    gather_row_portable(a, out)
}

#[inline(always)]
fn gather_row_portable(a: &RowArgs, out: &mut [f64]) {
    let nx = out.len();
    let m = nx - 4;
    let lo = a.lp0 + 2;
    // per family: its own slots (a ends) and the slots `offset` further on (b ends)
    let own: [&[f64]; FAMILIES] = std::array::from_fn(|f| &a.fam[f][lo..lo + m]);
    let far: [&[f64]; FAMILIES] =
        std::array::from_fn(|f| &a.fam[f][lo + a.offsets[f]..lo + a.offsets[f] + m]);
    let out = &mut out[2..2 + m];
    for c in own.iter().chain(&far) {
        assert_eq!(c.len(), m);
    }
    let [f1, f5] = a.row_first;
    // the pair in order: a end first (+A, then −B) or b end first (−B, then +A)
    let pair = |acc: f64, first: bool, own: f64, far: f64| {
        let (x, y) = if first { (own, -far) } else { (-far, own) };
        acc + x + y
    };
    for t in 0..m {
        // i = t + 2: families 0, 2, 3 alternate with i, family 4 every two
        let i = t + 2;
        let even = i % 2 == 0;
        let quad = (i / 2) % 2 == 0;
        let mut acc = a.w;
        acc = pair(acc, even, own[0][t], far[0][t]);
        acc = pair(acc, f1, own[1][t], far[1][t]);
        acc = pair(acc, even, own[2][t], far[2][t]);
        acc = pair(acc, even, own[3][t], far[3][t]);
        acc = pair(acc, quad, own[4][t], far[4][t]);
        acc = pair(acc, f5, own[5][t], far[5][t]);
        out[t] = acc;
    }
}

/// Weight plus the springs at point (i, j) (block index `lp`), in the generic pass's order, each
/// checked for existence (the edge points, and cloths missing a family).
fn sum_point(
    st: &Stencil,
    weight: DVec3,
    buf: &BlockForces,
    lp: usize,
    i: usize,
    j: usize,
) -> DVec3 {
    let (nx, ny) = (st.nx, st.ny);
    let mut acc = weight;
    for f in 0..FAMILIES {
        if !st.present[f] {
            continue;
        }
        let [fx, fy, fz] = &buf.f[f];
        let at = |q: usize| DVec3::new(fx[q], fy[q], fz[q]);
        let o = offset(nx, f);
        let (ha, hb) = (has_a(nx, f, i, j), has_b(nx, ny, f, i, j));
        if a_first(f, i, j) {
            if ha {
                acc += at(lp);
            }
            if hb {
                acc -= at(lp + o);
            }
        } else {
            if hb {
                acc -= at(lp + o);
            }
            if ha {
                acc += at(lp);
            }
        }
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::{Integrator, Lab, Orientation};
    use crate::sim::build::{build_cloth, mark_alive_triangles, triangle_count};
    use crate::sim::{forces, integrate, Cloth, Scene};

    /// A crumpled, moving, partly torn n × m cloth with damping and wind, so every term counts.
    fn busy(n: usize, m: usize, edit: impl Fn(&mut Lab)) -> (Cloth, Scene, Vec<DVec3>) {
        let mut lab = Lab::default();
        (lab.cloth.nx, lab.cloth.ny) = (n, m);
        lab.cloth.orientation = Orientation::Vertical;
        lab.cloth.spring_damping = 2.0;
        edit(&mut lab);
        let scene = Scene::from_lab(&lab);
        let mut cloth = build_cloth(&lab);
        let mut rng = crate::sim::build::SplitMix64(11);
        for p in 0..cloth.point_count() {
            let jitter = DVec3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 0.5);
            cloth.pos[p] += jitter * 0.003;
            cloth.vel[p] = jitter;
        }
        for k in (3..cloth.springs.len()).step_by(13) {
            cloth.springs.alive[k] = false;
        }
        let mut alive = Vec::new();
        mark_alive_triangles(&cloth, &mut alive);
        let mut wind = vec![DVec3::ZERO; triangle_count(n, m)];
        forces::wind_triangle_forces(&cloth, &alive, forces::wind_at(0.7, 300.0), &mut wind);
        (cloth, scene, wind)
    }

    fn bits(v: &[DVec3]) -> Vec<[u64; 3]> {
        v.iter().map(|p| p.to_array().map(f64::to_bits)).collect()
    }

    fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(f)
    }

    /// Total forces through the stencil kernel and through the generic pass (stencil removed).
    fn both_ways(cloth: &Cloth, scene: &Scene, wind: &[DVec3], threads: usize) -> [Vec<DVec3>; 2] {
        assert!(
            cloth.springs.stencil.is_some(),
            "build_cloth gave no stencil"
        );
        let n = cloth.point_count();
        let mut generic_cloth = cloth.clone();
        generic_cloth.springs.stencil = None;
        on_threads(threads, || {
            let (mut a, mut b) = (vec![DVec3::ZERO; n], vec![DVec3::ZERO; n]);
            forces::total_forces(cloth, scene, Some(wind), &mut a);
            forces::total_forces(&generic_cloth, scene, Some(wind), &mut b);
            [a, b]
        })
    }

    #[test]
    fn stencil_forces_give_the_generic_bits_on_one_and_two_threads() {
        // 70 × 60 points is above PAR_MIN_POINTS, so two threads split the rows
        let (cloth, scene, wind) = busy(70, 60, |_| {});
        let [one, generic] = both_ways(&cloth, &scene, &wind, 1);
        let [two, _] = both_ways(&cloth, &scene, &wind, 2);
        assert!(
            one.iter().any(|f| f.length() > 1.0),
            "forces too small to test"
        );
        assert_eq!(bits(&one), bits(&generic), "stencil vs generic, 1 thread");
        assert_eq!(bits(&two), bits(&generic), "stencil vs generic, 2 threads");
    }

    #[test]
    fn cloths_missing_a_family_or_tiny_still_match_the_generic_pass() {
        for (n, m, shearing, bending) in
            [(9, 7, false, true), (8, 8, true, false), (2, 3, true, true)]
        {
            let (cloth, scene, wind) = busy(n, m, |lab| {
                lab.cloth.shearing = shearing;
                lab.cloth.bending = bending;
            });
            let [stencil, generic] = both_ways(&cloth, &scene, &wind, 1);
            assert_eq!(bits(&stencil), bits(&generic), "{n}×{m}");
        }
    }

    #[test]
    fn fused_integration_gives_the_bits_of_forces_then_advance() {
        for integrator in [Integrator::SymplecticEuler, Integrator::Verlet] {
            let (cloth, mut scene, wind) = busy(64, 50, |lab| lab.cloth.pinned = vec![[0, 49]]);
            scene.integrator = integrator;
            let mut separate = cloth.clone();
            let mut force = vec![DVec3::ZERO; cloth.point_count()];
            forces::total_forces(&separate, &scene, Some(&wind), &mut force);
            integrate::advance(&mut separate, &scene, &force, 0.0, &mut Default::default());
            for threads in [1, 2] {
                let mut fused = cloth.clone();
                let mut kernel = forces::ForceKernel::default();
                on_threads(threads, || {
                    assert!(forces::forces_and_integrate(
                        &mut fused,
                        &scene,
                        Some(&wind),
                        &mut kernel
                    ));
                });
                let what = format!("{integrator:?} on {threads} threads");
                assert_eq!(bits(&fused.pos), bits(&separate.pos), "pos, {what}");
                assert_eq!(bits(&fused.prev), bits(&separate.prev), "prev, {what}");
                assert_eq!(bits(&fused.vel), bits(&separate.vel), "vel, {what}");
            }
        }
    }

    #[test]
    fn tearing_between_steps_refreshes_the_live_springs() {
        let (mut cloth, scene, wind) = busy(20, 20, |_| {});
        let mut kernel = forces::ForceKernel::default();
        let n = cloth.point_count();
        let (mut before, mut after) = (vec![DVec3::ZERO; n], vec![DVec3::ZERO; n]);
        forces::total_forces_with(&cloth, &scene, Some(&wind), &mut kernel, &mut before);
        cloth.springs.alive.iter_mut().for_each(|a| *a = false);
        forces::total_forces_with(&cloth, &scene, Some(&wind), &mut kernel, &mut after);
        // with every spring torn only weight and wind remain
        let mut expected = vec![scene.gravity * scene.point_mass; n];
        forces::add_wind_for_tests(cloth.nx, cloth.ny, &wind, &mut expected);
        assert_ne!(bits(&before), bits(&after));
        assert_eq!(bits(&after), bits(&expected));
    }

    #[test]
    fn springs_off_the_grid_pattern_get_no_stencil() {
        let (cloth, _, _) = busy(6, 6, |_| {});
        let mut s = cloth.springs.clone();
        assert!(Stencil::of(&s, 6, 6).is_some());
        // a spring across the cloth, not one of the six families
        s.b[0] = 35;
        s.build_incidence(36);
        assert!(Stencil::of(&s, 6, 6).is_none());
        // the wrong grid shape
        assert!(Stencil::of(&cloth.springs, 9, 4).is_none());
    }
}
