//! The spatial hash finds exactly the brute-force pairs, and the engine gives the same bits on one
//! and two threads.

use clothlab::lab::{Collider, Lab, Orientation, Plane, Sphere};
use clothlab::sim::collide::spatial_hash::{brute_force_pairs, Layout};
use clothlab::sim::collide::{self_collision, NearList, SpatialHash};
use clothlab::sim::run::{simulate, Duration, Run};
use glam::DVec3;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn hash_pairs_equal_brute_force_on_random_points(
        pts in prop::collection::vec((-0.3f64..0.3, -0.3f64..0.3, -0.3f64..0.3), 2..300),
        radius in 0.005f64..0.12,
        cell_scale in 1.0f64..3.0,
        far_point in any::<bool>(),
    ) {
        let mut pos: Vec<DVec3> = pts.iter().map(|&(x, y, z)| DVec3::new(x, y, z)).collect();
        if far_point {
            // a box too large for the dense grid: the hashed layout
            pos.push(DVec3::new(4e8, 0.0, -4e8));
        }
        let mut hash = SpatialHash::new();
        hash.build(&pos, radius * cell_scale);
        if far_point {
            prop_assert_eq!(hash.layout(), Layout::Hashed);
        }
        prop_assert_eq!(hash.pairs(&pos, radius), brute_force_pairs(&pos, radius));
    }
}

/// A cloth dropped in a heap on the floor with self-collision on.
fn crumpled_lab(n: usize) -> Lab {
    let mut lab = Lab::default();
    lab.cloth.nx = n;
    lab.cloth.ny = n;
    lab.cloth.pinned.clear();
    lab.cloth.point_mass = Some(0.06);
    lab.cloth.orientation = Orientation::Vertical;
    lab.cloth.offset = [0.0, 0.05, 0.0];
    lab.colliders.push(Collider::from(Plane {
        point: [0.0; 3],
        normal: [0.0, 1.0, 0.0],
        friction: 0.5,
    }));
    lab.self_collision.enabled = true;
    lab
}

#[test]
fn hash_pairs_equal_brute_force_on_a_crumpled_cloth() {
    let run = simulate(&crumpled_lab(24), Duration::Seconds(0.6));
    assert!(
        run.stats.self_collision_pairs_peak > 0,
        "the cloth never touched itself"
    );
    let reach = 2.0 * run.scene.self_collision.unwrap();
    let mut hash = SpatialHash::new();
    // self-collision's cell (a dense grid) and the narrowest allowed one (too many cells for a
    // grid over the pile: hash buckets)
    for (cell, layout) in [(2.0 * reach, Layout::Dense), (reach, Layout::Hashed)] {
        hash.build(&run.cloth.pos, cell);
        assert_eq!(hash.layout(), layout);
        let pairs = hash.pairs(&run.cloth.pos, reach);
        assert!(!pairs.is_empty());
        assert_eq!(pairs, brute_force_pairs(&run.cloth.pos, reach));
    }
}

#[test]
fn the_verlet_list_keeps_finding_the_brute_force_pairs_through_a_fall() {
    // a cloth falling onto the floor and folding: the list is kept while it falls and rests, and
    // remade as it folds; at every step it must hold exactly the brute-force pairs. (Wider than
    // self-collision's reach: its pushes leave few pairs closer than that at the end of a step.)
    let lab = crumpled_lab(24);
    let mut run = Run::new(&lab);
    let reach = 3.0 * run.scene.self_collision.unwrap();
    let mut near = NearList::new();
    let (mut builds, mut with_pairs) = (0, 0);
    for step in 0..1800 {
        run.run_for(1, |_, _| std::ops::ControlFlow::Continue(()));
        builds += near.refresh(&run.cloth.pos, reach, self_collision::cell_size, 64) as u32;
        let mut got = Vec::new();
        near.for_each_pair(&run.cloth.pos, |p| got.push((p.a.min(p.b), p.a.max(p.b))));
        got.sort_unstable();
        let expect = brute_force_pairs(&run.cloth.pos, reach);
        with_pairs += !expect.is_empty() as u32;
        assert_eq!(got, expect, "step {step}");
    }
    assert!(
        with_pairs > 100,
        "the cloth touched itself on {with_pairs} steps (peak {})",
        run.stats.self_collision_pairs_peak
    );
    assert!(builds > 1 && builds < 600, "{builds} builds in 1800 steps");
}

/// Runs `lab` for `steps` in a pool of `threads` threads; returns positions and the stats.
fn run_on(threads: usize, lab: &Lab, steps: u64) -> (Vec<DVec3>, clothlab::sim::Stats) {
    clothlab::sim::par::with_threads(threads, || {
        let mut run = Run::new(lab);
        run.run_for(steps, |_, _| std::ops::ControlFlow::Continue(()));
        (run.cloth.pos.clone(), run.stats.clone())
    })
    .unwrap()
}

#[test]
fn one_and_two_threads_give_bitwise_equal_positions() {
    // 72 × 72 points: above the size where the loops go parallel
    let mut lab = crumpled_lab(72);
    lab.wind.enabled = true;
    lab.colliders.push(Collider::from(Sphere {
        origin: [0.5, 0.2, 0.3],
        radius: 0.2,
        friction: 0.3,
    }));
    lab.tear.enabled = true;
    let (a, sa) = run_on(1, &lab, 60);
    let (b, sb) = run_on(2, &lab, 60);
    assert!(a
        .iter()
        .zip(&b)
        .all(|(p, q)| p.to_array().map(f64::to_bits) == q.to_array().map(f64::to_bits)));
    assert_eq!(sa.kinetic_energy.to_bits(), sb.kinetic_energy.to_bits());
    assert_eq!(sa.self_collision_pairs, sb.self_collision_pairs);
    // and the run did something
    assert!(sa.kinetic_energy > 0.0);
}
