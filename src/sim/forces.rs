//! The force model shared by every integrator: gravity · m, Hooke springs of the enabled types
//! (bending × bending_scale), damping along each spring, and wind per triangle.
//!
//! Forces are computed per spring (and per triangle) into buffers, then each point gathers its own
//! sum in a fixed order: no atomics, and the same bits on any number of threads.

use glam::DVec3;

use crate::sim::build::triangle_points;
use crate::sim::{par, Cloth, Scene};

/// Force on each spring's `a` end (its `b` end gets the opposite); zero for broken springs.
/// `vel` feeds the damping along the spring (force = dir · (k·(l − rest) + kd · dir·(v_b − v_a))).
pub fn spring_forces(cloth: &Cloth, scene: &Scene, out: &mut [DVec3]) {
    let s = &cloth.springs;
    let (pos, vel) = (&cloth.pos, &cloth.vel);
    let kd = scene.spring_damping;
    let k_of = [
        scene.spring_k(crate::sim::SpringKind::Structural),
        scene.spring_k(crate::sim::SpringKind::Shearing),
        scene.spring_k(crate::sim::SpringKind::Bending),
    ];
    par::fill(out, 0, |k| {
        if !s.alive[k] {
            return DVec3::ZERO;
        }
        let (a, b) = (s.a[k] as usize, s.b[k] as usize);
        let d = pos[b] - pos[a];
        let l = d.length();
        if l == 0.0 {
            return DVec3::ZERO;
        }
        let dir = d / l;
        let mut f = k_of[s.kind[k] as usize] * (l - s.rest[k]);
        if kd != 0.0 {
            f += kd * dir.dot(vel[b] - vel[a]);
        }
        dir * f
    });
}

/// The wind vector at time `t` (PHYSICS.md): unit(sin 1.3t, cos 0.7t, sin 0.9t) · strength.
pub fn wind_at(t: f64, strength: f64) -> DVec3 {
    DVec3::new((1.3 * t).sin(), (0.7 * t).cos(), (0.9 * t).sin()).normalize_or_zero() * strength
}

/// Wind force per grid triangle, already divided among its three vertices: (unit(n)·w)·n / 3 with
/// n = (p1 − p0) × (p2 − p0); zero for triangles gone by tearing.
pub fn wind_triangle_forces(cloth: &Cloth, alive: &[bool], wind: DVec3, out: &mut [DVec3]) {
    let (nx, pos) = (cloth.nx, &cloth.pos);
    par::fill(out, 0, |t| {
        if !alive[t] {
            return DVec3::ZERO;
        }
        let [p0, p1, p2] = triangle_points(nx, t).map(|p| pos[p]);
        let n = (p1 - p0).cross(p2 - p0);
        let len = n.length();
        if len == 0.0 {
            return DVec3::ZERO;
        }
        n * ((n / len).dot(wind) / 3.0)
    });
}

/// Total force on every point: gravity · m + its springs (+ its up to six triangles' wind shares).
pub fn gather(
    cloth: &Cloth,
    scene: &Scene,
    spring_force: &[DVec3],
    wind_share: Option<&[DVec3]>,
    out: &mut [DVec3],
) {
    let s = &cloth.springs;
    let weight = scene.gravity * scene.point_mass;
    let (nx, ny) = (cloth.nx, cloth.ny);
    par::fill(out, 0, |p| {
        let mut f = weight;
        for &e in s.incident(p) {
            let fk = spring_force[(e >> 1) as usize];
            if e & 1 == 0 {
                f += fk;
            } else {
                f -= fk;
            }
        }
        if let Some(w) = wind_share {
            let (i, j) = (p % nx, p / nx);
            let cell = |ci: usize, cj: usize| 2 * (cj * (nx - 1) + ci);
            // the six triangles around (i, j), in a fixed order
            if i + 1 < nx && j + 1 < ny {
                f += w[cell(i, j)];
            }
            if i >= 1 && j + 1 < ny {
                f += w[cell(i - 1, j)] + w[cell(i - 1, j) + 1];
            }
            if i + 1 < nx && j >= 1 {
                f += w[cell(i, j - 1)] + w[cell(i, j - 1) + 1];
            }
            if i >= 1 && j >= 1 {
                f += w[cell(i - 1, j - 1) + 1];
            }
        }
        f
    });
}
