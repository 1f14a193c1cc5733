//! One `Stats` record per step: the side panel, `--json`, checks and charts all read it.
//!
//! Counters (steps, times, breaks, self-collision pairs, Provot sweeps) are updated every step.
//! The whole-cloth measures (strain, energies, speed, min y, pinned drift) cost a pass over every
//! point and spring, so `Stepper` computes them with [`measure`] once per frame (every
//! `steps_per_frame` steps, where it also checks for divergence) and a caller wanting them fresh at
//! another publish point calls [`measure`] itself.

use serde::Serialize;

use glam::DVec3;

use crate::sim::kernels::sums::{
    family_sums, point_sums, spring_sums, PointSums, SpringSums, LANES,
};
use crate::sim::stencil::{FamilySlots, LiveRest, Scratch, Stencil, FAMILIES};
use crate::sim::{par, Cloth, Scene};

/// Wall time spent in each stage of the step pipeline, seconds, summed over all steps.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct StageTimes {
    pub forces: f64,
    pub integrate: f64,
    /// finding self-collision's pairs: checking the Verlet list, remaking it through the spatial
    /// hash when points have moved too far
    pub hash: f64,
    /// testing the listed pairs and applying their pushes
    pub self_collide: f64,
    pub collide: f64,
    pub constraints: f64,
    pub tear: f64,
}

impl StageTimes {
    /// Stage by stage, `f(this stage's time, the same stage's in other)`: e.g. the time a
    /// stretch of steps took per step, from the sums before and after it.
    pub fn zip_with(&self, other: &StageTimes, f: impl Fn(f64, f64) -> f64) -> StageTimes {
        StageTimes {
            forces: f(self.forces, other.forces),
            integrate: f(self.integrate, other.integrate),
            hash: f(self.hash, other.hash),
            self_collide: f(self.self_collide, other.self_collide),
            collide: f(self.collide, other.collide),
            constraints: f(self.constraints, other.constraints),
            tear: f(self.tear, other.tear),
        }
    }
}

/// Why and when a run stopped making sense.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Divergence {
    pub step: u64,
    pub time_s: f64,
    /// e.g. "non-finite position at point 17" or "kinetic energy grew 1e6 ×"
    pub reason: String,
}

/// Statistics after the latest step (counters are cumulative since the start or last reset).
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct Stats {
    pub steps: u64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    pub stage: StageTimes,
    pub points: usize,
    pub springs: usize,
    pub active_springs: usize,
    pub spring_breaks: usize,
    /// structural, shearing, bending
    pub spring_breaks_by_kind: [usize; 3],
    /// (step, spring index) of the most recent break
    pub last_break: Option<(u64, usize)>,
    pub self_collision_pairs: usize,
    pub self_collision_pairs_peak: usize,
    /// max over springs of (length − rest) / rest
    pub max_strain: f64,
    /// J, from the per-step velocities (what the integrator carries into the next step)
    pub kinetic_energy: f64,
    /// J, from each point's displacement over the latest frame divided by the frame's time: real
    /// motion, blind to back-and-forth jitter within the frame (0 before the first frame)
    pub kinetic_energy_frame: f64,
    /// J: gravity (relative to y = 0) + elastic
    pub potential_energy: f64,
    /// m/s
    pub max_speed: f64,
    /// m
    pub min_y: f64,
    /// m, max distance of a pinned point from where it was pinned
    pub pinned_drift: f64,
    pub diverged: Option<Divergence>,
    /// J, the elastic part of `potential_energy`
    pub elastic_energy: f64,
    /// Provot sweeps in the latest step, and the most in any step
    pub provot_sweeps: u32,
    pub provot_sweeps_max: u32,
    /// steps whose Provot pass ended with a spring over the bound (only possible when a step
    /// started outside it, e.g. after the limit was lowered live)
    pub provot_cap_hits: u64,
    /// Provot sweeps summed over all steps (mean = total / steps)
    pub provot_sweeps_total: u64,
    /// springs the Provot pass checked, summed over all steps (a full sweep checks each once)
    pub provot_spring_checks_total: u64,
    /// springs the Provot pass found over the bound and shortened, summed over all steps
    pub provot_fixes_total: u64,
    /// steps whose sweeps hit their cap and the exact blend towards the start of the step finished
    pub provot_fallbacks: u64,
    /// the smallest blend factor t a fallback used (None when none ran; 0 undoes a whole step)
    pub provot_fallback_t_min: Option<f64>,
    /// J: the most kinetic energy the run may reach at its current time before it counts as
    /// diverged (set from the initial state at the first step)
    pub energy_bound: f64,
    #[serde(skip)]
    pub(crate) budget: EnergyBudget,
    /// `measure` saw only finite positions and velocities (false: not, or not measured), so
    /// `divergence` need not look for the first non-finite one
    #[serde(skip)]
    pub(crate) all_finite: bool,
}

/// ½ · `point_mass` · Σ |(pos − start) / interval|² over the points: the kinetic energy of the
/// motion from `start` to `pos` in `interval` seconds (0 when the interval is not positive).
pub fn frame_kinetic_energy(start: &[DVec3], pos: &[DVec3], point_mass: f64, interval: f64) -> f64 {
    assert_eq!(start.len(), pos.len(), "positions of one cloth");
    if interval <= 0.0 {
        return 0.0;
    }
    let moved: f64 = start
        .iter()
        .zip(pos)
        .map(|(a, b)| (*b - *a).length_squared())
        .sum();
    0.5 * point_mass * moved / (interval * interval)
}

/// What can feed kinetic energy: the initial total energy (kinetic + gravity + elastic), plus
/// what wind may have added. Damping, friction and Provot only remove energy, so an honest run has
/// KE ≤ E0 − gravity PE(now) + wind work; an explicit blow-up passes any such margin.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct EnergyBudget {
    pub e0_j: f64,
    pub wind_force_n: f64,
    pub mass_kg: f64,
    /// J: a floor so rounding on tiny cloths is never a divergence
    pub floor_j: f64,
}

/// How far above the budget kinetic energy may go before the run counts as diverged.
const DIVERGENCE_MARGIN: f64 = 2.0;

impl EnergyBudget {
    pub fn at_start(cloth: &Cloth, scene: &Scene, stats: &Stats) -> Self {
        let mass_kg = scene.point_mass * cloth.point_count() as f64;
        let (lo, hi) = cloth.pos.iter().fold(
            (
                glam::DVec3::splat(f64::INFINITY),
                glam::DVec3::splat(f64::NEG_INFINITY),
            ),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        );
        let extent = if cloth.pos.is_empty() {
            0.0
        } else {
            (hi - lo).length()
        };
        // wind on a triangle is at most strength · |n| = strength · 2 · area; allow the cloth to
        // stretch to twice its size in each direction
        let tri_area = 0.5 * extent * extent / (cloth.nx * cloth.ny).max(1) as f64;
        let area = cloth.triangles().len() as f64 * tri_area;
        let wind_force_n = scene.wind.unwrap_or(0.0).abs() * 2.0 * area * 4.0;
        EnergyBudget {
            e0_j: stats.kinetic_energy + stats.potential_energy,
            wind_force_n,
            mass_kg,
            floor_j: 0.01 + 1e-3 * mass_kg * scene.gravity.length(),
        }
    }

    /// The largest kinetic energy explainable after `t` seconds with gravity PE `gravity_pe` now.
    pub fn bound(&self, t: f64, gravity_pe: f64) -> f64 {
        let wind = if self.mass_kg > 0.0 {
            (self.wind_force_n * t).powi(2) / (2.0 * self.mass_kg)
        } else {
            0.0
        };
        DIVERGENCE_MARGIN * (self.e0_j - gravity_pe + wind).max(0.0) + self.floor_j
    }
}

/// Fills the whole-cloth measures of `stats` from the current state (one pass over points and
/// springs; it builds the stencil layout and its live rest lengths afresh, where [`measure_with`]
/// reuses them).
pub fn measure(cloth: &Cloth, scene: &Scene, stats: &mut Stats) {
    measure_with(cloth, scene, stats, &mut Scratch::default());
}

/// [`measure`] with the stencil layout and its live rest lengths kept between calls (the `Stepper` passes its
/// force kernel's; they are refreshed here when a spring tore since): no allocation once warm.
pub fn measure_with(cloth: &Cloth, scene: &Scene, stats: &mut Stats, layout: &mut Scratch) {
    let m = scene.point_mass;
    let points = |h: usize| point_half(&cloth.pos, &cloth.vel, scene.gravity, h);
    let mut drift = 0.0f64;
    for k in (0..cloth.point_count()).filter(|&k| cloth.pinned[k]) {
        drift = drift.max(cloth.pos[k].distance(cloth.rest_pos[k]));
    }
    let s = &cloth.springs;
    let k_of = crate::sim::SpringKind::ALL.map(|kind| scene.spring_k(kind));
    let (p, e) = match layout.stencil(s) {
        Some(st) => {
            let st = &*st;
            layout.live.refresh(st, s);
            let live = &layout.live;
            // each half of the points with one half of the families, so the point sums are not
            // a serial part of the frame on two threads
            let half = |h: usize| (points(h), stencil_half(&cloth.pos, st, live, k_of, h));
            let ((p0, e0), (p1, e1)) = if cloth.pos.len() * FAMILIES > SPRINGS_PER_PIECE {
                par::join(|| half(0), || half(1))
            } else {
                (half(0), half(1))
            };
            (p0.then(p1), e0.then(e1))
        }
        None => (
            points(0).then(points(1)),
            spring_sums_split(&cloth.pos, s, 0..s.len(), k_of),
        ),
    };
    stats.points = cloth.point_count();
    stats.springs = s.len();
    stats.active_springs = e.active;
    stats.kinetic_energy = 0.5 * m * p.v2;
    stats.elastic_energy = e.elastic_j;
    let grav = -m * p.g_dot_x;
    stats.potential_energy = grav + stats.elastic_energy;
    stats.max_speed = p.max_v2.sqrt();
    stats.min_y = if p.min_y.is_finite() { p.min_y } else { 0.0 };
    stats.pinned_drift = drift;
    // a finite sum can still hide a non-finite coordinate only if it is NaN or infinite itself;
    // an overflowing sum of finite ones just makes `divergence` look
    stats.all_finite = p.coordinates.is_finite();
    stats.max_strain = e.strain();
    stats.energy_bound = stats.budget.bound(stats.sim_time_s, grav);
}

/// [`point_sums`] over half the points (`h` = 0: the first, 1: the rest, split at a multiple of
/// [`LANES`] by the count alone); `measure_with` adds the halves in that order.
fn point_half(pos: &[DVec3], vel: &[DVec3], g: DVec3, h: usize) -> PointSums {
    let n = pos.len().min(vel.len());
    let mid = (n / 2).next_multiple_of(LANES).min(n);
    let r = if h == 0 { 0..mid } else { mid..n };
    point_sums(&pos[r.clone()], &vel[r], g)
}

/// Springs summed in one piece at most: longer lists are split in halves (at a multiple of
/// [`LANES`], by length alone) summed apart, on two threads where there are two, and added in
/// order, so the bits are the same on any thread count (a long list summed serially holds up a
/// two-thread step).
const SPRINGS_PER_PIECE: usize = 16_384;

/// [`spring_sums`] over the springs `range` of `s`, split as [`SPRINGS_PER_PIECE`] says.
fn spring_sums_split(
    pos: &[DVec3],
    s: &crate::sim::Springs,
    range: std::ops::Range<usize>,
    k_of: [f64; 3],
) -> SpringSums {
    let n = range.len();
    if n <= SPRINGS_PER_PIECE {
        let r = range;
        return spring_sums(
            pos,
            &s.a()[r.clone()],
            &s.b()[r.clone()],
            &s.rest()[r.clone()],
            &s.kind()[r.clone()],
            &s.alive()[r],
            k_of,
        );
    }
    let mid = range.start + (n / 2).next_multiple_of(LANES);
    let (first, second) = par::join(
        || spring_sums_split(pos, s, range.start..mid, k_of),
        || spring_sums_split(pos, s, mid..range.end, k_of),
    );
    first.then(second)
}

/// The spring sums of half the families (`h` = 0: the first three present, 1: the rest) of a
/// cloth on the stencil's grid, family by family over contiguous slots: both ends' positions
/// stream in order instead of being gathered as [`spring_sums`] does. `measure_with` sums the two halves apart (on two
/// threads where there are two and the grid is large) and adds them in that order, so the bits
/// are the same on any thread count.
fn stencil_half(
    pos: &[DVec3],
    st: &Stencil,
    live: &LiveRest,
    k_of: [f64; 3],
    h: usize,
) -> SpringSums {
    let mut present = st.families(live);
    let families: [Option<FamilySlots>; FAMILIES] = std::array::from_fn(|_| present.next());
    let (first, second) = families.split_at(FAMILIES / 2);
    let half = if h == 0 { first } else { second };
    half.iter().flatten().fold(SpringSums::NONE, |sum, f| {
        let k = k_of[f.kind as usize];
        sum.then(family_sums(pos, f.offset, f.first, f.rest_live, k))
    })
}

/// Why the current state makes no sense, if it does not: a non-finite position or velocity, or
/// kinetic energy beyond the budget (needs `measure` first).
pub fn divergence(cloth: &Cloth, stats: &Stats) -> Option<String> {
    let nonfinite = |k: &usize| !cloth.pos[*k].is_finite() || !cloth.vel[*k].is_finite();
    let first = match stats.all_finite {
        true => None,
        false => (0..cloth.point_count()).find(nonfinite),
    };
    if let Some(k) = first {
        return Some(format!("non-finite position or velocity at point {k}"));
    }
    if !stats.kinetic_energy.is_finite() || stats.kinetic_energy > stats.energy_bound {
        return Some(format!(
            "kinetic energy {:.3e} J exceeds {:.3e} J, more than gravity, wind and the initial \
             energy can explain",
            stats.kinetic_energy, stats.energy_bound
        ));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::Lab;
    use crate::sim::build::{build_cloth, SplitMix64};

    #[test]
    fn the_frame_energy_of_a_uniform_motion_is_half_the_mass_times_the_speed_squared() {
        // 12 points of 0.25 kg each moving (3, 0, 4) m/s for 1/90 s: ½ · 3 kg · 25 m²/s²
        let start: Vec<DVec3> = (0..12).map(|k| DVec3::new(k as f64, 0.5, -1.0)).collect();
        let dt = 1.0 / 90.0;
        let pos: Vec<DVec3> = start
            .iter()
            .map(|p| *p + DVec3::new(3.0, 0.0, 4.0) * dt)
            .collect();
        let ke = frame_kinetic_energy(&start, &pos, 0.25, dt);
        assert!((ke - 37.5).abs() < 1e-9, "{ke}");
        assert_eq!(frame_kinetic_energy(&start, &start, 0.25, dt), 0.0);
        assert_eq!(frame_kinetic_energy(&start, &pos, 0.25, 0.0), 0.0);
    }

    /// A 70 × 70 cloth (28,702 springs, so the sums run in two pieces) stretched unevenly,
    /// moving, with every 17th spring torn; `stencil` false drops the stencil, so the sums take
    /// the gathering path.
    fn jostled(stencil: bool) -> (Cloth, Scene) {
        let mut lab = Lab::default();
        (lab.cloth.nx, lab.cloth.ny) = (70, 70);
        let scene = Scene::from_lab(&lab);
        let mut cloth = build_cloth(&lab);
        let mut rng = SplitMix64(5);
        for p in 0..cloth.point_count() {
            let jitter = DVec3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            );
            cloth.pos[p] += jitter * 0.004;
            cloth.vel[p] = jitter;
        }
        for k in (0..cloth.springs.len()).step_by(17) {
            cloth.springs.kill(k);
        }
        if !stencil {
            cloth.springs.drop_stencil();
        }
        (cloth, scene)
    }

    #[test]
    fn a_non_finite_point_is_named_after_measuring_and_a_finite_cloth_is_not_diverged() {
        let (mut cloth, scene) = jostled(true);
        let mut stats = Stats::default();
        measure(&cloth, &scene, &mut stats);
        stats.energy_bound = f64::INFINITY;
        assert!(stats.all_finite);
        assert_eq!(divergence(&cloth, &stats), None);
        for (k, bad) in [(1234, f64::NAN), (77, f64::INFINITY)] {
            let p = cloth.vel[k];
            cloth.vel[k].z = bad;
            measure(&cloth, &scene, &mut stats);
            assert!(!stats.all_finite);
            assert_eq!(
                divergence(&cloth, &stats).as_deref(),
                Some(format!("non-finite position or velocity at point {k}").as_str())
            );
            cloth.vel[k] = p;
        }
        // never measured: the scan runs anyway
        cloth.pos[9].x = f64::NEG_INFINITY;
        let unmeasured = Stats::default();
        assert_eq!(
            divergence(&cloth, &unmeasured).as_deref(),
            Some("non-finite position or velocity at point 9")
        );
    }

    #[test]
    fn the_spring_sums_match_a_plain_loop_and_not_the_thread_count() {
        for stencil in [true, false] {
            let (cloth, scene) = jostled(stencil);
            assert_eq!(
                crate::sim::stencil::Stencil::of_springs(&cloth.springs).is_some(),
                stencil
            );
            assert!(
                cloth.springs.len() > SPRINGS_PER_PIECE,
                "the sums are split"
            );
            let on = |threads: usize| {
                crate::sim::par::with_threads(threads, || {
                    let mut stats = Stats::default();
                    measure(&cloth, &scene, &mut stats);
                    stats
                })
                .unwrap()
            };
            let (one, two) = (on(1), on(2));
            for (a, b) in [
                (one.elastic_energy, two.elastic_energy),
                (one.max_strain, two.max_strain),
                (one.kinetic_energy, two.kinetic_energy),
            ] {
                assert_eq!(a.to_bits(), b.to_bits(), "{a} vs {b} (stencil {stencil})");
            }

            let s = &cloth.springs;
            let (mut energy, mut strain, mut active) = (0.0, 0.0f64, 0);
            for k in (0..s.len()).filter(|&k| s.alive()[k]) {
                let ends = (cloth.pos[s.a()[k] as usize], cloth.pos[s.b()[k] as usize]);
                let stretch = ends.0.distance(ends.1) - s.rest()[k];
                energy += crate::sim::model::spring_energy(scene.spring_k(s.kind()[k]), stretch);
                strain = strain.max(stretch / s.rest()[k]);
                active += 1;
            }
            assert_eq!(one.active_springs, active, "stencil {stencil}");
            assert!(strain > 0.05, "the jitter stretches some spring: {strain}");
            // the largest strain is one spring's own quotient, however the springs were compared
            assert_eq!(one.max_strain, strain, "stencil {stencil}");
            let e = one.elastic_energy;
            assert!(
                (e - energy).abs() <= 1e-12 * energy,
                "{e} vs {energy} (stencil {stencil})"
            );
        }
    }
}
