//! `clothlab tune`: the cheapest method, step and substeps or iterations meeting an error
//! tolerance, with every candidate it tried; `--write` puts the choice into the lab file
//! (comments and layout kept).

use std::path::PathBuf;

use super::{exit, CmdError, CmdResult};
use crate::lab::{self, edit};
use crate::out::num::fmt_num;
use crate::out::progress::Progress;
use crate::study::{tune, with_threads, Options};

#[derive(clap::Args, Debug)]
pub struct Args {
    pub lab: PathBuf,
    /// Largest allowed error (RMS distance / cloth size, end time and sampled frames)
    // hyphen values: a negative in exponent form (-1e-3) reaches the check below too
    #[arg(long, allow_hyphen_values = true)]
    pub tolerance: f64,
    /// Simulated seconds compared
    #[arg(long, default_value_t = 0.5)]
    pub until: f64,
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Write the choice into the lab
    #[arg(long)]
    pub write: bool,
    #[arg(long)]
    pub json: bool,
}

pub fn main(args: Args) -> CmdResult {
    if args.tolerance.is_nan() || args.tolerance <= 0.0 {
        return Err(CmdError(format!(
            "--tolerance {}: must be > 0",
            args.tolerance
        )));
    }
    let lab = lab::load(&args.lab).map_err(|e| CmdError(e.to_string()))?;
    let opts = Options {
        until: args.until,
        ..Options::default()
    };
    let progress = Progress::new(&format!("tune {}", args.lab.display()), 0);
    let tuning = with_threads(args.threads, || {
        tune::tune_with_progress(&lab, args.tolerance, &opts, args.threads, &progress)
    })
    .map_err(CmdError)?;
    progress.finish();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&tuning).map_err(|e| CmdError(e.to_string()))?
        );
    } else {
        print_report(&args, &lab, &tuning);
    }
    let Some(c) = &tuning.choice else {
        return Ok(exit::CHECK_FAILED);
    };
    if args.write {
        let file = args.lab.display().to_string();
        let text = std::fs::read_to_string(&args.lab)
            .map_err(|e| CmdError(format!("cannot read {file}: {e}")))?;
        let out = edit::apply_edits(&text, &file, &c.edits).map_err(|e| CmdError(e.to_string()))?;
        edit::save(&args.lab, &out).map_err(|e| CmdError(format!("cannot write {file}: {e}")))?;
        if !args.json {
            println!("wrote {}", file);
        }
    }
    Ok(exit::OK)
}

/// What the table's columns mean, printed under it.
pub const LEGEND: &str = "\
spf: steps per frame (dt = 1/(fps·spf)); substeps: XPBD's per step; iterations: VBD's sweeps per step
error: RMS distance of the points from the reference / cloth diagonal, the larger of the end time's and the sampled frames'
cost: wall seconds per simulated second; ~ predicted, not run; dominated: no cheaper than the best within the tolerance, so not run
";

/// The reference, every candidate tried (or skipped as dominated) and the choice, as a table.
fn print_report(args: &Args, lab: &lab::Lab, t: &tune::Tuning) {
    let r = &t.reference;
    println!(
        "{}: tolerance {:.1e} over {} s ({} samples, {} thread(s)); reference {} at dt {:.3e} s, its own error {:.1e}",
        args.lab.display(), t.tolerance, fmt_num(t.until), t.samples, t.threads, r.method, r.dt,
        r.error.max(r.error_frames),
    );
    if r.error.max(r.error_frames) >= 0.1 * t.tolerance {
        println!(
            "warning: the reference's own error is not below a tenth of the tolerance, so errors near the tolerance are uncertain by about that much"
        );
    }
    println!(
        "{:<17} {:>5} {:>8} {:>10} {:>11} {:>10} {:>11}  verdict",
        "method", "spf", "substeps", "iterations", "dt", "error", "cost"
    );
    for c in &t.candidates {
        let error = c.error.map_or("-".to_string(), |e| format!("{e:.3e}"));
        let cost = if c.verdict == "dominated" {
            format!("~{:.3e}", c.cost)
        } else {
            format!("{:.3e}", c.cost)
        };
        println!(
            "{:<17} {:>5} {:>8} {:>10} {:>11.4e} {:>10} {:>11}  {}",
            c.method, c.steps_per_frame, c.substeps, c.iterations, c.dt, error, cost, c.verdict
        );
    }
    print!("{LEGEND}");
    match &t.choice {
        None => println!(
            "no method meets error {:.1e} at the steps tried (steps_per_frame {:?})",
            t.tolerance,
            tune::candidate_spf(lab)
        ),
        Some(c) => {
            let method = lab::Integrator::from_name(c.method).expect("a tuner candidate");
            let knob = tune::knob_text(method, c.substeps, c.iterations);
            println!(
                "choice: {} at steps_per_frame {}{knob} (dt {:.4e} s): error {:.2e} <= {:.1e} at cost {:.3e}, the cheapest of {} settings within the tolerance ({} run, {} skipped as dominated)",
                c.method, c.steps_per_frame, c.dt, c.error, t.tolerance, c.cost,
                t.candidates.iter().filter(|c| c.verdict == "within").count(),
                t.candidates.iter().filter(|c| c.verdict != "dominated").count(),
                t.candidates.iter().filter(|c| c.verdict == "dominated").count(),
            );
            println!("{}", damping_line(lab.cloth.damping, c.damping));
        }
    }
}

/// The damping the choice writes, at 4 significant digits (the file gets the exact value).
fn damping_line(old: f64, new: f64) -> String {
    format!(
        "damping {}% -> {}% keeps the drag rate at the new step",
        fmt_num(old),
        fmt_num(new)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_damping_line_is_short() {
        assert_eq!(
            damping_line(0.2, 0.7479399053475722),
            "damping 0.2% -> 0.7479% keeps the drag rate at the new step"
        );
    }
}
