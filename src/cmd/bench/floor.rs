//! The divider floor of a spring-step on this machine, measured: what `bench` compares each row
//! against ("how far from what the hardware allows").
//!
//! Every spring force needs one square root (its length) and one division (1 / length), and on
//! x86 both run on the one divider unit of a core, which is not fully pipelined: on a recent Xeon
//! a 512-bit `vsqrtpd` or `vdivpd` occupies it for about 16 cycles, far longer than the spring's
//! twenty-odd multiplies, adds and loads take on the other ports. So no kernel computing the
//! spring forces exactly (same IEEE operations, no reciprocal estimates) can run faster per
//! spring than one sqrt and one div at full vector width. This module times just that, on the
//! same code path the kernel takes (AVX-512, AVX2 or baseline, `widest_simd!`), with every thread
//! of the pool running its own copy at once.

use std::time::Instant;

use crate::sim::simd::widest_simd;

/// Lanes per timed pass: 32 KB of input and output per thread, so the loads stay in L1 and the
/// divider, not memory, sets the pace.
const LANES: usize = 2048;

/// Passes per timing; the fastest of [`TRIALS`] timings is kept (a floor is a best case; a
/// shared machine only ever makes a timing slower).
const PASSES: usize = 200;
const TRIALS: usize = 5;

widest_simd! {
    /// `out[i] = 1 / sqrt(len2[i])`: one square root and one division per lane, every lane
    /// independent (the compiler vectorises it; sqrt and div are exact, so it may).
    fn sqrt_div(len2: &[f64], out: &mut [f64]) {
        for (o, &l) in out.iter_mut().zip(len2) {
            *o = 1.0 / l.sqrt();
        }
    }
}

/// Nanoseconds of wall time per spring-step at the divider floor with the current pool's threads
/// all working: the time of one sqrt and one div per spring, divided among the threads.
pub fn divider_floor_ns() -> f64 {
    let threads = rayon::current_num_threads().max(1);
    let per_lane = |_: usize| {
        let len2: Vec<f64> = (0..LANES).map(|i| 1.0 + i as f64 * 1e-3).collect();
        let mut out = vec![0.0; LANES];
        let mut best = f64::INFINITY;
        for _ in 0..TRIALS {
            let t = Instant::now();
            for _ in 0..PASSES {
                sqrt_div(std::hint::black_box(&len2), &mut out);
                std::hint::black_box(&mut out);
            }
            best = best.min(t.elapsed().as_secs_f64() / (PASSES * LANES) as f64);
        }
        best
    };
    // every thread at once, as the kernel runs; the slowest thread's rate is the pool's
    let worst = rayon::broadcast(|ctx| per_lane(ctx.index()))
        .into_iter()
        .fold(0.0f64, f64::max);
    worst * 1e9 / threads as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_timed_loop_computes_one_over_the_length() {
        let len2 = [4.0, 1.0, 0.25, 2.0];
        let mut out = [0.0; 4];
        sqrt_div(&len2, &mut out);
        assert_eq!(out, [0.5, 1.0, 2.0, 1.0 / 2f64.sqrt()]);
    }
}
