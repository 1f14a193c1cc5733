//! One headless simulation per lab, judging each check at its time: seconds, or the moment the
//! cloth comes to rest. A diverged run stops there; later checks are judged against the divergence.

use serde::Serialize;

use super::stability::likely_cause;
use super::{lookup, record, rest_threshold, Expectation, ParsedCheck, REST_WINDOW};
use crate::lab::Lab;
use crate::out::num::fmt_num;
use crate::sim::run::Run;
use crate::sim::{Cloth, Divergence, Stats};

/// Default most steps one lab's checks may run; `CLOTHLAB_MAX_STEPS` raises it.
pub const DEFAULT_MAX_STEPS: u64 = 2_000_000;

/// The step limit in force: `CLOTHLAB_MAX_STEPS` or [`DEFAULT_MAX_STEPS`].
pub fn max_steps() -> u64 {
    std::env::var("CLOTHLAB_MAX_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(DEFAULT_MAX_STEPS)
}

/// The verdict on one check.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Outcome {
    pub index: usize,
    /// the expectation as written
    pub expect: String,
    /// "2 s", "rest (1.234 s)", "rest (none by 3 s)"
    pub when: String,
    pub pass: bool,
    pub measured: String,
    pub bound: String,
}

/// How a lab's run went, for messages.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct RunSummary {
    pub steps: u64,
    pub sim_time_s: f64,
    /// first time the cloth was at rest (and stayed so for REST_WINDOW), seconds
    pub rest_at_s: Option<f64>,
    pub diverged: Option<Divergence>,
    /// dt against the predicted stability limit, when the run diverged
    pub likely_cause: Option<String>,
    /// a check of the lab expects it to diverge (`expect = "diverged"`), so a divergence is its
    /// intent, not a failure
    pub divergence_expected: bool,
}

/// When a check is judged.
fn deadline(lab: &Lab, c: &ParsedCheck) -> f64 {
    match (c.at, &c.expect) {
        (Some(t), _) => t,
        (None, Expectation::Rest { before, .. }) => *before,
        (None, _) => lab.sim.duration,
    }
}

/// Whether the simulation has gone bad: the stepper's verdict, or any non-finite number (a backstop
/// so no NaN reaches a check or a file).
pub fn divergence_of(stats: &Stats, cloth: &Cloth) -> Option<Divergence> {
    if let Some(d) = &stats.diverged {
        return Some(d.clone());
    }
    let bad_point = cloth.pos.iter().position(|p| !p.is_finite());
    if bad_point.is_some() || !stats.kinetic_energy.is_finite() || !stats.max_strain.is_finite() {
        return Some(Divergence {
            step: stats.steps,
            time_s: stats.sim_time_s,
            reason: match bad_point {
                Some(i) => format!("non-finite position at point {i}"),
                None => "non-finite kinetic energy or strain".to_string(),
            },
        });
    }
    None
}

/// Runs `lab` once and judges every check. Errors (a run over the step limit) end the lab.
pub fn run_checks(lab: &Lab, checks: &[ParsedCheck]) -> Result<(Vec<Outcome>, RunSummary), String> {
    let dt = lab.sim.dt();
    let horizon = checks.iter().map(|c| deadline(lab, c)).fold(0.0, f64::max);
    let steps_needed = (horizon / dt).ceil() as u64;
    let limit = max_steps();
    if steps_needed > limit {
        return Err(format!(
            "checking needs {steps_needed} steps ({} s at dt = {} s), over the limit of {limit}; \
             raise it with CLOTHLAB_MAX_STEPS={steps_needed}",
            fmt_num(horizon),
            fmt_num(dt)
        ));
    }

    let mut run = Run::new(lab);
    let spf = run.scene.steps_per_frame.max(1) as u64;
    let default_threshold = rest_threshold(lab);
    // each check watches for rest at its own threshold
    let mut rest: Vec<RestTracker> = checks
        .iter()
        .map(|c| {
            RestTracker::new(match c.expect {
                Expectation::Rest {
                    max_kinetic_energy: Some(x),
                    ..
                } => x,
                _ => default_threshold,
            })
        })
        .collect();

    let mut outcomes: Vec<Option<Outcome>> = vec![None; checks.len()];
    let mut diverged = None;
    let mut step: u64 = 0;
    let mut t = 0.0;
    loop {
        let over = step >= steps_needed;
        for (k, c) in checks.iter().enumerate() {
            let due = match c.at {
                Some(at) => t + 0.5 * dt >= at,
                None => rest[k].rest_at.is_some() || t + 0.5 * dt >= deadline(lab, c),
            };
            if outcomes[k].is_none() && (due || over || diverged.is_some()) {
                if !run.stats.steps.is_multiple_of(spf) {
                    // whole-cloth measures are fresh once a frame; a check between frames refreshes them
                    run.stepper.publish(&run.cloth, &run.scene, &mut run.stats);
                }
                let rec = record(lab, &run.stats, &run.cloth, &run.scene.colliders);
                let ctx = Context {
                    rec: &rec,
                    cloth: &run.cloth,
                    t,
                    rest: &rest[k],
                    diverged: diverged.as_ref(),
                };
                outcomes[k] = Some(judge(lab, c, &ctx));
            }
        }
        if outcomes.iter().all(Option::is_some) {
            break;
        }
        run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
        step += 1;
        t = step as f64 * dt;
        diverged = divergence_of(&run.stats, &run.cloth);
        // kinetic energy is measured once a frame
        if diverged.is_none() && step.is_multiple_of(spf) {
            for r in &mut rest {
                r.update(run.stats.kinetic_energy, t);
            }
        }
    }

    let likely = diverged.as_ref().map(|_| {
        likely_cause(
            dt,
            crate::sim::integrate::critical_dt(&run.cloth, &run.scene).dt,
        )
    });
    let summary = RunSummary {
        steps: step,
        sim_time_s: t,
        rest_at_s: rest
            .iter()
            .find(|r| r.threshold == default_threshold)
            .and_then(|r| r.rest_at),
        diverged,
        likely_cause: likely,
        divergence_expected: checks
            .iter()
            .any(|c| c.expect == Expectation::Diverged(true)),
    };
    Ok((
        outcomes
            .into_iter()
            .map(|o| o.expect("every check judged"))
            .collect(),
        summary,
    ))
}

/// Watches kinetic energy for rest: the cloth moved above the threshold once, then stayed below it
/// for REST_WINDOW; rest starts where that calm began.
#[derive(Clone, Debug)]
struct RestTracker {
    threshold: f64,
    moved: bool,
    calm_since: Option<f64>,
    rest_at: Option<f64>,
}

impl RestTracker {
    fn new(threshold: f64) -> Self {
        RestTracker {
            threshold,
            moved: false,
            calm_since: None,
            rest_at: None,
        }
    }
    fn update(&mut self, kinetic_energy: f64, t: f64) {
        if self.rest_at.is_some() {
            return;
        }
        if kinetic_energy >= self.threshold {
            self.moved = true;
            self.calm_since = None;
        } else if self.moved {
            let since = *self.calm_since.get_or_insert(t);
            if t - since >= REST_WINDOW {
                self.rest_at = Some(since);
            }
        }
    }
}

/// What a check is judged against.
struct Context<'a> {
    rec: &'a serde_json::Value,
    cloth: &'a Cloth,
    t: f64,
    rest: &'a RestTracker,
    diverged: Option<&'a Divergence>,
}

fn judge(lab: &Lab, c: &ParsedCheck, ctx: &Context) -> Outcome {
    let (rec, cloth, t, diverged) = (ctx.rec, ctx.cloth, ctx.t, ctx.diverged);
    let (rest_at, threshold) = (ctx.rest.rest_at, ctx.rest.threshold);
    let when = match (c.at, rest_at) {
        (Some(at), _) => format!("{} s", fmt_num(at)),
        (None, Some(r)) => format!("rest ({} s)", fmt_num(r)),
        (None, None) => format!("rest (none by {} s)", fmt_num(deadline(lab, c))),
    };
    let out = |pass: bool, measured: String, bound: String| Outcome {
        index: c.index,
        expect: c.text.clone(),
        when: when.clone(),
        pass,
        measured,
        bound,
    };
    let bound = c.expect.to_string();
    if let Expectation::Diverged(want) = c.expect {
        let measured = match diverged {
            Some(d) => format!("diverged at step {} ({} s)", d.step, fmt_num(d.time_s)),
            None => "not diverged".to_string(),
        };
        return out(diverged.is_some() == want, measured, bound);
    }
    if let Some(d) = diverged {
        let measured = format!(
            "diverged at step {} ({} s): {}",
            d.step,
            fmt_num(d.time_s),
            d.reason
        );
        return out(false, measured, bound);
    }
    // a "rest" check that never saw rest fails, whatever it expects
    if c.at.is_none() && rest_at.is_none() && !matches!(c.expect, Expectation::Rest { .. }) {
        return out(
            false,
            format!(
                "not at rest by {} s (kinetic_energy {} J, threshold {} J)",
                fmt_num(t),
                fmt_num(rec["kinetic_energy"].as_f64().unwrap_or(f64::NAN)),
                fmt_num(threshold)
            ),
            bound,
        );
    }
    match &c.expect {
        Expectation::Compare { stat, op, bound: b } => {
            let measured = match stat {
                super::Stat::Key(k) => lookup(rec, k).unwrap_or(f64::NAN),
                super::Stat::Point { ij, axis } => cloth.pos[cloth.index(ij[0], ij[1])][*axis],
            };
            out(
                op.holds(measured, *b),
                fmt_num(measured),
                format!("{} {}", op.symbol(), fmt_num(*b)),
            )
        }
        Expectation::Within { ij, lo, hi } => {
            let p = cloth.pos[cloth.index(ij[0], ij[1])].to_array();
            let inside = (0..3).all(|k| p[k] >= lo[k] && p[k] <= hi[k]);
            let v =
                |v: [f64; 3]| format!("[{}, {}, {}]", fmt_num(v[0]), fmt_num(v[1]), fmt_num(v[2]));
            out(inside, v(p), format!("{}..{}", v(*lo), v(*hi)))
        }
        Expectation::Rest { before, .. } => {
            let pass = rest_at.is_some_and(|r| r <= *before);
            let measured = match rest_at {
                Some(r) => format!("at rest from {} s", fmt_num(r)),
                None => format!(
                    "not at rest by {} s (kinetic_energy {} J)",
                    fmt_num(t),
                    fmt_num(rec["kinetic_energy"].as_f64().unwrap_or(f64::NAN))
                ),
            };
            out(
                pass,
                measured,
                format!(
                    "rest before {} s (kinetic_energy < {} J)",
                    fmt_num(*before),
                    fmt_num(threshold)
                ),
            )
        }
        Expectation::Diverged(_) => unreachable!("judged above"),
    }
}
