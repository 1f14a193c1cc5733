//! One `Stats` record per step: the side panel, `--json`, checks and charts all read it.

use serde::Serialize;

/// Wall time spent in each stage of the step pipeline, seconds, summed over all steps.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct StageTimes {
    pub forces: f64,
    pub integrate: f64,
    pub hash: f64,
    pub self_collide: f64,
    pub collide: f64,
    pub constraints: f64,
    pub tear: f64,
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
    /// J
    pub kinetic_energy: f64,
    /// J: gravity (relative to y = 0) + elastic
    pub potential_energy: f64,
    /// m/s
    pub max_speed: f64,
    /// m
    pub min_y: f64,
    /// m, max distance of a pinned point from where it was pinned
    pub pinned_drift: f64,
    pub diverged: Option<Divergence>,
}
