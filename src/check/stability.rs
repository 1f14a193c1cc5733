//! The predicted explicit-step stability limit of a lab (PHYSICS.md, "Beyond the course"): the cheap
//! bound ω_max² ≤ maxᵢ (2/mᵢ) Σ_{springs at i} k, so dt must stay below 2/ω_max (undamped), or
//! (√(γ² + 4ω²) − γ)/ω² with per-spring damping. Used to name the likely cause of a divergence.

use crate::lab::{Integrator, Lab};
use crate::sim::{Cloth, SpringKind};

/// The largest stable dt the cheap bound predicts for `lab` on its built `cloth`, in seconds;
/// infinite when no free point has a spring.
pub fn predicted_dt_limit(lab: &Lab, cloth: &Cloth) -> f64 {
    let n = cloth.point_count();
    let mut k_sum = vec![0.0_f64; n];
    let s = &cloth.springs;
    for e in 0..s.len() {
        if !s.alive[e] {
            continue;
        }
        let k = match s.kind[e] {
            SpringKind::Bending => lab.cloth.ks * lab.cloth.bending_scale,
            _ => lab.cloth.ks,
        };
        k_sum[s.a[e] as usize] += k;
        k_sum[s.b[e] as usize] += k;
    }
    let m = lab.point_mass();
    // per-spring damping only acts in the symplectic Euler model; the Verlet percentage is not a
    // per-mode rate, so the undamped bound (the stricter one) stands there
    let kd = match lab.sim.integrator {
        Integrator::SymplecticEuler => lab.cloth.spring_damping,
        Integrator::Verlet => 0.0,
    };
    let mut limit = f64::INFINITY;
    for (&k_i, &pinned) in k_sum.iter().zip(&cloth.pinned) {
        if pinned || k_i == 0.0 {
            continue;
        }
        let omega2 = 2.0 * k_i / m;
        // every spring at i carries the same kd, so γ scales with the spring count like ω² with k
        let springs_at_i = k_i / lab.cloth.ks.max(f64::MIN_POSITIVE);
        let gamma = 2.0 * kd * springs_at_i / m;
        let dt = ((gamma * gamma + 4.0 * omega2).sqrt() - gamma) / omega2;
        limit = limit.min(dt);
    }
    limit
}

/// One sentence on why a run likely diverged: dt against the predicted limit.
pub fn likely_cause(dt: f64, limit: f64) -> String {
    if dt > limit {
        format!(
            "dt = {} s is {:.1} × the predicted stability limit {} s (cheap bound, PHYSICS.md): \
             raise sim.steps_per_frame or lower cloth.ks",
            crate::check::fmt_num(dt),
            dt / limit,
            crate::check::fmt_num(limit)
        )
    } else {
        format!(
            "dt = {} s is within the predicted stability limit {} s: look at collisions, \
             self-collision and external forces",
            crate::check::fmt_num(dt),
            crate::check::fmt_num(limit)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::build::build_cloth;

    #[test]
    fn default_lab_is_inside_the_limit_and_the_stiff_one_far_outside() {
        let lab = crate::lab::Lab::default();
        let cloth = build_cloth(&lab);
        let limit = predicted_dt_limit(&lab, &cloth);
        // interior point: 8 springs of ks and 4 bending springs of 0.2·ks → Σk = 8.8·ks;
        // ω² = 2·8.8·5000/0.06, limit = 2/ω
        let expected = 2.0 / (2.0 * 8.8 * 5000.0 / 0.06_f64).sqrt();
        assert!((limit - expected).abs() < 1e-12, "{limit} vs {expected}");
        assert!(lab.sim.dt() < limit);

        let mut stiff = lab.clone();
        stiff.cloth.ks = 500_000.0;
        let stiff_limit = predicted_dt_limit(&stiff, &cloth);
        assert!((stiff_limit - expected / 10.0).abs() < 1e-12);
        assert!(stiff.sim.dt() > stiff_limit);
        assert!(
            likely_cause(stiff.sim.dt(), stiff_limit).contains("× the predicted stability limit")
        );
    }

    #[test]
    fn spring_damping_tightens_the_symplectic_euler_limit() {
        let mut lab = crate::lab::Lab::default();
        lab.sim.integrator = Integrator::SymplecticEuler;
        let cloth = build_cloth(&lab);
        let undamped = predicted_dt_limit(&lab, &cloth);
        lab.cloth.spring_damping = 10.0;
        let damped = predicted_dt_limit(&lab, &cloth);
        assert!(damped < undamped && damped > 0.0, "{damped} vs {undamped}");
    }
}
