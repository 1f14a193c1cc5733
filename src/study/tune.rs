//! The tuner: the cheapest method and step meeting an error tolerance on a lab, found by the
//! work-precision study over steps the lab can express (dt = 1/(fps·steps_per_frame)).

use serde::Serialize;

use super::precision::{study, Point, Study};
use super::Options;
use crate::lab::{Integrator, Lab};
use crate::sim::integrate::damping_percent_for;

/// The methods the tuner tries (RK4 is the reference, and not a contender).
pub const CANDIDATES: &[Integrator] = &[
    Integrator::Verlet,
    Integrator::SymplecticEuler,
    Integrator::ImplicitEuler,
    Integrator::Xpbd,
    Integrator::Vbd,
];

/// What the tuner picked and the edits that put it into the lab.
#[derive(Clone, Debug, Serialize)]
pub struct Choice {
    pub method: &'static str,
    pub steps_per_frame: u32,
    pub dt: f64,
    /// the larger of the end-time and the sampled-frame errors
    pub error: f64,
    pub cost: f64,
    /// the lab's damping percentage rescaled to the new step (same drag rate)
    pub damping: f64,
    /// (field, TOML value) for `lab::edit::apply_edits`
    pub edits: Vec<(String, String)>,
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

fn worst(p: &Point) -> f64 {
    p.error.max(p.error_frames)
}

/// Runs the study over the candidates and picks the cheapest point within `tolerance`.
pub fn tune(lab: &Lab, tolerance: f64, opts: &Options, threads: usize) -> (Study, Option<Choice>) {
    let spfs = candidate_spf(lab);
    let dts: Vec<f64> = spfs
        .iter()
        .map(|&s| 1.0 / (lab.sim.fps * s as f64))
        .collect();
    let s = study(lab, CANDIDATES, &dts, opts, 1, threads);
    let best = s
        .points
        .iter()
        .filter(|p| !p.exploded && worst(p) <= tolerance)
        .min_by(|a, b| a.cost.total_cmp(&b.cost));
    let choice = best.map(|p| {
        // the study shrinks a step to fit the horizon; map it back to the spf it came from
        let spf = spfs
            .iter()
            .copied()
            .min_by(|&a, &b| {
                let da = (1.0 / (lab.sim.fps * a as f64) - p.dt).abs();
                let db = (1.0 / (lab.sim.fps * b as f64) - p.dt).abs();
                da.total_cmp(&db)
            })
            .unwrap_or(lab.sim.steps_per_frame);
        let dt = 1.0 / (lab.sim.fps * spf as f64);
        let damping = damping_percent_for(lab.cloth.damping, lab.sim.dt(), dt);
        Choice {
            method: p.method,
            steps_per_frame: spf,
            dt,
            error: worst(p),
            cost: p.cost,
            damping,
            edits: vec![
                ("sim.integrator".into(), format!("\"{}\"", p.method)),
                ("sim.steps_per_frame".into(), spf.to_string()),
                ("cloth.damping".into(), format!("{damping:?}")),
            ],
        }
    });
    (s, choice)
}
