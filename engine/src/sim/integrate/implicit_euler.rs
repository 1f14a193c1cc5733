//! Linearly implicit (backward) Euler after Baraff & Witkin 1998: one Newton step per time step,
//!
//!   (M − h·∂f/∂v − h²·∂f/∂x) Δv = h·(f₀ + h·∂f/∂x·v₀),   v₁ = v₀ + Δv,   x₁ = x₀ + h·v₁,
//!
//! solved matrix-free by conjugate gradients with a 3 × 3 block-Jacobi preconditioner. Each
//! spring's stiffness block k·[d dᵀ + max(0, 1 − rest/l)(I − d dᵀ)] drops the (1 − rest/l) term
//! when compressed, so the system stays positive definite; pinned points keep Δv = 0. Every
//! buffer lives in `Scratch` and is only resized, so a warm step allocates nothing.

use glam::{DMat3, DVec3};

use super::{drag_rate, other_end, spring_k, Scratch};
use crate::sim::{par, Cloth, Scene};

/// CG stops when the preconditioned residual falls below this fraction of the right-hand side's.
pub const CG_TOLERANCE: f64 = 1e-10;
/// CG gives up after this many iterations (the result is still the best iterate so far).
pub const CG_MAX_ITERATIONS: usize = 2000;

#[derive(Default)]
pub struct Buffers {
    /// per spring: h·kd·d dᵀ + h²·K_e (the spring's block of h·D + h²·K, both made definite)
    blocks: Vec<DMat3>,
    /// per spring: K_e alone (for the h²·∂f/∂x·v₀ term of the right-hand side)
    stiffness: Vec<DMat3>,
    precond: Vec<DMat3>,
    rhs: Vec<DVec3>,
    dv: Vec<DVec3>,
    r: Vec<DVec3>,
    z: Vec<DVec3>,
    p: Vec<DVec3>,
    ap: Vec<DVec3>,
    /// CG iterations of the latest step
    pub iterations: usize,
}

/// The definite stiffness block of a spring from a to b at the current positions.
pub fn spring_block(k: f64, rest: f64, d: DVec3) -> (DMat3, DVec3) {
    let l = d.length();
    if l == 0.0 {
        return (DMat3::ZERO, DVec3::ZERO);
    }
    let dir = d / l;
    let ddt = DMat3::from_cols(dir * dir.x, dir * dir.y, dir * dir.z);
    let geometric = (1.0 - rest / l).max(0.0);
    ((ddt + (DMat3::IDENTITY - ddt) * geometric) * k, dir)
}

pub fn advance(cloth: &mut Cloth, scene: &Scene, force: &[DVec3], s: &mut Scratch) {
    let h = scene.dt;
    let n = cloth.point_count();
    let m = scene.point_mass;
    let c = drag_rate(scene);
    let kd = scene.spring_damping;
    let b = &mut s.implicit;
    let springs = &cloth.springs;
    b.blocks.resize(springs.len(), DMat3::ZERO);
    b.stiffness.resize(springs.len(), DMat3::ZERO);
    {
        // both blocks of a spring in one pass, into the buffers kept from the last step
        let pos = &cloth.pos;
        par::zip2(&mut b.blocks, &mut b.stiffness, |e, blk, stiff| {
            if !springs.alive()[e] {
                *blk = DMat3::ZERO;
                *stiff = DMat3::ZERO;
                return;
            }
            let d = pos[springs.b()[e] as usize] - pos[springs.a()[e] as usize];
            let (ke, dir) = spring_block(spring_k(cloth, scene, e), springs.rest()[e], d);
            let damp = DMat3::from_cols(dir * dir.x, dir * dir.y, dir * dir.z) * (kd * h);
            *blk = damp + ke * (h * h);
            *stiff = ke;
        });
    }
    let diag = m * (1.0 + c * h);
    // preconditioner and right-hand side, each point on its own
    b.precond.resize(n, DMat3::IDENTITY);
    b.rhs.resize(n, DVec3::ZERO);
    {
        let (blocks, stiffness, vel) = (&b.blocks, &b.stiffness, &cloth.vel);
        par::fill(&mut b.precond, 0, |p| {
            if cloth.pinned[p] {
                return DMat3::IDENTITY;
            }
            let mut a = DMat3::from_diagonal(DVec3::splat(diag));
            for &entry in springs.incident(p) {
                a += blocks[(entry >> 1) as usize];
            }
            a.inverse()
        });
        par::fill(&mut b.rhs, 0, |p| {
            if cloth.pinned[p] {
                return DVec3::ZERO;
            }
            // ∂f/∂x·v₀ at p = Σ K_e (v_other − v_p)
            let mut kv = DVec3::ZERO;
            for &entry in springs.incident(p) {
                let (e, q) = other_end(cloth, entry);
                kv += stiffness[e] * (vel[q] - vel[p]);
            }
            (force[p] - vel[p] * (c * m) + kv * h) * h
        });
    }
    b.dv.clear();
    b.dv.resize(n, DVec3::ZERO);
    b.iterations = conjugate_gradient(cloth, diag, b);
    let h = scene.dt;
    cloth.prev.copy_from_slice(&cloth.pos);
    for p in 0..n {
        if cloth.pinned[p] {
            cloth.vel[p] = DVec3::ZERO;
            continue;
        }
        cloth.vel[p] += b.dv[p];
        cloth.pos[p] += cloth.vel[p] * h;
    }
}

/// A·x for A = diag·I + Σ_springs L_e (blocks), identity on pinned rows.
fn apply(cloth: &Cloth, diag: f64, blocks: &[DMat3], x: &[DVec3], out: &mut [DVec3]) {
    let springs = &cloth.springs;
    par::fill(out, 0, |p| {
        if cloth.pinned[p] {
            return x[p];
        }
        let mut y = x[p] * diag;
        for &entry in springs.incident(p) {
            let (e, q) = other_end(cloth, entry);
            y += blocks[e] * (x[p] - x[q]);
        }
        y
    });
}

/// Sum in point order, so the result never depends on the thread count.
fn dot(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x.dot(*y)).sum()
}

/// Preconditioned CG on A·dv = rhs from dv = 0; returns the iterations it took.
fn conjugate_gradient(cloth: &Cloth, diag: f64, b: &mut Buffers) -> usize {
    let n = b.rhs.len();
    b.r.clear();
    b.r.extend_from_slice(&b.rhs);
    b.z.resize(n, DVec3::ZERO);
    b.p.resize(n, DVec3::ZERO);
    b.ap.resize(n, DVec3::ZERO);
    for k in 0..n {
        b.z[k] = b.precond[k] * b.r[k];
    }
    b.p.copy_from_slice(&b.z);
    let mut rz = dot(&b.r, &b.z);
    let stop = rz.abs() * CG_TOLERANCE * CG_TOLERANCE;
    if rz == 0.0 {
        return 0;
    }
    for it in 1..=CG_MAX_ITERATIONS {
        apply(cloth, diag, &b.blocks, &b.p, &mut b.ap);
        let pap = dot(&b.p, &b.ap);
        if pap <= 0.0 || !pap.is_finite() {
            return it;
        }
        let alpha = rz / pap;
        for k in 0..n {
            b.dv[k] += b.p[k] * alpha;
            b.r[k] -= b.ap[k] * alpha;
            b.z[k] = b.precond[k] * b.r[k];
        }
        let rz_next = dot(&b.r, &b.z);
        if rz_next <= stop {
            return it;
        }
        let beta = rz_next / rz;
        rz = rz_next;
        for k in 0..n {
            b.p[k] = b.z[k] + b.p[k] * beta;
        }
    }
    CG_MAX_ITERATIONS
}
