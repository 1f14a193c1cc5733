//! The record of one run, as `clothlab run --json` prints it and `[[check]]` expectations and sweep
//! CSVs read it: the run's statistics with rates and means worked out, non-finite numbers as
//! `null` (JSON has no NaN).

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::lab::Lab;
use crate::sim::Stats;

/// `clothlab run --json`'s object. Fields keep the names and order of the printed JSON; every
/// float that may be non-finite is an `Option` written as `null`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// the lab file, `null` for the built-in lab
    pub lab: Option<String>,
    pub integrator: String,
    pub dt_s: Option<f64>,
    pub threads: usize,
    pub steps: u64,
    pub sim_time_s: Option<f64>,
    pub wall_time_s: Option<f64>,
    pub steps_per_s: Option<f64>,
    pub points: usize,
    pub springs: usize,
    pub active_springs: usize,
    pub spring_breaks: usize,
    pub spring_breaks_by_kind: BreaksByKind,
    pub last_break: Option<LastBreak>,
    pub self_collision_pairs: usize,
    pub self_collision_pairs_peak: usize,
    pub max_strain: Option<f64>,
    pub kinetic_energy: Option<f64>,
    /// from the latest frame's displacements: real motion, without per-step jitter
    pub kinetic_energy_frame: Option<f64>,
    pub potential_energy: Option<f64>,
    pub elastic_energy: Option<f64>,
    pub max_speed: Option<f64>,
    pub min_y: Option<f64>,
    pub pinned_drift: Option<f64>,
    pub provot_sweeps_max: u32,
    pub provot_cap_hits: u64,
    pub provot_sweeps_mean: Option<f64>,
    pub provot_spring_checks_mean: Option<f64>,
    pub provot_fixes_mean: Option<f64>,
    pub provot_fallbacks: u64,
    pub provot_fallback_t_min: Option<f64>,
    pub stage_times_s: StageSeconds,
    /// `false`, or where and why the run diverged
    pub diverged: Diverged,
}

/// Springs broken, by kind.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BreaksByKind {
    pub structural: usize,
    pub shearing: usize,
    pub bending: usize,
}

/// The most recent break.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LastBreak {
    pub step: u64,
    pub spring: usize,
}

/// Wall seconds spent in each stage of the step, summed over the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageSeconds {
    pub forces: Option<f64>,
    pub integrate: Option<f64>,
    pub hash: Option<f64>,
    pub self_collide: Option<f64>,
    pub collide: Option<f64>,
    pub constraints: Option<f64>,
    pub tear: Option<f64>,
}

/// `"diverged": false`, or `{"step", "time_s", "reason"}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Diverged {
    /// always `false`
    No(bool),
    At {
        step: u64,
        time_s: Option<f64>,
        reason: String,
    },
}

/// A finite number, or None (written as `null`).
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

impl RunRecord {
    /// The record of `stats`, a run of `lab` on `threads` threads.
    pub fn new(lab: &Lab, s: &Stats, threads: usize) -> RunRecord {
        let steps_per_s = if s.wall_time_s > 0.0 {
            s.steps as f64 / s.wall_time_s
        } else {
            0.0
        };
        let per_step = |total: u64| {
            finite(if s.steps > 0 {
                total as f64 / s.steps as f64
            } else {
                0.0
            })
        };
        let st = &s.stage;
        RunRecord {
            lab: lab.source.as_ref().map(|p| p.display().to_string()),
            integrator: lab.sim.integrator.name().to_string(),
            dt_s: finite(lab.sim.dt()),
            threads,
            steps: s.steps,
            sim_time_s: finite(s.sim_time_s),
            wall_time_s: finite(s.wall_time_s),
            steps_per_s: finite(steps_per_s),
            points: s.points,
            springs: s.springs,
            active_springs: s.active_springs,
            spring_breaks: s.spring_breaks,
            spring_breaks_by_kind: BreaksByKind {
                structural: s.spring_breaks_by_kind[0],
                shearing: s.spring_breaks_by_kind[1],
                bending: s.spring_breaks_by_kind[2],
            },
            last_break: s
                .last_break
                .map(|(step, spring)| LastBreak { step, spring }),
            self_collision_pairs: s.self_collision_pairs,
            self_collision_pairs_peak: s.self_collision_pairs_peak,
            max_strain: finite(s.max_strain),
            kinetic_energy: finite(s.kinetic_energy),
            kinetic_energy_frame: finite(s.kinetic_energy_frame),
            potential_energy: finite(s.potential_energy),
            elastic_energy: finite(s.elastic_energy),
            max_speed: finite(s.max_speed),
            min_y: finite(s.min_y),
            pinned_drift: finite(s.pinned_drift),
            provot_sweeps_max: s.provot_sweeps_max,
            provot_cap_hits: s.provot_cap_hits,
            provot_sweeps_mean: per_step(s.provot_sweeps_total),
            provot_spring_checks_mean: per_step(s.provot_spring_checks_total),
            provot_fixes_mean: per_step(s.provot_fixes_total),
            provot_fallbacks: s.provot_fallbacks,
            provot_fallback_t_min: s.provot_fallback_t_min.and_then(finite),
            stage_times_s: StageSeconds {
                forces: finite(st.forces),
                integrate: finite(st.integrate),
                hash: finite(st.hash),
                self_collide: finite(st.self_collide),
                collide: finite(st.collide),
                constraints: finite(st.constraints),
                tear: finite(st.tear),
            },
            diverged: match &s.diverged {
                None => Diverged::No(false),
                Some(d) => Diverged::At {
                    step: d.step,
                    time_s: finite(d.time_s),
                    reason: d.reason.clone(),
                },
            },
        }
    }

    /// The record as a JSON value (what is printed, and what check paths look up).
    pub fn to_value(&self) -> Value {
        serde_json::to_value(self).expect("a record of numbers and strings serialises")
    }
}

/// The record of a run of `lab` as JSON: [`RunRecord::new`] then [`RunRecord::to_value`].
pub fn run_json(lab: &Lab, stats: &Stats, threads: usize) -> Value {
    RunRecord::new(lab, stats, threads).to_value()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::run::{simulate, Duration};
    use serde_json::json;

    /// Equal JSON, numbers to within a few ulp (serde_json's default float parsing is not
    /// correctly rounded in every case).
    fn same(a: &Value, b: &Value) -> bool {
        match (a, b) {
            (Value::Number(x), Value::Number(y)) => {
                let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                (x - y).abs() <= 4.0 * f64::EPSILON * x.abs().max(y.abs())
            }
            (Value::Object(x), Value::Object(y)) => {
                x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same(v, w)))
            }
            (Value::Array(x), Value::Array(y)) => {
                x.len() == y.len() && x.iter().zip(y).all(|(v, w)| same(v, w))
            }
            _ => a == b,
        }
    }

    fn small_lab() -> Lab {
        let mut lab = Lab::default();
        (lab.cloth.nx, lab.cloth.ny) = (8, 8);
        lab.cloth.pinned = vec![[0, 7], [7, 7]];
        lab
    }

    #[test]
    fn a_record_round_trips_through_its_json() {
        let lab = small_lab();
        let mut run = simulate(&lab, Duration::Steps(40));
        run.stats.last_break = Some((12, 3));
        run.stats.max_strain = f64::NAN;
        let rec = RunRecord::new(&lab, &run.stats, 2);
        let text = serde_json::to_string(&rec.to_value()).unwrap();
        assert!(!text.contains("NaN"), "{text}");
        let back: RunRecord = serde_json::from_str(&text).unwrap();
        assert!(same(&back.to_value(), &rec.to_value()), "{back:?}\n{rec:?}");
        assert_eq!(back.max_strain, None);
        assert_eq!(
            back.last_break,
            Some(LastBreak {
                step: 12,
                spring: 3
            })
        );

        run.stats.diverged = Some(crate::sim::Divergence {
            step: 40,
            time_s: f64::INFINITY,
            reason: "kinetic energy grew".into(),
        });
        let rec = RunRecord::new(&lab, &run.stats, 2);
        let v = rec.to_value();
        assert_eq!(
            v["diverged"],
            json!({"step": 40, "time_s": null, "reason": "kinetic energy grew"})
        );
        let back: RunRecord = serde_json::from_value(v.clone()).unwrap();
        assert!(same(&back.to_value(), &v));
    }

    #[test]
    fn the_record_has_the_fields_run_json_always_printed() {
        let v = run_json(&small_lab(), &Stats::default(), 1);
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        let mut want = vec![
            "lab",
            "integrator",
            "dt_s",
            "threads",
            "steps",
            "sim_time_s",
            "wall_time_s",
            "steps_per_s",
            "points",
            "springs",
            "active_springs",
            "spring_breaks",
            "spring_breaks_by_kind",
            "last_break",
            "self_collision_pairs",
            "self_collision_pairs_peak",
            "max_strain",
            "kinetic_energy",
            "kinetic_energy_frame",
            "potential_energy",
            "elastic_energy",
            "max_speed",
            "min_y",
            "pinned_drift",
            "provot_sweeps_max",
            "provot_cap_hits",
            "provot_sweeps_mean",
            "provot_spring_checks_mean",
            "provot_fixes_mean",
            "provot_fallbacks",
            "provot_fallback_t_min",
            "stage_times_s",
            "diverged",
        ];
        let mut got = keys.clone();
        got.sort_unstable();
        want.sort_unstable();
        assert_eq!(got, want);
        assert_eq!(v["diverged"], json!(false));
        assert_eq!(v["last_break"], Value::Null);
        assert_eq!(
            v["spring_breaks_by_kind"],
            json!({"structural": 0, "shearing": 0, "bending": 0})
        );
        assert_eq!(v["stage_times_s"]["forces"], json!(0.0));
        assert_eq!(v["integrator"], json!(Lab::default().sim.integrator.name()));
    }
}
