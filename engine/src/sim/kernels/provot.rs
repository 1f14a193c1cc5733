//! The Provot pass's data-parallel loops over x/y/z copies of the positions: the first check of
//! every spring. Each is one portable loop compiled three times
//! (AVX-512, AVX2, baseline) and picked at run time; every lane does the scalar code's IEEE
//! operations in the same order (no FMA: Rust never contracts), so the results do not depend on
//! the CPU or on how many lanes ran.

use glam::DVec3;

use super::{upto, widest_simd};

/// A stretch of the sweep order whose springs join consecutive points to the points `offset`
/// before them: spring `first + i` joins point `a + i` (its `a` end) to `a + i − offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Run {
    pub first: u32,
    pub len: u32,
    pub a: u32,
    pub offset: u32,
}

/// x/y/z copies of `pos` (each at least as long).
pub fn split(pos: &[DVec3], [x, y, z]: [&mut [f64]; 3]) {
    crate::sim::kernels::vector::split_xyz(pos, x, y, z)
}

/// For each spring of `runs`, 1 in `flags` when its squared length exceeds `tol2` (the sweeps'
/// own check, `(pos[b] − pos[a])² > tol2`), else 0. `tol2` covers the whole sweep order, `flags`
/// its slots from `base` on.
pub fn over_limit(xyz: [&[f64]; 3], runs: &[Run], tol2: &[f64], flags: &mut [u8], base: usize) {
    let [x, y, z] = xyz;
    over_limit_simd(x, y, z, runs, tol2, flags, base)
}

widest_simd! {
    fn over_limit_simd(
        x: &[f64],
        y: &[f64],
        z: &[f64],
        runs: &[Run],
        tol2: &[f64],
        flags: &mut [u8],
        base: usize,
    ) {
        for run in runs {
            let (n, first) = (run.len as usize, run.first as usize);
            let (a, b) = (run.a as usize, (run.a - run.offset) as usize);
            let (xa, ya, za) = (&x[a..a + n], &y[a..a + n], &z[a..a + n]);
            let (xb, yb, zb) = (&x[b..b + n], &y[b..b + n], &z[b..b + n]);
            let tol2 = &tol2[first..first + n];
            let flags = &mut flags[first - base..first - base + n];
            for i in upto(n) {
                let (dx, dy, dz) = (xb[i] - xa[i], yb[i] - ya[i], zb[i] - za[i]);
                flags[i] = (dx * dx + dy * dy + dz * dz > tol2[i]) as u8;
            }
        }
    }
}

/// [`over_limit`] and [`pack`] in one pass, where the widest vector unit is AVX2: the bit of
/// each spring of `runs` (slot k: bit k % 64 of word k / 64) is set in `words` when its squared
/// length exceeds `tol2`, as `over_limit`'s byte is (the same operations per lane, so the same
/// bits): four springs a compare, sixteen springs' masks ORed into the words at once, no byte
/// per slot written and read back. `words` must be clear where `runs` lie.
#[cfg(target_arch = "x86_64")]
pub fn over_limit_bits(xyz: [&[f64]; 3], runs: &[Run], tol2: &[f64], words: &mut [u64]) {
    let [x, y, z] = xyz;
    for run in runs {
        let (n, first) = (run.len as usize, run.first as usize);
        let a = run.a as usize;
        assert!(
            run.offset <= run.a
                && a + n <= x.len().min(y.len()).min(z.len())
                && first + n <= tol2.len()
                && first + n <= 64 * words.len(),
            "a run beyond the copies (either end), the bounds or the words"
        );
    }
    assert!(
        std::arch::is_x86_feature_detected!("avx2"),
        "the CPU has no AVX2"
    );
    // SAFETY: AVX2 asserted; every run's slots and points checked above (b = a − offset ≤ a)
    unsafe { over_limit_bits_avx2(x, y, z, runs, tol2, words) }
}

/// [`over_limit_bits`]' loop.
///
/// # Safety
/// The CPU must have AVX2; every run's points `a .. a + len` must lie in `x`, `y` and `z`, and
/// its slots `first .. first + len` in `tol2` and `words`' bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn over_limit_bits_avx2(
    x: &[f64],
    y: &[f64],
    z: &[f64],
    runs: &[Run],
    tol2: &[f64],
    words: &mut [u64],
) {
    use std::arch::x86_64::*;
    let lanes = _mm256_setr_epi64x(0, 1, 2, 3);
    let (x, y, z, t, w) = (
        x.as_ptr(),
        y.as_ptr(),
        z.as_ptr(),
        tol2.as_ptr(),
        words.as_mut_ptr(),
    );
    for run in runs {
        let (n, first) = (run.len as usize, run.first as usize);
        let (a, b) = (run.a as usize, (run.a - run.offset) as usize);
        // the four springs from i, as bits 0..4 (lanes from `left` on read as 0, never over)
        let four = |i: usize, left: usize| -> u64 {
            // SAFETY: lanes i .. i + 4 of the run, masked to its length: inside the slices
            unsafe {
                let mask = _mm256_cmpgt_epi64(_mm256_set1_epi64x(left as i64), lanes);
                let ld = |p: *const f64| {
                    if left >= 4 {
                        _mm256_loadu_pd(p)
                    } else {
                        _mm256_maskload_pd(p, mask)
                    }
                };
                let dx = _mm256_sub_pd(ld(x.add(b + i)), ld(x.add(a + i)));
                let dy = _mm256_sub_pd(ld(y.add(b + i)), ld(y.add(a + i)));
                let dz = _mm256_sub_pd(ld(z.add(b + i)), ld(z.add(a + i)));
                let l2 = _mm256_add_pd(
                    _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
                    _mm256_mul_pd(dz, dz),
                );
                // ordered greater-than, as `>` is
                let over = _mm256_cmp_pd::<_CMP_GT_OQ>(l2, ld(t.add(first + i)));
                _mm256_movemask_pd(over) as u64
            }
        };
        // the bits of slots k.. into their word, and the next when they spill over
        let put = |k: usize, bits: u64| {
            let wide = (bits as u128) << (k % 64);
            // SAFETY: bits only for slots of the run, whose words `words` holds
            unsafe {
                *w.add(k / 64) |= wide as u64;
                let spill = (wide >> 64) as u64;
                if spill != 0 {
                    *w.add(k / 64 + 1) |= spill;
                }
            }
        };
        let mut i = 0;
        while i + 16 <= n {
            let bits =
                four(i, 4) | four(i + 4, 4) << 4 | four(i + 8, 4) << 8 | four(i + 12, 4) << 12;
            put(first + i, bits);
            i += 16;
        }
        let mut bits = 0;
        for j in (i..n).step_by(4) {
            bits |= four(j, n - j) << (j - i);
        }
        put(first + i, bits);
    }
}

/// Packs 0/1 bytes into a bitset, byte `k` to bit `k % 64` of word `k / 64` (`words` must hold
/// them all; the bits past the last byte are cleared).
pub fn pack(flags: &[u8], words: &mut [u64]) {
    pack_simd(flags, words)
}

widest_simd! {
    fn pack_simd(flags: &[u8], words: &mut [u64]) {
        let mut chunks = flags.chunks_exact(64);
        for (w, chunk) in words.iter_mut().zip(&mut chunks) {
            // a fixed 64-byte compare into a mask: one instruction with AVX-512
            let chunk: &[u8; 64] = chunk.try_into().unwrap();
            let mut bits = 0u64;
            for (i, &f) in chunk.iter().enumerate() {
                bits |= ((f != 0) as u64) << i;
            }
            *w = bits;
        }
        let rest = chunks.remainder();
        if !rest.is_empty() {
            words[flags.len() / 64] = rest
                .iter()
                .enumerate()
                .fold(0, |bits, (i, &f)| bits | ((f != 0) as u64) << i);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pack_puts_byte_k_in_bit_k() {
        let flags: Vec<u8> = (0..150).map(|k| (k % 3 == 0 || k % 7 == 1) as u8).collect();
        let mut words = vec![u64::MAX; 3];
        pack(&flags, &mut words);
        for k in 0..192 {
            let bit = words[k / 64] >> (k % 64) & 1;
            let want = flags.get(k).map_or(0, |&f| f as u64);
            assert_eq!(bit, want, "bit {k}");
        }
    }

    /// `n` points along a curve, and their x/y/z copies by `split`.
    fn curve(n: usize) -> (Vec<DVec3>, [Vec<f64>; 3]) {
        let pos: Vec<DVec3> = (0..n)
            .map(|p| {
                let t = p as f64;
                DVec3::new((t * 0.37).sin(), (t * 0.11).cos() * 0.3, t * 0.01)
            })
            .collect();
        let (mut x, mut y, mut z) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        split(&pos, [&mut x, &mut y, &mut z]);
        (pos, [x, y, z])
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_bit_check_sets_the_bits_the_byte_check_and_pack_give() {
        if !crate::sim::kernels::vector::widest_is_avx2() {
            return;
        }
        let (_, [x, y, z]) = curve(120);
        // runs of every length from 1 to 37 (tails of 1–3 behind 16-spring blocks), one after
        // another, so their slots start at every offset in a word and spill into the next
        let mut runs = Vec::new();
        let mut first = 0;
        for len in 1..=37u32 {
            runs.push(Run {
                first,
                len,
                a: 9 + len,
                offset: 1 + len % 9,
            });
            first += len;
        }
        let slots = first as usize;
        let tol2: Vec<f64> = (0..slots).map(|k| 0.02 * (k % 13) as f64).collect();
        let mut flags = vec![0u8; slots];
        over_limit([&x, &y, &z], &runs, &tol2, &mut flags, 0);
        let mut want = vec![0u64; slots.div_ceil(64)];
        pack(&flags, &mut want);
        let mut got = vec![0u64; want.len()];
        over_limit_bits([&x, &y, &z], &runs, &tol2, &mut got);
        assert_eq!(got, want);
        let set = flags.iter().filter(|&&f| f == 1).count();
        assert!(set > 50 && set < slots - 50, "{set} of {slots} over");
    }

    #[test]
    fn the_vector_loops_give_the_scalar_formulas_bits() {
        let n = 37;
        let (pos, [x, y, z]) = curve(n);
        let run = Run {
            first: 0,
            len: 30,
            a: 7,
            offset: 5,
        };
        let tol2: Vec<f64> = (0..30).map(|i| 0.002 * i as f64).collect();
        let mut flags = vec![9u8; 30];
        over_limit([&x, &y, &z], &[run], &tol2, &mut flags, 0);
        for i in 0..30 {
            let (a, b) = (7 + i, 2 + i);
            let want = pos[b].distance_squared(pos[a]) > tol2[i];
            assert_eq!(flags[i], want as u8, "spring {i}");
        }
        assert!(flags.contains(&0) && flags.contains(&1));
    }
}
