//! The tuner: the cheapest method, step (dt = 1/(fps·steps_per_frame)) and substeps or iterations
//! that meet an error tolerance on a lab.
//!
//! It measures only what it needs: the RK4 reference is refined by halving until its own error
//! estimate is a tenth of the tolerance (not below every error a chart would show), each setting
//! of a method is tried from its coarsest step up and stops at the first step within the
//! tolerance (finer ones only cost more), and a run is skipped once its predicted cost (the
//! method's measured cost per step and substep or sweep, times the steps and substeps or sweeps
//! it would take) is no less than the cheapest run already within the tolerance: it is dominated.
//! The settings within the tolerance are then timed again and the cheapest one wins.

use serde::Serialize;

use super::precision::Reference;
use super::{cloth_size, compared_by_statistics, errors, trajectory, Options, Trajectory};
use crate::lab::{Integrator, Lab};
use crate::out::num::fmt_num;
use crate::out::progress::Progress;
use crate::sim::integrate::damping_percent_for;

/// The methods the tuner tries (RK4 is the reference, and not a contender).
pub const CANDIDATES: &[Integrator] = &[
    Integrator::Verlet,
    Integrator::SymplecticEuler,
    Integrator::ImplicitEuler,
    Integrator::Xpbd,
    Integrator::Vbd,
];

/// `sim.substeps` values tried for XPBD.
pub const XPBD_SUBSTEPS: &[u32] = &[1, 2, 4, 8];
/// `sim.iterations` values tried for VBD.
pub const VBD_ITERATIONS: &[u32] = &[2, 5, 10, 20];

/// The reference must estimate its own error below this fraction of the tolerance.
const REFERENCE_MARGIN: f64 = 0.1;
/// Runs (the search's, and more) whose least wall time is the cost of a setting within the
/// tolerance.
pub const FINALIST_REPEATS: usize = 3;
/// Halvings of the reference step before the tuner settles for the reference it has (its error
/// estimate is reported either way): RK4 at 1/32 of the lab's step is far below any tolerance on
/// a smooth scene, and each halving doubles the cost.
const REFERENCE_HALVINGS: usize = 4;
/// The same for scenes compared by statistics, whose contact and tearing events converge slowly
/// if at all.
const REFERENCE_HALVINGS_BY_STATISTICS: usize = 2;

/// What the tuner picked and the edits that put it into the lab.
#[derive(Clone, Debug, Serialize)]
pub struct Choice {
    pub method: &'static str,
    pub steps_per_frame: u32,
    /// XPBD's substeps per step (1 for the other methods)
    pub substeps: u32,
    /// VBD's sweeps per step (the lab's value for the other methods)
    pub iterations: u32,
    pub dt: f64,
    /// the larger of the end-time and the sampled-frame errors
    pub error: f64,
    pub cost: f64,
    /// the lab's damping percentage rescaled to the new step (same drag rate)
    pub damping: f64,
    /// (field, TOML value) for `lab::edit::apply_edits`
    pub edits: Vec<(String, String)>,
}

/// One setting the tuner considered, and what became of it.
#[derive(Clone, Debug, Serialize)]
pub struct Candidate {
    pub method: &'static str,
    pub steps_per_frame: u32,
    pub substeps: u32,
    pub iterations: u32,
    /// s, the step
    pub dt: f64,
    /// the larger of the end-time and the sampled-frame errors; None when not run
    pub error: Option<f64>,
    /// wall seconds per simulated second; predicted when not run
    pub cost: f64,
    /// "within", "over", "exploded" or "dominated" (not run: predicted cost >= the best's)
    pub verdict: &'static str,
}

/// Everything the tuner did: the reference, every candidate in the order tried, the choice.
#[derive(Clone, Debug, Serialize)]
pub struct Tuning {
    pub tolerance: f64,
    pub reference: Reference,
    pub candidates: Vec<Candidate>,
    pub choice: Option<Choice>,
    pub threads: usize,
    /// simulated seconds compared, a whole number of frames
    pub until: f64,
    /// sampled frames, each a whole number of the lab's frames
    pub samples: usize,
    /// compared by statistics (contact or tearing), not trajectories
    pub by_statistics: bool,
}

/// The steps_per_frame values tried: the lab's times 2^k, k = −3..=3, at least 1.
pub fn candidate_spf(lab: &Lab) -> Vec<u32> {
    let spf = lab.sim.steps_per_frame as f64;
    let mut out: Vec<u32> = (-3..=3)
        .map(|k| (spf * 2f64.powi(k)).round().max(1.0) as u32)
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}

/// The settings of a method's own knob: (substeps, iterations) pairs, cheapest first.
pub fn knobs(lab: &Lab, method: Integrator) -> Vec<(u32, u32)> {
    match method {
        Integrator::Xpbd => XPBD_SUBSTEPS
            .iter()
            .map(|&s| (s, lab.sim.iterations))
            .collect(),
        Integrator::Vbd => VBD_ITERATIONS.iter().map(|&i| (1, i)).collect(),
        _ => vec![(1, lab.sim.iterations)],
    }
}

/// `opts` with its horizon and samples on the lab's frames, so that every run at
/// dt = 1/(fps·spf) takes whole steps to each sample and runs at exactly that dt.
pub fn frame_aligned(lab: &Lab, opts: &Options) -> Options {
    let frames = (opts.until * lab.sim.fps).round().max(1.0) as usize;
    let samples = (1..=opts.samples.max(1).min(frames))
        .rev()
        .find(|s| frames.is_multiple_of(*s))
        .unwrap_or(1);
    Options {
        until: frames as f64 / lab.sim.fps,
        samples,
        ..opts.clone()
    }
}

/// `, 4 substeps` for XPBD, `, 10 iterations` for VBD, nothing for the others.
pub fn knob_text(method: Integrator, substeps: u32, iterations: u32) -> String {
    match method {
        Integrator::Xpbd => format!(", {substeps} substeps"),
        Integrator::Vbd => format!(", {iterations} iterations"),
        _ => String::new(),
    }
}

/// The work one step of a setting does, in units of the method's cheapest step.
fn work(substeps: u32, iterations: u32, method: Integrator) -> f64 {
    match method {
        Integrator::Xpbd => substeps as f64,
        Integrator::Vbd => iterations as f64,
        _ => 1.0,
    }
}

/// The reference: RK4 from half the lab's step, halved until its distance from itself at half
/// the step is below `REFERENCE_MARGIN` × `tolerance` (or the halvings run out). It ticks
/// `progress` once per run; count [`reference_runs`] for it.
pub fn reference(
    lab: &Lab,
    tolerance: f64,
    opts: &Options,
    size: f64,
    springs: f64,
    progress: &Progress,
) -> (Trajectory, Reference) {
    let by_stats = compared_by_statistics(lab);
    let mut dt = lab.sim.dt() / 2.0;
    progress.set_message(format!("reference rk4 dt {} s", fmt_num(dt)));
    let mut coarse = trajectory(lab, Integrator::Rk4, dt, opts);
    progress.tick();
    let most = reference_halvings(by_stats);
    let mut halvings = 0;
    loop {
        progress.set_message(format!("reference rk4 dt {} s", fmt_num(dt / 2.0)));
        let fine = trajectory(lab, Integrator::Rk4, dt / 2.0, opts);
        progress.tick();
        let (e, ef) = errors(&coarse, &fine, by_stats, size, springs);
        halvings += 1;
        if (e.max(ef) < REFERENCE_MARGIN * tolerance && fine.exploded.is_none()) || halvings >= most
        {
            let r = Reference {
                method: Integrator::Rk4.name(),
                dt: fine.dt,
                error: e,
                error_frames: ef,
            };
            // the halvings not needed leave the count
            progress.set_total(progress.total().saturating_sub((most - halvings) as u64));
            return (fine, r);
        }
        dt /= 2.0;
        coarse = fine;
    }
}

/// The most runs [`reference`] takes for `lab`.
pub fn reference_runs(lab: &Lab) -> u64 {
    1 + reference_halvings(compared_by_statistics(lab)) as u64
}

fn reference_halvings(by_stats: bool) -> usize {
    if by_stats {
        REFERENCE_HALVINGS_BY_STATISTICS
    } else {
        REFERENCE_HALVINGS
    }
}

/// Searches method × steps_per_frame × substeps or iterations for the cheapest setting within
/// `tolerance` (see the module doc). `threads` is only reported: the caller picks the pool.
pub fn tune(lab: &Lab, tolerance: f64, opts: &Options, threads: usize) -> Tuning {
    tune_with_progress(lab, tolerance, opts, threads, &Progress::hidden())
}

/// [`tune`], ticking `progress` once per run: its total is the most runs the search could take,
/// lowered as settings stop early or are skipped, raised by the finalists' repeats.
pub fn tune_with_progress(
    lab: &Lab,
    tolerance: f64,
    opts: &Options,
    threads: usize,
    progress: &Progress,
) -> Tuning {
    let opts = frame_aligned(lab, opts);
    let size = cloth_size(lab);
    let by_stats = compared_by_statistics(lab);
    let springs = crate::sim::build::build_cloth(lab).springs.len() as f64;
    progress.set_total(reference_runs(lab));
    let (reference_run, reference) = reference(lab, tolerance, &opts, size, springs, progress);
    let score = |t: &Trajectory| errors(t, &reference_run, by_stats, size, springs);
    let against = Against {
        reference,
        score: &score,
        cap: None,
    };
    search(lab, tolerance, &opts, threads, progress, against)
}

/// What [`search`] scores its runs against.
pub struct Against<'a> {
    pub reference: Reference,
    /// a run's (end-time, sampled-frame) errors against the reference
    pub score: &'a dyn Fn(&Trajectory) -> (f64, f64),
    /// a cost the choice must beat (trim's model at the lab's own method): a run predicted to
    /// cost no less is dominated from the start
    pub cap: Option<f64>,
}

/// The search of [`tune`] against a reference already run, so a caller may compare a changed
/// model (`trim` compares a coarser grid resampled onto the reference's). `opts` must be
/// [`frame_aligned`]; `progress` gets the search's runs added to its total.
pub fn search(
    lab: &Lab,
    tolerance: f64,
    opts: &Options,
    threads: usize,
    progress: &Progress,
    against: Against,
) -> Tuning {
    let Against {
        reference,
        score,
        cap,
    } = against;
    let opts = opts.clone();
    let by_stats = compared_by_statistics(lab);
    let spfs = candidate_spf(lab);
    let settings: usize = CANDIDATES.iter().map(|&m| knobs(lab, m).len()).sum();
    progress.set_total(progress.total() + (settings * spfs.len()) as u64);
    // runs of a setting's finer steps that the search will not take
    let skip = |from: usize| {
        progress.set_total(progress.total().saturating_sub((spfs.len() - from) as u64));
    };
    let mut candidates: Vec<Candidate> = Vec::new();
    let mut best: Option<usize> = None;
    for &method in CANDIDATES {
        // measured wall seconds per simulated second, per step per frame and unit of work
        let mut unit_cost: Option<f64> = None;
        for (substeps, iterations) in knobs(lab, method) {
            let w = work(substeps, iterations, method);
            for (k, &spf) in spfs.iter().enumerate() {
                let dt = 1.0 / (lab.sim.fps * spf as f64);
                let mut c = Candidate {
                    method: method.name(),
                    steps_per_frame: spf,
                    substeps,
                    iterations,
                    dt,
                    error: None,
                    cost: unit_cost.map_or(0.0, |u| u * spf as f64 * w),
                    verdict: "dominated",
                };
                let best_cost = match (best.map(|b| candidates[b].cost), cap) {
                    (Some(b), Some(c)) => Some(b.min(c)),
                    (b, c) => b.or(c),
                };
                if let (Some(_), Some(bc)) = (unit_cost, best_cost) {
                    if c.cost >= bc {
                        // finer steps of this setting cost more still
                        candidates.push(c);
                        skip(k);
                        break;
                    }
                }
                let o = Options {
                    substeps,
                    vbd_iterations: iterations,
                    ..opts.clone()
                };
                progress.set_message(format!(
                    "{} steps_per_frame {spf}{}",
                    method.name(),
                    knob_text(method, substeps, iterations)
                ));
                let t = trajectory(lab, method, dt, &o);
                progress.tick();
                c.cost = t.wall_s / opts.until;
                if t.exploded.is_some() {
                    c.verdict = "exploded";
                    candidates.push(c);
                    continue;
                }
                let u = c.cost / (spf as f64 * w);
                unit_cost = Some(unit_cost.map_or(u, |old: f64| old.min(u)));
                let (e, ef) = score(&t);
                c.error = Some(e.max(ef));
                let within = e.max(ef) <= tolerance;
                c.verdict = if within { "within" } else { "over" };
                candidates.push(c);
                if within {
                    let i = candidates.len() - 1;
                    if best.is_none_or(|b| candidates[i].cost < candidates[b].cost) {
                        best = Some(i);
                    }
                    skip(k + 1);
                    break;
                }
            }
        }
    }
    // the settings within the tolerance are timed again, the least of `FINALIST_REPEATS` runs,
    // so that a busy machine's noise does not pick the winner
    let finalists = candidates.iter().filter(|c| c.verdict == "within").count();
    progress.set_total(progress.total() + (finalists * (FINALIST_REPEATS - 1)) as u64);
    for c in candidates.iter_mut().filter(|c| c.verdict == "within") {
        let method = Integrator::from_name(c.method).expect("a tuner candidate");
        let o = Options {
            substeps: c.substeps,
            vbd_iterations: c.iterations,
            ..opts.clone()
        };
        for _ in 1..FINALIST_REPEATS {
            progress.set_message(format!(
                "timing {} steps_per_frame {}{} again",
                c.method,
                c.steps_per_frame,
                knob_text(method, c.substeps, c.iterations)
            ));
            let t = trajectory(lab, method, c.dt, &o);
            progress.tick();
            c.cost = c.cost.min(t.wall_s / opts.until);
        }
    }
    let best = (0..candidates.len())
        .filter(|&i| candidates[i].verdict == "within")
        .min_by(|&a, &b| candidates[a].cost.total_cmp(&candidates[b].cost));
    let choice = best.map(|b| {
        let c = &candidates[b];
        let damping = damping_percent_for(lab.cloth.damping, lab.sim.dt(), c.dt);
        let method = Integrator::from_name(c.method).expect("a tuner candidate");
        let mut edits = vec![
            ("sim.integrator".into(), format!("\"{}\"", c.method)),
            ("sim.steps_per_frame".into(), c.steps_per_frame.to_string()),
            ("cloth.damping".into(), format!("{damping:?}")),
        ];
        match method {
            Integrator::Xpbd => edits.push(("sim.substeps".into(), c.substeps.to_string())),
            Integrator::Vbd => edits.push(("sim.iterations".into(), c.iterations.to_string())),
            _ => {}
        }
        Choice {
            method: c.method,
            steps_per_frame: c.steps_per_frame,
            substeps: c.substeps,
            iterations: c.iterations,
            dt: c.dt,
            error: c.error.unwrap_or(f64::INFINITY),
            cost: c.cost,
            damping,
            edits,
        }
    });
    Tuning {
        tolerance,
        reference,
        candidates,
        choice,
        threads,
        until: opts.until,
        samples: opts.samples,
        by_statistics: by_stats,
    }
}
