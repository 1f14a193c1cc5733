//! The course's position Verlet: x_next = x + (1 − d/100)(x − x_prev) + (F/m)·dt².

use glam::DVec3;

use crate::sim::{par, Cloth, Scene};

pub fn advance(cloth: &mut Cloth, scene: &Scene, force: &[DVec3]) {
    let keep = 1.0 - scene.damping_percent / 100.0;
    let scale = scene.dt * scene.dt / scene.point_mass;
    let pinned = &cloth.pinned;
    par::zip2(&mut cloth.pos, &mut cloth.prev, |k, x, prev| {
        let now = *x;
        if !pinned[k] {
            *x = now + keep * (now - *prev) + force[k] * scale;
        }
        *prev = now;
    });
}
