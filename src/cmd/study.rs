//! `clothlab study`: the work-precision diagram of a lab (CSV, PNG, JSON or a table), or with
//! `--refine` its convergence under grid refinement.

use std::path::PathBuf;

use super::{exit, CmdError, CmdResult};
use crate::lab::{self, Integrator};
use crate::out::atomic::write_atomic;
use crate::out::progress::Progress;
use crate::study::precision::{study_with_progress, to_csv};
use crate::study::{chart, refine, with_threads, Options};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The lab file
    pub lab: PathBuf,
    /// Methods, comma-separated (default: all but rk4, which makes the reference)
    #[arg(long, value_delimiter = ',')]
    pub methods: Vec<String>,
    /// Steps to try, comma-separated seconds (default: the lab's dt times 4, 2, 1, 1/2, 1/4)
    #[arg(long, value_delimiter = ',', conflicts_with = "dt_range")]
    pub dt: Vec<f64>,
    /// Steps to try: six log-spaced between MIN..MAX seconds
    #[arg(long, value_name = "MIN..MAX")]
    pub dt_range: Option<String>,
    /// Simulated seconds
    #[arg(long, default_value_t = 0.5)]
    pub until: f64,
    /// Frames compared along the way
    #[arg(long, default_value_t = 10)]
    pub samples: usize,
    /// Runs per point; the cost is the least wall time
    #[arg(long, default_value_t = 2)]
    pub repeats: usize,
    /// Worker threads, fixed so costs compare
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Keep Provot's pass (a projection, not physics; off by default)
    #[arg(long)]
    pub provot: bool,
    #[arg(long, value_name = "FILE.csv")]
    pub csv: Option<PathBuf>,
    #[arg(long, value_name = "FILE.png")]
    pub png: Option<PathBuf>,
    /// Print one JSON object instead of the table
    #[arg(long)]
    pub json: bool,
    /// Instead: the lab at these points along the width (comma-separated, e.g. 12,25,50,100),
    /// each with its own method and step, against the finest
    #[arg(long, value_delimiter = ',', value_name = "N,N,...")]
    pub refine: Vec<usize>,
}

/// What the table's columns mean, printed under it.
pub const LEGEND: &str = "\
dt: the step, s; error: RMS distance of the points from the reference at the end time, over the cloth's diagonal
  (compared by statistics: of broken springs, lowest point and max strain instead)
err frames: the same error, the largest over the sampled frames; cost: wall seconds per simulated second (the least of --repeats runs)
";

/// Method names to integrators, with a clear error for an unknown one.
pub fn parse_methods(
    names: &[String],
    default: &[Integrator],
) -> Result<Vec<Integrator>, CmdError> {
    if names.is_empty() {
        return Ok(default.to_vec());
    }
    names
        .iter()
        .map(|n| {
            Integrator::from_name(n.trim()).ok_or_else(|| {
                CmdError(format!(
                    "unknown method `{n}`; expected one of {}",
                    lab::schema::INTEGRATORS.join(", ")
                ))
            })
        })
        .collect()
}

/// "MIN..MAX" to six log-spaced steps, largest first.
pub fn parse_range(text: &str) -> Result<Vec<f64>, CmdError> {
    let bad = || {
        CmdError(format!(
            "--dt-range `{text}`: expected MIN..MAX with 0 < MIN < MAX"
        ))
    };
    let (a, b) = text.split_once("..").ok_or_else(bad)?;
    let (lo, hi): (f64, f64) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return Err(bad());
    }
    Ok((0..6)
        .map(|i| hi * (lo / hi).powf(i as f64 / 5.0))
        .collect())
}

pub fn main(args: Args) -> CmdResult {
    let lab = lab::load(&args.lab).map_err(|e| CmdError(e.to_string()))?;
    if !args.refine.is_empty() {
        return refine_main(&args, &lab);
    }
    let default: Vec<Integrator> = Integrator::ALL
        .iter()
        .copied()
        .filter(|m| *m != Integrator::Rk4)
        .collect();
    let methods = parse_methods(&args.methods, &default)?;
    let dts = match (&args.dt_range, args.dt.is_empty()) {
        (Some(r), _) => parse_range(r)?,
        (None, false) => args.dt.clone(),
        (None, true) => [4.0, 2.0, 1.0, 0.5, 0.25]
            .iter()
            .map(|f| f * lab.sim.dt())
            .collect(),
    };
    if let Some(bad) = dts.iter().find(|d| !(**d > 0.0 && d.is_finite())) {
        return Err(CmdError(format!("--dt {bad}: a step must be > 0")));
    }
    if args.until.is_nan() || args.until <= 0.0 {
        return Err(CmdError(format!("--until {}: must be > 0", args.until)));
    }
    let opts = Options {
        until: args.until,
        samples: args.samples.max(1),
        provot: args.provot,
        ..Options::default()
    };
    let progress = Progress::new(&format!("study {}", args.lab.display()), 0);
    let s = with_threads(args.threads, || {
        study_with_progress(
            &lab,
            &methods,
            &dts,
            &opts,
            args.repeats,
            args.threads,
            &progress,
        )
    })
    .map_err(CmdError)?;
    progress.finish();
    if let Some(path) = &args.csv {
        write_atomic(path, to_csv(&s).as_bytes())
            .map_err(|e| CmdError(format!("cannot write {}: {e}", path.display())))?;
    }
    if let Some(path) = &args.png {
        let title = format!(
            "work-precision: {} (t = {} s, {} thread)",
            args.lab.display(),
            s.until,
            s.threads
        );
        chart::work_precision(&s, &title, path).map_err(CmdError)?;
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&s).map_err(|e| CmdError(e.to_string()))?
        );
    } else {
        println!(
            "work-precision of {} to t = {} s, {} thread(s), Provot {}, compared by {}",
            args.lab.display(),
            s.until,
            s.threads,
            if s.provot { "on" } else { "off" },
            if s.by_statistics {
                "statistics (contact or tearing)"
            } else {
                "trajectories"
            }
        );
        println!(
            "reference: {} at dt {:.3e}, own error {:.2e} ({} the smallest error shown, {:.2e})",
            s.reference.method,
            s.reference.dt,
            s.reference.error,
            if s.reference_ok { "below" } else { "NOT below" },
            s.min_error
        );
        println!(
            "{:<17} {:>10} {:>8} {:>11} {:>11} {:>11}",
            "method", "dt", "steps", "error", "err frames", "cost"
        );
        for p in &s.points {
            let e = if p.exploded {
                "exploded".to_string()
            } else {
                format!("{:.3e}", p.error)
            };
            println!(
                "{:<17} {:>10.3e} {:>8} {:>11} {:>11.3e} {:>11.3e}",
                p.method, p.dt, p.steps, e, p.error_frames, p.cost
            );
        }
        print!("{LEGEND}");
    }
    Ok(exit::OK)
}

/// `--refine`: the refinement's table (or JSON), CSV and chart.
fn refine_main(args: &Args, lab: &lab::Lab) -> CmdResult {
    if args.until.is_nan() || args.until <= 0.0 {
        return Err(CmdError(format!("--until {}: must be > 0", args.until)));
    }
    let opts = Options {
        until: args.until,
        samples: args.samples.max(1),
        ..Options::default()
    };
    let progress = Progress::new(&format!("study --refine {}", args.lab.display()), 0);
    let r = with_threads(args.threads, || {
        refine::refine(lab, &args.refine, &opts, args.threads, &progress)
    })
    .map_err(CmdError)?
    .map_err(CmdError)?;
    progress.finish();
    if let Some(path) = &args.csv {
        write_atomic(path, refine::to_csv(&r).as_bytes())
            .map_err(|e| CmdError(format!("cannot write {}: {e}", path.display())))?;
    }
    if let Some(path) = &args.png {
        let title = format!(
            "refinement: {} (t = {} s, {} thread)",
            args.lab.display(),
            r.until,
            r.threads
        );
        chart::refinement(&r, &title, path).map_err(CmdError)?;
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&r).map_err(|e| CmdError(e.to_string()))?
        );
        return Ok(exit::OK);
    }
    println!(
        "refinement of {} to t = {} s: {} at dt {:.3e} s on every grid, {} thread(s), compared by {} with the finest",
        args.lab.display(),
        r.until,
        r.method,
        r.dt,
        r.threads,
        if r.by_statistics { "statistics" } else { "trajectories" }
    );
    println!(
        "{:>9} {:>10} {:>11} {:>11} {:>11}",
        "grid", "h", "error", "err frames", "cost"
    );
    let num = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.3e}"));
    for l in &r.levels {
        let error = if l.exploded {
            "exploded".to_string()
        } else {
            num(l.error)
        };
        println!(
            "{:>9} {:>10.3e} {:>11} {:>11} {:>11}",
            format!("{}×{}", l.nx, l.ny),
            l.h,
            error,
            num(l.error_frames),
            num(l.cost)
        );
    }
    println!(
        "h: spacing along the width, m; error: RMS distance from the finest grid at its material points / cloth diagonal (end time); cost: wall s per simulated s"
    );
    match r.order {
        Some(p) => println!("measured order: {p:.2} (slope of log error against log h)"),
        None => println!("measured order: - (fewer than two grids with an error)"),
    }
    Ok(exit::OK)
}
