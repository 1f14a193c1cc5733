//! Tests of `spring_rows`.

use super::*;

#[test]
fn the_vector_spring_loop_agrees_with_the_portable_one() {
    // one family's block: 37 slots (a masked tail), random ends and velocities, random rest
    // lengths, every fifth spring dead, damping of the order of the spring force; the `b`
    // ends summed in rows below (27 points before the `a` ends, as in the kernel, so the two
    // ranges overlap) and in the `a` range's own row one or two slots back, the sums
    // starting from what they hold or from a given value
    let m = 37;
    let mut rng = crate::sim::build::SplitMix64(3);
    let mut v =
        |n: usize, lo: f64, hi: f64| -> Vec<f64> { (0..n).map(|_| rng.uniform(lo, hi)).collect() };
    let a: [Vec<f64>; 6] = std::array::from_fn(|_| v(m, -1.0, 1.0));
    let mut b: [Vec<f64>; 6] = std::array::from_fn(|_| v(m, -1.0, 1.0));
    // every seventh spring's ends coincide (l = 0: its scale is 0 · ∞, which must not reach
    // the sums as a NaN)
    for t in (4..m).step_by(7) {
        for c in 0..3 {
            b[c][t] = a[c][t];
        }
    }
    // dead springs' rest lengths are NaN
    let rest: Vec<f64> = v(m, 0.5, 2.0)
        .into_iter()
        .enumerate()
        .map(|(t, r)| if t % 5 == 3 { f64::NAN } else { r })
        .collect();
    let start: [Vec<f64>; 3] = std::array::from_fn(|_| v(m + 40, -3.0, 3.0));
    let ends = Ends {
        a: std::array::from_fn(|c| &a[c][..]),
        b: std::array::from_fn(|c| &b[c][..]),
        rest: &rest,
        k: 40.0,
        kd: 25.0,
    };
    let weight = DVec3::new(0.25, -9.5, 0.125);
    for damped in [true, false] {
        for b_ends in [BEnds::Row(3), BEnds::SameRow(1), BEnds::SameRow(2)] {
            for from in [None, Some(weight)] {
                let run = |portable: bool| {
                    let mut sum = start.clone();
                    let mut force: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; m]);
                    let targets = Targets {
                        sum: sum.each_mut().map(|s| &mut s[..]),
                        a: 30,
                        b: b_ends,
                        start: from,
                    };
                    let out = force.each_mut().map(|f| &mut f[..]);
                    if portable {
                        spring_row_portable(&ends, damped, targets, out);
                    } else {
                        spring_row(&ends, damped, targets, out);
                    }
                    sum
                };
                let (sum, sum_p) = (run(false), run(true));
                // the AVX2 path does the portable path's operations: the same bits, also
                // where the CPU would take the AVX-512 path
                #[cfg(target_arch = "x86_64")]
                if Level::Avx2.supported() {
                    let mut sum_2 = start.clone();
                    let targets = Targets {
                        sum: sum_2.each_mut().map(|s| &mut s[..]),
                        a: 30,
                        b: b_ends,
                        start: from,
                    };
                    // SAFETY: the CPU has AVX2 and FMA (checked above); every slice is m
                    // long
                    unsafe { spring_row_avx2(&ends, damped, targets) };
                    let bits = |s: &[f64]| s.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    for c in 0..3 {
                        assert_eq!(
                            bits(&sum_2[c]),
                            bits(&sum_p[c]),
                            "AVX2: damped {damped}, {b_ends:?}, start {from:?}, axis {c}"
                        );
                    }
                }
                #[cfg(target_arch = "x86_64")]
                if level() != Level::Avx512 {
                    for c in 0..3 {
                        let bits = |s: &[f64]| s.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                        assert_eq!(
                            bits(&sum[c]),
                            bits(&sum_p[c]),
                            "damped {damped}, {b_ends:?}, start {from:?}, axis {c}"
                        );
                    }
                }
                // the AVX-512 path's inverse square root and fused products round
                // differently; anything beyond a few ulps is a wrong term, slot or order
                for c in 0..3 {
                    for (t, (x, y)) in sum[c].iter().zip(&sum_p[c]).enumerate() {
                        let tol = 1e-13 * x.abs().max(y.abs()).max(1.0);
                        assert!(
                            (x - y).abs() <= tol,
                            "damped {damped}, {b_ends:?}, start {from:?}, axis {c}, sum {t}: \
                             {x} vs {y}"
                        );
                    }
                }
                // neither a dead slot nor coincident ends make a NaN
                for (c, axis) in sum.iter().enumerate() {
                    assert!(axis.iter().all(|x| x.is_finite()), "axis {c}: {axis:?}");
                }
                // untouched outside the a and b ranges
                let touched = |p: usize| {
                    (30..30 + m).contains(&p)
                        || matches!(b_ends, BEnds::Row(b) if (b..b + m).contains(&p))
                };
                for p in (0..m + 40).filter(|&p| !touched(p)) {
                    assert_eq!(sum[0][p].to_bits(), start[0][p].to_bits(), "point {p}");
                }
            }
        }
    }
}

#[test]
fn the_vector_spring_loop_gives_the_same_bits_on_a_window_laid_out_at_the_fixed_stride() {
    // the arrays of a task's window, STRIDE apart: the `a` ends from slot 30 of each state
    // array, the `b` ends from slot 3 (overlapping them, as in the kernel), the sums at the
    // same slots of the sum arrays
    let (m, ia, ib) = (37, 30, 3);
    let mut rng = crate::sim::build::SplitMix64(7);
    let mut block: Vec<f64> = (0..12 * STRIDE).map(|_| rng.uniform(-1.0, 1.0)).collect();
    let rest: Vec<f64> = (0..m)
        .map(|t| {
            if t % 5 == 3 {
                f64::NAN
            } else {
                rng.uniform(0.5, 2.0)
            }
        })
        .collect();
    let weight = DVec3::new(0.25, -9.5, 0.125);
    for damped in [true, false] {
        for b_ends in [BEnds::Row(ib), BEnds::SameRow(1), BEnds::SameRow(2)] {
            for start in [None, Some(weight)] {
                // the portable loop on slices of the block
                let mut portable = block.clone();
                {
                    let (state, sums) = portable.split_at_mut(6 * STRIDE);
                    let state: Vec<&[f64]> = state.chunks(STRIDE).collect();
                    let mut sums = sums.chunks_mut(STRIDE);
                    let mut sum = || &mut sums.next().expect("three sums")[..];
                    let ends = Ends {
                        a: std::array::from_fn(|c| &state[c][ia..ia + m]),
                        b: std::array::from_fn(|c| &state[c][ib..ib + m]),
                        rest: &rest,
                        k: 40.0,
                        kd: 25.0,
                    };
                    let targets = Targets {
                        sum: [sum(), sum(), sum()],
                        a: ia,
                        b: b_ends,
                        start,
                    };
                    let mut force: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; m]);
                    spring_row_portable(
                        &ends,
                        damped,
                        targets,
                        force.each_mut().map(|f| &mut f[..]),
                    );
                }
                #[cfg(target_arch = "x86_64")]
                if Level::Avx2.supported() {
                    let mut vector = block.clone();
                    let run = FixedRun {
                        a: ia,
                        b: ib,
                        rest: &rest,
                        k: 40.0,
                        kd: 25.0,
                        b_ends,
                        start,
                    };
                    // SAFETY: the CPU has AVX2 and FMA (checked above)
                    unsafe { spring_block_avx2(&mut vector, &run, damped) };
                    let bits = |s: &[f64]| s.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(
                        bits(&vector),
                        bits(&portable),
                        "damped {damped}, {b_ends:?}, start {start:?}"
                    );
                }
                // only the sums changed, and they did
                assert_eq!(portable[..6 * STRIDE], block[..6 * STRIDE]);
                assert_ne!(
                    portable[6 * STRIDE..9 * STRIDE],
                    block[6 * STRIDE..9 * STRIDE]
                );
                block = portable;
            }
        }
    }
}
