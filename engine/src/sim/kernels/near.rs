//! The self-collision near list's pairs, and their scan for the pairs closer than a reach.

use glam::DVec3;

use super::{level, Level};

/// Pairs of point indices, each below `points`: checked as they are pushed, so a scan of that
/// many positions never reads out of bounds.
#[derive(Clone, Debug, Default)]
pub struct PairList {
    pairs: Vec<(u32, u32)>,
    points: usize,
}

impl PairList {
    /// Empties the list for pairs of `points` points.
    pub fn clear(&mut self, points: usize) {
        self.pairs.clear();
        self.points = points;
    }

    /// Appends the pair (`a`, `b`); both must be below the list's point count.
    pub fn push(&mut self, a: u32, b: u32) {
        assert!(
            (a as usize) < self.points && (b as usize) < self.points,
            "pair ({a}, {b}) of {} points",
            self.points
        );
        self.pairs.push((a, b));
    }

    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// Calls `hit(a, b, pos[a] − pos[b])`, in the list's order, for each pair whose points are
    /// closer than `r2.sqrt()`, the distance squared as `DVec3::length_squared` computes it (so
    /// `hit` recomputing it gets the same value) at every level. `pos` must hold the list's
    /// points.
    pub fn scan(&self, pos: &[DVec3], r2: f64, mut hit: impl FnMut(u32, u32, DVec3)) {
        assert_eq!(pos.len(), self.points, "positions of another cloth");
        #[cfg(target_arch = "x86_64")]
        if level() >= Level::Avx2 {
            // SAFETY: the level has AVX2 (the CPU has it); every index is below pos.len()
            // (checked at `push`, and the length above)
            return unsafe { scan_avx2(pos, &self.pairs, r2, &mut hit) };
        }
        // SAFETY: as above
        unsafe { scan_portable(pos, &self.pairs, r2, &mut hit) }
    }
}

/// [`PairList::scan`] one pair at a time.
///
/// # Safety
/// Every index in `list` must be below `pos.len()`.
#[inline(always)]
unsafe fn scan_portable(
    pos: &[DVec3],
    list: &[(u32, u32)],
    r2: f64,
    hit: &mut impl FnMut(u32, u32, DVec3),
) {
    for &(a, b) in list {
        // SAFETY: the caller's promise
        let d = unsafe { *pos.get_unchecked(a as usize) - *pos.get_unchecked(b as usize) };
        if d.length_squared() < r2 {
            hit(a, b, d);
        }
    }
}

/// [`PairList::scan`] four pairs at a time: each point's x, y, z in one load, the four
/// differences transposed into x, y and z vectors, then the same operations as
/// `length_squared` per lane ((x² + y²) + z², no fused multiply-add). A step's pairs are a few
/// hundred of the list's thousands, so they are reported behind a branch, their difference
/// taken again as the portable scan takes it.
///
/// # Safety
/// As [`scan_portable`]; the CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn scan_avx2(
    pos: &[DVec3],
    list: &[(u32, u32)],
    r2: f64,
    hit: &mut impl FnMut(u32, u32, DVec3),
) {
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
            // SAFETY: the caller's promise
            let d = unsafe { *pos.get_unchecked(a as usize) - *pos.get_unchecked(b as usize) };
            hit(a, b, d);
        }
    }
    // SAFETY: the caller's promise
    unsafe { scan_portable(pos, rest, r2, hit) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::build::SplitMix64;

    #[test]
    fn every_level_reports_the_pairs_closer_than_the_reach_in_the_lists_order() {
        let mut rng = SplitMix64(11);
        let pos: Vec<DVec3> = (0..97)
            .map(|_| DVec3::new(rng.uniform(0.0, 0.2), rng.uniform(0.0, 0.2), 0.0))
            .collect();
        // every pair with the last point (whose coordinates end the array), then pseudo-random
        // ones, at list lengths around the four-pair groups
        let last = pos.len() as u32 - 1;
        let mut all: Vec<(u32, u32)> = (0..last).map(|a| (a, last)).collect();
        all.extend((0..300).map(|_| {
            let a = (rng.uniform(0.0, 97.0) as u32).min(last);
            (a, (a * 31 + 7) % 97)
        }));
        let r2 = 0.06f64.powi(2);
        for len in [0, 1, 3, 4, 5, 96, 397] {
            let pairs = &all[..len.min(all.len())];
            let expect: Vec<(u32, u32, DVec3)> = pairs
                .iter()
                .map(|&(a, b)| (a, b, pos[a as usize] - pos[b as usize]))
                .filter(|(_, _, d)| d.length_squared() < r2)
                .collect();
            let mut list = PairList::default();
            list.clear(pos.len());
            for &(a, b) in pairs {
                list.push(a, b);
            }
            let mut portable = Vec::new();
            // SAFETY: every index is below 97
            unsafe { scan_portable(&pos, pairs, r2, &mut |a, b, d| portable.push((a, b, d))) };
            assert_eq!(portable, expect, "portable, {len} pairs");
            #[cfg(target_arch = "x86_64")]
            if Level::Avx2.supported() {
                let mut avx2 = Vec::new();
                // SAFETY: the CPU has AVX2; every index is below 97
                unsafe { scan_avx2(&pos, pairs, r2, &mut |a, b, d| avx2.push((a, b, d))) };
                assert_eq!(avx2, expect, "AVX2, {len} pairs");
            }
            let mut got = Vec::new();
            list.scan(&pos, r2, |a, b, d| got.push((a, b, d)));
            assert_eq!(got, expect, "at this process's level, {len} pairs");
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
    #[should_panic(expected = "pair (3, 97) of 97 points")]
    fn a_pair_beyond_the_points_is_refused() {
        let mut list = PairList::default();
        list.clear(97);
        list.push(3, 97);
    }
}
