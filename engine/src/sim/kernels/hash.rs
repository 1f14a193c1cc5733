//! The spatial hash's candidate scan: 64 candidates' distances to a point at a time, and the
//! pair search compiled for the level whose scan it uses.

use glam::DVec3;

use super::{level, Level};

/// A candidate scan ([`scan64_portable`]'s contract); only this module makes the wide ones, and
/// only at a level that has them, so calling them is safe.
pub trait Scan64: Copy {
    fn scan64(self, c: Coords, lo: usize, hi: usize, xi: DVec3, r2: f64) -> u64;
}

/// The portable scan.
#[derive(Clone, Copy)]
pub struct Portable;

impl Scan64 for Portable {
    #[inline(always)]
    fn scan64(self, c: Coords, lo: usize, hi: usize, xi: DVec3, r2: f64) -> u64 {
        scan64_portable(c, lo, hi, xi, r2)
    }
}

/// The AVX2 scan; made only where the CPU has AVX2.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub struct Avx2(());

#[cfg(target_arch = "x86_64")]
impl Scan64 for Avx2 {
    #[inline(always)]
    fn scan64(self, c: Coords, lo: usize, hi: usize, xi: DVec3, r2: f64) -> u64 {
        // SAFETY: an `Avx2` exists only where the CPU has AVX2 (`with_scan`)
        unsafe { scan64_avx2(c, lo, hi, xi, r2) }
    }
}

/// The AVX-512 scan; made only where the CPU has AVX-512F.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub struct Avx512(());

#[cfg(target_arch = "x86_64")]
impl Scan64 for Avx512 {
    #[inline(always)]
    fn scan64(self, c: Coords, lo: usize, hi: usize, xi: DVec3, r2: f64) -> u64 {
        // SAFETY: an `Avx512` exists only where the CPU has AVX-512F (`with_scan`)
        unsafe { scan64_avx512(c, lo, hi, xi, r2) }
    }
}

/// Work generic over the scan, run by [`with_scan`] (a closure cannot be generic).
pub trait ScanUser {
    type Out;
    fn run<S: Scan64>(self, scan: S) -> Self::Out;
}

/// Runs `work` with the level's scan, compiled for that level: the whole search, inlined into
/// a function with the level's target features, not the scan alone.
pub fn with_scan<U: ScanUser>(work: U) -> U::Out {
    #[cfg(target_arch = "x86_64")]
    match level() {
        // SAFETY: the level is one the CPU has
        Level::Avx512 => return unsafe { run_avx512(work) },
        // SAFETY: as above
        Level::Avx2 => return unsafe { run_avx2(work) },
        Level::Portable => {}
    }
    work.run(Portable)
}

/// # Safety
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn run_avx512<U: ScanUser>(work: U) -> U::Out {
    work.run(Avx512(()))
}

/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<U: ScanUser>(work: U) -> U::Out {
    work.run(Avx2(()))
}

/// Candidates' coordinates, one slice per axis (of equal length).
#[derive(Clone, Copy)]
pub struct Coords<'a> {
    pub xs: &'a [f64],
    pub ys: &'a [f64],
    pub zs: &'a [f64],
}

/// Bit l of the result is set when candidate `lo + l` of `c` (l < 64, `lo + l < hi`) is closer
/// than `r2.sqrt()` to `xi`, the distance being that of `xi − point` squared as
/// `DVec3::length_squared` computes it. The hits come back as bits, not calls, so the loop holds
/// no call (a call would make the compiler keep its vectors in memory).
#[inline(always)]
fn scan64_portable(c: Coords, lo: usize, hi: usize, xi: DVec3, r2: f64) -> u64 {
    let mut bits = 0u64;
    for q in lo..hi.min(lo + 64) {
        let d = DVec3::new(xi.x - c.xs[q], xi.y - c.ys[q], xi.z - c.zs[q]);
        bits |= ((d.length_squared() < r2) as u64) << (q - lo);
    }
    bits
}

/// [`scan64_portable`] 8 candidates at a time: the same IEEE operations in the same order per
/// lane (x² + y², then + z²; no fused multiply-add), so the same hits.
///
/// # Safety
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn scan64_avx512(c: Coords, lo: usize, hi: usize, xi: DVec3, r2: f64) -> u64 {
    use std::arch::x86_64::*;
    let hi = hi.min(lo + 64).min(c.xs.len());
    let (xs, ys, zs) = (&c.xs[..hi], &c.ys[..hi], &c.zs[..hi]);
    let (vx, vy, vz) = (
        _mm512_set1_pd(xi.x),
        _mm512_set1_pd(xi.y),
        _mm512_set1_pd(xi.z),
    );
    let vr2 = _mm512_set1_pd(r2);
    let mut bits = 0u64;
    let mut q = lo;
    while q < hi {
        let left = hi - q;
        let lanes: __mmask8 = if left >= 8 { 0xff } else { (1u8 << left) - 1 };
        // SAFETY: the masked loads touch only lanes q..hi, inside the slices
        let (x, y, z) = unsafe {
            (
                _mm512_maskz_loadu_pd(lanes, xs.as_ptr().add(q)),
                _mm512_maskz_loadu_pd(lanes, ys.as_ptr().add(q)),
                _mm512_maskz_loadu_pd(lanes, zs.as_ptr().add(q)),
            )
        };
        let (dx, dy, dz) = (
            _mm512_sub_pd(vx, x),
            _mm512_sub_pd(vy, y),
            _mm512_sub_pd(vz, z),
        );
        let d2 = _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
            _mm512_mul_pd(dz, dz),
        );
        // ordered less-than: false on NaN, as `<` is
        let m = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(lanes, d2, vr2);
        bits |= (m as u64) << (q - lo);
        q += 8;
    }
    bits
}

/// [`scan64_portable`] 4 candidates at a time, with the same operations per lane, so the same
/// hits.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn scan64_avx2(c: Coords, lo: usize, hi: usize, xi: DVec3, r2: f64) -> u64 {
    use std::arch::x86_64::*;
    let hi = hi.min(lo + 64).min(c.xs.len());
    let (xs, ys, zs) = (&c.xs[..hi], &c.ys[..hi], &c.zs[..hi]);
    let (vx, vy, vz) = (
        _mm256_set1_pd(xi.x),
        _mm256_set1_pd(xi.y),
        _mm256_set1_pd(xi.z),
    );
    let vr2 = _mm256_set1_pd(r2);
    let lanes = _mm256_setr_epi64x(0, 1, 2, 3);
    let mut bits = 0u64;
    let mut q = lo;
    while q < hi {
        let left = hi - q;
        // SAFETY: full loads only with four candidates left; otherwise the masked loads touch
        // only lanes q..hi, inside the slices
        let (x, y, z, keep) = unsafe {
            if left >= 4 {
                (
                    _mm256_loadu_pd(xs.as_ptr().add(q)),
                    _mm256_loadu_pd(ys.as_ptr().add(q)),
                    _mm256_loadu_pd(zs.as_ptr().add(q)),
                    0b1111,
                )
            } else {
                let m = _mm256_cmpgt_epi64(_mm256_set1_epi64x(left as i64), lanes);
                (
                    _mm256_maskload_pd(xs.as_ptr().add(q), m),
                    _mm256_maskload_pd(ys.as_ptr().add(q), m),
                    _mm256_maskload_pd(zs.as_ptr().add(q), m),
                    (1 << left) - 1,
                )
            }
        };
        let (dx, dy, dz) = (
            _mm256_sub_pd(vx, x),
            _mm256_sub_pd(vy, y),
            _mm256_sub_pd(vz, z),
        );
        let d2 = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
            _mm256_mul_pd(dz, dz),
        );
        // ordered less-than: false on NaN, as `<` is
        let m = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(d2, vr2)) as u64 & keep;
        bits |= m << (q - lo);
        q += 4;
    }
    bits
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::sim::collide::spatial_hash::tests::points;

    #[test]
    fn vector_scan_finds_the_same_hits_as_the_scalar_one() {
        let pos = points(200, 0.2, 4);
        let (xs, ys, zs): (Vec<f64>, Vec<f64>, Vec<f64>) = (
            pos.iter().map(|p| p.x).collect(),
            pos.iter().map(|p| p.y).collect(),
            pos.iter().map(|p| p.z).collect(),
        );
        let c = Coords {
            xs: &xs,
            ys: &ys,
            zs: &zs,
        };
        let mut hits = 0;
        for (k, &xi) in pos.iter().enumerate() {
            for len in [0, 1, 7, 8, 9, 63, 64, 80] {
                let lo = (k * 7) % 120;
                let hi = (lo + len).min(pos.len());
                let scalar = scan64_portable(c, lo, hi, xi, 0.08 * 0.08);
                hits += scalar.count_ones();
                assert!(hi - lo >= 64 || scalar >> (hi - lo) == 0);
                #[cfg(target_arch = "x86_64")]
                if Level::Avx512.supported() {
                    // SAFETY: the CPU has AVX-512F (checked above)
                    let wide = unsafe { scan64_avx512(c, lo, hi, xi, 0.08 * 0.08) };
                    assert_eq!(wide, scalar, "k {k}, lo {lo}, hi {hi}");
                }
                #[cfg(target_arch = "x86_64")]
                if Level::Avx2.supported() {
                    // SAFETY: the CPU has AVX2 (checked above)
                    let wide = unsafe { scan64_avx2(c, lo, hi, xi, 0.08 * 0.08) };
                    assert_eq!(wide, scalar, "AVX2: k {k}, lo {lo}, hi {hi}");
                }
            }
        }
        assert!(hits > 100);
    }
}
