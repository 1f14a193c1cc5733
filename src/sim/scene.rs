//! The scene a cloth lives in: material, forces and colliders resolved from a `Lab`.
//! Everything here may change live without rebuilding the cloth.

use glam::{DMat3, DVec3};

use crate::lab::{Integrator, Lab};

/// A solid object the cloth collides with.
#[derive(Clone, Debug, PartialEq)]
pub enum Collider {
    Sphere {
        origin: DVec3,
        radius: f64,
        friction: f64,
    },
    Plane {
        point: DVec3,
        normal: DVec3,
        friction: f64,
    },
    /// oriented box: world = center + rotation · local, |local| ≤ half_extents
    Box {
        center: DVec3,
        half_extents: DVec3,
        rotation: DMat3,
        friction: f64,
    },
}

/// Parameters of the step pipeline. Options are `None` when the scene does not contain them, so
/// the stepper does no work for them.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub dt: f64,
    pub steps_per_frame: u32,
    pub integrator: Integrator,
    pub gravity: DVec3,
    /// kg per point
    pub point_mass: f64,
    pub ks: f64,
    pub bending_scale: f64,
    /// percent per step (Verlet)
    pub damping_percent: f64,
    /// N·s/m along springs
    pub spring_damping: f64,
    /// Provot limit as a strain (0.1 = 10 %), None when off
    pub provot: Option<f64>,
    pub colliders: Vec<Collider>,
    /// self-collision thickness, None when off
    pub self_collision: Option<f64>,
    /// wind strength, None when off
    pub wind: Option<f64>,
    /// tear threshold (× rest), None when off
    pub tear: Option<f64>,
}

impl Scene {
    pub fn from_lab(lab: &Lab) -> Scene {
        let _ = lab;
        todo!("Scene::from_lab")
    }
}
