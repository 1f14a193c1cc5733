//! Symplectic (semi-implicit) Euler: v += (F/m − c·v)·dt; x += v·dt. Damping comes from the force
//! model (per-spring damping, as in NVIDIA Warp's cloth benchmark, and the drag rate c).

use glam::DVec3;

use crate::sim::{par, Cloth, Scene};

/// The per-step constants of the update, computed once per step.
#[derive(Clone, Copy, Debug)]
pub struct Coefficients {
    pub(crate) dt: f64,
    /// dt / m
    pub(crate) dt_over_m: f64,
    /// c · dt
    pub(crate) drag: f64,
}

impl Coefficients {
    pub fn of(scene: &Scene) -> Self {
        let dt = scene.dt;
        Coefficients {
            dt,
            dt_over_m: (1.0 / scene.point_mass) * dt,
            drag: super::drag_rate(scene) * dt,
        }
    }
}

/// One point's next position and velocity from its total force, position and velocity: the one
/// formula of the buffered pass ([`advance`]) and the stencil kernel, which integrates each point
/// right after its force sum.
#[inline(always)]
pub fn next(c: &Coefficients, pinned: bool, force: DVec3, x: DVec3, v: DVec3) -> (DVec3, DVec3) {
    if pinned {
        (x, DVec3::ZERO)
    } else {
        let mut v1 = v + force * c.dt_over_m;
        if c.drag != 0.0 {
            v1 -= v * c.drag;
        }
        (x + v1 * c.dt, v1)
    }
}

/// One point's update in place ([`next`]).
#[inline(always)]
pub fn step_point(c: &Coefficients, pinned: bool, force: DVec3, x: &mut DVec3, v: &mut DVec3) {
    (*x, *v) = next(c, pinned, force, *x, *v);
}

pub fn advance(cloth: &mut Cloth, scene: &Scene, force: &[DVec3]) {
    let c = Coefficients::of(scene);
    let pinned = &cloth.pinned;
    cloth.prev.copy_from_slice(&cloth.pos);
    par::zip2(&mut cloth.pos, &mut cloth.vel, |k, x, v| {
        step_point(&c, pinned[k], force[k], x, v)
    });
}
