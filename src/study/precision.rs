//! The work-precision study: every method at every step against an RK4 reference at a much smaller
//! step, with the reference's own accuracy measured (against itself at half its step) and kept
//! below the smallest error shown.

use serde::Serialize;

use super::{cloth_size, compared_by_statistics, errors, trajectory, Options, Trajectory};
use crate::lab::{Integrator, Lab};
use crate::out::num::fmt_num;
use crate::out::progress::Progress;

/// One method at one step.
#[derive(Clone, Debug, Serialize)]
pub struct Point {
    pub method: &'static str,
    /// s, the step used
    pub dt: f64,
    pub steps: u64,
    /// RMS point distance from the reference at the end time, relative to the cloth size
    pub error: f64,
    /// the same, the largest over the sampled frames
    pub error_frames: f64,
    /// wall seconds per simulated second, the least over the repeats
    pub cost: f64,
    pub exploded: bool,
    /// why it exploded
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// The reference solution and its own accuracy.
#[derive(Clone, Debug, Serialize)]
pub struct Reference {
    pub method: &'static str,
    pub dt: f64,
    /// its error estimate: distance from the same method at half its step (end time / frames)
    pub error: f64,
    pub error_frames: f64,
}

/// The whole study.
#[derive(Clone, Debug, Serialize)]
pub struct Study {
    pub points: Vec<Point>,
    pub reference: Reference,
    pub threads: usize,
    pub until: f64,
    pub samples: usize,
    pub provot: bool,
    /// compared by statistics (contact or tearing), not trajectories
    pub by_statistics: bool,
    /// the smallest error of a run that did not explode
    pub min_error: f64,
    /// whether the reference's error estimate is below `min_error`
    pub reference_ok: bool,
}

/// How many times the reference step may be halved to get below the smallest error.
const REFINE: usize = 3;

/// Runs the study (the caller picks the thread pool; `threads` is only reported).
pub fn study(
    lab: &Lab,
    methods: &[Integrator],
    dts: &[f64],
    opts: &Options,
    repeats: usize,
    threads: usize,
) -> Study {
    let hidden = Progress::hidden();
    study_with_progress(lab, methods, dts, opts, repeats, threads, &hidden)
}

/// [`study`], ticking `progress` once per method and step and once per reference run.
pub fn study_with_progress(
    lab: &Lab,
    methods: &[Integrator],
    dts: &[f64],
    opts: &Options,
    repeats: usize,
    threads: usize,
    progress: &Progress,
) -> Study {
    let size = cloth_size(lab);
    let by_stats = compared_by_statistics(lab);
    // the reference's two runs per try are counted as they come
    let mut total = (methods.len() * dts.len() + 2) as u64;
    progress.set_total(total);
    let mut runs: Vec<(Trajectory, f64)> = Vec::new();
    for &m in methods {
        for &dt in dts {
            progress.set_message(format!("{} dt {} s", m.name(), fmt_num(dt)));
            let mut best: Option<Trajectory> = None;
            for _ in 0..repeats.max(1) {
                let t = trajectory(lab, m, dt, opts);
                let better = best.as_ref().is_none_or(|b| t.wall_s < b.wall_s);
                let stop = t.exploded.is_some();
                if better {
                    best = Some(t);
                }
                if stop {
                    break;
                }
            }
            let t = best.expect("at least one repeat");
            let cost = t.wall_s / opts.until;
            runs.push((t, cost));
            progress.tick();
        }
    }
    let springs = runs
        .first()
        .map(|_| crate::sim::build::build_cloth(lab).springs.len() as f64)
        .unwrap_or(1.0);
    let smallest = dts.iter().copied().fold(f64::INFINITY, f64::min);
    let mut ref_dt = smallest / 8.0;
    let mut refs = 0;
    loop {
        progress.set_message(format!("reference rk4 dt {} s", fmt_num(ref_dt / 2.0)));
        let coarse = trajectory(lab, Integrator::Rk4, ref_dt, opts);
        progress.tick();
        let fine = trajectory(lab, Integrator::Rk4, ref_dt / 2.0, opts);
        progress.tick();
        let (re, rf) = errors(&coarse, &fine, by_stats, size, springs);
        let (points, min_error) = score(
            runs.iter().map(|(t, cost)| (t, *cost)),
            &fine,
            by_stats,
            size,
            springs,
        );
        let ok = re.is_finite() && re < min_error;
        refs += 1;
        if ok || refs > REFINE || by_stats {
            return Study {
                points,
                reference: Reference {
                    method: Integrator::Rk4.name(),
                    dt: fine.dt,
                    error: re,
                    error_frames: rf,
                },
                threads,
                until: opts.until,
                samples: opts.samples,
                provot: opts.provot,
                by_statistics: by_stats,
                min_error,
                reference_ok: ok,
            };
        }
        ref_dt /= 2.0;
        total += 2;
        progress.set_total(total);
    }
}

/// Each run's point against the reference `fine` (cost in wall seconds per simulated second), and
/// the smallest error of a run that did not explode (infinite when there is none): the number
/// the reference's own error must stay below.
pub fn score<'a>(
    runs: impl IntoIterator<Item = (&'a Trajectory, f64)>,
    fine: &Trajectory,
    by_stats: bool,
    size: f64,
    springs: f64,
) -> (Vec<Point>, f64) {
    let points: Vec<Point> = runs
        .into_iter()
        .map(|(t, cost)| {
            let (e, ef) = errors(t, fine, by_stats, size, springs);
            Point {
                method: t.method.name(),
                dt: t.dt,
                steps: t.steps,
                error: e,
                error_frames: ef,
                cost,
                exploded: t.exploded.is_some(),
                reason: t.exploded.clone(),
            }
        })
        .collect();
    let min_error = points
        .iter()
        .filter(|p| !p.exploded && p.error > 0.0)
        .map(|p| p.error)
        .fold(f64::INFINITY, f64::min);
    (points, min_error)
}

/// The study as CSV: a header, then one line per method and step.
pub fn to_csv(s: &Study) -> String {
    let mut out = String::from("method,dt,steps,error,error_frames,cost,exploded\n");
    for p in &s.points {
        out.push_str(&format!(
            "{},{:e},{},{:e},{:e},{:e},{}\n",
            p.method, p.dt, p.steps, p.error, p.error_frames, p.cost, p.exploded
        ));
    }
    out
}

/// Measured convergence order between consecutive steps of one method: log(e₁/e₂)/log(dt₁/dt₂).
pub fn orders(points: &[Point], method: &str) -> Vec<f64> {
    let mine: Vec<&Point> = points
        .iter()
        .filter(|p| p.method == method && !p.exploded)
        .collect();
    mine.windows(2)
        .map(|w| (w[0].error / w[1].error).ln() / (w[0].dt / w[1].dt).ln())
        .collect()
}
