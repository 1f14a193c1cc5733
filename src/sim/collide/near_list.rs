//! A Verlet list (the molecular-dynamics neighbour list) over the spatial hash: the pairs closer
//! than reach + skin, found by the hash, are kept while no point has moved skin / 2 (apart from
//! a motion all share) since they were found; a step then tests only those, and finds exactly
//! the pairs closer than the reach.
//!
//! Two points closer than the reach now were closer than reach + skin when the list was made,
//! since neither has moved skin / 2 apart from a motion they share (the triangle inequality); so
//! every pair is on the list, and its exact distance decides. Any change of positions counts,
//! whatever made it (a step, a collision, an edit between steps, a reset), because the test
//! compares the positions themselves with those the list was made from. A cloth falling as a
//! whole, resting or folding slowly keeps its list for tens of steps.

use glam::DVec3;

use crate::sim::collide::spatial_hash::NearPair;
use crate::sim::collide::SpatialHash;
use crate::sim::simd::displacement_box;

/// The skin as a fraction of the reach: a wider one keeps the list longer but lists more pairs.
/// Measured on labs/self_collision.toml (4 s, one thread, two rounds), finding the pairs and
/// pushing took 54 / 49 / 62–63 µs a step with 0.25 / 0.5 / 1.0.
pub const SKIN: f64 = 0.5;

/// The pairs closer than a reach, from a list remade only when points have moved far enough.
#[derive(Clone, Debug, Default)]
pub struct NearList {
    hash: SpatialHash,
    /// the reach the list was made for (0 when there is none)
    reach: f64,
    /// how far any point may have moved since `anchor`, apart from the motion all points share
    /// (see `still_holds`), squared; negative when the list must be remade every time
    tolerance2: f64,
    /// the positions the list was made from
    anchor: Vec<DVec3>,
    /// every pair closer than reach + skin at `anchor`, in the hash's order
    candidates: Vec<(u32, u32)>,
    /// times the list was made
    pub builds: u64,
}

impl NearList {
    pub fn new() -> Self {
        Self::default()
    }

    /// Makes sure the list holds every pair of `pos` closer than `reach` (remaking it from the
    /// hash, with cells of `cell_size(reach + skin)`, when some point has moved too far or the
    /// reach or the points changed); returns whether it was remade. `par_min` as in
    /// [`SpatialHash::for_each_pair`].
    pub fn refresh(
        &mut self,
        pos: &[DVec3],
        reach: f64,
        cell_size: fn(f64) -> f64,
        par_min: usize,
    ) -> bool {
        if reach == self.reach && pos.len() == self.anchor.len() && self.still_holds(pos) {
            return false;
        }
        let skin = SKIN * reach;
        let wide = reach + skin;
        self.hash.build(pos, cell_size(wide));
        self.candidates.clear();
        let candidates = &mut self.candidates;
        self.hash
            .for_each_pair(wide, par_min, |p| candidates.push((p.a, p.b)));
        self.anchor.clear();
        self.anchor.extend_from_slice(pos);
        // Rounding: a displacement just under the tolerance, a distance just under the reach and
        // the list's own distance test each carry a few ulps of the coordinates; the tolerance
        // gives up 1e-6 of the skin and 1e-12 of the largest coordinate, far more than that.
        // Coordinates so large that nothing is left (or not finite) leave no tolerance: the list
        // is remade every step, which is the hash's own search.
        let largest = pos.iter().fold(0.0f64, |m, p| m.max(p.abs().max_element()));
        let tolerance = 0.5 * skin * (1.0 - 1e-6) - largest * 1e-12;
        self.tolerance2 = if tolerance > 0.0 {
            tolerance * tolerance
        } else {
            -1.0
        };
        self.reach = reach;
        self.builds += 1;
        true
    }

    /// Whether no point has moved more than the tolerance since the list was made, apart from
    /// a motion all points share (false on NaN, and always when there is no tolerance).
    ///
    /// A pair's distance changes by at most |Δa − Δb| ≤ |Δa − c| + |Δb − c| for any c, so what
    /// counts is each displacement Δ from a common c: with c the centre of the displacements'
    /// bounding box, half its diagonal bounds them all. A cloth falling or sliding as a whole
    /// keeps its list.
    fn still_holds(&self, pos: &[DVec3]) -> bool {
        let (lo, hi, finite) = displacement_box(pos, &self.anchor);
        finite && 0.25 * (hi - lo).length_squared() < self.tolerance2
    }

    /// Calls `f` once for every pair of `pos` closer than the reach of the last
    /// [`refresh`](Self::refresh) (which must have been given these positions), with
    /// `d = pos[a] − pos[b]`, in the order of the list: the hash's order when it was made.
    pub fn for_each_pair(&self, pos: &[DVec3], mut f: impl FnMut(&NearPair)) {
        assert_eq!(pos.len(), self.anchor.len(), "refresh first");
        let r2 = self.reach * self.reach;
        let mut report = |a: u32, b: u32| {
            // SAFETY: `scan` reports pairs of the list, whose points are those of `anchor`, as
            // many as `pos` holds (asserted)
            let d = unsafe { *pos.get_unchecked(a as usize) - *pos.get_unchecked(b as usize) };
            f(&NearPair {
                a,
                b,
                d,
                d2: d.length_squared(),
            });
        };
        // SAFETY: the list's points are those of `anchor`, as many as `pos` holds (asserted)
        unsafe { scan(pos, &self.candidates, r2, &mut report) }
    }

    /// The reach of the last [`refresh`](Self::refresh).
    pub fn reach(&self) -> f64 {
        self.reach
    }

    /// Pairs on the list (closer than reach + skin when it was made).
    pub fn candidates(&self) -> usize {
        self.candidates.len()
    }
}

/// Calls `hit(a, b)`, in the list's order, for each pair `(a, b)` of `list` whose points are
/// closer than `r2.sqrt()`, the distance squared as `DVec3::length_squared` computes it (so
/// `hit` recomputing it gets the same value) on every path.
///
/// # Safety
/// Every index in `list` must be below `pos.len()`.
#[inline(always)]
unsafe fn scan(pos: &[DVec3], list: &[(u32, u32)], r2: f64, hit: &mut impl FnMut(u32, u32)) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2; the caller's promise
        return unsafe { scan_avx2(pos, list, r2, hit) };
    }
    // SAFETY: the caller's promise
    unsafe { scan_portable(pos, list, r2, hit) }
}

/// [`scan`] one pair at a time.
///
/// # Safety
/// As [`scan`].
#[inline(always)]
unsafe fn scan_portable(
    pos: &[DVec3],
    list: &[(u32, u32)],
    r2: f64,
    hit: &mut impl FnMut(u32, u32),
) {
    for &(a, b) in list {
        // SAFETY: the caller's promise
        let d = unsafe { *pos.get_unchecked(a as usize) - *pos.get_unchecked(b as usize) };
        if d.length_squared() < r2 {
            hit(a, b);
        }
    }
}

/// [`scan`] four pairs at a time: each point's x, y, z in one load, the four differences
/// transposed into x, y and z vectors, then the same operations as `length_squared` per lane
/// ((x² + y²) + z², no fused multiply-add). A step's pairs are a few hundred of the list's
/// thousands, so they are reported behind a branch. Measured on labs/self_collision.toml (4 s,
/// one thread): the scan and pushes 2.84 G → 1.77 G instructions (cachegrind; the pushes are
/// 0.63 G of it), the self-collide stage 0.82 × the scalar loop's time (8 alternating runs,
/// paired medians). The list's pairs in bands of their distance when it was made, a step
/// testing only the bands a pair can have closed from (about two thirds of the list), cost more
/// in the build than they saved.
///
/// # Safety
/// As [`scan`]; the CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn scan_avx2(pos: &[DVec3], list: &[(u32, u32)], r2: f64, hit: &mut impl FnMut(u32, u32)) {
    use std::arch::x86_64::*;
    let base = pos.as_ptr().cast::<f64>();
    // x, y, z of a point, not the next point's x (which the last point has not)
    let xyz = _mm256_setr_epi64x(-1, -1, -1, 0);
    let vr2 = _mm256_set1_pd(r2);
    let quads = list.chunks_exact(4);
    let rest = quads.remainder();
    for q in quads {
        // SAFETY: the caller's promise: both points lie in `pos`
        let d = |(a, b): (u32, u32)| unsafe {
            let a = _mm256_maskload_pd(base.add(3 * a as usize), xyz);
            let b = _mm256_maskload_pd(base.add(3 * b as usize), xyz);
            _mm256_sub_pd(a, b)
        };
        let (d0, d1, d2, d3) = (d(q[0]), d(q[1]), d(q[2]), d(q[3]));
        // (x0 x1 z0 z1), (y0 y1 0 0), (x2 x3 z2 z3), (y2 y3 0 0)
        let (t0, t1) = (_mm256_unpacklo_pd(d0, d1), _mm256_unpackhi_pd(d0, d1));
        let (t2, t3) = (_mm256_unpacklo_pd(d2, d3), _mm256_unpackhi_pd(d2, d3));
        let x = _mm256_permute2f128_pd::<0x20>(t0, t2);
        let y = _mm256_permute2f128_pd::<0x20>(t1, t3);
        let z = _mm256_permute2f128_pd::<0x31>(t0, t2);
        let l2 = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(x, x), _mm256_mul_pd(y, y)),
            _mm256_mul_pd(z, z),
        );
        // ordered less-than: false on NaN, as `<` is
        let mut m = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(l2, vr2));
        while m != 0 {
            let (a, b) = q[m.trailing_zeros() as usize];
            m &= m - 1;
            hit(a, b);
        }
    }
    // SAFETY: the caller's promise
    unsafe { scan_portable(pos, rest, r2, hit) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::build::SplitMix64;
    use crate::sim::collide::spatial_hash::brute_force_pairs;

    /// The pairs the list reports, as (lower, higher) index, sorted.
    fn listed(near: &NearList, pos: &[DVec3]) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        near.for_each_pair(pos, |p| {
            assert_eq!(p.d, pos[p.a as usize] - pos[p.b as usize]);
            assert_eq!(p.d2, p.d.length_squared());
            out.push((p.a.min(p.b), p.a.max(p.b)));
        });
        out.sort_unstable();
        out
    }

    #[test]
    fn the_list_finds_the_brute_force_pairs_as_points_wander() {
        let mut rng = SplitMix64(7);
        let reach = 0.05;
        let mut pos: Vec<DVec3> = (0..400)
            .map(|_| {
                DVec3::new(
                    rng.uniform(0.0, 0.5),
                    rng.uniform(0.0, 0.5),
                    rng.uniform(0.0, 0.1),
                )
            })
            .collect();
        let mut near = NearList::new();
        let steps = 300u64;
        for step in 0..steps {
            // small random steps, all points drifting together, now and then one point thrown
            // across the box
            let drift = DVec3::new(0.003, -0.002, 0.001);
            for p in &mut pos {
                *p +=
                    drift + DVec3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 0.0) * 4e-4;
            }
            if step % 97 == 50 {
                pos[step as usize % 400] += DVec3::new(0.3, 0.1, 0.0);
            }
            near.refresh(&pos, reach, |r| 2.0 * r, 64);
            let expect = brute_force_pairs(&pos, reach);
            assert_eq!(listed(&near, &pos), expect, "step {step}");
        }
        assert!(near.candidates() > 0);
        // kept for many steps at a time (the drift alone never remakes it), remade after jumps
        assert!(
            near.builds >= 3 && near.builds < steps / 5,
            "{} builds",
            near.builds
        );
    }

    #[test]
    fn every_scan_path_reports_the_same_pairs_in_the_same_order() {
        let mut rng = SplitMix64(11);
        let pos: Vec<DVec3> = (0..97)
            .map(|_| DVec3::new(rng.uniform(0.0, 0.2), rng.uniform(0.0, 0.2), 0.0))
            .collect();
        // every pair with the last point (whose coordinates end the array), then pseudo-random
        // ones, at list lengths around the four-pair groups
        let last = pos.len() as u32 - 1;
        let mut list: Vec<(u32, u32)> = (0..last).map(|a| (a, last)).collect();
        list.extend((0..300).map(|_| {
            let a = (rng.uniform(0.0, 97.0) as u32).min(last);
            (a, (a * 31 + 7) % 97)
        }));
        let r2 = 0.06f64.powi(2);
        for len in [0, 1, 3, 4, 5, 96, 397] {
            let list = &list[..len.min(list.len())];
            let expect: Vec<(u32, u32)> = list
                .iter()
                .copied()
                .filter(|&(a, b)| (pos[a as usize] - pos[b as usize]).length_squared() < r2)
                .collect();
            let mut portable = Vec::new();
            // SAFETY: every index is below 97
            unsafe { scan_portable(&pos, list, r2, &mut |a, b| portable.push((a, b))) };
            assert_eq!(portable, expect, "portable, {len} pairs");
            let mut widest = Vec::new();
            // SAFETY: as above
            unsafe { scan(&pos, list, r2, &mut |a, b| widest.push((a, b))) };
            assert_eq!(widest, expect, "widest, {len} pairs");
            if len == 397 {
                // both outcomes, in numbers
                assert!(
                    expect.len() > 40 && expect.len() < 360,
                    "{} hits",
                    expect.len()
                );
            }
        }
    }

    #[test]
    fn a_new_reach_or_new_points_remake_the_list() {
        let pos: Vec<DVec3> = (0..50)
            .map(|i| DVec3::new(i as f64 * 0.01, 0.0, 0.0))
            .collect();
        let mut near = NearList::new();
        assert!(near.refresh(&pos, 0.015, |r| 2.0 * r, usize::MAX));
        assert!(!near.refresh(&pos, 0.015, |r| 2.0 * r, usize::MAX));
        assert_eq!(listed(&near, &pos).len(), 49);
        // a wider reach: the second neighbours too
        assert!(near.refresh(&pos, 0.025, |r| 2.0 * r, usize::MAX));
        assert_eq!(listed(&near, &pos), brute_force_pairs(&pos, 0.025));
        // fewer points
        assert!(near.refresh(&pos[..10], 0.025, |r| 2.0 * r, usize::MAX));
        assert_eq!(
            listed(&near, &pos[..10]),
            brute_force_pairs(&pos[..10], 0.025)
        );
        // a point gone non-finite: remade, every step
        let mut bad = pos.clone();
        bad[3].y = f64::NAN;
        assert!(near.refresh(&bad, 0.025, |r| 2.0 * r, usize::MAX));
        assert!(near.refresh(&bad, 0.025, |r| 2.0 * r, usize::MAX));
        assert_eq!(listed(&near, &bad), brute_force_pairs(&bad, 0.025));
    }

    #[test]
    fn a_shared_motion_keeps_the_list_and_a_relative_one_remakes_it() {
        let pos: Vec<DVec3> = (0..100)
            .map(|i| DVec3::new((i % 10) as f64 * 0.01, (i / 10) as f64 * 0.01, 0.0))
            .collect();
        let mut near = NearList::new();
        let reach = 0.012;
        near.refresh(&pos, reach, |r| 2.0 * r, usize::MAX);
        // the whole sheet moved a metre: the same pairs, no new list
        let moved: Vec<DVec3> = pos
            .iter()
            .map(|p| *p + DVec3::new(1.0, -2.0, 0.5))
            .collect();
        assert!(!near.refresh(&moved, reach, |r| 2.0 * r, usize::MAX));
        assert_eq!(listed(&near, &moved), brute_force_pairs(&moved, reach));
        // one point moved half a skin against the rest: each is within a quarter skin of the
        // displacements' centre, so the list still holds
        let mut nudged = moved.clone();
        nudged[0].y += 0.5 * SKIN * reach;
        assert!(!near.refresh(&nudged, reach, |r| 2.0 * r, usize::MAX));
        assert_eq!(listed(&near, &nudged), brute_force_pairs(&nudged, reach));
        // more than a skin: a new list, with the pairs it now makes
        let mut squeezed = moved.clone();
        squeezed[0].y += 1.2 * SKIN * reach;
        assert!(near.refresh(&squeezed, reach, |r| 2.0 * r, usize::MAX));
        assert_eq!(
            listed(&near, &squeezed),
            brute_force_pairs(&squeezed, reach)
        );
        assert_ne!(
            brute_force_pairs(&squeezed, reach),
            brute_force_pairs(&moved, reach)
        );
    }
}
