//! The grid kernel's spring loops: one family's Hooke (+ damping) forces over a block of a
//! window, added to both ends' sums, at each vector level.

use glam::DVec3;

use super::{level, upto, widest_simd, Level};
use crate::sim::model;

/// Values from one of a task window's arrays to the next where a window fits (up to 4,776 values:
/// rows of up to ~1,190 points): 597 cache lines, so the twelve arrays never start a multiple of
/// 4 KiB apart and fall in different cache sets; a constant, so the AVX2 loop reaches every
/// array of an end from one pointer.
pub const STRIDE: usize = 4776;

/// One family's springs along a row: both ends' positions and velocities (x, y, z, u, v, w),
/// and the rest lengths, NaN where there is no live spring.
pub struct Ends<'a> {
    pub a: [&'a [f64]; 6],
    pub b: [&'a [f64]; 6],
    pub rest: &'a [f64],
    pub k: f64,
    pub kd: f64,
}

/// Where one family's spring forces over a block go: slot t's force is added to `sum[a + t]`
/// (its `a` end) and subtracted from its `b` end's sum.
pub struct Targets<'a> {
    pub sum: [&'a mut [f64]; 3],
    pub a: usize,
    pub b: BEnds,
    /// the `a` range's sums start here, not at what they hold (the block's first family: the
    /// weight, which saves filling the sums first)
    pub start: Option<DVec3>,
}

/// Where the `b` ends' sums of a family's slots are.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BEnds {
    /// slot t's at `sum[b + t]`: in rows below (when rows are short, within eight slots of the
    /// `a` range)
    Row(usize),
    /// slot t's at `sum[a + t − dx]`: the `a` range's own row, dx slots back (horizontal
    /// families; the slots with no spring there, the first dx of each row, carry a zero force)
    SameRow(usize),
}

/// `$loop::<DAMPED, DX, START>(e, targets)` for the case `damped` and `targets` are: one loop
/// for each case, so none tests the case in its body.
macro_rules! each_case {
    ($loop:ident, $e:expr, $damped:expr, $targets:expr) => {
        each_case!(@ $loop, ($e, $targets), $damped, $targets.b, $targets.start.is_some())
    };
    // `$loop::<DAMPED, DX, START>($args)` for the case given
    (@ $loop:ident, ($($arg:expr),*), $damped:expr, $b:expr, $start:expr) => {
        match ($damped, $b, $start) {
            (true, BEnds::Row(_), false) => $loop::<true, 0, false>($($arg),*),
            (true, BEnds::Row(_), true) => $loop::<true, 0, true>($($arg),*),
            (true, BEnds::SameRow(1), false) => $loop::<true, 1, false>($($arg),*),
            (true, BEnds::SameRow(1), true) => $loop::<true, 1, true>($($arg),*),
            (true, BEnds::SameRow(2), false) => $loop::<true, 2, false>($($arg),*),
            (true, BEnds::SameRow(2), true) => $loop::<true, 2, true>($($arg),*),
            (false, BEnds::Row(_), false) => $loop::<false, 0, false>($($arg),*),
            (false, BEnds::Row(_), true) => $loop::<false, 0, true>($($arg),*),
            (false, BEnds::SameRow(1), false) => $loop::<false, 1, false>($($arg),*),
            (false, BEnds::SameRow(1), true) => $loop::<false, 1, true>($($arg),*),
            (false, BEnds::SameRow(2), false) => $loop::<false, 2, false>($($arg),*),
            (false, BEnds::SameRow(2), true) => $loop::<false, 2, true>($($arg),*),
            (_, BEnds::SameRow(_), _) => {
                unreachable!("horizontal families reach one or two slots back")
            }
        }
    };
}

/// Hooke (+ damping) forces of one family's springs over a block, added to their ends' sums,
/// with the widest vector unit the CPU has (`force` is scratch for the paths that keep the forces
/// between passes). On AVX-512 the inverse length comes from the hardware reciprocal square root
/// estimate refined by two Newton steps (a few ulps, like 1 / √ rounded twice) instead of a square
/// root and a division, and products are fused into the sums they feed; elsewhere it is 1 / √ and
/// plain multiplies. Either way each spring's force, and each sum's order of additions (every
/// point: its `a` slot's force, then minus its `b` slot's), is a fixed function of the inputs on
/// a given CPU, so the bits never depend on the number of threads.
pub fn spring_row(e: &Ends, damped: bool, t: Targets, force: [&mut [f64]; 3]) {
    let m = e.rest.len();
    let sum_len = t.sum.iter().map(|s| s.len()).min().unwrap_or(0);
    let b_ok = match t.b {
        BEnds::Row(b) => b + m <= sum_len,
        BEnds::SameRow(dx) => dx <= m,
    };
    let mut ok = t.a + m <= sum_len && b_ok;
    // indexed, not an iterator chain: this runs for every family of every block, and a chain
    // measured slower on small grids (docs/decisions.md)
    #[allow(clippy::needless_range_loop)]
    for c in upto(6) {
        ok &= (e.a[c].len() == m) & (e.b[c].len() == m);
    }
    #[allow(clippy::needless_range_loop)]
    for c in upto(3) {
        ok &= force[c].len() == m;
    }
    assert!(ok, "spring block slices out of range");
    #[cfg(target_arch = "x86_64")]
    {
        if level() == Level::Avx512 {
            // SAFETY: the level is AVX-512 (the CPU has it); every slice and target range is m
            // long (asserted)
            return unsafe { spring_row_avx512(e, damped, t) };
        }
        if avx2_fma() {
            // SAFETY: the CPU has AVX2 and FMA (checked above)
            return unsafe { spring_row_avx2(e, damped, t) };
        }
    }
    spring_row_portable(e, damped, t, force)
}

/// Whether the CPU has what the AVX2 spring loop needs: AVX2 and FMA (every AVX2 CPU but a few
/// VIA ones; elsewhere the portable path gives the same bits, its fused operations through
/// `f64::mul_add`).
#[cfg(target_arch = "x86_64")]
pub(crate) fn avx2_fma() -> bool {
    level() >= Level::Avx2
}

/// [`spring_row_portable`]'s operations four slots at a time (the last ones masked), each
/// force added to its sums right away instead of stored and summed in two more passes: the same
/// IEEE operations in the same order for every point, so the same bits as the portable path.
/// A horizontal family's `b` ends are held in registers as in [`spring_loop`].
///
/// Multiply-adds are fused where one feeds the other: l² and the damping dot product (dx²,
/// then + dy², then + dz²), the damping term into the scale, and a vertical family's d · s into
/// both ends' sums (a horizontal family's d · s is needed rounded, for the shifted subtraction):
/// fewer operations per slot, which is what moves this loop (docs/decisions.md, "Speed").
///
/// # Safety
/// The CPU must have AVX2 and FMA, and every slice `e` and the sums hold must be
/// `e.rest.len()` long.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn spring_row_avx2(e: &Ends, damped: bool, targets: Targets) {
    let mut targets = targets;
    let sum = targets.sum.each_mut().map(|c| c.as_mut_ptr());
    let b_row = match targets.b {
        BEnds::Row(b) => b,
        BEnds::SameRow(_) => 0,
    };
    // raw pointers: the a and b ranges of one array overlap when the rows are short
    let streams = Streams {
        a: e.a.map(|c| c.as_ptr()),
        b: e.b.map(|c| c.as_ptr()),
        rest: e.rest.as_ptr(),
        // SAFETY: the caller's promise: the a range lies in the sums
        sa: sum.map(|c| unsafe { c.add(targets.a) }),
        sb: sum.map(|c| c.wrapping_add(b_row)),
        m: e.rest.len(),
        k: e.k,
        kd: e.kd,
        start: targets.start,
    };
    // SAFETY: the caller's promise, and each_case! calls the loop of the case `targets` has
    unsafe {
        each_case!(@ spring_loop_avx2_any, (&streams), damped, targets.b, targets.start.is_some())
    }
}

/// One family's springs over a block of a window at [`STRIDE`] ([`spring_block_avx2`]): the
/// window slots of the first `a` and `b` ends, and what [`Ends`] and [`Targets`] hold besides.
pub struct FixedRun<'a> {
    pub a: usize,
    pub b: usize,
    pub rest: &'a [f64],
    pub k: f64,
    pub kd: f64,
    pub b_ends: BEnds,
    pub start: Option<DVec3>,
}

/// [`spring_row`] on a task's window laid out at [`STRIDE`] (`block`: its twelve arrays,
/// `STRIDE` apart), where the level is AVX2 (at AVX-512 and portable [`spring_row`] is as fast):
/// whether it ran.
pub fn spring_block(block: &mut [f64], run: &FixedRun, damped: bool) -> bool {
    #[cfg(target_arch = "x86_64")]
    if level() == Level::Avx2 {
        // SAFETY: the level is AVX2, which includes FMA (the CPU has both)
        unsafe { spring_block_avx2(block, run, damped) };
        return true;
    }
    let _ = (block, run, damped);
    false
}

/// [`spring_row_avx2`] on a task's window laid out at [`STRIDE`] (`block`: its twelve arrays,
/// `STRIDE` apart): every stream of an end is that end's first one plus a constant offset, so
/// the loop keeps one pointer an end (and the rest lengths') in registers instead of nineteen.
/// The pointers all come from `block`, so they may reach any of its arrays.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn spring_block_avx2(block: &mut [f64], run: &FixedRun, damped: bool) {
    let m = run.rest.len();
    // every slot the loop touches: state 0..6 and sums 6..9, at a..a + m and b..b + m
    assert!(
        block.len() >= 9 * STRIDE && run.a + m <= STRIDE && run.b + m <= STRIDE,
        "spring block out of the window"
    );
    let base = block.as_mut_ptr();
    let at = |array: usize, slot: usize| base.wrapping_add(array * STRIDE + slot);
    let streams = Streams {
        a: std::array::from_fn(|c| at(c, run.a).cast_const()),
        b: std::array::from_fn(|c| at(c, run.b).cast_const()),
        rest: run.rest.as_ptr(),
        sa: std::array::from_fn(|c| at(6 + c, run.a)),
        sb: std::array::from_fn(|c| at(6 + c, run.b)),
        m,
        k: run.k,
        kd: run.kd,
        start: run.start,
    };
    // SAFETY: the CPU has AVX2 and FMA; every stream lies in `block` (asserted) at the layout
    // `spring_loop_avx2_fixed` assumes, and each_case! calls the loop of the case `run` has
    unsafe {
        each_case!(@ spring_loop_avx2_fixed, (&streams), damped, run.b_ends, run.start.is_some())
    }
}

/// [`spring_loop_avx2`] on streams of one block at [`STRIDE`]: each stream of an end is its first
/// one plus a multiple of `STRIDE` (the sums 6, 7 and 8 strides on), and all come from the
/// pointer to the whole block, so the loop derives them from `e.a[0]` and `e.b[0]`.
///
/// # Safety
/// As [`spring_loop_avx2`], with that layout.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn spring_loop_avx2_fixed<const DAMPED: bool, const DX: usize, const START: bool>(
    e: &Streams,
) {
    // SAFETY: the caller's promise
    unsafe { spring_loop_avx2::<DAMPED, DX, START, true>(e) }
}

/// [`spring_loop_avx2`] on streams anywhere.
///
/// # Safety
/// As [`spring_loop_avx2`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn spring_loop_avx2_any<const DAMPED: bool, const DX: usize, const START: bool>(
    e: &Streams,
) {
    // SAFETY: the caller's promise
    unsafe { spring_loop_avx2::<DAMPED, DX, START, false>(e) }
}

/// What the AVX2 spring loop reads and writes, as raw pointers to each stream's first slot:
/// both ends' positions and velocities (x, y, z, u, v, w), the rest lengths, the `a` ends' sums
/// and the `b` ends' (vertical families only), `m` slots.
#[cfg(target_arch = "x86_64")]
struct Streams {
    a: [*const f64; 6],
    b: [*const f64; 6],
    rest: *const f64,
    sa: [*mut f64; 3],
    sb: [*mut f64; 3],
    m: usize,
    k: f64,
    kd: f64,
    start: Option<DVec3>,
}

/// [`spring_row_avx2`] for one case, as [`spring_loop`] is for AVX-512. With `FIXED` the
/// streams are derived from `e.a[0]` and `e.b[0]` by constant offsets (the layout
/// [`spring_block_avx2`] gives), which keeps the loop's pointers in registers.
///
/// # Safety
/// The CPU must have AVX2 and FMA; every stream of `e` must hold `e.m` slots (the sums of a
/// horizontal family's `b` ends are its `a` sums: `sb` is not read then); the case must be
/// `e`'s; with `FIXED` the streams must lie as `spring_block_avx2` lays them, in one
/// allocation.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn spring_loop_avx2<
    const DAMPED: bool,
    const DX: usize,
    const START: bool,
    const FIXED: bool,
>(
    e: &Streams,
) {
    use std::arch::x86_64::*;
    let m = e.m;
    let (zero, one) = (_mm256_setzero_pd(), _mm256_set1_pd(1.0));
    let (k, kd) = (_mm256_set1_pd(e.k), _mm256_set1_pd(e.kd));
    let (pa, pb, sa, sb) = if FIXED {
        let (a0, b0) = (e.a[0], e.b[0]);
        let at = |p: *const f64, array: usize| p.wrapping_add(array * STRIDE);
        (
            std::array::from_fn(|c| at(a0, c)),
            std::array::from_fn(|c| at(b0, c)),
            std::array::from_fn(|c| at(a0, 6 + c).cast_mut()),
            std::array::from_fn(|c| at(b0, 6 + c).cast_mut()),
        )
    } else {
        (e.a, e.b, e.sa, e.sb)
    };
    let start = e
        .start
        .unwrap_or(DVec3::ZERO)
        .to_array()
        .map(|w| _mm256_set1_pd(w));
    // lanes below `left` of the four from t
    let lanes = _mm256_setr_epi64x(0, 1, 2, 3);
    let tail = |left: usize| _mm256_cmpgt_epi64(_mm256_set1_epi64x(left as i64), lanes);
    let (mut held, mut held_force) = ([zero; 3], [zero; 3]);
    let finish = |held: __m256d, before: __m256d, next: __m256d| -> __m256d {
        // lanes DX.. of `before`, then lanes ..DX of `next`: the forces of slots q + DX
        let across = _mm256_permute2f128_pd::<0x21>(before, next);
        let shifted = match DX {
            1 => _mm256_shuffle_pd::<0b0101>(before, across),
            2 => across,
            _ => unreachable!("horizontal families reach one or two slots back"),
        };
        _mm256_sub_pd(held, shifted)
    };
    // the four slots from t (lanes off `mask` read as 0): d = b − a and the scale s of their
    // forces (force = d · s)
    let force_at = |t: usize, mask: Option<__m256i>| -> ([__m256d; 3], __m256d) {
        // SAFETY: lanes t .. t + 4, masked to the slices' length m
        let ld = |p: *const f64| unsafe {
            match mask {
                None => _mm256_loadu_pd(p.add(t)),
                Some(mask) => _mm256_maskload_pd(p.add(t), mask),
            }
        };
        let dx = _mm256_sub_pd(ld(pb[0]), ld(pa[0]));
        let dy = _mm256_sub_pd(ld(pb[1]), ld(pa[1]));
        let dz = _mm256_sub_pd(ld(pb[2]), ld(pa[2]));
        let l2 = _mm256_fmadd_pd(dz, dz, _mm256_fmadd_pd(dy, dy, _mm256_mul_pd(dx, dx)));
        // `model::lengths`: the quotient beside the root, not after it
        let l = _mm256_sqrt_pd(l2);
        let inv_l2 = _mm256_div_pd(one, l2);
        let rest = ld(e.rest);
        let stretch = _mm256_mul_pd(k, _mm256_sub_pd(l, rest));
        let s = if DAMPED {
            let du = _mm256_sub_pd(ld(pb[3]), ld(pa[3]));
            let dv = _mm256_sub_pd(ld(pb[4]), ld(pa[4]));
            let dw = _mm256_sub_pd(ld(pb[5]), ld(pa[5]));
            let dot = _mm256_fmadd_pd(dz, dw, _mm256_fmadd_pd(dy, dv, _mm256_mul_pd(dx, du)));
            _mm256_mul_pd(_mm256_fmadd_pd(stretch, l, _mm256_mul_pd(kd, dot)), inv_l2)
        } else {
            _mm256_mul_pd(stretch, _mm256_mul_pd(l, inv_l2))
        };
        // `model::spring_scale`'s NaN test: dead slots (a NaN rest length), coincident ends (0 · ∞)
        let defined = _mm256_cmp_pd::<_CMP_ORD_Q>(s, s);
        ([dx, dy, dz], _mm256_and_pd(defined, s))
    };
    // the four slots' forces into their ends' sums
    let mut apply = |t: usize, mask: Option<__m256i>, d: [__m256d; 3], s: __m256d| {
        // SAFETY: as the loads
        unsafe {
            let load = |p: *const f64| match mask {
                None => _mm256_loadu_pd(p),
                Some(mask) => _mm256_maskload_pd(p, mask),
            };
            let store = |p: *mut f64, v: __m256d| match mask {
                None => _mm256_storeu_pd(p, v),
                Some(mask) => _mm256_maskstore_pd(p, mask, v),
            };
            for c in upto(3) {
                let p = sa[c].add(t);
                let sum_a = if START { start[c] } else { load(p) };
                if DX == 0 {
                    store(p, _mm256_fmadd_pd(d[c], s, sum_a));
                    let p = sb[c].add(t);
                    store(p, _mm256_fnmadd_pd(d[c], s, load(p)));
                } else {
                    let fv = _mm256_mul_pd(d[c], s);
                    if t > 0 {
                        let done = finish(held[c], held_force[c], fv);
                        _mm256_storeu_pd(sa[c].add(t - 4), done);
                    }
                    held[c] = _mm256_add_pd(sum_a, fv);
                    held_force[c] = fv;
                }
            }
        }
    };
    let mut t = 0;
    while t + 8 <= m {
        let (d0, s0) = force_at(t, None);
        let (d1, s1) = force_at(t + 4, None);
        apply(t, None, d0, s0);
        apply(t + 4, None, d1, s1);
        t += 8;
    }
    while t < m {
        let mask = (m - t < 4).then(|| tail(m - t));
        let (d, s) = force_at(t, mask);
        apply(t, mask, d, s);
        t += 4;
    }
    if DX > 0 && m > 0 {
        let before = (m - 1) / 4 * 4;
        // the last slots: no slot beyond m pulls back on them (the masked lanes' forces are 0)
        let mask = tail(m - before);
        for c in upto(3) {
            let done = finish(held[c], held_force[c], zero);
            // SAFETY: lanes before .. m of the a range
            unsafe { _mm256_maskstore_pd(sa[c].add(before), mask, done) };
        }
    }
}

/// [`model::spring_scale`] slot by slot into `force`, then the sums.
#[inline(always)]
pub(crate) fn spring_row_portable(
    e: &Ends,
    damped: bool,
    mut targets: Targets,
    force: [&mut [f64]; 3],
) {
    let m = e.rest.len();
    let ([xa, ya, za, ua, va, wa], [xb, yb, zb, ub, vb, wb]) = (e.a, e.b);
    let (rest, k, kd) = (&e.rest[..m], e.k, e.kd);
    let [fx, fy, fz] = force;
    let (fx, fy, fz) = (&mut fx[..m], &mut fy[..m], &mut fz[..m]);
    let (xa, ya, za, xb, yb, zb) = (&xa[..m], &ya[..m], &za[..m], &xb[..m], &yb[..m], &zb[..m]);
    let d = |t: usize| [xb[t] - xa[t], yb[t] - ya[t], zb[t] - za[t]];
    // the vertical families' forces go into their sums fused (see `spring_loop_avx2`), so they
    // keep d · s unrounded: each slot's scale s in fx, d recomputed from the positions
    let fused_sums = matches!(targets.b, BEnds::Row(_));
    for t in upto(m) {
        let [dx, dy, dz] = d(t);
        let l2 = squared_length(dx, dy, dz);
        let s = if damped {
            let dv = [ub[t] - ua[t], vb[t] - va[t], wb[t] - wa[t]];
            let dot = model::damping_dot([dx, dy, dz], dv);
            model::spring_scale::<true>(l2, rest[t], k, kd, dot)
        } else {
            model::spring_scale::<false>(l2, rest[t], k, kd, 0.0)
        };
        if fused_sums {
            fx[t] = s;
        } else {
            (fx[t], fy[t], fz[t]) = (dx * s, dy * s, dz * s);
        }
    }
    let a = targets.a;
    for (c, sum) in targets.sum.iter_mut().enumerate() {
        if let Some(w) = targets.start {
            sum[a..a + m].fill(w[c]);
        }
    }
    // every point gets one a-end and one b-end force per family, so passes over the a range,
    // then the b range give the fused loop's order: its a slot's force, then minus its b slot's
    match targets.b {
        BEnds::Row(b) => {
            for (c, sum) in targets.sum.iter_mut().enumerate() {
                for t in upto(m) {
                    sum[a + t] = d(t)[c].mul_add(fx[t], sum[a + t]);
                }
                for t in upto(m) {
                    sum[b + t] = (-d(t)[c]).mul_add(fx[t], sum[b + t]);
                }
            }
        }
        BEnds::SameRow(dx) => {
            let f = [&*fx, &*fy, &*fz];
            for (s, f) in targets.sum.iter_mut().zip(f) {
                add(&mut s[a..a + m], f);
                sub(&mut s[a..a + m - dx], &f[dx..]);
            }
        }
    }
}

/// |d|² as the AVX2 loop rounds it: dx², then + dy², then + dz², each fused.
#[inline(always)]
fn squared_length(dx: f64, dy: f64, dz: f64) -> f64 {
    dz.mul_add(dz, dy.mul_add(dy, dx * dx))
}

/// [`spring_row_portable`] eight slots at a time (the last ones masked), each force added to its
/// sums right away, with the inverse length y of l² from `vrsqrt14pd` (relative error < 2⁻¹⁴)
/// and two Newton steps y ← y (3/2 − l²/2 · y²) (error ~2⁻⁵⁶ before rounding); l = l² · y.
/// Multiply-adds are fused (the Newton steps, the damping dot product and term, both ends' sums
/// in other rows): faster than `vsqrtpd` + `vdivpd`, at the price of the last bits (the other
/// levels round as `model::lengths` does; tests/spring_rows bound the difference).
///
/// A horizontal family's `b` ends lie in its own `a` range, dx slots back: each vector of `a`-end
/// sums is held in registers until the next vector's forces are in, then stored less the forces
/// of the slots dx further on (`valignq` of the two force vectors), so the sums are written once
/// and the forces never (the first family starts the sums at the weight instead of loading
/// them), with the same bits: the same two roundings per point, in the same order.
///
/// A slot with no live spring has a NaN rest length (`LiveRest`), so liveness comes
/// from the one array the loop streams anyway, not from a mask of its own.
///
/// # Safety
/// The CPU must have AVX-512F, and every slice `e` and the sums hold must be `e.rest.len()` long.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn spring_row_avx512(e: &Ends, damped: bool, targets: Targets) {
    // SAFETY: the caller's promise, and each_case! calls the loop of the case `targets` has
    unsafe { each_case!(spring_loop, e, damped, targets) }
}

/// [`spring_row_avx512`] for one case: damped or not, the `b` ends in rows below (`DX` = 0) or
/// `DX` slots back in the same row, the sums started at the weight (`START`) or not.
///
/// # Safety
/// As [`spring_row_avx512`]; `targets` must be of the case.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn spring_loop<const DAMPED: bool, const DX: usize, const START: bool>(
    e: &Ends,
    mut targets: Targets,
) {
    use std::arch::x86_64::*;
    let m = e.rest.len();
    let (zero, half, three_halves) = (
        _mm512_setzero_pd(),
        _mm512_set1_pd(0.5),
        _mm512_set1_pd(1.5),
    );
    let (k, kd) = (_mm512_set1_pd(e.k), _mm512_set1_pd(e.kd));
    // raw pointers: the a and b ranges of one array overlap when the rows are short
    let sum = targets.sum.each_mut().map(|c| c.as_mut_ptr());
    let sa = sum.map(|c| c.add(targets.a));
    let start = targets
        .start
        .unwrap_or(DVec3::ZERO)
        .to_array()
        .map(|w| _mm512_set1_pd(w));
    let b_row = match targets.b {
        BEnds::Row(b) => b,
        BEnds::SameRow(_) => 0,
    };
    // SameRow: the a-end sums of the eight slots before `t` (not stored yet) and their forces,
    // finished once slot t's forces are known: minus the force of the slot DX further on
    let (mut held, mut held_force) = ([zero; 3], [zero; 3]);
    let finish = |held: __m512d, before: __m512d, next: __m512d| -> __m512d {
        // lanes DX.. of `before`, then lanes ..DX of `next`: the forces of slots q + DX
        let (b, n) = (_mm512_castpd_si512(before), _mm512_castpd_si512(next));
        let shifted = match DX {
            1 => _mm512_alignr_epi64::<1>(n, b),
            2 => _mm512_alignr_epi64::<2>(n, b),
            _ => unreachable!("horizontal families reach one or two slots back"),
        };
        _mm512_sub_pd(held, _mm512_castsi512_pd(shifted))
    };
    // the eight slots from t: d = b − a and the scale s of their forces (force = d · s)
    let force_at = |t: usize, mask: __mmask8| -> ([__m512d; 3], __m512d) {
        // SAFETY: lanes t .. t + 8 masked to the slices' length m
        let ld = |s: &[f64]| unsafe { _mm512_maskz_loadu_pd(mask, s.as_ptr().add(t)) };
        let dx = _mm512_sub_pd(ld(e.b[0]), ld(e.a[0]));
        let dy = _mm512_sub_pd(ld(e.b[1]), ld(e.a[1]));
        let dz = _mm512_sub_pd(ld(e.b[2]), ld(e.a[2]));
        // l² unfused, rounded as the rest lengths' were (`DVec3::distance`): fused, a weightless
        // cloth at rest picked up 5e-30 J (tests/sim_physics wants exactly none)
        let l2 = _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
            _mm512_mul_pd(dz, dz),
        );
        let h = _mm512_mul_pd(half, l2);
        let mut y = _mm512_rsqrt14_pd(l2);
        for _ in upto(2) {
            // y (3/2 − (h y) y)
            let step = _mm512_fnmadd_pd(_mm512_mul_pd(h, y), y, three_halves);
            y = _mm512_mul_pd(y, step);
        }
        let positive = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(l2, zero);
        let inv_l = _mm512_maskz_mov_pd(positive, y);
        let l = _mm512_mul_pd(l2, inv_l);
        // a NaN rest length: no live spring in the slot
        let rest = ld(e.rest);
        let live = _mm512_cmp_pd_mask::<_CMP_ORD_Q>(rest, rest);
        let mut f = _mm512_mul_pd(k, _mm512_sub_pd(l, rest));
        if DAMPED {
            let du = _mm512_sub_pd(ld(e.b[3]), ld(e.a[3]));
            let dv = _mm512_sub_pd(ld(e.b[4]), ld(e.a[4]));
            let dw = _mm512_sub_pd(ld(e.b[5]), ld(e.a[5]));
            let dot = _mm512_fmadd_pd(dz, dw, _mm512_fmadd_pd(dy, dv, _mm512_mul_pd(dx, du)));
            f = _mm512_fmadd_pd(_mm512_mul_pd(kd, dot), inv_l, f);
        }
        // dead slots' lanes (NaN there) zeroed
        ([dx, dy, dz], _mm512_maskz_mul_pd(live, f, inv_l))
    };
    // the eight slots' forces into their ends' sums
    let mut apply = |t: usize, mask: __mmask8, d: [__m512d; 3], s: __m512d| {
        // SAFETY: as the loads
        unsafe {
            for c in upto(3) {
                let p = sa[c].add(t);
                let sum_a = if START {
                    start[c]
                } else {
                    _mm512_maskz_loadu_pd(mask, p)
                };
                if DX == 0 {
                    // both ends take the same exact product d·s, each rounded once
                    _mm512_mask_storeu_pd(p, mask, _mm512_fmadd_pd(d[c], s, sum_a));
                    let p = sum[c].add(b_row + t);
                    let sum_b = _mm512_maskz_loadu_pd(mask, p);
                    _mm512_mask_storeu_pd(p, mask, _mm512_fnmadd_pd(d[c], s, sum_b));
                } else {
                    // the force rounded once, added here and subtracted DX slots back
                    let fv = _mm512_mul_pd(d[c], s);
                    if t > 0 {
                        let done = finish(held[c], held_force[c], fv);
                        _mm512_storeu_pd(sa[c].add(t - 8), done);
                    }
                    held[c] = _mm512_add_pd(sum_a, fv);
                    held_force[c] = fv;
                }
            }
        }
    };
    let mut t = 0;
    // two vectors' forces, then their sums in order, so two independent chains from the
    // positions through the inverse length are in flight. The same operations on every lane,
    // and the sums in the same order, so the same bits.
    while t + 16 <= m {
        let (d0, s0) = force_at(t, 0xff);
        let (d1, s1) = force_at(t + 8, 0xff);
        apply(t, 0xff, d0, s0);
        apply(t + 8, 0xff, d1, s1);
        t += 16;
    }
    while t < m {
        let mask: __mmask8 = if m - t >= 8 {
            0xff
        } else {
            (1u8 << (m - t)) - 1
        };
        let (d, s) = force_at(t, mask);
        apply(t, mask, d, s);
        t += 8;
    }
    if DX > 0 && m > 0 {
        let before = (m - 1) / 8 * 8;
        // the last slots: no slot beyond m pulls back on them (the masked lanes' forces are 0)
        let mask: __mmask8 = if m - before >= 8 {
            0xff
        } else {
            (1u8 << (m - before)) - 1
        };
        for c in upto(3) {
            let done = finish(held[c], held_force[c], zero);
            // SAFETY: lanes before .. m of the a range
            unsafe { _mm512_mask_storeu_pd(sa[c].add(before), mask, done) };
        }
    }
}

widest_simd! {
    /// `s[i] += a[i]`.
    pub(crate) fn add(s: &mut [f64], a: &[f64]) {
        for (s, a) in s.iter_mut().zip(a) {
            *s += *a;
        }
    }
}

widest_simd! {
    /// `s[i] -= b[i]`.
    pub(crate) fn sub(s: &mut [f64], b: &[f64]) {
        for (s, b) in s.iter_mut().zip(b) {
            *s -= *b;
        }
    }
}

#[cfg(test)]
mod tests;
