//! Tests of `one_sweep`.

use super::*;

/// A 9 × 6 grid's structural-x and bending-y springs as runs of one region, stretched at
/// random, against a plain forward sweep spring by spring.
#[test]
fn the_sweep_moves_every_point_as_the_plain_forward_sweep_does() {
    let (nx, ny) = (9usize, 6usize);
    let n = nx * ny;
    let mut runs = Vec::new();
    let mut first = 0u32;
    for j in 0..ny as u32 {
        // structural x: (i, j) to (i − 1, j), i ≥ 1
        runs.push(Run {
            first,
            len: nx as u32 - 1,
            a: j * nx as u32 + 1,
            offset: 1,
        });
        first += nx as u32 - 1;
        if j >= 2 {
            // bending y: (i, j) to (i, j − 2)
            runs.push(Run {
                first,
                len: nx as u32,
                a: j * nx as u32,
                offset: 2 * nx as u32,
            });
            first += nx as u32;
        }
    }
    let slots = first as usize;
    let mut seed = 7u64;
    let mut rand = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let pos: Vec<DVec3> = (0..n)
        .map(|p| {
            let (i, j) = ((p % nx) as f64, (p / nx) as f64);
            DVec3::new(i * 0.1, j * 0.1, 0.0) + DVec3::new(rand(), rand(), rand()) * 0.03
        })
        .collect();
    let rest: Vec<f64> = (0..slots)
        .map(|k| if k % 5 == 3 { 0.2 } else { 0.1 })
        .collect();
    // an empty slot, and ends that do not move (a pinned end takes no share)
    let tol2: Vec<f64> = (0..slots)
        .map(|k| {
            if k == 11 {
                f64::INFINITY
            } else {
                (1.1 * rest[k]).powi(2)
            }
        })
        .collect();
    let target: Vec<f64> = rest.iter().map(|r| 1.1 * r).collect();
    let wa: Vec<f64> = (0..slots)
        .map(|k| if k % 7 == 0 { 0.0 } else { 0.5 })
        .collect();
    let wb: Vec<f64> = (0..slots)
        .map(|k| if k % 7 == 0 { 1.0 } else { 0.5 })
        .collect();
    let mut want = pos.clone();
    let mut want_fixes = Vec::new();
    for r in &runs {
        for i in 0..r.len as usize {
            let (k, a) = (r.first as usize + i, r.a as usize + i);
            let b = a - r.offset as usize;
            let d = want[b] - want[a];
            let l2 = d.length_squared();
            if l2 > tol2[k] {
                let l = l2.sqrt();
                let c = d * (1.0 * (l - target[k]) / l);
                if wa[k] != 0.0 {
                    want[a] += c * wa[k];
                }
                if wb[k] != 0.0 {
                    want[b] += c * -wb[k];
                }
                want_fixes.push(k as u32);
            }
        }
    }
    assert!(want_fixes.len() > 10, "{} fixes", want_fixes.len());
    let mut order = OneSweep::new(n, &runs, (&[0], 1), &wa, &wb);
    order.set_bounds(&tol2, &target);
    let mut got = pos.clone();
    order.run(&mut got, 1.0, false);
    assert_eq!(got, want);
    let fixes: Vec<u32> = order.fixes().map(|k| k as u32).collect();
    assert_eq!(fixes, want_fixes);
    assert_eq!(order.fix_count(), fixes.len());
}

#[test]
#[should_panic(expected = "two stripes' points 0..5 and 4..8 overlap")]
fn stripes_that_share_a_point_are_refused() {
    let runs = [
        Run {
            first: 0,
            len: 4,
            a: 1,
            offset: 1,
        },
        Run {
            first: 64,
            len: 3,
            a: 5,
            offset: 1,
        },
    ];
    let shares = vec![0.5; 128];
    OneSweep::new(10, &runs, (&[0, 64], 2), &shares, &shares);
}
