//! The plane collider's crossing test, several points at a time.

use glam::DVec3;

#[cfg(target_arch = "x86_64")]
use super::{level, Level};

/// Calls `crossed(q, &mut pos[q], prev[q])` for each point `q` whose signed distance to the
/// plane through `point` with unit `normal` changed sign between `prev` and `pos` (the test of
/// `collide::plane::collide`: d ≥ 0 on one side only, false for NaN), in order, over a prefix
/// of the points; returns the prefix's length (0 at the portable level: the caller tests the
/// rest point by point).
pub fn each_crossing(
    pos: &mut [DVec3],
    prev: &[DVec3],
    point: DVec3,
    normal: DVec3,
    crossed: impl FnMut(usize, &mut DVec3, DVec3),
) -> usize {
    assert_eq!(prev.len(), pos.len());
    #[cfg(target_arch = "x86_64")]
    if level() >= Level::Avx2 {
        // SAFETY: the level has AVX2 (the CPU has it); the slices are as long (asserted)
        return unsafe { crossed_avx2(pos, prev, point, normal, crossed) };
    }
    let _ = (point, normal, crossed);
    0
}

/// [`each_crossing`] over the whole vectors of four points.
///
/// # Safety
/// The CPU must have AVX2, and the slices must be as long.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn crossed_avx2(
    pos: &mut [DVec3],
    prev: &[DVec3],
    point: DVec3,
    normal: DVec3,
    mut crossed: impl FnMut(usize, &mut DVec3, DVec3),
) -> usize {
    use super::vector::load_xyz4_avx2;
    use std::arch::x86_64::*;
    let n = pos.len() / 4 * 4;
    let p = point.to_array().map(|c| _mm256_set1_pd(c));
    let m = normal.to_array().map(|c| _mm256_set1_pd(c));
    let zero = _mm256_setzero_pd();
    // `(q − point).dot(normal)` as glam computes it: (x·nx + y·ny) + z·nz
    let distance = |q: [__m256d; 3]| {
        let d: [__m256d; 3] =
            std::array::from_fn(|c| _mm256_mul_pd(_mm256_sub_pd(q[c], p[c]), m[c]));
        _mm256_add_pd(_mm256_add_pd(d[0], d[1]), d[2])
    };
    for k in (0..n).step_by(4) {
        // SAFETY: points k .. k + 4 are in both slices (k + 4 ≤ n ≤ their length)
        let (last, now) = unsafe {
            (
                load_xyz4_avx2(prev.as_ptr().add(k)),
                load_xyz4_avx2(pos.as_ptr().add(k)),
            )
        };
        let side1 = _mm256_cmp_pd::<_CMP_GE_OQ>(distance(last), zero);
        let side2 = _mm256_cmp_pd::<_CMP_GE_OQ>(distance(now), zero);
        let mut mask = _mm256_movemask_pd(_mm256_xor_pd(side1, side2));
        while mask != 0 {
            let q = k + mask.trailing_zeros() as usize;
            mask &= mask - 1;
            crossed(q, &mut pos[q], prev[q]);
        }
    }
    n
}
