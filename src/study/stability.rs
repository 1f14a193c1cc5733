//! Explicit stability: the predicted critical step (`integrate::critical_dt`) against the
//! measured one (bisection on dt until a run blows up within a fixed number of steps), and a
//! stable/unstable map over ks × dt.

use glam::DVec3;
use serde::Serialize;

use super::{prepare, Options};
use crate::lab::{Integrator, Lab};
use crate::sim::build::SplitMix64;
use crate::sim::integrate::critical::{loaded_omega_squared, stable_step};
use crate::sim::integrate::critical_dt;

/// Steps a run must survive to count as stable.
pub const HORIZON_STEPS: u64 = 1000;
/// Bisection halvings of the bracket (2⁻²⁴ of it: far below the 5 % the tests allow).
const BISECTIONS: usize = 24;
/// A run has blown up once a spring is stretched to this strain, its kinetic energy passes what
/// gravity and the start can explain (`Stats::diverged`), or anything is non-finite; soft cloths
/// sag to strains near 1, so the strain bar sits well above that.
const BLOWN_STRAIN: f64 = 10.0;

/// Predicted and measured critical step of one method on one lab.
#[derive(Clone, Debug, Serialize)]
pub struct Limit {
    pub method: &'static str,
    /// rad/s
    pub omega_max: f64,
    pub drag_rate: f64,
    pub spring_gamma: f64,
    /// s
    pub predicted_dt: f64,
    /// s; None when the bisection found no unstable step below 4 × the prediction
    pub measured_dt: Option<f64>,
    /// rad/s, the largest top frequency of the tangent stiffness over the states the lab passes
    /// through within the horizon (stretched springs stiffen it transversely)
    pub omega_max_loaded: f64,
    /// s, the critical step at `omega_max_loaded`: what the lab's own run (gravity, wind) can take
    pub predicted_dt_loaded: f64,
    /// s, measured with gravity and wind off, so the cloth stays at the rest state the
    /// prediction describes; equal to `measured_dt` when the lab has neither
    pub measured_dt_unloaded: Option<f64>,
}

/// Whether `lab` run with `method` at `dt` survives `steps` steps from a slightly disturbed
/// start (a seeded displacement of 10⁻⁶ of the cloth size at every free point, so every mode,
/// the unstable one included, starts above round-off).
pub fn survives(lab: &Lab, method: Integrator, dt: f64, steps: u64) -> bool {
    let opts = Options::default();
    let mut run = prepare(lab, method, dt, &opts);
    let size = super::cloth_size(lab);
    let mut rng = SplitMix64(11);
    for k in 0..run.cloth.point_count() {
        if !run.cloth.pinned[k] {
            let d = DVec3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            ) * (1e-6 * size);
            run.cloth.pos[k] += d;
            run.cloth.prev[k] += d;
        }
    }
    run.scene.steps_per_frame = super::lab_frame_steps(lab, dt);
    for _ in 0..steps / 50 {
        for _ in 0..50 {
            run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
        }
        crate::sim::stats::measure(&run.cloth, &run.scene, &mut run.stats);
        let finite = run.cloth.pos.iter().all(|p| p.is_finite());
        if !finite || run.stats.max_strain > BLOWN_STRAIN || run.stats.diverged.is_some() {
            return false;
        }
    }
    true
}

/// The largest step that survives, by bisection in [lo, hi] (None when `hi` survives).
pub fn measured_dt(lab: &Lab, method: Integrator, lo: f64, hi: f64) -> Option<f64> {
    if survives(lab, method, hi, HORIZON_STEPS) {
        return None;
    }
    let (mut lo, mut hi) = (lo, hi);
    while !survives(lab, method, lo, HORIZON_STEPS) {
        hi = lo;
        lo /= 2.0;
        if lo < 1e-12 {
            return Some(0.0);
        }
    }
    for _ in 0..BISECTIONS {
        let mid = (lo * hi).sqrt();
        if survives(lab, method, mid, HORIZON_STEPS) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(lo)
}

/// Predicted (at the lab's damping, drag rate kept) and measured critical step of `method`, at
/// rest and under the lab's load.
pub fn limit(lab: &Lab, method: Integrator) -> Limit {
    let run = prepare(lab, method, lab.sim.dt(), &Options::default());
    let c = critical_dt(&run.cloth, &run.scene);
    let measure = |l: &Lab| {
        if c.dt.is_finite() {
            measured_dt(l, method, c.dt * 0.5, c.dt * 4.0)
        } else {
            None
        }
    };
    let measured = measure(lab);
    let unloaded = unloaded(lab);
    let measured_unloaded = if unloaded == *lab {
        measured
    } else {
        measure(&unloaded)
    };
    let omega_loaded = loaded_omega_max(lab, method, c.dt).max(c.omega_max);
    Limit {
        method: method.name(),
        omega_max: c.omega_max,
        drag_rate: c.drag_rate,
        spring_gamma: c.spring_gamma,
        predicted_dt: c.dt,
        measured_dt: measured,
        omega_max_loaded: omega_loaded,
        predicted_dt_loaded: stable_step(method, omega_loaded, c.drag_rate, c.spring_gamma),
        measured_dt_unloaded: measured_unloaded,
    }
}

/// The lab without gravity and wind: nothing moves the cloth from its rest state.
pub fn unloaded(lab: &Lab) -> Lab {
    let mut l = lab.clone();
    l.sim.gravity = [0.0; 3];
    l.wind.enabled = false;
    l
}

/// Sampled states per horizon at which `loaded_omega_max` evaluates the tangent stiffness.
const LOAD_SAMPLES: u64 = 20;

/// The largest top frequency of the tangent stiffness over the lab's run for as long as the
/// bisection's horizon lasts at the critical step `critical` (run at a safely stable step).
pub fn loaded_omega_max(lab: &Lab, method: Integrator, critical: f64) -> f64 {
    if !critical.is_finite() {
        return 0.0;
    }
    let dt = lab.sim.dt().min(0.5 * critical);
    let mut run = prepare(lab, method, dt, &Options::default());
    let horizon = HORIZON_STEPS as f64 * critical;
    let per = ((horizon / LOAD_SAMPLES as f64) / dt).ceil().max(1.0) as u64;
    run.scene.steps_per_frame = super::lab_frame_steps(lab, dt);
    let mut w2 = loaded_omega_squared(&run.cloth, &run.scene);
    for _ in 0..LOAD_SAMPLES {
        for _ in 0..per {
            run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
        }
        if run.cloth.pos.iter().any(|p| !p.is_finite()) {
            break;
        }
        w2 = w2.max(loaded_omega_squared(&run.cloth, &run.scene));
    }
    w2.sqrt()
}

/// One cell of the stability map.
#[derive(Clone, Debug, Serialize)]
pub struct Cell {
    pub method: &'static str,
    pub ks: f64,
    pub dt: f64,
    pub stable: bool,
}

/// Stable or not for every ks × dt (each run `HORIZON_STEPS` steps).
pub fn map(lab: &Lab, methods: &[Integrator], ks: &[f64], dts: &[f64]) -> Vec<Cell> {
    let mut out = Vec::new();
    for &m in methods {
        for &k in ks {
            let mut l = lab.clone();
            l.cloth.ks = k;
            for &dt in dts {
                out.push(Cell {
                    method: m.name(),
                    ks: k,
                    dt,
                    stable: survives(&l, m, dt, HORIZON_STEPS),
                });
            }
        }
    }
    out
}
