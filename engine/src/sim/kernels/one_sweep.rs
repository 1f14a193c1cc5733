//! The course's single Provot sweep (`sim.provot_sweeps = 1`) over a grid's sweep order in one
//! pass: at AVX2 eight springs' squared lengths are checked at once on x/y/z copies of the
//! positions; along x (ends one or two points apart) each spring over its bound is shortened
//! before the springs after it in its eight are checked again, elsewhere the eight share no
//! point and those over their bounds are shortened at once. Every spring is thus checked with
//! the positions of its turn: one forward Gauss–Seidel sweep, with the bits of the scalar loop
//! (the same IEEE operations in the same order, no FMA), without the worklist's first check,
//! queues and rounds. The order's regions (stripes of rows, then the bands between them) share
//! no point within each kind, so two threads share the stripes, and each band as soon as the
//! stripes it joins are swept ([`claims`]).

use std::ops::Range;
use std::time::Instant;

use glam::DVec3;

use self::claims::Claims;
use super::provot::Run;
use super::upto;
use crate::sim::par;

mod claims;

/// Runs shorter than this are swept spring by spring (the vector loop reads whole eights,
/// never past a run).
const LANES: usize = 8;

/// A grid's sweep order as runs, split into regions (stripes that share no point, then bands
/// that share no point with each other), with each slot's bound and shares, and everything
/// [`OneSweep::run`]'s unchecked accesses rely on checked once in [`OneSweep::new`].
#[derive(Clone, Debug, Default)]
pub struct OneSweep {
    points: usize,
    regions: Vec<Region>,
    /// how many of the regions are stripes (the first ones)
    stripes: usize,
    /// per slot, ((1 + limit + tolerance) · rest)² (∞ for an empty slot: never over), where a
    /// fix aims, and the share of a correction each end takes
    tol2: Vec<f64>,
    target: Vec<f64>,
    wa: Vec<f64>,
    wb: Vec<f64>,
    /// x/y/z copies of the positions for the vector checks
    xyz: [Vec<f64>; 3],
    /// the latest run's fixes, region by region
    fixes: Vec<Fixes>,
    /// which thread sweeps which region, on two threads
    claims: Claims,
}

/// One region's fixes, two cache lines to itself: every fix pushes onto it, and with two
/// threads' lists on one line the line went back and forth at each push (pinned2 one sweep:
/// the halves ran slower on two threads than on one, docs/decisions.md).
#[derive(Clone, Debug, Default)]
#[repr(align(128))]
struct Fixes {
    list: Vec<Fixed>,
    /// how long the region's latest sweep on two threads took (what the stripes are handed
    /// out by)
    nanos: u64,
}

/// The regions' fixes, for the thread that took a region to write its own.
///
/// Invariant: made in `OneSweep::run` from its `fixes`, which outlive it; each region's entry
/// is reached only by the one thread [`Claims`] handed that region to.
#[derive(Clone, Copy)]
struct FixesOf(*mut Fixes);

// SAFETY: threads reach disjoint entries (the invariant above)
unsafe impl Send for FixesOf {}
unsafe impl Sync for FixesOf {}

impl FixesOf {
    /// Region r's fixes.
    ///
    /// # Safety
    /// r is a region of the run and the caller's alone (the invariant of `FixesOf`).
    #[allow(clippy::mut_from_ref)]
    unsafe fn region(&self, r: usize) -> &mut Fixes {
        // SAFETY: the caller's contract
        unsafe { &mut *self.0.add(r) }
    }
}

/// One region of the order: its runs, and the points they join (a stripe's task copies them).
#[derive(Clone, Debug, Default)]
struct Region {
    runs: Vec<Run>,
    hull: Range<usize>,
}

/// Springs a sweep shortened: lanes `lanes` (bits 0..4) of the four from slot `slot`, lane l
/// joining points `a + l` and `b + l`.
#[derive(Clone, Copy, Debug, Default)]
struct Fixed {
    slot: u32,
    a: u32,
    b: u32,
    lanes: u32,
}

impl Fixed {
    fn one(slot: usize, a: usize, b: usize) -> Fixed {
        Fixed {
            slot: slot as u32,
            a: a as u32,
            b: b as u32,
            lanes: 1,
        }
    }

    /// The lanes set, ascending.
    fn lanes(self) -> impl DoubleEndedIterator<Item = usize> {
        (0..4).filter(move |l| self.lanes >> l & 1 == 1)
    }
}

/// Where one [`OneSweep::run`] works: the positions, their x/y/z copies and the bounds.
///
/// Invariant (what makes the loops' accesses sound): made only in `OneSweep::run` from the
/// order's own slices, and indexed only with the ends and slots of the order's runs, which
/// `OneSweep::new` checked lie inside them; the regions swept at once (stripes with stripes,
/// bands with bands) each read and write only the points of their own range, which do not
/// overlap (a stripe's copied by its own task); the borrows it came from outlive every copy.
#[derive(Clone, Copy)]
struct Shared {
    pos: *mut DVec3,
    x: *mut f64,
    y: *mut f64,
    z: *mut f64,
    tol2: *const f64,
    target: *const f64,
    wa: *const f64,
    wb: *const f64,
}

// SAFETY: the threads that use copies at once touch disjoint points (the invariant above)
unsafe impl Send for Shared {}
unsafe impl Sync for Shared {}

impl OneSweep {
    /// The runs of an order over `points` points, in regions from the slots `starts` (the
    /// first region's 0, ascending), the first `stripes` of them stripes and the rest bands
    /// (runs in ascending slots), and each slot's shares of a correction (`wa`, `wb`: 0 for an
    /// end that does not move). The bounds start infinite ([`OneSweep::set_bounds`] sets them).
    ///
    /// Panics when a run names a point outside the cloth or a slot without shares, two
    /// stripes' points, or two bands', are not separate ranges (a grid cut between rows), or a
    /// band joins a point outside the stripes'.
    pub fn new(
        points: usize,
        runs: &[Run],
        (starts, stripes): (&[usize], usize),
        wa: &[f64],
        wb: &[f64],
    ) -> Self {
        assert_eq!(wa.len(), wb.len(), "shares for both ends of every slot");
        assert!(
            starts.first() == Some(&0) && starts.is_sorted() && stripes <= starts.len(),
            "regions from slot 0 up, the stripes among them"
        );
        let slots = wa.len();
        let mut regions = vec![Region::default(); starts.len()];
        let mut hulls = vec![(usize::MAX, 0usize); starts.len()];
        for &r in runs {
            let (first, len) = (r.first as usize, r.len as usize);
            assert!(
                r.offset <= r.a && (r.a as usize) + len <= points && first + len <= slots,
                "run {r:?} names points outside the cloth's {points} or slots past {slots}"
            );
            let region = starts.partition_point(|&s| s <= first) - 1;
            assert!(
                starts
                    .get(region + 1)
                    .is_none_or(|&next| first + len <= next),
                "run {r:?} crosses into the next region"
            );
            if len > 0 {
                let h = &mut hulls[region];
                *h = (
                    h.0.min((r.a - r.offset) as usize),
                    h.1.max(r.a as usize + len),
                );
            }
            regions[region].runs.push(r);
        }
        for (region, (lo, hi)) in regions.iter_mut().zip(hulls) {
            region.hull = if lo < hi { lo..hi } else { 0..0 };
        }
        let apart = |rs: &[Region], what: &str| {
            let mut hulls: Vec<Range<usize>> = rs.iter().map(|r| r.hull.clone()).collect();
            hulls.retain(|h| !h.is_empty());
            hulls.sort_by_key(|h| h.start);
            for w in hulls.windows(2) {
                assert!(
                    w[0].end <= w[1].start,
                    "two {what}' points {:?} and {:?} overlap",
                    w[0],
                    w[1]
                );
            }
        };
        apart(&regions[..stripes], "stripes");
        apart(&regions[stripes..], "bands");
        let inside = |p: usize| regions[..stripes].iter().any(|r| r.hull.contains(&p));
        for r in regions[stripes..].iter().flat_map(|r| &r.runs) {
            let (a, b) = (r.a as usize, (r.a - r.offset) as usize);
            let ends = (a..a + r.len as usize).chain(b..b + r.len as usize);
            assert!(
                ends.clone().all(inside),
                "run {r:?} of a band joins points outside the stripes"
            );
        }
        let hulls: Vec<Range<usize>> = regions.iter().map(|r| r.hull.clone()).collect();
        let claims = Claims::new(&hulls[..stripes], &hulls[stripes..]);
        OneSweep {
            points,
            regions,
            stripes,
            tol2: vec![f64::INFINITY; slots],
            target: vec![0.0; slots],
            wa: wa.to_vec(),
            wb: wb.to_vec(),
            xyz: Default::default(),
            fixes: vec![Fixes::default(); hulls.len()],
            claims,
        }
    }

    /// Whether the order has more than one stripe (what two threads can share).
    pub fn is_split(&self) -> bool {
        self.stripes > 1
    }

    /// Sets each slot's bound ((1 + limit + tolerance) · rest)² (∞: an empty slot) and the
    /// length its fix aims at.
    ///
    /// Panics unless both cover exactly the order's slots.
    pub fn set_bounds(&mut self, tol2: &[f64], target: &[f64]) {
        let slots = self.tol2.len();
        assert!(
            tol2.len() == slots && target.len() == slots,
            "a bound per slot"
        );
        self.tol2.copy_from_slice(tol2);
        self.target.copy_from_slice(target);
    }

    /// The latest [`OneSweep::run`]'s fixes, region by region in sweep order.
    fn fixed(&self) -> impl DoubleEndedIterator<Item = &Fixed> + '_ {
        self.fixes.iter().flat_map(|f| &f.list)
    }

    /// The latest [`OneSweep::run`]'s fixed slots, in sweep order.
    pub fn fixes(&self) -> impl DoubleEndedIterator<Item = usize> + '_ {
        self.fixed()
            .flat_map(|&f| f.lanes().map(move |l| f.slot as usize + l))
    }

    /// How many slots the latest [`OneSweep::run`] fixed.
    pub fn fix_count(&self) -> usize {
        self.fixed().map(|f| f.lanes.count_ones() as usize).sum()
    }

    /// One forward Gauss–Seidel sweep over the order on `pos`, over-relaxed by `over_relax`:
    /// the stripes, then the bands; with `parallel` and more than one stripe on two threads,
    /// which take the stripes longest first and each band once the stripes it joins are swept,
    /// else in turn, with the
    /// same result: the stripes share no point, nor do the bands, and a band joins only points
    /// of swept stripes.
    ///
    /// Panics when `pos` is not the order's cloth.
    pub fn run(&mut self, pos: &mut [DVec3], over_relax: f64, parallel: bool) {
        let n = self.points;
        assert_eq!(pos.len(), n, "the positions of the order's cloth");
        #[cfg(target_arch = "x86_64")]
        let avx2 = super::level() >= super::Level::Avx2;
        #[cfg(not(target_arch = "x86_64"))]
        let avx2 = false;
        let copy = |v: &mut Vec<f64>| {
            if avx2 {
                v.resize(n, 0.0);
                v.as_mut_ptr()
            } else {
                std::ptr::null_mut()
            }
        };
        let [x, y, z] = &mut self.xyz;
        let shared = Shared {
            pos: pos.as_mut_ptr(),
            x: copy(x),
            y: copy(y),
            z: copy(z),
            tol2: self.tol2.as_ptr(),
            target: self.target.as_ptr(),
            wa: self.wa.as_ptr(),
            wb: self.wb.as_ptr(),
        };
        let (regions, stripes) = (&self.regions, self.stripes);
        // region r's sweep: at AVX2 on the copies, a stripe's points copied first by its own
        // task (a band's were, by the stripes) and the points it moved written back
        let sweep = |r: usize, out: &mut Vec<Fixed>| {
            out.clear();
            let runs = &regions[r].runs;
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                let copied = if r < stripes {
                    regions[r].hull.clone()
                } else {
                    0..0
                };
                // SAFETY: the CPU has AVX2 (the level); `copied` is this task's own range of
                // points (or empty), inside the cloth and the copies; every run's points and
                // slots were checked (the invariant of `Shared`), and the fixes a sweep records
                // join its runs' points
                return unsafe {
                    copy_xyz(shared, copied);
                    sweep_avx2(shared, runs, over_relax, out);
                    write_back(shared, out);
                };
            }
            // SAFETY: as above, without the copies, which the scalar loop does not read
            unsafe { sweep_scalar(shared, runs, over_relax, out) }
        };
        if !(parallel && self.is_split()) {
            for (r, f) in self.fixes.iter_mut().enumerate() {
                sweep(r, &mut f.list);
            }
            return;
        }
        let fixes = &mut self.fixes;
        self.claims.reset(|s| fixes[s].nanos);
        let (claims, of) = (&self.claims, FixesOf(fixes.as_mut_ptr()));
        let work = || {
            while let Some(s) = claims.next_stripe() {
                let started = Instant::now();
                // SAFETY: stripe s is this thread's alone (`FixesOf`)
                let f = unsafe { of.region(s) };
                sweep(s, &mut f.list);
                f.nanos = started.elapsed().as_nanos() as u64;
                claims.finish_stripe(s);
            }
            while let Some(b) = claims.next_band() {
                // SAFETY: band b is this thread's alone (`FixesOf`)
                sweep(stripes + b, unsafe { &mut of.region(stripes + b).list });
            }
        };
        par::join(work, work);
    }
}

/// The x/y/z copies of the points `range`.
///
/// # Safety
/// `p` as `OneSweep::run` makes it, with copies; `range` inside the cloth and this task's.
#[cfg(target_arch = "x86_64")]
unsafe fn copy_xyz(p: Shared, range: Range<usize>) {
    let (start, len) = (range.start, range.len());
    // SAFETY: the caller's contract: no other task reads or writes these points meanwhile
    unsafe {
        let part = |q: *mut f64| std::slice::from_raw_parts_mut(q.add(start), len);
        let pos = std::slice::from_raw_parts(p.pos.add(start), len);
        super::vector::split_xyz(pos, part(p.x), part(p.y), part(p.z));
    }
}

/// The positions of the points `fixed` moved, from the copies a sweep moved them in.
///
/// # Safety
/// `p` as `OneSweep::run` makes it, with copies; `fixed` joining points of the cloth, this
/// task's.
#[cfg(target_arch = "x86_64")]
unsafe fn write_back(p: Shared, fixed: &[Fixed]) {
    for f in fixed {
        for l in f.lanes() {
            for e in [f.a as usize + l, f.b as usize + l] {
                // SAFETY: the caller's contract
                unsafe { *p.pos.add(e) = DVec3::new(*p.x.add(e), *p.y.add(e), *p.z.add(e)) };
            }
        }
    }
}

/// Point `i` where a sweep keeps it: the positions (`COPIES` false) or the copies.
///
/// # Safety
/// `i` a point of the cloth `p` was made from, this task's; copies in `p` when `COPIES`.
#[inline(always)]
unsafe fn get<const COPIES: bool>(p: Shared, i: usize) -> DVec3 {
    // SAFETY: the caller's contract
    unsafe {
        if COPIES {
            DVec3::new(*p.x.add(i), *p.y.add(i), *p.z.add(i))
        } else {
            *p.pos.add(i)
        }
    }
}

/// Sets point `i` where a sweep keeps it (see [`get`]).
///
/// # Safety
/// As [`get`].
#[inline(always)]
unsafe fn put<const COPIES: bool>(p: Shared, i: usize, q: DVec3) {
    // SAFETY: the caller's contract
    unsafe {
        if COPIES {
            (*p.x.add(i), *p.y.add(i), *p.z.add(i)) = (q.x, q.y, q.z);
        } else {
            *p.pos.add(i) = q;
        }
    }
}

/// Shortens slot `k` (ends `a`, `b`), which is over its bound, towards its target: the
/// correction of the worklist's rounds (`sweep::rounds`), operation for operation.
///
/// # Safety
/// As [`get`] for `a` and `b`; `k` a slot of the order.
#[inline(always)]
unsafe fn fix<const COPIES: bool>(p: Shared, over_relax: f64, k: usize, (a, b): (usize, usize)) {
    // SAFETY: the caller's contract
    unsafe {
        let (pa, pb) = (get::<COPIES>(p, a), get::<COPIES>(p, b));
        let d = pb - pa;
        let l = d.length_squared().sqrt();
        let c = d * (over_relax * (l - *p.target.add(k)) / l);
        let (wa, wb) = (*p.wa.add(k), *p.wb.add(k));
        if wa != 0.0 {
            put::<COPIES>(p, a, pa + c * wa);
        }
        if wb != 0.0 {
            put::<COPIES>(p, b, pb + c * -wb);
        }
    }
}

/// One run, spring by spring, where the sweep keeps the points (see [`get`]); its fixes into
/// `out`.
///
/// # Safety
/// `p` as `OneSweep::run` makes it (with copies when `COPIES`), `run` a run of its order swept
/// by this task.
#[inline(always)]
unsafe fn sweep_run_scalar<const COPIES: bool>(
    p: Shared,
    run: &Run,
    over_relax: f64,
    out: &mut Vec<Fixed>,
) {
    let (n, first) = (run.len as usize, run.first as usize);
    let (a, b) = (run.a as usize, (run.a - run.offset) as usize);
    for i in upto(n) {
        // SAFETY: points and slots of a checked run
        unsafe {
            let d = get::<COPIES>(p, b + i) - get::<COPIES>(p, a + i);
            if d.length_squared() > *p.tol2.add(first + i) {
                fix::<COPIES>(p, over_relax, first + i, (a + i, b + i));
                out.push(Fixed::one(first + i, a + i, b + i));
            }
        }
    }
}

/// The sweep over `runs`, spring by spring on the positions; the fixes into `out`.
///
/// # Safety
/// `p` as `OneSweep::run` makes it, `runs` one region of its order swept by this task.
unsafe fn sweep_scalar(p: Shared, runs: &[Run], over_relax: f64, out: &mut Vec<Fixed>) {
    for run in runs {
        // SAFETY: the caller's contract
        unsafe { sweep_run_scalar::<false>(p, run, over_relax, out) }
    }
}

/// The sweep over `runs` on the copies, eight springs' checks at a time (two vectors of four;
/// a run's last eight end at its last spring, the ones already swept masked off; runs under
/// eight spring by spring). Where a run's springs join points at least eight apart (every
/// family but the two along x), no spring of an eight shares a point with another, so the
/// springs of an eight over their bounds are all shortened at once, lane by lane the scalar
/// fix; along x each is fixed in turn and the springs after it checked again. The fixes go into
/// `out`.
///
/// # Safety
/// The CPU must have AVX2; `p` as `OneSweep::run` makes it, with copies of every point the
/// runs join; `runs` one region of its order swept by this task.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sweep_avx2(p: Shared, runs: &[Run], over_relax: f64, out: &mut Vec<Fixed>) {
    use std::arch::x86_64::*;
    let relax = _mm256_set1_pd(over_relax);
    let lane_bits = _mm256_setr_epi64x(1, 2, 4, 8);
    for run in runs {
        let (n, first) = (run.len as usize, run.first as usize);
        if n < LANES {
            // SAFETY: the caller's contract
            unsafe { sweep_run_scalar::<true>(p, run, over_relax, out) };
            continue;
        }
        let (a, b) = (run.a as usize, (run.a - run.offset) as usize);
        // SAFETY (every load and store below): springs i .. i + 4 of the run (i + 4 ≤ n):
        // their points and slots
        let ld = |q: *const f64| unsafe { _mm256_loadu_pd(q) };
        // the springs i .. i + 4: d = pos[b] − pos[a] by coordinate, l² (the scalar loop's sum
        // in its order), and which are over their bounds, as a mask and as bits 0..4
        let four = |i: usize| unsafe {
            let dx = _mm256_sub_pd(ld(p.x.add(b + i)), ld(p.x.add(a + i)));
            let dy = _mm256_sub_pd(ld(p.y.add(b + i)), ld(p.y.add(a + i)));
            let dz = _mm256_sub_pd(ld(p.z.add(b + i)), ld(p.z.add(a + i)));
            let l2 = _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
                _mm256_mul_pd(dz, dz),
            );
            // ordered greater-than, as `>` is
            let over = _mm256_cmp_pd::<_CMP_GT_OQ>(l2, ld(p.tol2.add(first + i)));
            ([dx, dy, dz], l2, _mm256_movemask_pd(over) as u32)
        };
        let eight = |at: usize| four(at).2 | four(at + 4).2 << 4;
        let mut i = 0;
        while i < n {
            // the eight from `at`, of which the springs from i are still to sweep
            let at = i.min(n - LANES);
            let mine = 0xFFu32 << (i - at) & 0xFF;
            if (run.offset as usize) < LANES {
                // a fix moves a point a later spring of its eight reads (lane j's ends are
                // a + j and a + j − offset): one at a time, the lanes after it checked again
                let mut over = eight(at) & mine;
                while over != 0 {
                    let j = at + over.trailing_zeros() as usize;
                    // SAFETY: spring j of the run
                    unsafe { fix::<true>(p, over_relax, first + j, (a + j, b + j)) };
                    out.push(Fixed::one(first + j, a + j, b + j));
                    let after = mine & !((2u32 << (j - at)) - 1);
                    over = if after == 0 { 0 } else { eight(at) & after };
                }
            } else {
                for q in [at, at + 4] {
                    let (d, l2, bits) = four(q);
                    let bits = bits & mine >> (q - at);
                    if bits == 0 {
                        continue;
                    }
                    // SAFETY: as for the loads
                    unsafe { fix_four(p, relax, q, (a, b, first), d, l2, bits, lane_bits) };
                    out.push(Fixed {
                        slot: (first + q) as u32,
                        a: (a + q) as u32,
                        b: (b + q) as u32,
                        lanes: bits,
                    });
                }
            }
            i = at + LANES;
        }
    }
}

/// [`fix`] on the copies for the springs `q .. q + 4` of a run (ends from `a + q` and
/// `b + q`, slots from `first + q`) whose lanes are set in `bits`, at once: `d` and `l2` as
/// the check computed them, each lane the scalar fix's operations; the other lanes' points are
/// stored back as they were. The eight points must be distinct (a run's ends eight or more
/// apart).
///
/// # Safety
/// The CPU must have AVX2; springs q .. q + 4 of a run of `p`'s order swept by this task.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn fix_four(
    p: Shared,
    relax: std::arch::x86_64::__m256d,
    q: usize,
    (a, b, first): (usize, usize, usize),
    [dx, dy, dz]: [std::arch::x86_64::__m256d; 3],
    l2: std::arch::x86_64::__m256d,
    bits: u32,
    lane_bits: std::arch::x86_64::__m256i,
) {
    use std::arch::x86_64::*;
    // SAFETY: the caller's contract
    unsafe {
        let ld = |r: *const f64| _mm256_loadu_pd(r);
        let on = _mm256_cmpeq_epi64(
            _mm256_and_si256(_mm256_set1_epi64x(bits as i64), lane_bits),
            lane_bits,
        );
        let on = _mm256_castsi256_pd(on);
        let l = _mm256_sqrt_pd(l2);
        let t = ld(p.target.add(first + q));
        // over_relax · (l − target) / l
        let s = _mm256_div_pd(_mm256_mul_pd(relax, _mm256_sub_pd(l, t)), l);
        let (wa, wb) = (ld(p.wa.add(first + q)), ld(p.wb.add(first + q)));
        let zero = _mm256_setzero_pd();
        let move_a = _mm256_and_pd(on, _mm256_cmp_pd::<_CMP_NEQ_UQ>(wa, zero));
        let move_b = _mm256_and_pd(on, _mm256_cmp_pd::<_CMP_NEQ_UQ>(wb, zero));
        // −wb exactly
        let minus_wb = _mm256_xor_pd(wb, _mm256_set1_pd(-0.0));
        for (copy, d) in [(p.x, dx), (p.y, dy), (p.z, dz)] {
            let c = _mm256_mul_pd(d, s);
            let (at_a, at_b) = (copy.add(a + q), copy.add(b + q));
            let (va, vb) = (ld(at_a), ld(at_b));
            let na = _mm256_add_pd(va, _mm256_mul_pd(c, wa));
            let nb = _mm256_add_pd(vb, _mm256_mul_pd(c, minus_wb));
            _mm256_storeu_pd(at_a, _mm256_blendv_pd(va, na, move_a));
            _mm256_storeu_pd(at_b, _mm256_blendv_pd(vb, nb, move_b));
        }
    }
}

#[cfg(test)]
mod tests;
