//! `clothlab bench`: steps per second of labs at several grid sizes and thread counts, with the
//! time of each stage of the step, as a table or JSON (docs/speed.md compares it with Warp).

use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;

use super::{exit, CmdError, CmdResult};
use crate::lab::Lab;
use crate::out::progress::Progress;
use crate::sim::run::Run;
use crate::sim::StageTimes;

/// Arguments of `clothlab bench`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Labs to time (TOML or CS184 JSON); default labs/warp_bench.toml
    pub labs: Vec<PathBuf>,
    /// Grid sizes N (N × N points); the lab's spacing is kept, so the cloth grows with N.
    /// Default: the lab's own grid
    #[arg(long, value_delimiter = ',')]
    pub sizes: Vec<usize>,
    /// Thread counts to run each size with
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 2])]
    pub threads: Vec<usize>,
    /// Timed steps per repeat (default: 2·10⁷ spring-steps' worth, 20 to 20,000 steps, so the
    /// count depends on the lab alone and two binaries time the same simulation)
    #[arg(long)]
    pub steps: Option<u64>,
    /// Timed repeats per case; the median is reported
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Print a JSON array, one object per (lab, size, threads)
    #[arg(long)]
    pub json: bool,
    /// Override a field of every lab timed, e.g. --set sim.provot_sweeps=1 (repeatable)
    #[arg(long = "set", value_name = "FIELD=VALUE")]
    pub set: Vec<String>,
}

/// What a timing was measured on, so tables from two machines can be told apart: the CPU's
/// model name (from /proc/cpuinfo where there is one, else the architecture), its logical
/// cores, and the vector unit the kernels use.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Machine {
    pub cpu: String,
    pub cores: usize,
    pub vector_unit: &'static str,
}

impl Machine {
    /// This machine, read once per process (every row and the table's header share it).
    pub fn here() -> Machine {
        static HERE: std::sync::OnceLock<Machine> = std::sync::OnceLock::new();
        HERE.get_or_init(Machine::read).clone()
    }

    fn read() -> Machine {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|info| {
                info.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, name)| name.trim().to_string())
            })
            .filter(|name| !name.is_empty())
            .unwrap_or_else(|| std::env::consts::ARCH.to_string());
        Machine {
            cpu,
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            vector_unit: crate::sim::vector_unit(),
        }
    }
}

/// One measured case.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct BenchRow {
    pub lab: String,
    pub size: usize,
    pub nx: usize,
    pub ny: usize,
    pub threads: usize,
    pub points: usize,
    pub springs: usize,
    /// timed steps per repeat
    pub steps: u64,
    /// median over repeats
    pub steps_per_s: f64,
    pub ns_per_spring_step: f64,
    /// simulated seconds per wall second (steps_per_s · dt)
    pub real_time_factor: f64,
    /// every repeat's steps/s, in order
    pub repeats: Vec<f64>,
    /// of the median repeat: microseconds per step spent in each stage
    pub stage_us_per_step: StageTimes,
    /// mean Provot sweeps per timed step (0 without Provot)
    pub provot_sweeps_mean: f64,
    /// mean springs the Provot pass shortened per timed step (0 without Provot)
    pub provot_fixes_mean: f64,
    pub diverged: bool,
    pub machine: Machine,
}

/// `lab` with an n × n grid at the lab's spacing (width/(nx − 1)), pins moved to the same relative
/// place (corners stay corners).
pub fn rescaled(lab: &Lab, n: usize) -> Lab {
    let mut out = lab.clone();
    let c = &mut out.cloth;
    let scale = |len: f64, count: usize| {
        if count > 1 {
            len / (count - 1) as f64 * (n - 1) as f64
        } else {
            len
        }
    };
    let remap = |i: usize, count: usize| {
        if count > 1 {
            ((i as f64) * (n - 1) as f64 / (count - 1) as f64).round() as usize
        } else {
            0
        }
    };
    let (nx, ny) = (c.nx, c.ny);
    c.width = scale(c.width, nx);
    c.height = scale(c.height, ny);
    // a density-based point mass already follows from the new area; an explicit one is per point
    c.pinned = c
        .pinned
        .iter()
        .map(|&[i, j]| [remap(i, nx), remap(j, ny)])
        .collect();
    c.pinned.sort_unstable();
    c.pinned.dedup();
    (c.nx, c.ny) = (n, n);
    out
}

/// Spring-steps a repeat times by default: about 0.1 s at today's 5 ns a spring-step.
const DEFAULT_SPRING_STEPS: usize = 20_000_000;

/// Timed steps per repeat when `--steps` is not given: a count of the lab's alone (never of the
/// machine's speed), so a faster binary simulates exactly what a slower one did and the stage
/// columns compare; the same work a repeat whatever the grid.
pub fn default_steps(springs: usize) -> u64 {
    (DEFAULT_SPRING_STEPS / springs.max(1)).clamp(20, 20_000) as u64
}

/// Times `lab` on `threads` threads: a warm-up of a quarter of `steps` (at least 5), then
/// `repeats` runs of `steps` steps ([`default_steps`] when None), continuing one simulation.
pub fn measure(lab: &Lab, threads: usize, steps: Option<u64>, repeats: usize) -> BenchRow {
    crate::sim::par::with_threads(threads, || measure_here(lab, threads, steps, repeats))
        .expect("a rayon pool")
}

/// [`measure`] on the current pool, which has `threads` threads.
fn measure_here(lab: &Lab, threads: usize, steps: Option<u64>, repeats: usize) -> BenchRow {
    let mut run = Run::new(lab);
    let steps = steps.unwrap_or_else(|| default_steps(run.cloth.springs.len()));
    for _ in 0..(steps / 4).max(5) {
        step(&mut run);
    }
    let mut rates = Vec::new();
    let mut stages = Vec::new();
    let (mut sweeps, mut fixes) = (Vec::new(), Vec::new());
    for _ in 0..repeats.max(1) {
        let before = run.stats.stage;
        let fixes_before = run.stats.provot_fixes_total;
        let mut provot = 0u64;
        let t = Instant::now();
        for _ in 0..steps {
            step(&mut run);
            provot += run.stats.provot_sweeps as u64;
        }
        rates.push(steps as f64 / t.elapsed().as_secs_f64());
        stages.push(per_step_micros(&before, &run.stats.stage, steps));
        sweeps.push(provot as f64 / steps as f64);
        fixes.push((run.stats.provot_fixes_total - fixes_before) as f64 / steps as f64);
    }
    let mut order: Vec<usize> = (0..rates.len()).collect();
    order.sort_by(|&a, &b| rates[a].total_cmp(&rates[b]));
    let mid = order[order.len() / 2];
    let springs = run.cloth.springs.len();
    BenchRow {
        lab: lab
            .source
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| "(built-in lab)".into()),
        size: lab.cloth.nx,
        nx: lab.cloth.nx,
        ny: lab.cloth.ny,
        threads,
        points: run.cloth.point_count(),
        springs,
        steps,
        steps_per_s: rates[mid],
        ns_per_spring_step: 1e9 / rates[mid] / springs.max(1) as f64,
        real_time_factor: rates[mid] * run.scene.dt,
        repeats: rates.clone(),
        stage_us_per_step: stages[mid],
        provot_sweeps_mean: sweeps[mid],
        provot_fixes_mean: fixes[mid],
        diverged: run.stats.diverged.is_some(),
        machine: Machine::here(),
    }
}

fn step(run: &mut Run) {
    run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
}

fn per_step_micros(before: &StageTimes, after: &StageTimes, steps: u64) -> StageTimes {
    before.zip_with(after, |a, b| (b - a) * 1e6 / steps.max(1) as f64)
}

pub fn main(args: Args) -> CmdResult {
    let labs = if args.labs.is_empty() {
        vec![PathBuf::from("labs/warp_bench.toml")]
    } else {
        args.labs.clone()
    };
    if let Some(&t) = args.threads.iter().find(|&&t| t == 0) {
        return Err(CmdError(format!("--threads {t}: must be at least 1")));
    }
    if let Some(&n) = args.sizes.iter().find(|&&n| n < 2) {
        return Err(CmdError(format!(
            "--sizes {n}: a grid needs at least 2 × 2 points"
        )));
    }
    if args.steps == Some(0) {
        return Err(CmdError("--steps 0: must be at least 1".into()));
    }
    let mut rows = Vec::new();
    if !args.json {
        let m = Machine::here();
        println!(
            "machine: {}, {} logical cores, kernels on {}",
            m.cpu, m.cores, m.vector_unit
        );
        println!("{}", header());
    }
    let sizes: Vec<Option<usize>> = if args.sizes.is_empty() {
        vec![None]
    } else {
        args.sizes.iter().map(|&n| Some(n)).collect()
    };
    let cases = labs.len() * sizes.len() * args.threads.len();
    let progress = Progress::new("bench", cases as u64);
    for path in &labs {
        let mut lab = crate::lab::load(path).map_err(|e| CmdError(e.to_string()))?;
        super::render::apply_sets(&mut lab, &args.set)?;
        for &size in &sizes {
            let sized = match size {
                Some(n) => rescaled(&lab, n),
                None => lab.clone(),
            };
            for &threads in &args.threads {
                progress.set_message(format!(
                    "{} {}×{}, {threads} thread{}",
                    path.display(),
                    sized.cloth.nx,
                    sized.cloth.ny,
                    if threads == 1 { "" } else { "s" }
                ));
                let row = measure(&sized, threads, args.steps, args.repeats);
                progress.tick();
                if !args.json {
                    // above the progress line, which stays at the bottom
                    progress.println(table_line(&row));
                }
                rows.push(row);
            }
        }
    }
    progress.finish();
    if !args.json {
        print!("{LEGEND}");
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&rows).map_err(|e| CmdError(e.to_string()))?
        );
    }
    Ok(if rows.iter().any(|r| r.diverged) {
        exit::DIVERGED
    } else {
        exit::OK
    })
}

/// What the table's columns mean, printed under it.
pub const LEGEND: &str = "\
steps/s: the median repeat's steps per wall second; ns/sp·st: nanoseconds per spring per step (steps/s over the springs, inverted)
× real: simulated seconds per wall second; µs/step: each stage's microseconds per step (integr. integrate, self-col self-collision, constr. constraints)
sweeps, fixes: Provot sweeps and springs shortened per step (0 without Provot); grid: points across × down; thr: threads
";

fn header() -> String {
    format!(
        "{:<28} {:>9} {:>3} {:>11} {:>8} {:>8} | µs/step: {:>8} {:>8} {:>7} {:>8} {:>7} {:>8} {:>7} {:>7}",
        "lab",
        "grid",
        "thr",
        "steps/s",
        "ns/sp·st",
        "× real",
        "forces",
        "integr.",
        "hash",
        "self-col",
        "collide",
        "constr.",
        "sweeps",
        "fixes"
    )
}

fn table_line(r: &BenchRow) -> String {
    let s = &r.stage_us_per_step;
    let name = std::path::Path::new(&r.lab)
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| r.lab.clone());
    format!(
        "{:<28} {:>9} {:>3} {:>11.1} {:>8.2} {:>8.2} |          {:>8.1} {:>8.1} {:>7.1} {:>8.1} {:>7.1} {:>8.1} {:>7.2} {:>7.0}{}",
        name,
        format!("{}×{}", r.nx, r.ny),
        r.threads,
        r.steps_per_s,
        r.ns_per_spring_step,
        r.real_time_factor,
        s.forces,
        s.integrate,
        s.hash,
        s.self_collide,
        s.collide,
        s.constraints,
        r.provot_sweeps_mean,
        r.provot_fixes_mean,
        if r.diverged { "  DIVERGED" } else { "" }
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rescaling_keeps_the_spacing_and_moves_corner_pins_to_the_new_corners() {
        let mut lab = Lab::default();
        (lab.cloth.nx, lab.cloth.ny) = (32, 32);
        (lab.cloth.width, lab.cloth.height) = (3.1, 3.1);
        lab.cloth.pinned = vec![[0, 0], [31, 0], [31, 31]];
        let big = rescaled(&lab, 128);
        assert_eq!((big.cloth.nx, big.cloth.ny), (128, 128));
        assert!(
            (big.cloth.width - 12.7).abs() < 1e-12,
            "{}",
            big.cloth.width
        );
        assert!((big.cloth.height - 12.7).abs() < 1e-12);
        assert_eq!(big.cloth.pinned, vec![[0, 0], [127, 0], [127, 127]]);
        // density-based mass per point is w·h·ρ/(nx·ny) with w = spacing·(n − 1): it follows
        // ((n − 1)/n)², nearly constant at the same spacing
        let (m0, m1) = (lab.point_mass(), rescaled(&lab, 64).point_mass());
        let expected = m0 * (63.0f64 / 64.0).powi(2) / (31.0f64 / 32.0).powi(2);
        assert!((m1 - expected).abs() / m0 < 1e-12, "{m1} vs {expected}");
    }

    #[test]
    fn the_default_step_count_follows_the_springs_alone() {
        // the same work a repeat on every grid, never the machine's speed, so two binaries time
        // the same simulation
        assert_eq!(default_steps(14_502), 1_379, "pinned2, 50²");
        assert_eq!(default_steps(390_658), 51, "warp_bench, 256²");
        assert_eq!(default_steps(502), 20_000, "at most 20,000");
        assert_eq!(default_steps(5_000_000), 20, "at least 20");
        assert_eq!(default_steps(0), 20_000, "a cloth without springs");
    }

    #[test]
    fn a_measured_row_counts_points_springs_and_steps() {
        let mut lab = Lab::default();
        (lab.cloth.nx, lab.cloth.ny) = (8, 8);
        lab.cloth.pinned = vec![[0, 7], [7, 7]];
        let row = measure(&rescaled(&lab, 10), 1, Some(30), 3);
        assert_eq!((row.points, row.size, row.steps), (100, 10, 30));
        // PHYSICS.md counts for 10 × 10: 180 structural, 162 shearing, 160 bending
        assert_eq!(row.springs, 502);
        assert_eq!(row.repeats.len(), 3);
        assert!(row.steps_per_s > 0.0 && row.ns_per_spring_step > 0.0);
        assert!(
            row.repeats.contains(&row.steps_per_s),
            "the median is one of the repeats"
        );
        assert!(row.provot_sweeps_mean >= 1.0, "the default lab runs Provot");
        assert!(!row.diverged);
    }
}
