//! Vector loops over point coordinates shared by several stages, with the same results at every
//! level.

use super::{level, upto, widest_simd, Level};

/// Whether the level is AVX2 exactly: where the hand-written AVX2 loops run instead of the
/// compiler's (at AVX-512 the compiler's builds of the same loops need no hand-written
/// transposes).
#[cfg(target_arch = "x86_64")]
pub(crate) fn widest_is_avx2() -> bool {
    level() == Level::Avx2
}

widest_simd! {
    /// `x[p], y[p], z[p] = src[p]` (each at least as long as `src`): the x/y/z copies the vector
    /// loops read (the copy waits on memory, so the compiler's build is as fast as a transpose).
    pub(crate) fn split_xyz(src: &[glam::DVec3], x: &mut [f64], y: &mut [f64], z: &mut [f64]) {
        let n = src.len();
        let (x, y, z) = (&mut x[..n], &mut y[..n], &mut z[..n]);
        for p in upto(n) {
            (x[p], y[p], z[p]) = (src[p].x, src[p].y, src[p].z);
        }
    }
}

/// The points' coordinates as one run of f64s (x0 y0 z0 x1 …), for loops the compiler
/// vectorises across points.
pub(crate) fn coords(v: &[glam::DVec3]) -> &[f64] {
    bytemuck::cast_slice(v)
}

/// [`coords`], writable.
pub(crate) fn coords_mut(v: &mut [glam::DVec3]) -> &mut [f64] {
    bytemuck::cast_slice_mut(v)
}

// DVec3 is three f64s without padding (`load_xyz4_avx2` and `store_xyz4_avx2` rely on it)
const _: () =
    assert!(std::mem::size_of::<glam::DVec3>() == 24 && std::mem::align_of::<glam::DVec3>() == 8);

widest_simd! {
    /// `out[k] = (a[k] − b[k]) · s` (`a` and `b` at least as long as `out`): a velocity from two
    /// positions, coordinate by coordinate, the same operations as `(a − b) * s` on DVec3s.
    pub(crate) fn scaled_difference(a: &[f64], b: &[f64], s: f64, out: &mut [f64]) {
        let n = out.len();
        let (a, b) = (&a[..n], &b[..n]);
        for k in upto(n) {
            out[k] = (a[k] - b[k]) * s;
        }
    }
}

/// The bounding box (lo, hi) of the displacements `now[p] − then[p]`, and whether every one is
/// finite (`then` at least as long as `now`). Four points at a time, in twelve lanes each for
/// lo and hi: the box is the same whatever order the values come in, and the comparisons (not
/// `f64::min`, whose NaN rule costs blends) keep a NaN out of it, which the finite test reports
/// anyway. At AVX2 the twelve lanes are three vectors written out, which the compiler's build of
/// the loop shuffles between.
pub(crate) fn displacement_box(
    now: &[glam::DVec3],
    then: &[glam::DVec3],
) -> (glam::DVec3, glam::DVec3, bool) {
    #[cfg(target_arch = "x86_64")]
    if widest_is_avx2() {
        let then = &then[..now.len()];
        // SAFETY: the level is AVX2 (the CPU has it), and the slices are of one length
        return unsafe { displacement_box_avx2(coords(now), coords(then)) };
    }
    displacement_box_compiled(now, then)
}

/// [`displacement_box`] over the coordinates (`a − b`, of one length, a multiple of 3), twelve
/// lanes as three vectors: `_mm256_min_pd(d, lo)` is `if d < lo { d } else { lo }`, the
/// compiled loop's comparison, so the same box.
///
/// # Safety
/// The CPU must have AVX2; `a` and `b` must be of one length.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn displacement_box_avx2(a: &[f64], b: &[f64]) -> (glam::DVec3, glam::DVec3, bool) {
    use std::arch::x86_64::*;
    let body = a.len() / 12 * 12;
    let (mut lo, mut hi) = (
        [_mm256_set1_pd(f64::INFINITY); 3],
        [_mm256_set1_pd(f64::NEG_INFINITY); 3],
    );
    let (zero, mut finite) = (_mm256_setzero_pd(), [_mm256_setzero_pd(); 3]);
    let mut k = 0;
    while k < body {
        for v in upto(3) {
            // SAFETY: k + 4v + 4 ≤ body ≤ the length of both
            let d = unsafe {
                _mm256_sub_pd(
                    _mm256_loadu_pd(a.as_ptr().add(k + 4 * v)),
                    _mm256_loadu_pd(b.as_ptr().add(k + 4 * v)),
                )
            };
            lo[v] = _mm256_min_pd(d, lo[v]);
            hi[v] = _mm256_max_pd(d, hi[v]);
            // Δ · 0 is 0 for a finite Δ and NaN otherwise
            finite[v] = _mm256_add_pd(finite[v], _mm256_mul_pd(d, zero));
        }
        k += 12;
    }
    let mut lanes = Lanes::new();
    for v in upto(3) {
        // SAFETY: four doubles each
        unsafe {
            _mm256_storeu_pd(lanes.lo[v].as_mut_ptr(), lo[v]);
            _mm256_storeu_pd(lanes.hi[v].as_mut_ptr(), hi[v]);
            _mm256_storeu_pd(lanes.zero[v].as_mut_ptr(), finite[v]);
        }
    }
    for (k, (x, y)) in a[body..].iter().zip(&b[body..]).enumerate() {
        lanes.take(k / 4, k % 4, x - y);
    }
    lanes.finish()
}

/// [`displacement_box`]'s twelve lanes: lane 4v + l holds coordinate (4v + l) mod 3 of its
/// points.
struct Lanes {
    lo: [[f64; 4]; 3],
    hi: [[f64; 4]; 3],
    /// Δ · 0 summed: 0 while every Δ is finite
    zero: [[f64; 4]; 3],
}

impl Lanes {
    #[inline(always)]
    fn new() -> Self {
        Lanes {
            lo: [[f64::INFINITY; 4]; 3],
            hi: [[f64::NEG_INFINITY; 4]; 3],
            zero: [[0.0; 4]; 3],
        }
    }

    /// One displacement coordinate into lane 4v + l (comparisons, not `f64::min`: see
    /// [`displacement_box`]).
    #[inline(always)]
    fn take(&mut self, v: usize, l: usize, moved: f64) {
        if moved < self.lo[v][l] {
            self.lo[v][l] = moved;
        }
        if moved > self.hi[v][l] {
            self.hi[v][l] = moved;
        }
        // Δ · 0 is 0 for a finite Δ and NaN otherwise
        self.zero[v][l] += moved * 0.0;
    }

    /// The box and the finite test.
    #[inline(always)]
    fn finish(self) -> (glam::DVec3, glam::DVec3, bool) {
        let (mut blo, mut bhi) = (glam::DVec3::INFINITY, glam::DVec3::NEG_INFINITY);
        for v in upto(3) {
            for l in upto(4) {
                let c = (4 * v + l) % 3;
                blo[c] = blo[c].min(self.lo[v][l]);
                bhi[c] = bhi[c].max(self.hi[v][l]);
            }
        }
        let finite = self.zero.iter().flatten().all(|&z| z == 0.0);
        (blo, bhi, finite)
    }
}

widest_simd! {
    fn displacement_box_compiled(now: &[glam::DVec3], then: &[glam::DVec3]) -> (glam::DVec3, glam::DVec3, bool) {
        let n = now.len();
        let (a, b) = (coords(now), coords(&then[..n]));
        let mut lanes = Lanes::new();
        let body = a.len() / 12 * 12;
        for (ca, cb) in a[..body].chunks_exact(12).zip(b[..body].chunks_exact(12)) {
            for v in upto(3) {
                for l in upto(4) {
                    lanes.take(v, l, ca[4 * v + l] - cb[4 * v + l]);
                }
            }
        }
        for (k, (x, y)) in a[body..].iter().zip(&b[body..]).enumerate() {
            lanes.take(k / 4, k % 4, x - y);
        }
        lanes.finish()
    }
}

/// The x, y and z of the four points from `src`, as three vectors.
///
/// # Safety
/// The CPU must have AVX2, and `src` must point to four readable `DVec3`s.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) unsafe fn load_xyz4_avx2(src: *const glam::DVec3) -> [std::arch::x86_64::__m256d; 3] {
    use std::arch::x86_64::*;
    // DVec3 is three f64s, no padding: 4 points are 12 contiguous f64s
    let flat = src as *const f64;
    // SAFETY: the caller's promise
    let (a0, a1, a2) = unsafe {
        (
            _mm256_loadu_pd(flat),        // x0 y0 z0 x1
            _mm256_loadu_pd(flat.add(4)), // y1 z1 x2 y2
            _mm256_loadu_pd(flat.add(8)), // z2 x3 y3 z3
        )
    };
    let xy = _mm256_permute2f128_pd::<0x30>(a0, a1); // x0 y0 x2 y2
    let zx = _mm256_permute2f128_pd::<0x21>(a0, a2); // z0 x1 z2 x3
    let yz = _mm256_permute2f128_pd::<0x30>(a1, a2); // y1 z1 y3 z3
    [
        _mm256_shuffle_pd::<0b1010>(xy, zx),
        _mm256_shuffle_pd::<0b0101>(xy, yz),
        _mm256_shuffle_pd::<0b1010>(zx, yz),
    ]
}

/// `out[p] = (x[p], y[p], z[p])` for four points at `out`, from three vectors: the inverse of
/// [`load_xyz4_avx2`].
///
/// # Safety
/// The CPU must have AVX2, and `out` must point to four writable `DVec3`s.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) unsafe fn store_xyz4_avx2(
    out: *mut glam::DVec3,
    x: std::arch::x86_64::__m256d,
    y: std::arch::x86_64::__m256d,
    z: std::arch::x86_64::__m256d,
) {
    use std::arch::x86_64::*;
    let xy_lo = _mm256_unpacklo_pd(x, y); // x0 y0 x2 y2
    let yz_hi = _mm256_unpackhi_pd(y, z); // y1 z1 y3 z3
    let zx = _mm256_shuffle_pd::<0b1010>(z, x); // z0 x1 z2 x3
    let flat = out as *mut f64;
    // SAFETY: the caller's promise: 12 f64s from `out`
    // the three vectors: x0 y0 z0 x1 | y1 z1 x2 y2 | z2 x3 y3 z3
    unsafe {
        _mm256_storeu_pd(flat, _mm256_permute2f128_pd::<0x20>(xy_lo, zx));
        _mm256_storeu_pd(flat.add(4), _mm256_blend_pd::<0b1100>(yz_hi, xy_lo));
        _mm256_storeu_pd(flat.add(8), _mm256_permute2f128_pd::<0x31>(zx, yz_hi));
    }
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    #[test]
    fn split_xyz_copies_every_point_tail_included() {
        for n in [0, 1, 3, 4, 5, 11, 16] {
            let src = points(n);
            let (mut x, mut y, mut z) = (vec![f64::NAN; n + 2], vec![0.0; n + 2], vec![0.0; n]);
            super::split_xyz(&src, &mut x, &mut y, &mut z);
            for (p, s) in src.iter().enumerate() {
                assert_eq!((x[p], y[p], z[p]), (s.x, s.y, s.z), "n {n}, point {p}");
            }
            // beyond `src` untouched
            assert!(x[n].is_nan() && x[n + 1].is_nan());
        }
    }

    #[test]
    fn the_avx2_load_transposes_four_points_and_the_store_inverts_it() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            use std::arch::x86_64::*;
            let src = points(4);
            let mut out = vec![DVec3::splat(7.0); 6];
            // SAFETY: the CPU has AVX2 (checked above); `src` holds 4 points, `out` 4 from 1
            let lanes = unsafe {
                let [x, y, z] = super::load_xyz4_avx2(src.as_ptr());
                super::store_xyz4_avx2(out.as_mut_ptr().add(1), x, y, z);
                [x, y, z].map(|v| {
                    let mut a = [0.0; 4];
                    _mm256_storeu_pd(a.as_mut_ptr(), v);
                    a
                })
            };
            for (p, s) in src.iter().enumerate() {
                assert_eq!(
                    [lanes[0][p], lanes[1][p], lanes[2][p]],
                    s.to_array(),
                    "point {p}"
                );
            }
            assert_eq!(&out[1..5], &src[..], "the store puts them back");
            assert_eq!(
                (out[0], out[5]),
                (DVec3::splat(7.0), DVec3::splat(7.0)),
                "and no more"
            );
        }
    }

    #[test]
    fn scaled_difference_gives_the_bits_of_the_dvec3_formula() {
        for n in [0, 1, 3, 5, 17] {
            let (a, b) = (points(n), points(n + 1)[1..].to_vec());
            let s = 1.0 / 3.0;
            let mut out = vec![DVec3::splat(f64::NAN); n];
            super::scaled_difference(
                super::coords(&a),
                super::coords(&b),
                s,
                super::coords_mut(&mut out),
            );
            for p in 0..n {
                let want = (a[p] - b[p]) * s;
                assert_eq!(
                    out[p].to_array().map(f64::to_bits),
                    want.to_array().map(f64::to_bits)
                );
            }
        }
    }

    #[test]
    fn the_displacement_box_is_the_point_by_point_one_and_catches_a_non_finite_motion() {
        let plain = |now: &[DVec3], then: &[DVec3]| {
            let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
            for (p, a) in now.iter().zip(then) {
                lo = lo.min(*p - *a);
                hi = hi.max(*p - *a);
            }
            (lo, hi)
        };
        // every length around the four-point chunks, the largest motion in every position
        for n in 1..14 {
            for big in 0..n {
                let then = points(n);
                let mut now: Vec<DVec3> = then
                    .iter()
                    .enumerate()
                    .map(|(p, q)| *q + DVec3::new(0.01 * p as f64, -0.02, 0.003 * (p % 3) as f64))
                    .collect();
                now[big] += DVec3::new(-5.0, 7.0, 0.5);
                // the widest path and the compiled loop
                type BoxFn = fn(&[DVec3], &[DVec3]) -> (DVec3, DVec3, bool);
                let paths: [BoxFn; 2] = [super::displacement_box, super::displacement_box_compiled];
                for f in paths {
                    let (lo, hi, finite) = f(&now, &then);
                    assert!(finite);
                    assert_eq!((lo, hi), plain(&now, &then), "n {n}, big {big}");
                    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                        let mut odd = now.clone();
                        odd[big].y = bad;
                        assert!(!f(&odd, &then).2, "n {n}, {bad} at {big}");
                    }
                }
            }
        }
    }

    fn points(n: usize) -> Vec<DVec3> {
        (0..n)
            .map(|p| DVec3::new(p as f64 + 0.25, -(p as f64) - 0.5, 1e3 * p as f64 + 0.125))
            .collect()
    }
}
