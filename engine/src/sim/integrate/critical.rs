//! The critical step of the explicit methods, predicted from the stiffness at rest.
//!
//! ω_max² is the largest eigenvalue of M⁻¹K, K the spring stiffness at rest (k·d dᵀ per spring,
//! pinned points removed), found by power iteration; γ is the damping of that mode (drag rate
//! plus the Rayleigh quotient of the spring damping). Symplectic Euler is stable for
//! h ≤ (√(γ² + 4ω²) − γ)/ω² (PHYSICS.md); Verlet, whose damping acts through the previous step,
//! for h²ω² < 2(1 + e^(−c·h) − h·γ_spring); RK4 (undamped) for h < 2√2/ω.

use std::sync::Mutex;

use glam::{DMat3, DVec3};
use serde::Serialize;

use super::implicit_euler::spring_block;
use super::{drag_rate, is_explicit, spring_k};
use crate::lab::Integrator;
use crate::sim::{Cloth, Scene};

/// What `critical_dt` found for a cloth in a scene.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CriticalStep {
    /// rad/s, √(largest eigenvalue of M⁻¹K at rest)
    pub omega_max: f64,
    /// 1/s, the drag rate c
    pub drag_rate: f64,
    /// 1/s, the top mode's damping from the springs' own damping
    pub spring_gamma: f64,
    /// s, the largest stable step of the scene's integrator; infinite for the implicit ones
    pub dt: f64,
}

/// Power iteration stops when the Rayleigh quotient changes less than this (relative).
const POWER_TOLERANCE: f64 = 1e-9;
const POWER_MAX_ITERATIONS: usize = 3_000;

/// ω_max² of the cloth at rest and the top mode (unit length, zero at pins).
pub fn top_mode(cloth: &Cloth, scene: &Scene) -> (f64, Vec<DVec3>) {
    let n = cloth.point_count();
    let s = &cloth.springs;
    // rest directions and stiffness of the alive springs
    let dirs: Vec<(usize, usize, DVec3, f64)> = (0..s.len())
        .filter(|&e| s.alive()[e])
        .filter_map(|e| {
            let (a, b) = (s.a()[e] as usize, s.b()[e] as usize);
            let d = cloth.rest_pos[b] - cloth.rest_pos[a];
            let k = spring_k(cloth, scene, e);
            (d.length() > 0.0 && k > 0.0).then(|| (a, b, d.normalize(), k))
        })
        .collect();
    let inv_m = 1.0 / scene.point_mass;
    let apply = |x: &[DVec3], y: &mut Vec<DVec3>| {
        y.clear();
        y.resize(n, DVec3::ZERO);
        for &(a, b, d, k) in &dirs {
            let f = d * (k * d.dot(x[a] - x[b]));
            y[a] += f;
            y[b] -= f;
        }
        forces_to_accelerations(cloth, inv_m, y);
    };
    let mut x = checkerboard(cloth);
    let norm = |x: &[DVec3]| x.iter().map(|v| v.length_squared()).sum::<f64>().sqrt();
    let mut y = Vec::new();
    let mut lambda = 0.0;
    let first = norm(&x);
    if first == 0.0 {
        return (0.0, x);
    }
    x.iter_mut().for_each(|v| *v /= first);
    for _ in 0..POWER_MAX_ITERATIONS {
        apply(&x, &mut y);
        let next: f64 = x.iter().zip(&y).map(|(a, b)| a.dot(*b)).sum();
        let ny = norm(&y);
        if ny == 0.0 {
            return (0.0, x);
        }
        for (a, b) in x.iter_mut().zip(&y) {
            *a = *b / ny;
        }
        let done = (next - lambda).abs() <= POWER_TOLERANCE * next.abs();
        lambda = next;
        if done {
            break;
        }
    }
    (lambda.max(0.0), x)
}

/// ω_max² of M⁻¹K_t at the cloth's current positions, K_t the springs' tangent stiffness made
/// definite as implicit Euler makes it, k·[d dᵀ + max(0, 1 − rest/l)(I − d dᵀ)]. A stretched
/// spring adds the transverse term k·(1 − rest/l), so a cloth hanging under load has a higher top
/// frequency, and a smaller critical step, than the same cloth at rest (`top_mode`).
pub fn loaded_omega_squared(cloth: &Cloth, scene: &Scene) -> f64 {
    let n = cloth.point_count();
    let s = &cloth.springs;
    let blocks: Vec<(usize, usize, DMat3)> = (0..s.len())
        .filter(|&e| s.alive()[e])
        .filter_map(|e| {
            let (a, b) = (s.a()[e] as usize, s.b()[e] as usize);
            let k = spring_k(cloth, scene, e);
            let (ke, _) = spring_block(k, s.rest()[e], cloth.pos[b] - cloth.pos[a]);
            (k > 0.0).then_some((a, b, ke))
        })
        .collect();
    let inv_m = 1.0 / scene.point_mass;
    let mut x: Vec<DVec3> = checkerboard(cloth);
    let norm = |x: &[DVec3]| x.iter().map(|v| v.length_squared()).sum::<f64>().sqrt();
    let mut y = vec![DVec3::ZERO; n];
    let mut lambda = 0.0;
    for _ in 0..POWER_MAX_ITERATIONS {
        let nx = norm(&x);
        if nx == 0.0 {
            return 0.0;
        }
        x.iter_mut().for_each(|v| *v /= nx);
        y.fill(DVec3::ZERO);
        for &(a, b, ke) in &blocks {
            let f = ke * (x[a] - x[b]);
            y[a] += f;
            y[b] -= f;
        }
        forces_to_accelerations(cloth, inv_m, &mut y);
        let next: f64 = x.iter().zip(&y).map(|(a, b)| a.dot(*b)).sum();
        std::mem::swap(&mut x, &mut y);
        let done = (next - lambda).abs() <= POWER_TOLERANCE * next.abs();
        lambda = next;
        if done {
            break;
        }
    }
    lambda.max(0.0)
}

/// Turns the forces `y` of a stiffness product into accelerations, M⁻¹ y with pinned points
/// held (zero): the one step both power iterations share.
fn forces_to_accelerations(cloth: &Cloth, inv_m: f64, y: &mut [DVec3]) {
    for (p, v) in y.iter_mut().enumerate() {
        *v = if cloth.pinned[p] {
            DVec3::ZERO
        } else {
            *v * inv_m
        };
    }
}

/// The power iteration's start: near the highest-frequency pattern (neighbours opposite), plus
/// a seeded jitter so no mode is missed; zero at pins.
fn checkerboard(cloth: &Cloth) -> Vec<DVec3> {
    let mut rng = crate::sim::build::SplitMix64(7);
    (0..cloth.point_count())
        .map(|p| {
            if cloth.pinned[p] {
                return DVec3::ZERO;
            }
            let sign = if (p % cloth.nx + p / cloth.nx).is_multiple_of(2) {
                1.0
            } else {
                -1.0
            };
            DVec3::new(
                sign + 0.1 * rng.uniform(-1.0, 1.0),
                sign + 0.1 * rng.uniform(-1.0, 1.0),
                sign + 0.1 * rng.uniform(-1.0, 1.0),
            )
        })
        .collect()
}

/// The damping rate (1/s) the springs' own damping gives a unit mode `x`: xᵀDx / xᵀMx.
fn spring_gamma(cloth: &Cloth, scene: &Scene, x: &[DVec3]) -> f64 {
    if scene.spring_damping == 0.0 {
        return 0.0;
    }
    let s = &cloth.springs;
    let mut num = 0.0;
    for e in 0..s.len() {
        if !s.alive()[e] {
            continue;
        }
        let (a, b) = (s.a()[e] as usize, s.b()[e] as usize);
        let d = cloth.rest_pos[b] - cloth.rest_pos[a];
        if d.length() == 0.0 {
            continue;
        }
        let u = d.normalize().dot(x[a] - x[b]);
        num += scene.spring_damping * u * u;
    }
    let den: f64 = x.iter().map(|v| v.length_squared()).sum::<f64>() * scene.point_mass;
    if den > 0.0 {
        num / den
    } else {
        0.0
    }
}

/// The largest stable step of `integrator` for a mode of frequency `omega` with drag rate `c`
/// and spring damping rate `gamma_s`.
pub fn stable_step(integrator: Integrator, omega: f64, c: f64, gamma_s: f64) -> f64 {
    if omega <= 0.0 || !is_explicit(integrator) {
        return f64::INFINITY;
    }
    let w2 = omega * omega;
    match integrator {
        Integrator::SymplecticEuler => {
            let g = c + gamma_s;
            ((g * g + 4.0 * w2).sqrt() - g) / w2
        }
        Integrator::Verlet => {
            // h²ω² < 2(1 + e^(−c·h) − h·γ_s): the left side grows and the right one falls with h
            let ok = |h: f64| h * h * w2 < 2.0 * (1.0 + (-c * h).exp() - h * gamma_s);
            let (mut lo, mut hi) = (0.0, 2.0 / omega);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if ok(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo
        }
        _ => 2.0 * std::f64::consts::SQRT_2 / omega,
    }
}

/// The critical step of the scene's integrator for `cloth` (infinite for implicit methods and for
/// a cloth without springs).
pub fn critical_dt(cloth: &Cloth, scene: &Scene) -> CriticalStep {
    let (w2, mode) = top_mode(cloth, scene);
    let omega = w2.sqrt();
    let c = drag_rate(scene);
    let gs = spring_gamma(cloth, scene, &mode);
    CriticalStep {
        omega_max: omega,
        drag_rate: c,
        spring_gamma: gs,
        dt: stable_step(scene.integrator, omega, c, gs),
    }
}

/// What `critical_dt` depends on, to reuse its answer while nothing relevant changed.
#[derive(Clone, Debug, PartialEq)]
struct CacheKey {
    nx: usize,
    ny: usize,
    alive: usize,
    pinned: usize,
    first_pos: [u64; 3],
    numbers: [u64; 6],
    integrator: Integrator,
}

static CACHE: Mutex<Option<(CacheKey, CriticalStep)>> = Mutex::new(None);

/// `critical_dt`, remembered for the last cloth and scene asked about (the terminal UI asks on
/// every frame; the power iteration costs far more than a frame).
pub fn critical_dt_cached(cloth: &Cloth, scene: &Scene) -> CriticalStep {
    let key = cache_key(cloth, scene);
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((k, v)) = cache.as_ref() {
        if *k == key {
            return *v;
        }
    }
    let v = critical_dt(cloth, scene);
    *cache = Some((key, v));
    v
}

fn cache_key(cloth: &Cloth, scene: &Scene) -> CacheKey {
    CacheKey {
        nx: cloth.nx,
        ny: cloth.ny,
        alive: cloth.springs.alive_count(),
        pinned: cloth.pinned.iter().filter(|&&p| p).count(),
        first_pos: cloth
            .rest_pos
            .first()
            .map_or([0; 3], |p| p.to_array().map(f64::to_bits)),
        numbers: [
            scene.ks,
            scene.bending_scale,
            scene.point_mass,
            scene.spring_damping,
            scene.damping_percent,
            scene.dt,
        ]
        .map(f64::to_bits),
        integrator: scene.integrator,
    }
}

/// The key of the computation `critical_dt_background` has in flight, if any.
static IN_FLIGHT: Mutex<Option<CacheKey>> = Mutex::new(None);

/// PHYSICS.md's cheap bound, ω_max² ≤ maxᵢ (2/mᵢ) Σ_{springs at i} k, as the undamped step 2/ω:
/// never larger than the true limit, and instant, so it stands in while `critical_dt` runs.
/// Infinite for a cloth whose free points have no spring.
pub fn cheap_critical_dt(cloth: &Cloth, scene: &Scene) -> f64 {
    let s = &cloth.springs;
    let mut k_sum = vec![0.0_f64; cloth.point_count()];
    for e in (0..s.len()).filter(|&e| s.alive()[e]) {
        let k = spring_k(cloth, scene, e);
        k_sum[s.a()[e] as usize] += k;
        k_sum[s.b()[e] as usize] += k;
    }
    let max_k = k_sum
        .iter()
        .zip(&cloth.pinned)
        .filter(|(_, &pinned)| !pinned)
        .map(|(&k, _)| k)
        .fold(0.0, f64::max);
    let w2 = 2.0 * max_k / scene.point_mass;
    if w2 > 0.0 {
        2.0 / w2.sqrt()
    } else {
        f64::INFINITY
    }
}

/// `critical_dt_cached` without waiting: the answer when it is known, otherwise None while a
/// worker thread computes it (the terminal UI shows its cheap bound meanwhile, so a frame never
/// waits on the power iteration).
pub fn critical_dt_background(cloth: &Cloth, scene: &Scene) -> Option<CriticalStep> {
    let key = cache_key(cloth, scene);
    {
        let cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((k, v)) = cache.as_ref() {
            if *k == key {
                return Some(*v);
            }
        }
    }
    let mut flight = IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner());
    if flight.as_ref() != Some(&key) {
        *flight = Some(key.clone());
        let (cloth, scene) = (cloth.clone(), scene.clone());
        std::thread::spawn(move || {
            let v = critical_dt(&cloth, &scene);
            *CACHE.lock().unwrap_or_else(|e| e.into_inner()) = Some((key, v));
        });
    }
    None
}
