//! XPBD (Macklin, Müller & Chentanez 2016) in the "Small Steps" form (Macklin et al. 2019): each
//! step of `scene.dt` is split into `scene.substeps` substeps (`sim.substeps`) of one constraint
//! iteration each, which converges like more substeps rather than like more iterations. Each
//! spring is a distance constraint C = l − rest with compliance α = 1/k, its damping kd enters as
//! XPBD's damping term γ = α̃·β̃/h = kd/(k·h) at the substep h, and the drag rate as an
//! acceleration −c·v. Constant external accelerations (gravity, and wind and drag over a substep)
//! are integrated exactly, x* = x + h·v + ½h²·a and v₁ = (x₁ − x₀)/h + ½h·a, so free fall is exact.
//!
//! The constraint pass is Gauss-Seidel over the spring colours (springs of one colour share no
//! point), in a fixed order, so the result never depends on the thread count.

use glam::DVec3;

use super::{drag_rate, forces_at, inv_mass, spring_k, Scratch};
use crate::sim::{Cloth, Scene};

pub fn advance(cloth: &mut Cloth, scene: &Scene, t: f64, s: &mut Scratch) {
    let substeps = scene.substeps.max(1);
    if substeps == 1 {
        substep(cloth, scene, t, scene.dt, s);
        return;
    }
    // collisions blend against the position at the start of the whole step
    s.x0.clear();
    s.x0.extend_from_slice(&cloth.pos);
    let h = scene.dt / substeps as f64;
    for i in 0..substeps {
        substep(cloth, scene, t + i as f64 * h, h, s);
    }
    cloth.prev.copy_from_slice(&s.x0);
}

/// One substep of length `h` from time `t`; leaves the substep's start in `cloth.prev`.
fn substep(cloth: &mut Cloth, scene: &Scene, t: f64, h: f64, s: &mut Scratch) {
    let n = cloth.point_count();
    let c = drag_rate(scene);
    let kd = scene.spring_damping;
    let inv_m = 1.0 / scene.point_mass;
    // external acceleration over the substep: gravity and wind at its start, drag at its start
    let mut ext = std::mem::take(&mut s.stage_force);
    forces_at(cloth, scene, t, false, &mut s.forces, &mut ext);
    s.acc_v.resize(n, DVec3::ZERO);
    cloth.prev.copy_from_slice(&cloth.pos);
    // one point across five parallel arrays (pins, forces, velocities, positions, accelerations)
    #[allow(clippy::needless_range_loop)]
    for k in 0..n {
        if cloth.pinned[k] {
            s.acc_v[k] = DVec3::ZERO;
            cloth.vel[k] = DVec3::ZERO;
            continue;
        }
        let a = ext[k] * inv_m - cloth.vel[k] * c;
        s.acc_v[k] = a;
        cloth.pos[k] += cloth.vel[k] * h + a * (0.5 * h * h);
    }
    s.stage_force = ext;

    let springs = &cloth.springs;
    for range in springs.colors() {
        for e in range.clone() {
            if !springs.alive()[e] {
                continue;
            }
            let k = spring_k(cloth, scene, e);
            if k <= 0.0 {
                continue; // infinite compliance: no constraint
            }
            let (a, b) = (springs.a()[e] as usize, springs.b()[e] as usize);
            let (wa, wb) = (inv_mass(cloth, scene, a), inv_mass(cloth, scene, b));
            if wa + wb == 0.0 {
                continue;
            }
            let d = cloth.pos[b] - cloth.pos[a];
            let l = d.length();
            if l == 0.0 {
                continue;
            }
            let dir = d / l;
            let alpha = 1.0 / (k * h * h);
            let gamma = kd / (k * h);
            let moved = (cloth.pos[b] - cloth.prev[b]) - (cloth.pos[a] - cloth.prev[a]);
            let dl = (-(l - springs.rest()[e]) - gamma * dir.dot(moved))
                / ((1.0 + gamma) * (wa + wb) + alpha);
            cloth.pos[a] -= dir * (wa * dl);
            cloth.pos[b] += dir * (wb * dl);
        }
    }
    let inv_h = 1.0 / h;
    for k in 0..n {
        if !cloth.pinned[k] {
            cloth.vel[k] = (cloth.pos[k] - cloth.prev[k]) * inv_h + s.acc_v[k] * (0.5 * h);
        }
    }
}
