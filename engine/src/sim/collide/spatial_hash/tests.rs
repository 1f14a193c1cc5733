//! Tests of `spatial_hash`.

use super::*;
use crate::sim::kernels::hash::Portable;

#[test]
fn floor_without_libm_equals_floor_as_i64_everywhere() {
    let cases = [
        0.0,
        -0.0,
        0.5,
        -0.5,
        1.0,
        -1.0,
        -1e-300,
        2.999_999_999,
        -2.000_000_001,
        4.5e15,
        -4.5e15 - 0.5,
        9.3e18,
        -9.3e18,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        f64::MAX,
        f64::MIN,
    ];
    for x in cases {
        assert_eq!(floor_i64(x), x.floor() as i64, "x = {x:e}");
    }
}

/// Deterministic points in a cube of side `side` (xorshift; no test dependency needed).
pub(crate) fn points(n: usize, side: f64, seed: u64) -> Vec<DVec3> {
    let mut x = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64 * side
    };
    (0..n).map(|_| DVec3::new(next(), next(), next())).collect()
}

/// Every pair reported by `for_each_pair`, as reported (on the current thread pool).
fn reported(hash: &SpatialHash, radius: f64, par_min: usize) -> Vec<NearPair> {
    let mut out = Vec::new();
    hash.for_each_pair(radius, par_min, |p| out.push(*p));
    out
}

fn check_against_brute_force(pos: &[DVec3], radius: f64, cell: f64, layout: Layout) {
    let mut hash = SpatialHash::new();
    hash.build(pos, cell);
    assert_eq!(hash.layout(), layout, "radius {radius}, cell {cell}");
    let brute = brute_force_pairs(pos, radius);
    assert_eq!(
        hash.pairs(pos, radius),
        brute,
        "radius {radius}, cell {cell}"
    );
    // each pair once, with the difference and squared distance of its two points
    for p in reported(&hash, radius, usize::MAX) {
        let d = pos[p.a as usize] - pos[p.b as usize];
        assert_eq!(
            p.d.to_array().map(f64::to_bits),
            d.to_array().map(f64::to_bits)
        );
        assert_eq!(p.d2.to_bits(), d.length_squared().to_bits());
    }
    // and each point's own query finds exactly its brute-force neighbours
    for i in 0..pos.len() {
        let mut near = Vec::new();
        hash.for_each_near(pos, i, radius, |j, d, d2| {
            assert_eq!(d, pos[i] - pos[j]);
            assert_eq!(d2, d.length_squared());
            near.push(j as u32);
        });
        near.sort_unstable();
        let mut expect: Vec<u32> = brute
            .iter()
            .filter_map(|&(a, b)| {
                (a as usize == i)
                    .then_some(b)
                    .or((b as usize == i).then_some(a))
            })
            .collect();
        expect.sort_unstable();
        assert_eq!(near, expect, "point {i}");
    }
}

#[test]
fn dense_grid_finds_the_brute_force_pairs_for_every_cell_size() {
    let pos = points(600, 0.5, 1);
    // 2·radius (self-collision's choice), just over the radius, exactly the radius (the
    // per-point range path) and 3·radius
    for (radius, scale) in [(0.04, 2.0), (0.04, 1.0 + 1e-6), (0.03, 1.0), (0.05, 3.0)] {
        check_against_brute_force(&pos, radius, radius * scale, Layout::Dense);
    }
}

#[test]
fn pairs_on_cell_boundaries_and_at_the_radius_exactly() {
    // a lattice whose spacing is the cell side and the radius: points on cell faces, pairs at
    // exactly the radius (not closer: no pair) and the diagonal ones (farther)
    let h = 0.25;
    let mut pos = Vec::new();
    for x in 0..6 {
        for y in 0..6 {
            for z in 0..3 {
                pos.push(DVec3::new(x as f64, y as f64, z as f64) * h);
            }
        }
    }
    check_against_brute_force(&pos, h, h, Layout::Dense);
    check_against_brute_force(&pos, h, 2.0 * h, Layout::Dense);
    // one ulp more than the spacing: the axis neighbours are pairs
    let r = f64::from_bits(h.to_bits() + 1);
    assert!(!brute_force_pairs(&pos, r).is_empty());
    check_against_brute_force(&pos, r, 2.0 * r, Layout::Dense);
    // coincident points are a pair too
    pos.push(pos[7]);
    check_against_brute_force(&pos, 0.1, 0.2, Layout::Dense);
}

#[test]
fn hashed_layout_for_boxes_a_grid_cannot_hold() {
    // one point far away: the box is too large for a dense grid
    let mut pos = points(300, 0.4, 2);
    pos.push(DVec3::new(1e9, -1e9, 3.0));
    check_against_brute_force(&pos, 0.05, 0.1, Layout::Hashed);
    // a non-finite point pairs with nothing and the rest are still found
    pos.push(DVec3::new(f64::NAN, 0.1, 0.1));
    pos.push(DVec3::new(0.1, f64::INFINITY, 0.1));
    check_against_brute_force(&pos, 0.05, 0.1, Layout::Hashed);
    check_against_brute_force(&pos, 0.05, 0.05, Layout::Hashed);
}

#[test]
fn empty_and_single_point_clouds_have_no_pairs() {
    let mut hash = SpatialHash::new();
    hash.build(&[], 0.1);
    assert!(hash.pairs(&[], 0.05).is_empty());
    hash.build(&[DVec3::ONE], 0.1);
    assert_eq!(hash.layout(), Layout::Dense);
    assert!(hash.pairs(&[DVec3::ONE], 0.05).is_empty());
}

#[test]
fn cell_lookup_and_point_ranges_report_the_same_pairs_in_the_same_order() {
    // cells twice the radius (self-collision's), just over it (both neighbours on most axes)
    // and 1.5 radii; points on a plane (a flat cloth) and in a volume (a pile)
    let mut flat = points(2000, 0.5, 5);
    for p in &mut flat {
        p.z = 0.25;
    }
    for pos in [flat, points(2000, 0.4, 6)] {
        for (radius, scale) in [(0.03, 2.0), (0.03, 1.0 + 1e-6), (0.02, 1.5)] {
            let mut hash = SpatialHash::new();
            hash.build(&pos, radius * scale);
            assert_eq!(hash.layout(), Layout::Dense);
            assert!(hash.grid.reach_in_cells(radius) < 1.0);
            let by_cell = reported(&hash, radius, usize::MAX);
            let mut by_point = Vec::new();
            hash.dense_pairs_by_point(Portable, 0, pos.len(), radius, &mut |p| by_point.push(*p));
            assert!(by_cell.len() > 100, "{} pairs", by_cell.len());
            assert_eq!(by_cell, by_point, "radius {radius}, cell {scale} radii");
        }
    }
}

#[test]
fn pairs_come_in_the_same_order_on_one_and_two_threads() {
    // dense enough that many cells hold several points and the tasks split cells
    let pos = points(3000, 0.6, 3);
    let (radius, cell) = (0.03, 0.06);
    let mut hash = SpatialHash::new();
    hash.build(&pos, cell);
    let on =
        |threads| crate::sim::par::with_threads(threads, || reported(&hash, radius, 1)).unwrap();
    let (one, two) = (on(1), on(2));
    assert!(one.len() > 1000, "{} pairs", one.len());
    assert_eq!(one, two);
    assert_eq!(one, reported(&hash, radius, usize::MAX));
}
