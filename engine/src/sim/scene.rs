//! The scene a cloth lives in: material, forces and colliders resolved from a `Lab`.
//! Everything here may change live without rebuilding the cloth.

use glam::DVec3;

use crate::lab::{Integrator, Lab, ProvotVelocity};

/// Provot's limit: a spring may stretch at most 10 % over its rest length (PHYSICS.md).
pub const PROVOT_LIMIT: f64 = 0.1;

/// How far collision responses keep a point off a surface, metres (the course's SURFACE_OFFSET).
pub const SURFACE_OFFSET: f64 = 0.0001;

pub use crate::sim::collide::Collider;

/// Provot's pass as a scene runs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProvotScene {
    /// the limit as a strain (0.1 = 10 %)
    pub limit: f64,
    /// sweeps per step at most (`sim.provot_sweeps`; 0: until the bound holds)
    pub sweeps: u32,
    pub velocity: ProvotVelocity,
}

/// Parameters of the step pipeline. Options are `None` when the scene does not contain them, so
/// the stepper does no work for them.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub dt: f64,
    pub steps_per_frame: u32,
    pub integrator: Integrator,
    /// XPBD substeps per step (`sim.substeps`)
    pub substeps: u32,
    /// VBD sweeps per step (`sim.iterations`)
    pub iterations: u32,
    pub gravity: DVec3,
    /// kg per point
    pub point_mass: f64,
    pub ks: f64,
    pub bending_scale: f64,
    /// percent per step (Verlet)
    pub damping_percent: f64,
    /// N·s/m along springs
    pub spring_damping: f64,
    /// Provot's pass, None when off
    pub provot: Option<ProvotScene>,
    pub colliders: Vec<Collider>,
    /// self-collision thickness, None when off
    pub self_collision: Option<f64>,
    /// wind strength, None when off
    pub wind: Option<f64>,
    /// tear threshold (× rest), None when off
    pub tear: Option<f64>,
}

impl Scene {
    /// Resolves the lab's physics; parts the lab switches off become `None` or stay out of
    /// `colliders`, so the stepper skips them entirely.
    pub fn from_lab(lab: &Lab) -> Scene {
        let v = DVec3::from_array;
        Scene {
            dt: lab.sim.dt(),
            steps_per_frame: lab.sim.steps_per_frame,
            integrator: lab.sim.integrator,
            substeps: lab.sim.substeps,
            iterations: lab.sim.iterations,
            gravity: v(lab.sim.gravity),
            point_mass: lab.point_mass(),
            ks: lab.cloth.ks,
            bending_scale: lab.cloth.bending_scale,
            damping_percent: lab.cloth.damping,
            spring_damping: lab.cloth.spring_damping,
            provot: lab.sim.provot.then_some(ProvotScene {
                limit: PROVOT_LIMIT,
                sweeps: lab.sim.provot_sweeps,
                velocity: lab.sim.provot_velocity,
            }),
            colliders: lab.colliders.clone(),
            self_collision: lab
                .self_collision
                .enabled
                .then_some(lab.self_collision.thickness),
            wind: lab.wind.enabled.then_some(lab.wind.strength),
            tear: lab.tear.enabled.then_some(lab.tear.threshold),
        }
    }

    /// Spring constant of a spring of `kind` (bending springs are softer by `bending_scale`).
    pub fn spring_k(&self, kind: crate::sim::SpringKind) -> f64 {
        match kind {
            crate::sim::SpringKind::Bending => self.ks * self.bending_scale,
            _ => self.ks,
        }
    }
}
