//! The trimmer: which parts of a lab's model (grid resolution, spring families, self-collision,
//! spring damping) it can drop or coarsen while its result stays within an error tolerance of
//! the full model, how much each saves, and the combination that saves most.
//!
//! Every run is the lab's own method at its own step (the model changes, not the method), with
//! Provot's pass off as in every study (its projection depends on the step, so an RK4 reference
//! with it does not converge as the step is halved), compared with tune's RK4 reference of the
//! full model by tune's error measure; a coarser
//! grid's frames are resampled onto the reference's points first (`resample`). Parts within the
//! tolerance alone are combined greedily (the least error first, then the grid that saves most)
//! and each combination is run as a whole; tune's search then picks the cheapest method and step
//! for the trimmed model against the same reference, and the chosen lab is run once more: the
//! error reported for it is that run's. A lab with the pass on also gets two rows run with it
//! (as written, and its single sweep) against the same reference: reported, not combined.

use std::sync::atomic::{AtomicBool, Ordering};

use serde::Serialize;

use super::precision::Reference;
use super::resample::{comparable, grid_edits, grid_of, halved, Grid};
use super::tune::{self, frame_aligned};
use super::{cloth_size, compared_by_statistics, errors, trajectory, Options, Trajectory};
use crate::lab::{Lab, LabError};
use crate::out::progress::Progress;

/// A part of the model that can be dropped by one edit: (what the row says, field, value,
/// whether the lab has the part on). Wind and tearing are the scene, so they are not here;
/// Provot's sweeps are judged with the pass on (`provot_rows`).
pub type Drop = (&'static str, &'static str, &'static str, fn(&Lab) -> bool);

/// The most simulated seconds a trim compares unless told otherwise (the lab's `sim.duration`
/// when shorter): long enough for a dropped cloth to reach its collider (the shipped ones fall
/// 0.6 to 1 m, 0.35 to 0.45 s) and for a hanging one to swing (at 0.1 s pinned2 had fallen 5 cm
/// and every model, 4 × 4 without springs included, read within 1e-2), short enough that every
/// shipped lab trims in under a minute on one thread.
pub const DEFAULT_UNTIL_S: f64 = 1.0;

/// The simulated seconds a trim of `lab` compares by default: its `sim.duration`, at most
/// [`DEFAULT_UNTIL_S`].
pub fn default_until(lab: &Lab) -> f64 {
    lab.sim.duration.min(DEFAULT_UNTIL_S)
}

/// The droppable parts, in the order their rows are shown.
pub const DROPS: &[Drop] = &[
    ("structural springs off", "cloth.structural", "false", |l| {
        l.cloth.structural
    }),
    ("shearing springs off", "cloth.shearing", "false", |l| {
        l.cloth.shearing
    }),
    ("bending springs off", "cloth.bending", "false", |l| {
        l.cloth.bending
    }),
    (
        "self-collision off",
        "self_collision.enabled",
        "false",
        |l| l.self_collision.enabled,
    ),
    ("spring damping off", "cloth.spring_damping", "0.0", |l| {
        l.cloth.spring_damping > 0.0
    }),
];

/// Which grid lines a coarsening chain halves: along i, along j, both.
const CHAINS: [(bool, bool); 3] = [(true, false), (false, true), (true, true)];

/// What kind of row: the lab itself, a candidate, or a combination.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Part {
    AsWritten,
    Drop,
    Grid,
    /// the parts combined, the lab's method kept
    Combination,
    /// the combination with tune's method and step: what `--write` writes
    Chosen,
    /// a lab with Provot's pass on, run with it (every other row runs it off): as written, and
    /// with the single sweep; reported, never combined
    Provot,
}

/// One row of the table.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// what was changed, e.g. `grid 25×25` or `bending springs off`
    pub change: String,
    pub part: Part,
    /// (field, TOML value) that make the change, for `lab::edit::apply_edits`
    pub edits: Vec<(String, String)>,
    /// the larger of the end-time and sampled-frame errors (tune's measure); None once exploded
    pub error: Option<f64>,
    /// the same from positions even where the lab is compared by statistics
    pub trajectory_error: Option<f64>,
    /// wall seconds per simulated second; None once exploded
    pub cost: Option<f64>,
    /// the lab as written's cost over this one's; None when either exploded
    pub speedup: Option<f64>,
    /// `droppable`, `needed`, `exploded` for candidates; `within` or `over` for the lab as
    /// written and the combinations
    pub verdict: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// Everything the trimmer did.
#[derive(Clone, Debug, Serialize)]
pub struct Trim {
    pub tolerance: f64,
    pub reference: Reference,
    /// the lab as written, every candidate, then the combination and the chosen lab
    pub rows: Vec<Row>,
    /// tune's choice for the trimmed model, when it was asked for and beat the lab's method
    pub method: Option<tune::Choice>,
    pub threads: usize,
    pub until: f64,
    pub samples: usize,
    pub by_statistics: bool,
}

impl Trim {
    /// The last row: the lab `--write` writes.
    pub fn chosen(&self) -> &Row {
        self.rows
            .last()
            .expect("a trim has the lab as written at least")
    }

    /// Whether the reference is good enough to judge at the tolerance: its own error (RK4 at
    /// half its step) within it. When it is not, no verdict is certain.
    pub fn judged(&self) -> bool {
        judged(&self.reference, self.tolerance)
    }
}

fn judged(reference: &Reference, tolerance: f64) -> bool {
    reference.error.max(reference.error_frames) <= tolerance
}

/// How to trim.
#[derive(Clone, Debug)]
pub struct Settings {
    pub tolerance: f64,
    /// horizon and samples (aligned to the lab's frames), Provot's pass on or off (off: see the
    /// module doc)
    pub opts: Options,
    /// only reported: the caller picks the pool
    pub threads: usize,
    /// run tune's search for the method and step of the trimmed model
    pub method: bool,
}

/// What the trimmer reports to while it works.
pub struct Hooks<'a> {
    pub progress: &'a Progress,
    /// set to stop between runs (the result is then None)
    pub cancel: Option<&'a AtomicBool>,
    /// each row as it is finished
    pub on_row: &'a (dyn Fn(&Row) + Sync),
}

/// `lab` with `edits` applied as `--set` would.
pub fn edited(lab: &Lab, edits: &[(String, String)]) -> Result<Lab, LabError> {
    let mut out = lab.clone();
    for (path, value) in edits {
        out.set(path, value)?;
    }
    Ok(out)
}

/// The full model's reference and how a changed model's run is scored against it.
struct Judge<'a> {
    lab: &'a Lab,
    opts: Options,
    reference: Trajectory,
    by_stats: bool,
    size: f64,
    springs: f64,
    tolerance: f64,
    progress: &'a Progress,
}

impl Judge<'_> {
    /// (tune's measure, from positions) of `run` of `model` against the reference.
    fn score(&self, model: &Lab, run: &Trajectory) -> (f64, f64) {
        let springs = crate::sim::build::build_cloth(model).springs.len().max(1) as f64;
        let c = comparable(
            run,
            grid_of(model),
            grid_of(self.lab),
            self.springs / springs,
        );
        let (e, ef) = errors(&c, &self.reference, self.by_stats, self.size, self.springs);
        let (p, pf) = errors(&c, &self.reference, false, self.size, self.springs);
        (e.max(ef), p.max(pf))
    }

    /// Runs the lab with `edits` (its own method and step) and scores it.
    fn measure(&self, change: String, part: Part, edits: Vec<(String, String)>) -> Row {
        self.progress.set_message(change.clone());
        let mut row = Row {
            change,
            part,
            edits,
            error: None,
            trajectory_error: None,
            cost: None,
            speedup: None,
            verdict: "exploded",
            reason: None,
        };
        let model = match edited(self.lab, &row.edits) {
            Ok(m) => m,
            Err(e) => {
                row.verdict = "needed";
                row.reason = Some(e.to_string());
                return row;
            }
        };
        let run = trajectory(&model, model.sim.integrator, model.sim.dt(), &self.opts);
        self.progress.tick();
        if let Some(reason) = &run.exploded {
            row.reason = Some(reason.clone());
            return row;
        }
        row.cost = Some(run.wall_s / self.opts.until);
        let (e, p) = self.score(&model, &run);
        row.error = Some(e);
        row.trajectory_error = Some(p);
        let within = e <= self.tolerance;
        row.verdict = match part {
            Part::Drop | Part::Grid if within => "droppable",
            Part::Drop | Part::Grid => "needed",
            _ if within => "within",
            _ => "over",
        };
        row
    }
}

/// Trims `lab` (see the module doc); None when cancelled.
pub fn trim(lab: &Lab, settings: &Settings, hooks: &Hooks) -> Option<Trim> {
    let cancelled = || hooks.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
    let progress = hooks.progress;
    let opts = Options {
        vbd_iterations: 0,
        substeps: 0,
        ..frame_aligned(lab, &settings.opts)
    };
    let size = cloth_size(lab);
    let springs = crate::sim::build::build_cloth(lab).springs.len() as f64;
    let drops: Vec<&Drop> = DROPS.iter().filter(|d| (d.3)(lab)).collect();
    progress.set_total(tune::reference_runs(lab) + 1 + drops.len() as u64);
    let tolerance = settings.tolerance;
    let (reference_run, reference) =
        tune::reference(lab, tolerance, &opts, size, springs, progress);
    let mut judge = Judge {
        lab,
        opts: opts.clone(),
        reference: reference_run,
        by_stats: compared_by_statistics(lab),
        size,
        springs,
        tolerance,
        progress,
    };
    let mut rows: Vec<Row> = Vec::new();
    let push = |mut row: Row, rows: &mut Vec<Row>| {
        let base = rows.first().map_or(row.cost, |b: &Row| b.cost);
        row.speedup = base.zip(row.cost).map(|(b, c)| b / c);
        (hooks.on_row)(&row);
        rows.push(row);
    };
    if cancelled() {
        return None;
    }
    push(
        judge.measure("as written".into(), Part::AsWritten, vec![]),
        &mut rows,
    );
    for &&(what, field, value, _) in &drops {
        if cancelled() {
            return None;
        }
        let row = judge.measure(what.into(), Part::Drop, vec![(field.into(), value.into())]);
        push(row, &mut rows);
    }
    for (along_i, along_j) in CHAINS {
        let mut grid: Grid = grid_of(lab);
        loop {
            let next = (
                if along_i {
                    halved(grid.0)
                } else {
                    Some(grid.0)
                },
                if along_j {
                    halved(grid.1)
                } else {
                    Some(grid.1)
                },
            );
            let (Some(nx), Some(ny)) = next else { break };
            if cancelled() {
                return None;
            }
            grid = (nx, ny);
            progress.set_total(progress.total() + 1);
            let row = judge.measure(format!("grid {nx}×{ny}"), Part::Grid, grid_edits(lab, grid));
            let droppable = row.verdict == "droppable";
            push(row, &mut rows);
            if !droppable {
                break;
            }
        }
    }
    if lab.sim.provot && lab.sim.provot_sweeps != 1 {
        for row in provot_rows(&mut judge, &cancelled)? {
            push(row, &mut rows);
        }
    }
    let combination = combine(&judge, &rows, &cancelled)?;
    push(combination, &mut rows);
    let combination = rows.last().expect("just pushed").clone();
    let mut method = None;
    let mut chosen_edits = combination.edits.clone();
    // a reference whose own error is over the tolerance cannot tell a setting within it from
    // one over it: tune's search would only spend time
    if settings.method && judged(&reference, tolerance) && combination.error.is_some() {
        let model = edited(lab, &combination.edits).expect("a measured combination is valid");
        let score = |t: &Trajectory| {
            let e = judge.score(&model, t).0;
            (e, e)
        };
        // a setting no cheaper than the combination at the lab's method would not be kept
        let against = tune::Against {
            reference: reference.clone(),
            score: &score,
            cap: combination.cost,
        };
        let tuning = tune::search(
            &model,
            tolerance,
            &opts,
            settings.threads,
            progress,
            against,
        );
        let beats = |c: &tune::Choice| combination.cost.is_none_or(|own| c.cost < own);
        if let Some(c) = tuning.choice.filter(beats) {
            chosen_edits.extend(c.edits.iter().cloned());
            method = Some(c);
        }
    }
    if cancelled() {
        return None;
    }
    let chosen = if method.is_some() {
        progress.set_total(progress.total() + 1);
        judge.measure(
            "chosen (with tune's method and step)".into(),
            Part::Chosen,
            chosen_edits,
        )
    } else {
        // the combination's own run is the chosen lab's
        Row {
            change: "chosen (the lab's method and step)".into(),
            part: Part::Chosen,
            ..combination
        }
    };
    push(chosen, &mut rows);
    Some(Trim {
        tolerance,
        reference,
        rows,
        method,
        threads: settings.threads,
        until: opts.until,
        samples: opts.samples,
        by_statistics: judge.by_stats,
    })
}

/// The lab run with Provot's pass on as written, and with its single sweep, against the same
/// reference as every row: the single sweep is droppable when its own error is within the
/// tolerance. None when cancelled.
fn provot_rows(judge: &mut Judge, cancelled: &dyn Fn() -> bool) -> Option<[Row; 2]> {
    judge.progress.set_total(judge.progress.total() + 2);
    let off = judge.opts.provot;
    judge.opts.provot = true;
    let mut rows = Vec::new();
    for (change, edits) in [
        ("Provot pass on, as written", vec![]),
        (
            "Provot pass on, one sweep",
            vec![("sim.provot_sweeps".to_string(), "1".to_string())],
        ),
    ] {
        if cancelled() {
            judge.opts.provot = off;
            return None;
        }
        rows.push(judge.measure(change.into(), Part::Provot, edits));
    }
    judge.opts.provot = off;
    let [written, mut single]: [Row; 2] = rows.try_into().ok()?;
    if single.verdict == "within" || single.verdict == "over" {
        single.verdict = if single.verdict == "within" {
            "droppable"
        } else {
            "needed"
        };
    }
    Some([written, single])
}

/// The greedy combination of the droppable rows: drops by least error first, then the grid
/// that saves most, each kept when the combination run as a whole stays within the tolerance.
/// With nothing droppable it is the lab as written, measured again.
fn combine(judge: &Judge, rows: &[Row], cancelled: &dyn Fn() -> bool) -> Option<Row> {
    let droppable = |part: Part| {
        let mut v: Vec<&Row> = rows
            .iter()
            .filter(|r| r.part == part && r.verdict == "droppable")
            .collect();
        v.sort_by(|a, b| a.error.unwrap_or(0.0).total_cmp(&b.error.unwrap_or(0.0)));
        v
    };
    // the fewest points first: the saving expected, not a noisy timing
    let mut grids = droppable(Part::Grid);
    let points = |r: &Row| {
        let n = |k: &str| {
            r.edits
                .iter()
                .find(|(f, _)| f == k)
                .and_then(|(_, v)| v.parse::<usize>().ok())
                .unwrap_or(usize::MAX)
        };
        n("cloth.nx").saturating_mul(n("cloth.ny"))
    };
    grids.sort_by_key(|r| points(r));
    let mut kept: Vec<&Row> = Vec::new();
    let mut best: Option<Row> = None;
    let mut grid_kept = false;
    for candidate in droppable(Part::Drop).into_iter().chain(grids) {
        if candidate.part == Part::Grid && grid_kept {
            continue;
        }
        if cancelled() {
            return None;
        }
        let mut trial: Vec<&Row> = kept.clone();
        trial.push(candidate);
        let edits: Vec<(String, String)> = trial.iter().flat_map(|r| r.edits.clone()).collect();
        let change = trial
            .iter()
            .map(|r| r.change.as_str())
            .collect::<Vec<_>>()
            .join(", ");
        let row = if kept.is_empty() {
            // a single part's own run is already this combination's
            Row {
                change,
                part: Part::Combination,
                verdict: "within",
                ..candidate.clone()
            }
        } else {
            judge.progress.set_total(judge.progress.total() + 1);
            judge.measure(change, Part::Combination, edits)
        };
        if row.verdict == "within" {
            grid_kept |= candidate.part == Part::Grid;
            kept.push(candidate);
            best = Some(row);
        }
    }
    // nothing droppable: the lab as written's own run is the combination's
    Some(best.unwrap_or_else(|| Row {
        change: "nothing dropped".into(),
        part: Part::Combination,
        ..rows[0].clone()
    }))
}
