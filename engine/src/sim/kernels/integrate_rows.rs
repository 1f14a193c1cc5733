//! The grid kernel's last pass over finished rows: each point's total force stored, or its
//! Verlet or symplectic Euler step taken, at each vector level with the same bits.

use glam::DVec3;

use super::{span, upto, widest_simd};
use crate::sim::integrate::{symplectic_euler, verlet};

/// Finished rows: their points' total forces and start-of-step positions and velocities, as
/// x, y, z arrays (from the window; velocities only when loaded).
pub struct Line<'a> {
    pub force: [&'a [f64]; 3],
    pub pinned: &'a [bool],
    pub x: [&'a [f64]; 3],
    pub v: [&'a [f64]; 3],
}

impl Line<'_> {
    #[inline(always)]
    fn force(&self, i: usize) -> DVec3 {
        DVec3::new(self.force[0][i], self.force[1][i], self.force[2][i])
    }

    #[inline(always)]
    fn x(&self, i: usize) -> DVec3 {
        DVec3::new(self.x[0][i], self.x[1][i], self.x[2][i])
    }

    #[inline(always)]
    fn v(&self, i: usize) -> DVec3 {
        DVec3::new(self.v[0][i], self.v[1][i], self.v[2][i])
    }

    /// Every input as long as `m`, so the loops carry no bounds checks.
    #[inline(always)]
    fn check(&self, m: usize) {
        let rows = self.force.iter().chain(&self.x).chain(&self.v);
        assert!(rows.fold(self.pinned.len() == m, |ok, r| ok & (r.len() == m)));
    }
}

widest_simd! {
    pub fn store_row(line: &Line, out: &mut [DVec3]) {
        line.check(out.len());
        for (i, o) in out.iter_mut().enumerate() {
            *o = line.force(i);
        }
    }
}

/// [`verlet::next`] for each point of finished rows: `out` holds the previous positions on
/// entry, the next ones on return.
pub fn verlet_row(line: &Line, c: verlet::Coefficients, out: &mut [DVec3]) {
    #[cfg(target_arch = "x86_64")]
    if crate::sim::kernels::vector::widest_is_avx2() {
        // SAFETY: the CPU has AVX2 (checked above)
        return unsafe { verlet_row_avx2(line, c, out) };
    }
    verlet_row_auto(line, c, out)
}

/// [`verlet_row`] four points at a time, with `next`'s operations in its order (the same bits),
/// as [`symplectic_row_avx2`].
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn verlet_row_avx2(line: &Line, c: verlet::Coefficients, out: &mut [DVec3]) {
    use crate::sim::kernels::vector::{load_xyz4_avx2, store_xyz4_avx2};
    use std::arch::x86_64::*;
    let m = out.len();
    line.check(m);
    let (keep, scale) = (_mm256_set1_pd(c.keep), _mm256_set1_pd(c.scale));
    let mut p = 0;
    while p + 4 <= m {
        // SAFETY: lanes p .. p + 4 of every slice (all m long, checked above)
        unsafe {
            let ld = |s: &[f64]| _mm256_loadu_pd(s.as_ptr().add(p));
            let pinned = pinned4(line.pinned, p);
            let prev = load_xyz4_avx2(out.as_ptr().add(p));
            let mut x1 = [_mm256_setzero_pd(); 3];
            for a in upto(3) {
                let x = ld(line.x[a]);
                let moved = _mm256_add_pd(x, _mm256_mul_pd(keep, _mm256_sub_pd(x, prev[a])));
                let next = _mm256_add_pd(moved, _mm256_mul_pd(ld(line.force[a]), scale));
                x1[a] = _mm256_blendv_pd(next, x, pinned);
            }
            store_xyz4_avx2(out.as_mut_ptr().add(p), x1[0], x1[1], x1[2]);
        }
        p += 4;
    }
    for (i, x) in out.iter_mut().enumerate().skip(p) {
        *x = verlet::next(&c, line.pinned[i], line.force(i), line.x(i), *x);
    }
}

/// All-ones lanes where `pinned[p .. p + 4]` is set.
///
/// # Safety
/// The CPU must have AVX2, and `pinned` must hold p + 4 flags.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn pinned4(pinned: &[bool], p: usize) -> std::arch::x86_64::__m256d {
    use std::arch::x86_64::*;
    // SAFETY: the caller's promise; a bool is one byte
    let bytes = unsafe { std::ptr::read_unaligned(pinned.as_ptr().add(p) as *const [u8; 4]) };
    _mm256_castsi256_pd(_mm256_cmpgt_epi64(
        _mm256_cvtepu8_epi64(_mm_cvtsi32_si128(i32::from_le_bytes(bytes))),
        _mm256_setzero_si256(),
    ))
}

widest_simd! {
    fn verlet_row_auto(line: &Line, c: verlet::Coefficients, out: &mut [DVec3]) {
        line.check(out.len());
        for (i, x) in out.iter_mut().enumerate() {
            *x = verlet::next(&c, line.pinned[i], line.force(i), line.x(i), *x);
        }
    }
}

/// [`symplectic_euler::next`] for each point of finished rows, into `out` and `out_vel`.
pub fn symplectic_row(
    line: &Line,
    c: symplectic_euler::Coefficients,
    out: &mut [DVec3],
    out_vel: &mut [DVec3],
) {
    #[cfg(target_arch = "x86_64")]
    if crate::sim::kernels::vector::widest_is_avx2() {
        // SAFETY: the CPU has AVX2 (checked above)
        return unsafe { symplectic_row_avx2(line, c, out, out_vel) };
    }
    symplectic_row_auto(line, c, out, out_vel)
}

/// [`symplectic_row`] four points at a time, with `next`'s operations in its order (no FMA: the
/// same bits), the results transposed into the x, y, z triples in registers
/// ([`store_xyz4_avx2`]); the compiler's AVX2 version of the loop spent most of its time
/// shuffling (12 % of a warp_bench 128² step on an AMD EPYC without AVX-512).
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn symplectic_row_avx2(
    line: &Line,
    c: symplectic_euler::Coefficients,
    out: &mut [DVec3],
    out_vel: &mut [DVec3],
) {
    use crate::sim::kernels::vector::store_xyz4_avx2;
    use std::arch::x86_64::*;
    let m = out.len();
    line.check(m);
    assert_eq!(out_vel.len(), m);
    let (dt_over_m, dt, drag) = (
        _mm256_set1_pd(c.dt_over_m),
        _mm256_set1_pd(c.dt),
        _mm256_set1_pd(c.drag),
    );
    let with_drag = c.drag != 0.0;
    let mut p = 0;
    while p + 4 <= m {
        // SAFETY: lanes p .. p + 4 of every slice (all m long, checked above)
        unsafe {
            let ld = |s: &[f64]| _mm256_loadu_pd(s.as_ptr().add(p));
            let pinned = pinned4(line.pinned, p);
            let mut x1 = [_mm256_setzero_pd(); 3];
            let mut v1 = [_mm256_setzero_pd(); 3];
            for a in upto(3) {
                let (x, v) = (ld(line.x[a]), ld(line.v[a]));
                let mut u = _mm256_add_pd(v, _mm256_mul_pd(ld(line.force[a]), dt_over_m));
                if with_drag {
                    u = _mm256_sub_pd(u, _mm256_mul_pd(v, drag));
                }
                // pinned points keep their position, with zero velocity
                x1[a] = _mm256_blendv_pd(_mm256_add_pd(x, _mm256_mul_pd(u, dt)), x, pinned);
                v1[a] = _mm256_andnot_pd(pinned, u);
            }
            store_xyz4_avx2(out.as_mut_ptr().add(p), x1[0], x1[1], x1[2]);
            store_xyz4_avx2(out_vel.as_mut_ptr().add(p), v1[0], v1[1], v1[2]);
        }
        p += 4;
    }
    for i in span(p, m) {
        (out[i], out_vel[i]) =
            symplectic_euler::next(&c, line.pinned[i], line.force(i), line.x(i), line.v(i));
    }
}

widest_simd! {
    fn symplectic_row_auto(
        line: &Line,
        c: symplectic_euler::Coefficients,
        out: &mut [DVec3],
        out_vel: &mut [DVec3],
    ) {
        line.check(out.len());
        assert_eq!(out_vel.len(), out.len());
        for (i, (x, v)) in out.iter_mut().zip(out_vel.iter_mut()).enumerate() {
            (*x, *v) = symplectic_euler::next(&c, line.pinned[i], line.force(i), line.x(i), line.v(i));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::Lab;
    use crate::sim::Scene;

    #[test]
    fn the_avx2_integration_rows_give_the_bits_of_the_formulas() {
        #[cfg(target_arch = "x86_64")]
        if crate::sim::kernels::Level::Avx2.supported() {
            // 23 points: five vectors and a tail; every third point pinned
            let m = 23;
            let mut rng = crate::sim::build::SplitMix64(5);
            let mut v =
                |lo: f64, hi: f64| -> Vec<f64> { (0..m).map(|_| rng.uniform(lo, hi)).collect() };
            let (force, x, vel) = (
                [v(-50.0, 50.0), v(-50.0, 50.0), v(-50.0, 50.0)],
                [v(-1.0, 1.0), v(-1.0, 1.0), v(-1.0, 1.0)],
                [v(-3.0, 3.0), v(-3.0, 3.0), v(-3.0, 3.0)],
            );
            let prev: Vec<DVec3> = (0..m)
                .map(|p| {
                    DVec3::new(x[0][p], x[1][p], x[2][p])
                        - DVec3::new(vel[0][p], vel[1][p], vel[2][p]) * 1e-3
                })
                .collect();
            let pinned: Vec<bool> = (0..m).map(|p| p % 3 == 1).collect();
            let line = Line {
                force: std::array::from_fn(|c| &force[c][..]),
                pinned: &pinned,
                x: std::array::from_fn(|c| &x[c][..]),
                v: std::array::from_fn(|c| &vel[c][..]),
            };
            let bits = |v: &[DVec3]| {
                v.iter()
                    .map(|p| p.to_array().map(f64::to_bits))
                    .collect::<Vec<_>>()
            };
            for drag in [0.0, 0.3] {
                let mut scene = Scene::from_lab(&Lab::default());
                scene.point_mass = 0.1;
                scene.damping_percent = 0.2;
                let mut c = symplectic_euler::Coefficients::of(&scene);
                c.drag = drag * scene.dt;
                let (mut out, mut out_vel) = (vec![DVec3::ZERO; m], vec![DVec3::ZERO; m]);
                // SAFETY: the CPU has AVX2 (checked above)
                unsafe { symplectic_row_avx2(&line, c, &mut out, &mut out_vel) };
                let (mut want, mut want_vel) = (vec![DVec3::ZERO; m], vec![DVec3::ZERO; m]);
                for p in 0..m {
                    (want[p], want_vel[p]) =
                        symplectic_euler::next(&c, pinned[p], line.force(p), line.x(p), line.v(p));
                }
                assert_eq!(bits(&out), bits(&want), "symplectic x, drag {drag}");
                assert_eq!(bits(&out_vel), bits(&want_vel), "symplectic v, drag {drag}");
                let cv = verlet::Coefficients::of(&scene);
                let mut out = prev.clone();
                // SAFETY: as above
                unsafe { verlet_row_avx2(&line, cv, &mut out) };
                let want: Vec<DVec3> = (0..m)
                    .map(|p| verlet::next(&cv, pinned[p], line.force(p), line.x(p), prev[p]))
                    .collect();
                assert_eq!(bits(&out), bits(&want), "verlet");
            }
        }
    }
}
