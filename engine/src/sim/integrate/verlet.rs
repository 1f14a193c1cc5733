//! The course's position Verlet: x_next = x + (1 − d/100)(x − x_prev) + (F/m)·dt².

use glam::DVec3;

use crate::sim::{par, Cloth, Scene};

/// The per-step constants of the update, computed once per step.
#[derive(Clone, Copy, Debug)]
pub struct Coefficients {
    /// 1 − d/100
    pub(crate) keep: f64,
    /// dt² / m
    pub(crate) scale: f64,
}

impl Coefficients {
    pub fn of(scene: &Scene) -> Self {
        Coefficients {
            keep: 1.0 - scene.damping_percent / 100.0,
            scale: scene.dt * scene.dt / scene.point_mass,
        }
    }
}

/// One point's next position from its total force, position and previous position: the one
/// formula of [`advance`] and the stencil kernel.
#[inline(always)]
pub fn next(c: &Coefficients, pinned: bool, force: DVec3, x: DVec3, prev: DVec3) -> DVec3 {
    if pinned {
        x
    } else {
        x + c.keep * (x - prev) + force * c.scale
    }
}

/// One point's update in place ([`next`], and the position it leaves becomes `prev`).
#[inline(always)]
pub fn step_point(c: &Coefficients, pinned: bool, force: DVec3, x: &mut DVec3, prev: &mut DVec3) {
    let now = *x;
    *x = next(c, pinned, force, now, *prev);
    *prev = now;
}

pub fn advance(cloth: &mut Cloth, scene: &Scene, force: &[DVec3]) {
    let c = Coefficients::of(scene);
    let pinned = &cloth.pinned;
    par::zip2(&mut cloth.pos, &mut cloth.prev, |k, x, prev| {
        step_point(&c, pinned[k], force[k], x, prev)
    });
}
