//! Classic fourth-order Runge-Kutta on (x, v) with a = F(x, v, t)/m − c·v: four force evaluations
//! a step. Too costly for everyday use; it is the reference the methods study measures against.

use glam::DVec3;

use super::{drag_rate, forces_at, Scratch};
use crate::sim::{Cloth, Scene};

pub fn advance(cloth: &mut Cloth, scene: &Scene, force: &[DVec3], t: f64, s: &mut Scratch) {
    let h = scene.dt;
    let n = cloth.point_count();
    let inv_m = 1.0 / scene.point_mass;
    let c = drag_rate(scene);
    s.x0.clear();
    s.x0.extend_from_slice(&cloth.pos);
    s.v0.clear();
    s.v0.extend_from_slice(&cloth.vel);
    s.acc_x.clear();
    s.acc_x.resize(n, DVec3::ZERO);
    s.acc_v.clear();
    s.acc_v.resize(n, DVec3::ZERO);
    let accel = |f: DVec3, v: DVec3| f * inv_m - v * c;

    // stage 1 uses the force the stepper computed at the start of the step
    // (k_x = v, k_v = a); weights 1, 2, 2, 1 and stage offsets ½, ½, 1
    let weights = [1.0, 2.0, 2.0, 1.0];
    let offsets = [0.5, 0.5, 1.0];
    for stage in 0..4 {
        let w = weights[stage];
        {
            let f: &[DVec3] = if stage == 0 { force } else { &s.stage_force };
            // one point across the state, the stage's force and the accumulators
            #[allow(clippy::needless_range_loop)]
            for k in 0..n {
                if cloth.pinned[k] {
                    continue;
                }
                let (kx, kv) = (cloth.vel[k], accel(f[k], cloth.vel[k]));
                s.acc_x[k] += kx * w;
                s.acc_v[k] += kv * w;
                if stage < 3 {
                    // the state the next stage evaluates at
                    let o = offsets[stage] * h;
                    cloth.pos[k] = s.x0[k] + kx * o;
                    cloth.vel[k] = s.v0[k] + kv * o;
                }
            }
        }
        if stage < 3 {
            let mut out = std::mem::take(&mut s.stage_force);
            forces_at(
                cloth,
                scene,
                t + offsets[stage] * h,
                true,
                &mut s.forces,
                &mut out,
            );
            s.stage_force = out;
        }
    }
    for k in 0..n {
        if cloth.pinned[k] {
            cloth.pos[k] = s.x0[k];
            cloth.vel[k] = DVec3::ZERO;
        } else {
            cloth.pos[k] = s.x0[k] + s.acc_x[k] * (h / 6.0);
            cloth.vel[k] = s.v0[k] + s.acc_v[k] * (h / 6.0);
        }
    }
    cloth.prev.copy_from_slice(&s.x0);
}
