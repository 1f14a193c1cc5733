//! Symplectic (semi-implicit) Euler: v += (F/m − c·v)·dt; x += v·dt. Damping comes from the force
//! model (per-spring damping, as in NVIDIA Warp's cloth benchmark, and the drag rate c).

use glam::DVec3;

use crate::sim::{par, Cloth, Scene};

pub fn advance(cloth: &mut Cloth, scene: &Scene, force: &[DVec3]) {
    let dt = scene.dt;
    let inv_m = 1.0 / scene.point_mass;
    let drag = super::drag_rate(scene) * dt;
    let pinned = &cloth.pinned;
    cloth.prev.copy_from_slice(&cloth.pos);
    par::zip2(&mut cloth.pos, &mut cloth.vel, |k, x, v| {
        if pinned[k] {
            *v = DVec3::ZERO;
        } else {
            let before = *v;
            *v += force[k] * (inv_m * dt);
            if drag != 0.0 {
                *v -= before * drag;
            }
            *x += *v * dt;
        }
    });
}
