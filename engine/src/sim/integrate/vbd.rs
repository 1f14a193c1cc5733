//! Vertex Block Descent (Chen et al. 2024): each step minimises the implicit-Euler incremental
//! potential by `sim.iterations` Gauss-Seidel sweeps over the points, one 3 × 3 Newton solve per
//! point,
//!
//!   m/h²·(xᵢ − yᵢ) − fᵢ(x) = 0,   yᵢ = xᵢ + h·vᵢ + ½h²·aᵢ,
//!
//! with spring Hessians k·[d dᵀ + max(0, 1 − rest/l)(I − d dᵀ)] (definite for compressed springs)
//! and the spring damping as the paper's Rayleigh term (kd/h)·d dᵀ on the step's displacement.
//! Constant external accelerations a (gravity, wind and drag at the start of the step) go into the
//! inertial target with the exact ½h² weight, and v₁ = (x₁ − x₀)/h + ½h·a, so free fall is exact.
//!
//! Points are coloured so that no two points of a colour share a spring: a colour's points are
//! solved in parallel from the same neighbour positions and written back together, in a fixed
//! order, so the result never depends on the thread count.

use glam::{DMat3, DVec3};

use super::implicit_euler::spring_block;
use super::{drag_rate, forces_at, other_end, spring_k, Scratch};
use crate::sim::{par, Cloth, Scene};

/// The default of `sim.iterations` (the schema holds it; a test keeps the two equal), for
/// scenes built by hand.
pub const DEFAULT_ITERATIONS: u32 = 10;

#[derive(Default)]
pub struct Buffers {
    /// points of each colour, ascending
    colours: Vec<Vec<u32>>,
    /// (points, springs) the colouring was made for
    coloured_for: (usize, usize),
    target: Vec<DVec3>,
    solved: Vec<DVec3>,
}

/// Greedy colouring over the spring graph, in point order: each point takes the smallest colour
/// none of its neighbours has.
pub fn colour_points(cloth: &Cloth) -> Vec<Vec<u32>> {
    let n = cloth.point_count();
    let mut colour = vec![u32::MAX; n];
    let mut groups: Vec<Vec<u32>> = Vec::new();
    let mut taken: Vec<bool> = Vec::new();
    for p in 0..n {
        taken.clear();
        taken.resize(groups.len() + 1, false);
        for &entry in cloth.springs.incident(p) {
            let (_, q) = other_end(cloth, entry);
            if colour[q] != u32::MAX {
                taken[colour[q] as usize] = true;
            }
        }
        let c = taken.iter().position(|&t| !t).unwrap_or(groups.len());
        if c == groups.len() {
            groups.push(Vec::new());
        }
        colour[p] = c as u32;
        groups[c].push(p as u32);
    }
    groups
}

pub fn advance(cloth: &mut Cloth, scene: &Scene, t: f64, s: &mut Scratch) {
    let h = scene.dt;
    let n = cloth.point_count();
    let m = scene.point_mass;
    let c = drag_rate(scene);
    let kd = scene.spring_damping;
    // the scratch's override (studies), else the scene's `sim.iterations`
    let iterations = match (s.vbd_iterations, scene.iterations) {
        (0, 0) => DEFAULT_ITERATIONS,
        (0, lab) => lab,
        (sweeps, _) => sweeps,
    };
    if s.vbd.coloured_for != (n, cloth.springs.len()) || s.vbd.colours.is_empty() {
        s.vbd.colours = colour_points(cloth);
        s.vbd.coloured_for = (n, cloth.springs.len());
    }
    let mut ext = std::mem::take(&mut s.stage_force);
    forces_at(cloth, scene, t, false, &mut s.forces, &mut ext);
    s.acc_v.resize(n, DVec3::ZERO);
    s.vbd.target.resize(n, DVec3::ZERO);
    cloth.prev.copy_from_slice(&cloth.pos);
    // one point across five parallel arrays (pins, forces, velocities, positions, accelerations)
    #[allow(clippy::needless_range_loop)]
    for k in 0..n {
        if cloth.pinned[k] {
            s.acc_v[k] = DVec3::ZERO;
            cloth.vel[k] = DVec3::ZERO;
            s.vbd.target[k] = cloth.pos[k];
            continue;
        }
        let a = ext[k] / m - cloth.vel[k] * c;
        s.acc_v[k] = a;
        s.vbd.target[k] = cloth.pos[k] + cloth.vel[k] * h + a * (0.5 * h * h);
        cloth.pos[k] = s.vbd.target[k];
    }
    s.stage_force = ext;

    let inertia = m / (h * h);
    let damping = kd / h;
    let buffers = &mut s.vbd;
    for _ in 0..iterations {
        for colour in &buffers.colours {
            buffers.solved.resize(colour.len(), DVec3::ZERO);
            {
                let (pos, prev, target) = (&cloth.pos, &cloth.prev, &buffers.target);
                let cl = &*cloth;
                par::fill(&mut buffers.solved, 0, |idx| {
                    let p = colour[idx] as usize;
                    if cl.pinned[p] {
                        return pos[p];
                    }
                    let mut f = (target[p] - pos[p]) * inertia;
                    let mut hess = DMat3::from_diagonal(DVec3::splat(inertia));
                    for &entry in cl.springs.incident(p) {
                        let (e, q) = other_end(cl, entry);
                        if !cl.springs.alive()[e] {
                            continue;
                        }
                        let d = pos[q] - pos[p];
                        let l = d.length();
                        if l == 0.0 {
                            continue;
                        }
                        let k = spring_k(cl, scene, e);
                        let (ke, dir) = spring_block(k, cl.springs.rest()[e], d);
                        f += dir * (k * (l - cl.springs.rest()[e]));
                        hess += ke;
                        if damping != 0.0 {
                            let ddt = DMat3::from_cols(dir * dir.x, dir * dir.y, dir * dir.z);
                            let rel = (pos[q] - prev[q]) - (pos[p] - prev[p]);
                            f += ddt * rel * damping;
                            hess += ddt * damping;
                        }
                    }
                    let det = hess.determinant();
                    if det.abs() <= 1e-300 || !det.is_finite() {
                        return pos[p];
                    }
                    pos[p] + hess.inverse() * f
                });
            }
            for (idx, &p) in colour.iter().enumerate() {
                cloth.pos[p as usize] = buffers.solved[idx];
            }
        }
    }
    let inv_h = 1.0 / h;
    for k in 0..n {
        if !cloth.pinned[k] {
            cloth.vel[k] = (cloth.pos[k] - cloth.prev[k]) * inv_h + s.acc_v[k] * (0.5 * h);
        }
    }
}
