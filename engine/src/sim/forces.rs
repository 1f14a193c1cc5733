//! The force model shared by every integrator: gravity · m, Hooke springs of the enabled types
//! (bending × bending_scale), damping along each spring, and wind per triangle.
//!
//! Every point sums weight, then its springs in a fixed order, then its wind shares: no atomics,
//! the same bits on any number of threads. Cloths on `build_cloth`'s grid run the stencil kernel
//! (`sim::stencil`, fused with symplectic Euler or Verlet when the scene uses them, springs summed
//! row by row); any other spring set runs the generic passes here (springs in ascending index),
//! which agree with it to rounding.

use glam::DVec3;

use crate::lab::Integrator;
use crate::sim::constraints::split_min_points;
use crate::sim::grid::wind_at_point;
use crate::sim::integrate::{symplectic_euler, verlet};
use crate::sim::stencil::{self, Finish, ForceModel, Io};
use crate::sim::{model, par, Cloth, Scene, Springs};

/// Buffers of the force pass kept from step to step (the stencil kernel's layout, live masks,
/// task windows and spare velocity buffer).
#[derive(Default)]
pub struct ForceKernel {
    stencil: stencil::Scratch,
}

impl ForceKernel {
    /// The stencil kernel's layout and live rest lengths, which the statistics read too
    /// (refreshing them when a spring tore since the step's force pass).
    pub fn layout(&mut self) -> &mut stencil::Scratch {
        &mut self.stencil
    }
}

/// The kernel's constants. A step whose rest is a Provot pass splits its force pass across
/// threads from the size the pass splits at ([`split_min_points`]), so the second thread is still
/// awake for the pass's halves (below it the pass is serial, the worker sleeps through it, and
/// waking it each step cost more than the split saved: pinned2 at 32², 17,800–18,700 steps/s
/// split against 22,000 not, docs/speed.md); with self-collision the rest of the step is parallel
/// too and the split pays from [`stencil::PAR_MIN_POINTS`] (docs/decisions.md).
fn model(scene: &Scene) -> ForceModel {
    ForceModel {
        k: stiffness(scene),
        kd: scene.spring_damping,
        weight: scene.gravity * scene.point_mass,
        parallel_from: match scene.provot {
            Some(p) if scene.self_collision.is_none() => split_min_points(p.sweeps),
            _ => stencil::PAR_MIN_POINTS,
        },
    }
}

/// Below this many springs the generic pass runs on the calling thread: the parallel pass's
/// per-spring buffer and gather cost more than they save on smaller spring sets.
pub const PAR_MIN_SPRINGS: usize = 60_000;

/// The Hooke + damping force of spring `k` on its `a` end ([`model::spring_scale`]; zero for a
/// broken or zero-length spring), which both the buffered and the fused passes use, so they agree
/// to the bit. A broken spring is scaled by 0 rather than skipped, so the loop has no branch on it.
#[inline(always)]
fn spring_force(
    s: &Springs,
    pos: &[DVec3],
    vel: &[DVec3],
    k_of: &[f64; 3],
    kd: f64,
    k: usize,
) -> DVec3 {
    let (a, b) = (s.a()[k] as usize, s.b()[k] as usize);
    let d = pos[b] - pos[a];
    // l² unfused, as the rest lengths were measured (`DVec3::distance`): a spring at rest gives
    // exactly no force
    let (l2, rest, ks) = (d.length_squared(), s.rest()[k], k_of[s.kind()[k] as usize]);
    let scale = if kd != 0.0 {
        let dot = model::damping_dot(d.to_array(), (vel[b] - vel[a]).to_array());
        model::spring_scale::<true>(l2, rest, ks, kd, dot)
    } else {
        model::spring_scale::<false>(l2, rest, ks, kd, 0.0)
    };
    let live = if s.alive()[k] { scale } else { 0.0 };
    d * live
}

fn stiffness(scene: &Scene) -> [f64; 3] {
    [
        scene.spring_k(crate::sim::SpringKind::Structural),
        scene.spring_k(crate::sim::SpringKind::Shearing),
        scene.spring_k(crate::sim::SpringKind::Bending),
    ]
}

/// Total force on every point, gravity · m + springs (+ wind shares), in one pass over the springs
/// that adds each spring's force to both its ends: no per-spring buffer, no incidence gather.
///
/// Each point receives weight first, then its springs in ascending index order, then its wind
/// shares: exactly the order of [`gather`] over [`spring_forces`], so both give the same bits.
/// Large spring sets run as [`spring_forces`] then [`gather`] in parallel (the same bits), so
/// they do not depend on the number of threads either.
pub fn total_forces(cloth: &Cloth, scene: &Scene, wind_share: Option<&[DVec3]>, out: &mut [DVec3]) {
    total_forces_with(cloth, scene, wind_share, &mut ForceKernel::default(), out);
}

/// [`total_forces`] with buffers kept from step to step: the stencil kernel when the cloth has
/// one, else the generic pass.
pub fn total_forces_with(
    cloth: &Cloth,
    scene: &Scene,
    wind_share: Option<&[DVec3]>,
    kernel: &mut ForceKernel,
    out: &mut [DVec3],
) {
    if let Some(st) = kernel.stencil.stencil(&cloth.springs) {
        let k = &mut kernel.stencil;
        k.refresh_live(&st, &cloth.springs);
        let io = Io {
            pos: &cloth.pos,
            vel: &cloth.vel,
            out,
            out_vel: &mut [],
        };
        let m = model(scene);
        stencil::run(&st, k, &m, wind_share, Finish::Store, &cloth.pinned, io);
        return;
    }
    generic_total_forces(cloth, scene, wind_share, out);
}

/// Forces and the integration step in one pass, each point integrated right after its force sum
/// (the same bits as [`total_forces`] then `integrate::advance`; `pos`, `prev` and, for
/// symplectic Euler, `vel` come back as other buffers, swapped in). Only for symplectic Euler and
/// Verlet on a cloth with a stencil; returns false, having done nothing, otherwise.
pub fn forces_and_integrate(
    cloth: &mut Cloth,
    scene: &Scene,
    wind_share: Option<&[DVec3]>,
    kernel: &mut ForceKernel,
) -> bool {
    let finish = match scene.integrator {
        Integrator::SymplecticEuler => {
            Finish::SymplecticEuler(symplectic_euler::Coefficients::of(scene))
        }
        Integrator::Verlet => Finish::Verlet(verlet::Coefficients::of(scene)),
        _ => return false,
    };
    let Some(st) = kernel.stencil.stencil(&cloth.springs) else {
        return false;
    };
    let m = model(scene);
    let k = &mut kernel.stencil;
    k.refresh_live(&st, &cloth.springs);
    // the kernel reads the start-of-step state throughout and writes the next positions into
    // `prev` (Verlet reads each point's own `prev` first) and symplectic Euler's velocities into
    // the spare buffer; swapping them in leaves `prev` holding the start-of-step positions
    let mut vel_next = std::mem::take(&mut k.vel_next);
    let symplectic = matches!(finish, Finish::SymplecticEuler(_));
    vel_next.resize(if symplectic { cloth.pos.len() } else { 0 }, DVec3::ZERO);
    let io = Io {
        pos: &cloth.pos,
        vel: &cloth.vel,
        out: &mut cloth.prev,
        out_vel: &mut vel_next,
    };
    stencil::run(&st, k, &m, wind_share, finish, &cloth.pinned, io);
    std::mem::swap(&mut cloth.pos, &mut cloth.prev);
    if symplectic {
        std::mem::swap(&mut cloth.vel, &mut vel_next);
    }
    k.vel_next = vel_next;
    true
}

/// The generic fused pass: each spring's force added to both its ends, in spring index order.
fn generic_total_forces(
    cloth: &Cloth,
    scene: &Scene,
    wind_share: Option<&[DVec3]>,
    out: &mut [DVec3],
) {
    let s = &cloth.springs;
    let (pos, vel) = (&cloth.pos[..], &cloth.vel[..]);
    let (k_of, kd) = (stiffness(scene), scene.spring_damping);
    let weight = scene.gravity * scene.point_mass;
    out.fill(weight);
    if s.len() >= PAR_MIN_SPRINGS && rayon::current_num_threads() > 1 {
        // in parallel: each spring's force, then each point's sum in the same order as below
        let mut per_spring = vec![DVec3::ZERO; s.len()];
        spring_forces(cloth, scene, &mut per_spring);
        gather(cloth, scene, &per_spring, wind_share, out);
        return;
    }
    for k in 0..s.len() {
        let f = spring_force(s, pos, vel, &k_of, kd, k);
        out[s.a()[k] as usize] += f;
        out[s.b()[k] as usize] -= f;
    }
    if let Some(w) = wind_share {
        add_wind(cloth.nx, cloth.ny, w, out);
    }
}

/// [`add_wind`], for tests that build the expected forces by hand.
#[cfg(test)]
pub(crate) fn add_wind_for_tests(nx: usize, ny: usize, w: &[DVec3], out: &mut [DVec3]) {
    add_wind(nx, ny, w, out)
}

/// Adds each point's up to six triangle wind shares, in the fixed order [`gather`] uses.
fn add_wind(nx: usize, ny: usize, w: &[DVec3], out: &mut [DVec3]) {
    par::fill_in_place(out, |p, f| *f += wind_at_point(nx, ny, w, p));
}

/// Force on each spring's `a` end (its `b` end gets the opposite); zero for broken springs.
/// `vel` feeds the damping along the spring (force = dir · (k·(l − rest) + kd · dir·(v_b − v_a))).
pub fn spring_forces(cloth: &Cloth, scene: &Scene, out: &mut [DVec3]) {
    let s = &cloth.springs;
    let (pos, vel) = (&cloth.pos[..], &cloth.vel[..]);
    let (k_of, kd) = (stiffness(scene), scene.spring_damping);
    par::fill(out, 0, |k| spring_force(s, pos, vel, &k_of, kd, k));
}

/// Total force on every point: gravity · m + its springs (+ its up to six triangles' wind shares),
/// from per-spring forces computed by [`spring_forces`] (the stepper uses the fused
/// [`total_forces`], which gives the same bits).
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
            f += wind_at_point(nx, ny, w, p);
        }
        f
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::{Lab, Orientation};
    use crate::sim::build::build_cloth;
    use crate::sim::wind::WindShares;

    /// A crumpled, partly torn, moving cloth, so every term of the force is non-trivial.
    fn busy_cloth(n: usize) -> (Cloth, Scene) {
        let mut lab = Lab::default();
        (lab.cloth.nx, lab.cloth.ny) = (n, n);
        lab.cloth.orientation = Orientation::Vertical;
        lab.cloth.spring_damping = 3.0;
        let scene = Scene::from_lab(&lab);
        let mut cloth = build_cloth(&lab);
        let mut rng = crate::sim::build::SplitMix64(7);
        for p in 0..cloth.point_count() {
            let jitter = DVec3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 0.0);
            cloth.pos[p] += jitter * 0.004;
            cloth.vel[p] = jitter;
        }
        for k in (0..cloth.springs.len()).step_by(17) {
            cloth.springs.kill(k);
        }
        // the generic pass (sim::stencil's tests compare the stencil kernel against it)
        cloth.springs.drop_stencil();
        (cloth, scene)
    }

    fn fused_equals_buffered(n: usize, threads: usize) {
        let (cloth, scene) = busy_cloth(n);
        let wind = WindShares::default()
            .at(&cloth, 0.3, 500.0)
            .unwrap()
            .to_vec();
        let mut per_spring = vec![DVec3::ZERO; cloth.springs.len()];
        let (mut buffered, mut fused) = (vec![DVec3::ZERO; n * n], vec![DVec3::ZERO; n * n]);
        crate::sim::par::with_threads(threads, || {
            spring_forces(&cloth, &scene, &mut per_spring);
            gather(&cloth, &scene, &per_spring, Some(&wind), &mut buffered);
            total_forces(&cloth, &scene, Some(&wind), &mut fused);
        })
        .unwrap();
        assert!(buffered.iter().any(|f| f.length() > 1.0));
        for p in 0..n * n {
            assert_eq!(
                fused[p].to_array().map(f64::to_bits),
                buffered[p].to_array().map(f64::to_bits),
                "point {p}: fused {} vs buffered {}",
                fused[p],
                buffered[p]
            );
        }
    }

    #[test]
    fn fused_pass_gives_the_bits_of_spring_forces_then_gather_on_a_small_cloth() {
        fused_equals_buffered(20, 1);
    }

    #[test]
    fn fused_colour_parallel_pass_gives_the_same_bits_on_two_threads() {
        // 120 x 120 points has about 85,000 springs: above PAR_MIN_SPRINGS
        fused_equals_buffered(120, 2);
    }
}
