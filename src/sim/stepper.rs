//! The step pipeline: forces → integrate → self-collision → colliders → tear → Provot, with
//! reusable scratch buffers so no step allocates.

use crate::sim::{Cloth, Scene, Stats};

/// Owns only scratch buffers; all state comes in as arguments, so one stepper can run many cloths.
#[derive(Default)]
pub struct Stepper {}

impl Stepper {
    pub fn new() -> Self {
        Stepper::default()
    }

    /// Advances `cloth` by one `scene.dt` and updates `stats` for that step.
    pub fn step(&mut self, cloth: &mut Cloth, scene: &Scene, stats: &mut Stats) {
        let _ = (cloth, scene, stats);
        todo!("Stepper::step")
    }
}
