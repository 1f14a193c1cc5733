//! Tests of `stencil`.

use super::*;
use crate::lab::{Integrator, Lab, Orientation};
use crate::sim::build::build_cloth;
use crate::sim::wind::WindShares;
use crate::sim::{forces, integrate, Cloth, Scene};

/// A crumpled, moving, partly torn n × m cloth with damping and wind, so every term counts.
fn busy(n: usize, m: usize, edit: impl Fn(&mut Lab)) -> (Cloth, Scene, Vec<DVec3>) {
    let mut lab = Lab::default();
    (lab.cloth.nx, lab.cloth.ny) = (n, m);
    lab.cloth.orientation = Orientation::Vertical;
    lab.cloth.spring_damping = 2.0;
    edit(&mut lab);
    let scene = Scene::from_lab(&lab);
    let mut cloth = build_cloth(&lab);
    let mut rng = crate::sim::build::SplitMix64(11);
    for p in 0..cloth.point_count() {
        let jitter = DVec3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 0.5);
        cloth.pos[p] += jitter * 0.003;
        cloth.vel[p] = jitter;
    }
    for k in (3..cloth.springs.len()).step_by(13) {
        cloth.springs.kill(k);
    }
    let wind = WindShares::default()
        .at(&cloth, 0.7, 300.0)
        .unwrap()
        .to_vec();
    (cloth, scene, wind)
}

fn bits(v: &[DVec3]) -> Vec<[u64; 3]> {
    v.iter().map(|p| p.to_array().map(f64::to_bits)).collect()
}

fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    crate::sim::par::with_threads(threads, f).unwrap()
}

/// Total forces through the stencil kernel and through the generic pass (stencil removed).
fn both_ways(cloth: &Cloth, scene: &Scene, wind: &[DVec3], threads: usize) -> [Vec<DVec3>; 2] {
    assert!(
        Stencil::of_springs(&cloth.springs).is_some(),
        "build_cloth gave no stencil"
    );
    let n = cloth.point_count();
    let mut generic_cloth = cloth.clone();
    generic_cloth.springs.drop_stencil();
    on_threads(threads, || {
        let (mut a, mut b) = (vec![DVec3::ZERO; n], vec![DVec3::ZERO; n]);
        forces::total_forces(cloth, scene, Some(wind), &mut a);
        forces::total_forces(&generic_cloth, scene, Some(wind), &mut b);
        [a, b]
    })
}

/// The stencil kernel sums in another order (and on AVX-512 inverts lengths differently) than
/// the generic pass: equal to rounding, relative to the largest force on the cloth.
fn assert_close(stencil: &[DVec3], generic: &[DVec3], what: &str) {
    let scale = generic.iter().map(|f| f.length()).fold(0.0, f64::max);
    for (p, (a, b)) in stencil.iter().zip(generic).enumerate() {
        assert!(
            (*a - *b).length() <= 1e-12 * scale,
            "{what}: point {p}: stencil {a} vs generic {b} (largest force {scale})"
        );
    }
}

#[test]
fn lines_start_on_a_cache_line_keep_their_values_and_zero_new_ones() {
    let mut l = Lines::default();
    for (len, keep) in [(3usize, 0usize), (20, 3), (7, 7), (64, 7), (1, 1), (100, 1)] {
        l.resize(len);
        assert_eq!(l.len(), len);
        assert_eq!(l.as_ptr() as usize % 64, 0, "len {len}");
        // what was written before the resize stays; everything past it is zero
        for (i, &v) in l.iter().enumerate() {
            let want = if i < keep { i as f64 + 1.0 } else { 0.0 };
            assert_eq!(v, want, "len {len}, index {i}");
        }
        for (i, v) in l.iter_mut().enumerate() {
            *v = i as f64 + 1.0;
        }
    }
    // a window row at PAD + r·nx starts on a line whenever nx is a multiple of eight
    assert_eq!(PAD % 8, 0);
}

#[test]
fn stencil_forces_match_the_generic_pass_and_are_the_same_bits_on_one_and_two_threads() {
    // 70 × 60 points is above both parallel thresholds, so two threads split the rows
    let (cloth, scene, wind) = busy(70, 60, |_| {});
    let [one, generic] = both_ways(&cloth, &scene, &wind, 1);
    let [two, _] = both_ways(&cloth, &scene, &wind, 2);
    assert!(
        one.iter().any(|f| f.length() > 1.0),
        "forces too small to test"
    );
    assert_close(&one, &generic, "1 thread");
    assert_eq!(bits(&two), bits(&one), "stencil on 2 threads vs 1");
}

#[test]
fn cloths_missing_a_family_tiny_or_wide_still_match_the_generic_pass() {
    // (1,300 × 4: rows too long for a window at the fixed stride, the loop's other layout)
    for (n, m, shearing, bending) in [
        (9, 7, false, true),
        (8, 8, true, false),
        (2, 3, true, true),
        (1300, 4, true, true),
    ] {
        let (cloth, scene, wind) = busy(n, m, |lab| {
            lab.cloth.shearing = shearing;
            lab.cloth.bending = bending;
        });
        let [stencil, generic] = both_ways(&cloth, &scene, &wind, 1);
        assert_close(&stencil, &generic, &format!("{n}×{m}"));
    }
}

#[test]
fn fused_integration_gives_the_bits_of_forces_then_advance() {
    for integrator in [Integrator::SymplecticEuler, Integrator::Verlet] {
        let (cloth, mut scene, wind) = busy(64, 50, |lab| lab.cloth.pinned = vec![[0, 49]]);
        scene.integrator = integrator;
        let mut separate = cloth.clone();
        let mut force = vec![DVec3::ZERO; cloth.point_count()];
        forces::total_forces(&separate, &scene, Some(&wind), &mut force);
        integrate::advance(&mut separate, &scene, &force, 0.0, &mut Default::default());
        for threads in [1, 2] {
            let mut fused = cloth.clone();
            let mut kernel = forces::ForceKernel::default();
            on_threads(threads, || {
                assert!(forces::forces_and_integrate(
                    &mut fused,
                    &scene,
                    Some(&wind),
                    &mut kernel
                ));
            });
            let what = format!("{integrator:?} on {threads} threads");
            assert_eq!(bits(&fused.pos), bits(&separate.pos), "pos, {what}");
            assert_eq!(bits(&fused.prev), bits(&separate.prev), "prev, {what}");
            assert_eq!(bits(&fused.vel), bits(&separate.vel), "vel, {what}");
        }
    }
}

#[test]
fn tearing_between_steps_refreshes_the_live_springs() {
    let (mut cloth, scene, wind) = busy(20, 20, |_| {});
    let mut kernel = forces::ForceKernel::default();
    let n = cloth.point_count();
    let (mut before, mut after) = (vec![DVec3::ZERO; n], vec![DVec3::ZERO; n]);
    forces::total_forces_with(&cloth, &scene, Some(&wind), &mut kernel, &mut before);
    (0..cloth.springs.len()).for_each(|k| cloth.springs.kill(k));
    forces::total_forces_with(&cloth, &scene, Some(&wind), &mut kernel, &mut after);
    // with every spring torn only weight and wind remain
    let mut expected = vec![scene.gravity * scene.point_mass; n];
    forces::add_wind_for_tests(cloth.nx, cloth.ny, &wind, &mut expected);
    assert_ne!(bits(&before), bits(&after));
    assert_eq!(bits(&after), bits(&expected));
}

#[test]
fn springs_off_the_grid_pattern_get_no_stencil() {
    let (cloth, _, _) = busy(6, 6, |_| {});
    assert!(Stencil::of(&cloth.springs, 6, 6).is_some());
    // a spring across the cloth, not one of the six families
    let mut l = cloth.springs.to_list();
    l.b[0] = 35;
    let s = crate::sim::Springs::new(36, l, None);
    assert!(Stencil::of(&s, 6, 6).is_none());
    // the wrong grid shape
    assert!(Stencil::of(&cloth.springs, 9, 4).is_none());
}
