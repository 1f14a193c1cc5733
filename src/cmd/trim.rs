//! `clothlab trim`: the parts of a lab's model it can drop or coarsen within an error tolerance,
//! a row each as it is measured, then the combination chosen; `--write` puts it into the lab
//! file (comments and layout kept), as `tune --write` does.

use std::path::PathBuf;

use super::{exit, CmdError, CmdResult};
use crate::lab::{self, edit};
use crate::out::num::fmt_num;
use crate::out::progress::Progress;
use crate::study::trim::{self, Hooks, Row, Settings};
use crate::study::{with_threads, Options};

#[derive(clap::Args, Debug)]
pub struct Args {
    pub lab: PathBuf,
    /// Largest allowed error (RMS distance / cloth size, end time and sampled frames)
    #[arg(long, allow_hyphen_values = true)]
    pub tolerance: f64,
    /// Simulated seconds compared [default: the lab's sim.duration, at most 1]
    #[arg(long, allow_hyphen_values = true)]
    pub until: Option<f64>,
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Write the chosen combination into the lab
    #[arg(long)]
    pub write: bool,
    /// Print one JSON object instead of the table
    #[arg(long)]
    pub json: bool,
}

/// What the table's columns mean, printed under it.
pub const LEGEND: &str = "\
error: RMS distance of the points from the full model's reference / cloth diagonal, the larger of the end time's and the sampled frames'
  (a coarser grid is sampled at the reference's material points; compared by statistics: of broken springs, lowest point and max strain)
cost: wall seconds per simulated second, the lab's method and step (one run; on a busy machine costs are noisy); speed-up: the lab as written's cost over the row's
";

pub fn main(args: Args) -> CmdResult {
    if !(args.tolerance > 0.0 && args.tolerance.is_finite()) {
        return Err(CmdError(format!(
            "--tolerance {}: must be > 0",
            args.tolerance
        )));
    }
    if let Some(until) = args.until.filter(|u| !(*u > 0.0 && u.is_finite())) {
        return Err(CmdError(format!("--until {until}: must be > 0")));
    }
    let lab = lab::load(&args.lab).map_err(|e| CmdError(e.to_string()))?;
    let until = args.until.unwrap_or_else(|| trim::default_until(&lab));
    let settings = Settings {
        tolerance: args.tolerance,
        opts: Options {
            until,
            ..Options::default()
        },
        threads: args.threads,
        method: true,
    };
    let progress = Progress::new(&format!("trim {}", args.lab.display()), 0);
    let by_stats = crate::study::compared_by_statistics(&lab);
    if !args.json {
        progress.println(format!(
            "{}: tolerance {:.1e}, {} thread(s), compared by {}",
            args.lab.display(),
            args.tolerance,
            args.threads,
            if by_stats {
                "statistics (contact or tearing; traj: the positions' error, for information)"
            } else {
                "trajectories"
            }
        ));
        progress.println(header(by_stats));
    }
    let on_row = |r: &Row| {
        if !args.json {
            progress.println(row_line(r, by_stats));
        }
    };
    let hooks = Hooks {
        progress: &progress,
        cancel: None,
        on_row: &on_row,
    };
    let result = with_threads(args.threads, || trim::trim(&lab, &settings, &hooks))
        .map_err(CmdError)?
        .expect("not cancelled");
    progress.finish();
    let chosen = result.chosen();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&result).map_err(|e| CmdError(e.to_string()))?
        );
    } else {
        print!("{LEGEND}");
        let r = &result.reference;
        println!(
            "reference {} at dt {:.3e} s over {} s ({} samples), its own error {:.1e}",
            r.method,
            r.dt,
            fmt_num(result.until),
            result.samples,
            r.error.max(r.error_frames)
        );
        if let Some(m) = &result.method {
            println!(
                "method: {} at steps_per_frame {} (tune's search on the trimmed model)",
                m.method, m.steps_per_frame
            );
        }
        println!("{}", summary(&result));
    }
    if chosen.verdict != "within" || !result.judged() {
        return Ok(exit::CHECK_FAILED);
    }
    if args.write {
        let file = args.lab.display().to_string();
        let text = std::fs::read_to_string(&args.lab)
            .map_err(|e| CmdError(format!("cannot read {file}: {e}")))?;
        let out =
            edit::apply_edits(&text, &file, &chosen.edits).map_err(|e| CmdError(e.to_string()))?;
        edit::save(&args.lab, &out).map_err(|e| CmdError(format!("cannot write {file}: {e}")))?;
        if !args.json {
            println!("wrote {file}");
        }
    }
    Ok(exit::OK)
}

/// The table's header line.
pub fn header(by_stats: bool) -> String {
    let traj = if by_stats {
        format!(" {:>10}", "traj")
    } else {
        String::new()
    };
    format!(
        "{:<40} {:>10}{traj} {:>10} {:>8}  verdict",
        "change", "error", "cost", "speed-up"
    )
}

/// One row of the table.
pub fn row_line(r: &Row, by_stats: bool) -> String {
    let e = |x: Option<f64>| x.map_or("-".to_string(), |e| format!("{e:.3e}"));
    let traj = if by_stats {
        format!(" {:>10}", e(r.trajectory_error))
    } else {
        String::new()
    };
    let cost = r.cost.map_or("-".to_string(), |c| format!("{c:.3e}"));
    let speedup = r.speedup.map_or("-".to_string(), |s| format!("{s:.2}×"));
    format!(
        "{:<40} {:>10}{traj} {:>10} {:>8}  {}",
        r.change,
        e(r.error),
        cost,
        speedup,
        r.verdict
    )
}

/// An edit's value as the closing line shows it: a computed float (the damping that keeps the
/// drag rate at a new step) at four significant digits, as `tune` shows it; `--write` writes it
/// whole.
fn shown_value(v: &str) -> String {
    match v.parse::<f64>() {
        Ok(x) if v.len() > 8 && x.is_finite() => fmt_num(x),
        _ => v.to_string(),
    }
}

/// The closing line: what the chosen lab changes and what it saves.
pub fn summary(t: &trim::Trim) -> String {
    let c = t.chosen();
    if !t.judged() {
        let reference = t.reference.error.max(t.reference.error_frames);
        return format!(
            "the reference's own error {reference:.1e} is over {:.1e} (RK4 at half its step differs by that much): nothing can be judged at this tolerance; try a looser one or a shorter --until",
            t.tolerance
        );
    }
    let fields: Vec<String> = c
        .edits
        .iter()
        .map(|(k, v)| format!("{k} = {}", shown_value(v)))
        .collect();
    match c.error {
        Some(e) if c.verdict == "within" => format!(
            "chosen: error {e:.2e} <= {:.1e}, {} the lab as written's speed; {}",
            t.tolerance,
            c.speedup
                .map_or("-".to_string(), |s| format!("{s:.2}×")),
            if fields.is_empty() {
                "nothing to change".to_string()
            } else {
                fields.join(", ")
            }
        ),
        _ => format!(
            "the lab as written is not within {:.1e} of the reference at its own method and step; run `clothlab tune` first",
            t.tolerance
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::shown_value;

    #[test]
    fn a_computed_damping_shows_four_digits_and_short_values_stay_as_written() {
        assert_eq!(shown_value("0.7479399053475722"), "0.7479");
        assert_eq!(shown_value("0.0"), "0.0");
        assert_eq!(shown_value("\"symplectic_euler\""), "\"symplectic_euler\"");
        assert_eq!(shown_value("25"), "25");
    }
}
