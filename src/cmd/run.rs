//! `clothlab run`: run a lab headless and print a summary or one JSON object.

use std::io::IsTerminal;
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::Instant;

use super::{exit, CmdError, CmdResult};
use crate::lab::Lab;
use crate::out::record::run_json;
use crate::sim::run::{Duration, Run};
use crate::sim::Stats;

/// Arguments of `clothlab run`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The lab file (TOML, or a CS184 JSON scene)
    pub lab: PathBuf,
    /// Seconds of simulated time (default: the lab's sim.duration)
    #[arg(long, conflicts_with = "steps")]
    pub seconds: Option<f64>,
    /// Number of steps instead of seconds
    #[arg(long)]
    pub steps: Option<u64>,
    /// Worker threads (default: rayon's choice, one per core)
    #[arg(long)]
    pub threads: Option<usize>,
    /// Override a lab field, e.g. --set cloth.ks=20000 (repeatable)
    #[arg(long = "set", value_name = "FIELD=VALUE")]
    pub set: Vec<String>,
    /// Print one JSON object instead of the summary
    #[arg(long)]
    pub json: bool,
    /// Write the final positions as x,y,z lines in grid order
    #[arg(long, value_name = "FILE.csv")]
    pub dump_positions: Option<PathBuf>,
}

pub fn main(args: Args) -> CmdResult {
    let mut lab = crate::lab::load(&args.lab).map_err(|e| CmdError(e.to_string()))?;
    super::render::apply_sets(&mut lab, &args.set)?;
    if let Some(s) = args.seconds {
        if !(s.is_finite() && s >= 0.0) {
            return Err(CmdError(format!("--seconds {s}: must be a number ≥ 0")));
        }
    }
    let duration = match (args.seconds, args.steps) {
        (_, Some(n)) => Duration::Steps(n),
        (Some(s), None) => Duration::Seconds(s),
        (None, None) => Duration::Seconds(lab.sim.duration),
    };
    if args.threads == Some(0) {
        return Err(CmdError("--threads 0: must be at least 1".into()));
    }
    // Always on a pool's worker, even by default: from outside a pool every parallel loop is a
    // hand-off to the pool and back.
    let threads = args.threads.unwrap_or_else(rayon::current_num_threads);
    let run =
        crate::sim::par::with_threads(threads, || execute(&lab, duration)).map_err(CmdError)?;

    if let Some(path) = &args.dump_positions {
        let mut csv = String::with_capacity(run.cloth.point_count() * 40);
        csv.push_str("x,y,z\n");
        for p in &run.cloth.pos {
            csv.push_str(&format!("{},{},{}\n", p.x, p.y, p.z));
        }
        crate::out::atomic::write_atomic(path, csv.as_bytes())
            .map_err(|e| CmdError(format!("{}: {e}", path.display())))?;
    }
    let code = if run.stats.diverged.is_some() {
        exit::DIVERGED
    } else {
        exit::OK
    };
    if args.json {
        println!("{}", run_json(&lab, &run.stats, threads));
    } else {
        print!("{}", summary(&lab, &run.stats, threads));
    }
    Ok(code)
}

/// Runs the lab, with a progress bar on a terminal once the run has taken more than a second.
fn execute(lab: &Lab, duration: Duration) -> Run {
    let mut run = Run::new(lab);
    let steps = duration.steps(run.scene.dt);
    let bar = indicatif::ProgressBar::hidden();
    bar.set_length(steps);
    let tty = std::io::stderr().is_terminal();
    let started = Instant::now();
    let mut shown = false;
    run.run_for(steps, |_, stats| {
        if tty && !shown && started.elapsed().as_secs_f64() > 1.0 {
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            shown = true;
        }
        bar.set_position(stats.steps);
        ControlFlow::Continue(())
    });
    bar.finish_and_clear();
    run
}

/// The human summary.
pub fn summary(lab: &Lab, s: &Stats, threads: usize) -> String {
    let name = lab
        .source
        .as_ref()
        .map(|p| p.display().to_string())
        .unwrap_or_else(|| "(built-in lab)".into());
    let mut out = format!(
        "{name}: {} steps, {:.3} s simulated in {:.3} s ({:.0} steps/s, {threads} thread{})\n",
        s.steps,
        s.sim_time_s,
        s.wall_time_s,
        if s.wall_time_s > 0.0 {
            s.steps as f64 / s.wall_time_s
        } else {
            0.0
        },
        if threads == 1 { "" } else { "s" },
    );
    out += &format!(
        "  {} points, {} of {} springs intact ({} broke), max strain {:.4}\n",
        s.points, s.active_springs, s.springs, s.spring_breaks, s.max_strain
    );
    out += &format!(
        "  kinetic {:.4} J, potential {:.4} J, max speed {:.3} m/s, min y {:.4} m\n",
        s.kinetic_energy, s.potential_energy, s.max_speed, s.min_y
    );
    if s.self_collision_pairs_peak > 0 {
        out += &format!(
            "  self-collision pairs {} (peak {})\n",
            s.self_collision_pairs, s.self_collision_pairs_peak
        );
    }
    if s.provot_cap_hits > 0 {
        out += &format!(
            "  Provot bound not met in {} steps (a step started outside it)\n",
            s.provot_cap_hits
        );
    }
    if let Some(d) = &s.diverged {
        out += &format!(
            "  DIVERGED at step {} (t = {:.4} s): {}\n",
            d.step, d.time_s, d.reason
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::run::simulate;
    use serde_json::{json, Value};

    #[test]
    fn json_of_a_diverged_run_has_no_nan_and_names_the_step() {
        let mut lab = Lab::default();
        (lab.cloth.nx, lab.cloth.ny) = (10, 10);
        lab.cloth.pinned = vec![[0, 9], [9, 9]];
        lab.cloth.ks = 500_000.0;
        lab.cloth.point_mass = Some(0.06);
        let mut run = simulate(&lab, Duration::Seconds(1.0));
        run.stats.max_strain = f64::NAN;
        let text = run_json(&lab, &run.stats, 1).to_string();
        assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");
        let v: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["max_strain"], Value::Null);
        let step = v["diverged"]["step"].as_u64().expect("diverged object");
        assert_eq!(step, v["steps"].as_u64().unwrap());
        assert!(v["diverged"]["reason"]
            .as_str()
            .unwrap()
            .contains("kinetic energy"));
        assert!(summary(&lab, &run.stats, 1).contains("DIVERGED at step"));
    }

    #[test]
    fn json_of_a_calm_run_reports_diverged_false() {
        let mut lab = Lab::default();
        (lab.cloth.nx, lab.cloth.ny) = (8, 8);
        lab.cloth.pinned = vec![[0, 7], [7, 7]];
        let run = simulate(&lab, Duration::Steps(90));
        let v = run_json(&lab, &run.stats, 2);
        assert_eq!(v["diverged"], json!(false));
        assert_eq!(v["steps"], json!(90));
        assert_eq!(v["points"], json!(64));
        assert_eq!(v["threads"], json!(2));
    }
}
