//! Explicit-step stability margin for the side panel: dt against the cheap critical-dt bound.
//!
//! PHYSICS.md "Beyond the course": ω_max² ≤ maxᵢ (2/mᵢ) Σ_{springs at i} k, and an undamped explicit
//! step is stable for dt < 2/ω_max. Lives here until the methods work moves it into the engine.

use crate::sim::{Cloth, Scene, SpringKind};

/// The cheap upper bound on ω_max² (rad²/s²) of the cloth at rest: free points only, since a pinned
/// point has infinite mass; alive springs only, since a broken spring adds no stiffness.
pub fn omega_max_sq_bound(cloth: &Cloth, scene: &Scene) -> f64 {
    let mut k_sum = vec![0.0f64; cloth.point_count()];
    let s = &cloth.springs;
    for idx in 0..s.len() {
        if !s.alive[idx] {
            continue;
        }
        let k = match s.kind[idx] {
            SpringKind::Bending => scene.ks * scene.bending_scale,
            _ => scene.ks,
        };
        k_sum[s.a[idx] as usize] += k;
        k_sum[s.b[idx] as usize] += k;
    }
    let max_k = k_sum
        .iter()
        .zip(&cloth.pinned)
        .filter(|(_, &pinned)| !pinned)
        .map(|(&k, _)| k)
        .fold(0.0, f64::max);
    2.0 * max_k / scene.point_mass
}

/// Critical time step 2/ω_max in seconds; infinite when nothing is stiff (no springs).
pub fn critical_dt(cloth: &Cloth, scene: &Scene) -> f64 {
    let w2 = omega_max_sq_bound(cloth, scene);
    if w2 > 0.0 {
        2.0 / w2.sqrt()
    } else {
        f64::INFINITY
    }
}

/// dt / critical dt: below 1 the bound promises stability, above 1 expect a blow-up.
pub fn stability_margin(cloth: &Cloth, scene: &Scene) -> f64 {
    scene.dt / critical_dt(cloth, scene)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::{Integrator, Lab};
    use crate::sim::build::build_cloth;
    use glam::DVec3;

    fn scene(ks: f64, bending_scale: f64, mass: f64, dt: f64) -> Scene {
        Scene {
            dt,
            steps_per_frame: 1,
            integrator: Integrator::Verlet,
            gravity: DVec3::new(0.0, -9.8, 0.0),
            point_mass: mass,
            ks,
            bending_scale,
            damping_percent: 0.0,
            spring_damping: 0.0,
            provot: None,
            colliders: vec![],
            self_collision: None,
            wind: None,
            tear: None,
        }
    }

    #[test]
    fn interior_point_of_full_grid_sets_the_bound() {
        // An interior point has 4 structural, 4 shearing and 4 bending springs:
        // Σk = 8·ks + 4·ks·bending_scale.
        let lab = Lab::default();
        let cloth = build_cloth(&lab);
        let s = scene(5000.0, 0.2, 0.006, 1.0 / 2700.0);
        let expected = 2.0 * (8.0 * 5000.0 + 4.0 * 1000.0) / 0.006;
        assert!((omega_max_sq_bound(&cloth, &s) - expected).abs() < 1e-6 * expected);
        let crit = 2.0 / expected.sqrt();
        assert!((critical_dt(&cloth, &s) - crit).abs() < 1e-15);
        assert!((stability_margin(&cloth, &s) - (1.0 / 2700.0) / crit).abs() < 1e-12);
    }

    #[test]
    fn broken_springs_and_pins_relax_the_bound() {
        let mut lab = Lab::default();
        lab.cloth.nx = 2;
        lab.cloth.ny = 2;
        lab.cloth.pinned = vec![[0, 1]];
        lab.cloth.bending = false;
        let mut cloth = build_cloth(&lab);
        let s = scene(100.0, 0.2, 1.0, 0.01);
        // 2×2 grid: every point has 2 structural + 1 shearing spring.
        assert!((omega_max_sq_bound(&cloth, &s) - 600.0).abs() < 1e-9);
        cloth.springs.alive.iter_mut().for_each(|a| *a = false);
        assert_eq!(critical_dt(&cloth, &s), f64::INFINITY);
        assert_eq!(stability_margin(&cloth, &s), 0.0);
    }
}
