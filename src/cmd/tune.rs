//! `clothlab tune`: the cheapest method and step meeting an error tolerance; `--write` puts it
//! into the lab file (comments and layout kept).

use std::path::PathBuf;

use super::{exit, CmdError, CmdResult};
use crate::lab::{self, edit};
use crate::study::{tune, with_threads, Options};

#[derive(clap::Args, Debug)]
pub struct Args {
    pub lab: PathBuf,
    /// Largest allowed error (RMS distance / cloth size, end time and sampled frames)
    #[arg(long)]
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
    if !(args.tolerance > 0.0) {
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
    let (study, choice) = with_threads(args.threads, || {
        tune::tune(&lab, args.tolerance, &opts, args.threads)
    })
    .map_err(CmdError)?;
    if args.json {
        let v =
            serde_json::json!({ "tolerance": args.tolerance, "choice": choice, "study": study });
        println!(
            "{}",
            serde_json::to_string_pretty(&v).map_err(|e| CmdError(e.to_string()))?
        );
    }
    let Some(c) = choice else {
        if !args.json {
            println!(
                "no method meets error {:.1e} at the steps tried (steps_per_frame {:?})",
                args.tolerance,
                tune::candidate_spf(&lab)
            );
        }
        return Ok(exit::CHECK_FAILED);
    };
    if !args.json {
        println!(
            "{}: {} at steps_per_frame {} (dt {:.4e} s): error {:.2e} <= {:.1e}, cost {:.3e} s per simulated s, the cheapest of {} runs within the tolerance ({} tried, {} thread(s))",
            args.lab.display(), c.method, c.steps_per_frame, c.dt, c.error, args.tolerance, c.cost,
            study.points.iter().filter(|p| !p.exploded && p.error.max(p.error_frames) <= args.tolerance).count(),
            study.points.len(), study.threads,
        );
        if c.method == "xpbd" {
            println!("xpbd: one substep of one iteration per step, so steps_per_frame is its substep count");
        }
        println!(
            "damping {}% -> {}% keeps the drag rate at the new step",
            lab.cloth.damping, c.damping
        );
    }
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
