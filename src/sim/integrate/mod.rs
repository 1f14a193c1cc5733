//! Time integrators, one file each, all driven by the same force model (`sim::forces`).
//!
//! Each one advances positions (and velocities) by one `scene.dt` from the total force on every
//! point, leaves pinned points where they are, and stores the pre-step position in `cloth.prev`
//! (collisions blend against it; Verlet also needs it as its history).

pub mod symplectic_euler;
pub mod verlet;

use glam::DVec3;

use crate::lab::Integrator;
use crate::sim::{Cloth, Scene};

/// Advances `cloth` by one step with the scene's integrator, given the force on every point.
pub fn advance(cloth: &mut Cloth, scene: &Scene, force: &[DVec3]) {
    match scene.integrator {
        Integrator::Verlet => verlet::advance(cloth, scene, force),
        Integrator::SymplecticEuler => symplectic_euler::advance(cloth, scene, force),
    }
}

/// Whether the integrator keeps velocities itself (true) or derives them from positions (false).
pub fn has_velocity_state(integrator: Integrator) -> bool {
    match integrator {
        Integrator::Verlet => false,
        Integrator::SymplecticEuler => true,
    }
}
