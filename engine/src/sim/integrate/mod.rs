//! Time integrators, one file each, all driven by the same force model (`sim::forces`).
//!
//! Each one advances positions (and velocities) by one `scene.dt` from the total force on every
//! point, leaves pinned points where they are, and stores the pre-step position in `cloth.prev`
//! (collisions blend against it; Verlet also needs it as its history).
//!
//! The model is the same for every method: gravity, Hooke springs, damping along each spring
//! (`spring_damping`, N·s/m), wind, and a drag rate c (1/s) on every point, a = F/m − c·v. The
//! course's damping is a percentage d of velocity removed per step; it maps onto the drag rate at
//! the scene's own step, c = −ln(1 − d/100)/dt ([`drag_rate`]), so Verlet's (1 − d/100) factor is
//! exactly e^(−c·dt). A study that changes dt rescales the percentage ([`damping_percent_for`]) so
//! that c, and with it the model, stays the same.

pub mod critical;
pub mod implicit_euler;
pub mod rk4;
pub mod symplectic_euler;
pub mod vbd;
pub mod verlet;
pub mod xpbd;

pub use critical::{
    cheap_critical_dt, critical_dt, critical_dt_background, critical_dt_cached, CriticalStep,
};

use glam::DVec3;

use crate::lab::Integrator;
use crate::sim::wind::WindShares;
use crate::sim::{forces, Cloth, Scene};

/// Buffers the methods reuse from step to step (kept by the `Stepper`), and the tunables of
/// the methods that have any.
#[derive(Default)]
pub struct Scratch {
    /// Gauss-Seidel sweeps per step of VBD when not 0, overriding `scene.iterations`
    pub vbd_iterations: u32,
    forces: ForceScratch,
    x0: Vec<DVec3>,
    v0: Vec<DVec3>,
    acc_x: Vec<DVec3>,
    acc_v: Vec<DVec3>,
    stage_force: Vec<DVec3>,
    implicit: implicit_euler::Buffers,
    vbd: vbd::Buffers,
}

/// Buffers of one evaluation of the force model at the cloth's current positions and velocities.
#[derive(Default)]
pub struct ForceScratch {
    spring_force: Vec<DVec3>,
    wind: WindShares,
}

/// Total force on every point at the cloth's current `pos` and `vel` and time `t` (gravity,
/// springs with their damping, wind), exactly as the stepper computes it before integrating.
/// With `springs == false` only the external part (gravity and wind).
pub fn forces_at(
    cloth: &Cloth,
    scene: &Scene,
    t: f64,
    springs: bool,
    s: &mut ForceScratch,
    out: &mut Vec<DVec3>,
) {
    s.spring_force.resize(cloth.springs.len(), DVec3::ZERO);
    out.resize(cloth.point_count(), DVec3::ZERO);
    if springs {
        forces::spring_forces(cloth, scene, &mut s.spring_force);
    } else {
        s.spring_force.fill(DVec3::ZERO);
    }
    let wind = scene
        .wind
        .and_then(|strength| s.wind.at(cloth, t, strength));
    forces::gather(cloth, scene, &s.spring_force, wind, out);
}

/// The drag rate c (1/s) of the model: the course's per-step percentage at the scene's step,
/// c = −ln(1 − d/100)/dt. Infinite for d = 100 % (every step stops the cloth).
pub fn drag_rate(scene: &Scene) -> f64 {
    -(1.0 - scene.damping_percent / 100.0).ln() / scene.dt
}

/// The per-step percentage that gives the drag rate of `percent` at `dt_from` when the step is
/// `dt_to`: 100·(1 − (1 − d/100)^(dt_to/dt_from)). Exact (no rounding) when the steps are equal.
pub fn damping_percent_for(percent: f64, dt_from: f64, dt_to: f64) -> f64 {
    if dt_from == dt_to {
        return percent;
    }
    100.0 * (1.0 - (1.0 - percent / 100.0).powf(dt_to / dt_from))
}

/// Advances `cloth` by one step with the scene's integrator, given the force on every point at
/// the start of the step (`t` is the time at the start, for the wind).
pub fn advance(cloth: &mut Cloth, scene: &Scene, force: &[DVec3], t: f64, s: &mut Scratch) {
    match scene.integrator {
        Integrator::Verlet => verlet::advance(cloth, scene, force),
        Integrator::SymplecticEuler => symplectic_euler::advance(cloth, scene, force),
        Integrator::Rk4 => rk4::advance(cloth, scene, force, t, s),
        Integrator::ImplicitEuler => implicit_euler::advance(cloth, scene, force, s),
        Integrator::Xpbd => xpbd::advance(cloth, scene, t, s),
        Integrator::Vbd => vbd::advance(cloth, scene, t, s),
    }
}

/// Whether the integrator keeps velocities itself (true) or derives them from positions (false).
pub fn has_velocity_state(integrator: Integrator) -> bool {
    !matches!(integrator, Integrator::Verlet)
}

/// The order of accuracy of a method in dt on a smooth scene (global error ∝ dt^order).
pub fn order(integrator: Integrator) -> u32 {
    match integrator {
        Integrator::Verlet => 2,
        Integrator::Rk4 => 4,
        Integrator::SymplecticEuler
        | Integrator::ImplicitEuler
        | Integrator::Xpbd
        | Integrator::Vbd => 1,
    }
}

/// Whether the method is explicit (stable only below a critical step).
pub fn is_explicit(integrator: Integrator) -> bool {
    matches!(
        integrator,
        Integrator::Verlet | Integrator::SymplecticEuler | Integrator::Rk4
    )
}

/// 1 / m for a free point, 0 for a pinned one (a pin is an infinite mass).
fn inv_mass(cloth: &Cloth, scene: &Scene, k: usize) -> f64 {
    if cloth.pinned[k] {
        0.0
    } else {
        1.0 / scene.point_mass
    }
}

/// Spring constant of spring `e` in the scene.
fn spring_k(cloth: &Cloth, scene: &Scene, e: usize) -> f64 {
    scene.spring_k(cloth.springs.kind()[e])
}

/// The other end of an incidence entry at point `p` (`spring << 1 | side`).
fn other_end(cloth: &Cloth, entry: u32) -> (usize, usize) {
    let e = (entry >> 1) as usize;
    let s = &cloth.springs;
    let other = if entry & 1 == 0 { s.b()[e] } else { s.a()[e] };
    (e, other as usize)
}

/// `critical::stable_step`, for tests that check the formulas from an independent eigenvalue.
pub use critical::stable_step as stable_step_for_tests;
