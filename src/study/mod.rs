//! Speed against accuracy: runs of one lab with any method and step, compared against a
//! reference solution (work-precision), explicit stability limits, the tuner built on both, and
//! the trimmer that asks the same of the model (grid resolution, spring families, self-collision).
//!
//! Every run here keeps the lab's model fixed while the step changes: the per-step damping
//! percentage is rescaled to the same drag rate (`integrate::damping_percent_for`), Provot's pass
//! is off unless asked for (it is a projection, not physics), and Verlet starts from a consistent
//! history x₋₁ = x₀ − h·v₀ + ½h²·a₀ so that it shows its second order.

pub mod chart;
pub mod precision;
pub mod refine;
pub mod resample;
pub mod stability;
pub mod trim;
pub mod tune;

use std::time::Instant;

use glam::DVec3;

use crate::lab::{Integrator, Lab};
use crate::sim::integrate::{self, ForceScratch};
use crate::sim::run::Run;

/// How the study runs a lab.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// simulated seconds
    pub until: f64,
    /// frames compared along the way (the last one is the end time)
    pub samples: usize,
    /// keep Provot's pass on (off by default)
    pub provot: bool,
    /// VBD sweeps per step (0: the lab's `sim.iterations`)
    pub vbd_iterations: u32,
    /// XPBD substeps per step (0: the lab's `sim.substeps`)
    pub substeps: u32,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            until: 0.5,
            samples: 10,
            provot: false,
            vbd_iterations: 0,
            substeps: 0,
        }
    }
}

/// What one run of a method at a step produced.
#[derive(Clone, Debug)]
pub struct Trajectory {
    pub method: Integrator,
    /// the step actually used: the asked step shrunk so that every sample time is a whole
    /// number of steps
    pub dt: f64,
    pub steps: u64,
    /// positions at each sample time (the last at the end time); empty once exploded
    pub frames: Vec<Vec<DVec3>>,
    /// per sample: broken springs, lowest point, max strain (for scenes compared by statistics)
    pub stats: Vec<[f64; 3]>,
    /// wall seconds of the stepping alone
    pub wall_s: f64,
    /// why the run stopped making sense, if it did
    pub exploded: Option<String>,
}

/// Whether a lab has contact or tearing, so runs are compared by statistics, not trajectories.
pub fn compared_by_statistics(lab: &Lab) -> bool {
    !lab.colliders.is_empty() || lab.self_collision.enabled || lab.tear.enabled
}

/// The number of steps for `dt` over `until` in `samples` equal frames, and the step it gives.
pub fn steps_for(dt: f64, until: f64, samples: usize) -> (u64, f64) {
    let samples = samples.max(1) as u64;
    let per = ((until / samples as f64) / dt * (1.0 - 1e-12))
        .ceil()
        .max(1.0) as u64;
    let steps = per * samples;
    (steps, until / steps as f64)
}

/// A run of `lab` with `method` at `dt`, its model kept (see the module doc), ready to step.
pub fn prepare(lab: &Lab, method: Integrator, dt: f64, opts: &Options) -> Run {
    let mut run = Run::new(lab);
    let lab_dt = lab.sim.dt();
    let scene = &mut run.scene;
    scene.integrator = method;
    scene.damping_percent = integrate::damping_percent_for(lab.cloth.damping, lab_dt, dt);
    scene.dt = dt;
    if !opts.provot {
        scene.provot = None;
    }
    if opts.vbd_iterations != 0 {
        scene.iterations = opts.vbd_iterations;
    }
    if opts.substeps != 0 {
        scene.substeps = opts.substeps;
    }
    if method == Integrator::Verlet {
        let mut f = Vec::new();
        integrate::forces_at(
            &run.cloth,
            &run.scene,
            0.0,
            true,
            &mut ForceScratch::default(),
            &mut f,
        );
        let m = run.scene.point_mass;
        // one point across four parallel arrays
        #[allow(clippy::needless_range_loop)]
        for k in 0..run.cloth.point_count() {
            if !run.cloth.pinned[k] {
                run.cloth.prev[k] =
                    run.cloth.pos[k] - run.cloth.vel[k] * dt + f[k] * (0.5 * dt * dt / m);
            }
        }
    }
    run
}

/// The steps of the lab's frame at step `dt`: a study run's `steps_per_frame`, not its sample
/// interval's, because self-collision spreads its push over a frame's steps (`apply_pushes`), so
/// the push per second stays the lab's at any step.
pub fn lab_frame_steps(lab: &Lab, dt: f64) -> u32 {
    (1.0 / (lab.sim.fps * dt))
        .round()
        .clamp(1.0, u32::MAX as f64) as u32
}

/// Runs `lab` with `method` at (about) `dt` to `opts.until`, recording every sample frame.
pub fn trajectory(lab: &Lab, method: Integrator, dt: f64, opts: &Options) -> Trajectory {
    let (steps, dt) = steps_for(dt, opts.until, opts.samples);
    let mut run = prepare(lab, method, dt, opts);
    let per = steps / opts.samples.max(1) as u64;
    run.scene.steps_per_frame = lab_frame_steps(lab, dt);
    let mut frames = Vec::with_capacity(opts.samples);
    let mut stats = Vec::with_capacity(opts.samples);
    let mut exploded = None;
    let started = Instant::now();
    'outer: for _ in 0..opts.samples.max(1) {
        for _ in 0..per {
            run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
            if let Some(d) = &run.stats.diverged {
                exploded = Some(d.reason.clone());
                break 'outer;
            }
        }
        run.stepper.publish(&run.cloth, &run.scene, &mut run.stats);
        if let Some(d) = &run.stats.diverged {
            exploded = Some(d.reason.clone());
            break;
        }
        frames.push(run.cloth.pos.clone());
        stats.push([
            run.stats.spring_breaks as f64,
            run.stats.min_y,
            run.stats.max_strain,
        ]);
    }
    let wall_s = started.elapsed().as_secs_f64();
    if exploded.is_some() {
        frames.clear();
    }
    Trajectory {
        method,
        dt,
        steps,
        frames,
        stats,
        wall_s,
        exploded,
    }
}

/// The size errors are relative to: the diagonal of the cloth's rectangle.
pub fn cloth_size(lab: &Lab) -> f64 {
    lab.cloth.width.hypot(lab.cloth.height)
}

/// RMS distance of all points between two frames, relative to `size`.
pub fn rms_error(a: &[DVec3], b: &[DVec3], size: f64) -> f64 {
    if a.is_empty() || a.len() != b.len() {
        return f64::INFINITY;
    }
    let sum: f64 = a.iter().zip(b).map(|(x, y)| x.distance_squared(*y)).sum();
    (sum / a.len() as f64).sqrt() / size
}

/// Errors of `run` against `reference`: (at the end time, max over the sampled frames). For
/// scenes with contact or tearing, the statistics (broken springs as a fraction of all springs,
/// lowest point and max strain relative to the cloth size and 1) stand in for the positions.
pub fn errors(
    run: &Trajectory,
    reference: &Trajectory,
    by_statistics: bool,
    size: f64,
    springs: f64,
) -> (f64, f64) {
    if run.exploded.is_some() || reference.frames.len() != run.frames.len() {
        return (f64::INFINITY, f64::INFINITY);
    }
    let per_frame: Vec<f64> = (0..run.frames.len())
        .map(|i| {
            if by_statistics {
                let (a, b) = (run.stats[i], reference.stats[i]);
                let d = [
                    (a[0] - b[0]) / springs.max(1.0),
                    (a[1] - b[1]) / size,
                    a[2] - b[2],
                ];
                (d.iter().map(|x| x * x).sum::<f64>() / 3.0).sqrt()
            } else {
                rms_error(&run.frames[i], &reference.frames[i], size)
            }
        })
        .collect();
    let end = per_frame.last().copied().unwrap_or(f64::INFINITY);
    let max = per_frame.iter().copied().fold(0.0, f64::max);
    (end, max)
}

/// Studies run on a pool of exactly the threads asked for, so costs are comparable.
pub use crate::sim::par::with_threads;
