//! The statistics' sums over points and springs, in interleaved lanes combined in one fixed
//! order, so they are the same bits at every level and on any thread count.

use glam::DVec3;

use super::{upto, widest_simd};
use crate::sim::model;

/// Sums and extremes are taken in this many interleaved lanes (point or spring k in lane k % 8),
/// combined in lane order: vectorisable, and one fixed order, whatever the thread count.
pub const LANES: usize = 8;

/// Σ |v|², Σ g·x, max |v|², min y over the points, and Σ of every coordinate of x and v (finite
/// when they all are; a non-finite one makes it NaN or infinite).
pub struct PointSums {
    pub v2: f64,
    pub g_dot_x: f64,
    pub max_v2: f64,
    pub min_y: f64,
    pub coordinates: f64,
}

widest_simd! {
    pub fn point_sums(pos: &[DVec3], vel: &[DVec3], g: DVec3) -> PointSums {
        let (mut v2s, mut gx) = ([0.0; LANES], [0.0; LANES]);
        let (mut max_v2, mut min_y) = ([0.0f64; LANES], [f64::INFINITY; LANES]);
        let mut coordinates = [0.0; LANES];
        let n = pos.len().min(vel.len());
        for (x, v) in pos[..n].chunks(LANES).zip(vel[..n].chunks(LANES)) {
            for l in upto(x.len().min(v.len())) {
                let v2 = v[l].length_squared();
                v2s[l] += v2;
                gx[l] += g.dot(x[l]);
                max_v2[l] = max_v2[l].max(v2);
                min_y[l] = min_y[l].min(x[l].y);
                coordinates[l] += x[l].element_sum() + v[l].element_sum();
            }
        }
        PointSums {
            v2: v2s.iter().sum(),
            g_dot_x: gx.iter().sum(),
            max_v2: max_v2.iter().fold(0.0, |a, &b| a.max(b)),
            min_y: min_y.iter().fold(f64::INFINITY, |a, &b| a.min(b)),
            coordinates: coordinates.iter().sum(),
        }
    }
}

impl PointSums {
    /// `self` then `later` (the points after it), in that order.
    pub fn then(self, later: PointSums) -> PointSums {
        PointSums {
            v2: self.v2 + later.v2,
            g_dot_x: self.g_dot_x + later.g_dot_x,
            max_v2: self.max_v2.max(later.max_v2),
            min_y: self.min_y.min(later.min_y),
            coordinates: self.coordinates + later.coordinates,
        }
    }
}

/// Σ elastic energy (J), max strain (springs with a rest length) and the count over the live springs.
pub struct SpringSums {
    pub elastic_j: f64,
    /// the largest strain as stretch / rest (rest > 0), kept apart so no spring pays a division
    pub max_strain: (f64, f64),
    pub active: usize,
}

impl SpringSums {
    /// No springs.
    pub const NONE: SpringSums = SpringSums {
        elastic_j: 0.0,
        max_strain: (0.0, 1.0),
        active: 0,
    };

    /// `self` then `later` (the springs after it), in that order.
    pub fn then(self, later: SpringSums) -> SpringSums {
        SpringSums {
            elastic_j: self.elastic_j + later.elastic_j,
            max_strain: larger_strain(self.max_strain, later.max_strain),
            active: self.active + later.active,
        }
    }

    pub fn strain(&self) -> f64 {
        self.max_strain.0 / self.max_strain.1
    }
}

/// The larger of two strains given as (stretch, rest), rest > 0, compared without dividing.
#[inline(always)]
fn larger_strain(s: (f64, f64), t: (f64, f64)) -> (f64, f64) {
    if t.0 * s.1 > s.0 * t.1 {
        t
    } else {
        s
    }
}

/// One family's slots as [`family_sums`] reads them (all slices of one length): the ends and
/// the live rest lengths (NaN: no live spring).
struct Slots<'a> {
    a: &'a [DVec3],
    b: &'a [DVec3],
    rest_live: &'a [f64],
    k: f64,
}

/// Running spring sums, spring t in lane t % LANES: elastic energy, the largest strain as (stretch,
/// rest) (comparing cross products instead of dividing keeps a spring at one square root), live
/// springs.
struct Lanes {
    e: [f64; LANES],
    num: [f64; LANES],
    den: [f64; LANES],
    active: [f64; LANES],
}

/// Slots [`Lanes::add`] takes at a time, through x/y/z copies on the stack.
const BLOCK: usize = 256;

impl Lanes {
    const START: Lanes = Lanes {
        e: [0.0; LANES],
        num: [0.0; LANES],
        den: [1.0; LANES],
        active: [0.0; LANES],
    };

    /// Adds one spring of stiffness `k` in lane `l`, branch-free (a broken spring counts 0) so
    /// the loops around it vectorise.
    #[inline(always)]
    fn push(&mut self, l: usize, k: f64, stretch: f64, rest: f64, live: bool) {
        self.e[l] += if live {
            model::spring_energy(k, stretch)
        } else {
            0.0
        };
        let larger = live & (rest > 0.0) & (stretch * self.den[l] > self.num[l] * rest);
        self.num[l] = if larger { stretch } else { self.num[l] };
        self.den[l] = if larger { rest } else { self.den[l] };
        self.active[l] += if live { 1.0 } else { 0.0 };
    }

    /// The lanes combined in lane order.
    fn total(self) -> SpringSums {
        let lane = |l: usize| SpringSums {
            elastic_j: self.e[l],
            max_strain: (self.num[l], self.den[l]),
            active: self.active[l] as usize,
        };
        (1..LANES).fold(lane(0), |sum, l| sum.then(lane(l)))
    }

    /// Adds the `len` ≤ [`BLOCK`] slots from `c` on.
    #[inline(always)]
    fn add(&mut self, s: &Slots, c: usize, len: usize) {
        // x/y/z copies of both ends and the live rest lengths, NaN (no spring) past `len`: the
        // lane loop below is then contiguous vector work with no branch
        let mut d = [[0.0f64; BLOCK]; 3];
        let mut rest = [f64::NAN; BLOCK];
        let (a, b, r) = (&s.a[c..c + len], &s.b[c..c + len], &s.rest_live[c..c + len]);
        for t in upto(len) {
            (d[0][t], d[1][t], d[2][t]) = (b[t].x - a[t].x, b[t].y - a[t].y, b[t].z - a[t].z);
            rest[t] = r[t];
        }
        for base in (0..BLOCK).step_by(LANES) {
            for l in upto(LANES) {
                let t = base + l;
                let (dx, dy, dz, r) = (d[0][t], d[1][t], d[2][t], rest[t]);
                let stretch = (dx * dx + dy * dy + dz * dz).sqrt() - r;
                self.push(l, s.k, stretch, r, !r.is_nan());
            }
        }
    }
}

/// [`spring_sums`] over one family's slots `first..` (slot p: between points p and p − offset,
/// live rest length `rest_live[p]`, NaN where there is no live spring), all of stiffness `k`.
pub fn family_sums(
    pos: &[DVec3],
    offset: usize,
    first: usize,
    rest_live: &[f64],
    k: f64,
) -> SpringSums {
    let n = pos.len().min(rest_live.len());
    if first >= n {
        return SpringSums::NONE;
    }
    // one slice per stream, all of one length, so the loops carry no bounds checks
    let (a, b) = (&pos[first..n], &pos[first - offset..n - offset]);
    let rest_live = &rest_live[first..n];
    #[cfg(target_arch = "x86_64")]
    if crate::sim::kernels::vector::widest_is_avx2() {
        // SAFETY: the level is AVX2 (the CPU has it); the slices are of one length
        return unsafe { family_sums_avx2(a, b, rest_live, k) };
    }
    family_sums_compiled(a, b, rest_live, k)
}

/// [`family_sums`]' lane operations eight slots a time in two vectors (slot t in lane t % 8, as
/// [`Lanes::add`] has it), the positions transposed in registers instead of copied to the
/// stack one coordinate at a time; the last slots through [`Lanes::add`]. The same operations
/// per lane in the same order, so the same bits.
///
/// # Safety
/// The CPU must have AVX2, and `a`, `b` and `rest_live` must be of one length.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn family_sums_avx2(a: &[DVec3], b: &[DVec3], rest_live: &[f64], k: f64) -> SpringSums {
    use crate::sim::kernels::vector::load_xyz4_avx2;
    use std::arch::x86_64::*;
    let m = a.len();
    assert!(b.len() == m && rest_live.len() == m);
    let (zero, one, kv) = (_mm256_setzero_pd(), _mm256_set1_pd(1.0), _mm256_set1_pd(k));
    let half = _mm256_set1_pd(0.5);
    // lanes 0..4 and 4..8 of Lanes' e, num, den and active
    let mut e = [zero; 2];
    let mut num = [zero; 2];
    let mut den = [one; 2];
    let mut active = [zero; 2];
    let full = m - m % LANES;
    let mut t = 0;
    while t < full {
        for h in upto(2) {
            let s = t + 4 * h;
            // SAFETY: slots s .. s + 4 lie in the slices (s + 4 <= full <= m)
            let (pa, pb, r) = unsafe {
                (
                    load_xyz4_avx2(a.as_ptr().add(s)),
                    load_xyz4_avx2(b.as_ptr().add(s)),
                    _mm256_loadu_pd(rest_live.as_ptr().add(s)),
                )
            };
            let d: [__m256d; 3] = std::array::from_fn(|c| _mm256_sub_pd(pb[c], pa[c]));
            let l2 = _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(d[0], d[0]), _mm256_mul_pd(d[1], d[1])),
                _mm256_mul_pd(d[2], d[2]),
            );
            let stretch = _mm256_sub_pd(_mm256_sqrt_pd(l2), r);
            let live = _mm256_cmp_pd::<_CMP_ORD_Q>(r, r);
            // `model::spring_energy`: ½ (k · stretch · stretch)
            let energy = _mm256_mul_pd(half, _mm256_mul_pd(_mm256_mul_pd(kv, stretch), stretch));
            e[h] = _mm256_add_pd(e[h], _mm256_and_pd(live, energy));
            // `push`'s live & (rest > 0) & (stretch · den > num · rest): a NaN rest fails
            // rest > 0 already
            let larger = _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GT_OQ>(r, zero),
                _mm256_cmp_pd::<_CMP_GT_OQ>(
                    _mm256_mul_pd(stretch, den[h]),
                    _mm256_mul_pd(num[h], r),
                ),
            );
            num[h] = _mm256_blendv_pd(num[h], stretch, larger);
            den[h] = _mm256_blendv_pd(den[h], r, larger);
            active[h] = _mm256_add_pd(active[h], _mm256_and_pd(live, one));
        }
        t += LANES;
    }
    let lanes = |v: [__m256d; 2]| {
        let mut out = [0.0; LANES];
        // SAFETY: out holds two vectors
        unsafe {
            _mm256_storeu_pd(out.as_mut_ptr(), v[0]);
            _mm256_storeu_pd(out.as_mut_ptr().add(4), v[1]);
        }
        out
    };
    let mut sums = Lanes {
        e: lanes(e),
        num: lanes(num),
        den: lanes(den),
        active: lanes(active),
    };
    // the last slots through the compiled loop's own block code (`full` is a multiple of LANES,
    // so its lanes are theirs)
    if full < m {
        sums.add(&Slots { a, b, rest_live, k }, full, m - full);
    }
    sums.total()
}

widest_simd! {
    /// [`family_sums`] as the compiler vectorises it.
    fn family_sums_compiled(a: &[DVec3], b: &[DVec3], rest_live: &[f64], k: f64) -> SpringSums {
        let m = a.len();
        // blocks of BLOCK slots, so the lane loop has a fixed length and becomes vector code
        let mut lanes = Lanes::START;
        let full = m - m % BLOCK;
        let slots = Slots { a, b, rest_live, k };
        for c in (0..full).step_by(BLOCK) {
            lanes.add(&slots, c, BLOCK);
        }
        if full < m {
            lanes.add(&slots, full, m - full);
        }
        lanes.total()
    }
}

widest_simd! {
    pub fn spring_sums(
        pos: &[DVec3],
        a: &[u32],
        b: &[u32],
        rest: &[f64],
        kind: &[crate::sim::SpringKind],
        alive: &[bool],
        k_of: [f64; 3],
    ) -> SpringSums {
        let mut lanes = Lanes::START;
        let n = a.len();
        assert!(b.len() == n && rest.len() == n && kind.len() == n && alive.len() == n);
        for c in (0..n).step_by(LANES) {
            for l in upto(LANES.min(n - c)) {
                let k = c + l;
                let stretch = pos[b[k] as usize].distance(pos[a[k] as usize]) - rest[k];
                lanes.push(l, k_of[kind[k] as usize], stretch, rest[k], alive[k]);
            }
        }
        lanes.total()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::build::SplitMix64;

    #[test]
    fn the_avx2_family_sums_give_the_bits_of_the_compiled_ones() {
        #[cfg(target_arch = "x86_64")]
        if super::super::Level::Avx2.supported() {
            let mut rng = SplitMix64(11);
            // lengths around the eight-slot trips, dead slots, and springs at rest (strain 0)
            for m in [0, 1, 7, 8, 9, 13, 64, 301] {
                let mut point = || {
                    DVec3::new(
                        rng.uniform(-1.0, 1.0),
                        rng.uniform(-1.0, 1.0),
                        rng.uniform(-1.0, 1.0),
                    )
                };
                let a: Vec<DVec3> = (0..m).map(|_| point()).collect();
                let b: Vec<DVec3> = (0..m).map(|_| point()).collect();
                let rest: Vec<f64> = (0..m)
                    .map(|t| match t % 5 {
                        0 => f64::NAN,
                        1 => b[t].distance(a[t]),
                        _ => 0.2 + t as f64 * 1e-3,
                    })
                    .collect();
                let compiled = family_sums_compiled(&a, &b, &rest, 40.0);
                // SAFETY: the CPU has AVX2 (checked above); the slices are of one length
                let vector = unsafe { family_sums_avx2(&a, &b, &rest, 40.0) };
                let bits = |s: &SpringSums| {
                    (
                        s.elastic_j.to_bits(),
                        s.max_strain.0.to_bits(),
                        s.max_strain.1.to_bits(),
                        s.active,
                    )
                };
                assert_eq!(bits(&vector), bits(&compiled), "{m} slots");
                assert_eq!(vector.active, m - m.div_ceil(5), "{m} slots");
            }
        }
    }
}
