//! `clothlab stability`: predicted and measured critical step of the explicit methods, at rest
//! and under the lab's load, and a ks × dt stability map.

use std::path::PathBuf;

use serde_json::json;

use super::study::parse_methods;
use super::{exit, CmdError, CmdResult};
use crate::lab::{self, Integrator};
use crate::study::{chart, stability, with_threads};

#[derive(clap::Args, Debug)]
pub struct Args {
    pub lab: PathBuf,
    /// One method (default: verlet and symplectic_euler)
    #[arg(long)]
    pub method: Option<String>,
    #[arg(long)]
    pub json: bool,
    /// Stability map over ks × dt as a PNG
    #[arg(long, value_name = "FILE.png")]
    pub png: Option<PathBuf>,
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
}

/// What the table's columns mean, printed under it.
pub const LEGEND: &str = "\
omega_max: the top vibration frequency of the cloth at rest, rad/s (from the spring stiffness and point mass)
drag: the drag rate c from cloth.damping, 1/s; gamma_s: the damping rate the springs' own damping gives the top mode, 1/s
predicted_dt: the largest stable step those predict, s; unloaded: the largest step measured stable at rest (gravity and wind off), s
omega_load: the top frequency under the lab's load (stretched springs stiffen it), rad/s; then its predicted step and the step measured on the lab's own run
diff: measured against predicted; none < 4x: no unstable step below 4 x the prediction
";

pub fn main(args: Args) -> CmdResult {
    let lab = lab::load(&args.lab).map_err(|e| CmdError(e.to_string()))?;
    let names: Vec<String> = args.method.iter().cloned().collect();
    let methods = parse_methods(&names, &[Integrator::Verlet, Integrator::SymplecticEuler])?;
    let (limits, cells) = with_threads(args.threads, || {
        let limits: Vec<_> = methods.iter().map(|&m| stability::limit(&lab, m)).collect();
        let cells = args.png.as_ref().map(|_| {
            let ks: Vec<f64> = (-2..=2).map(|i| lab.cloth.ks * 4f64.powi(i)).collect();
            let dts: Vec<f64> = (-3..=2).map(|i| lab.sim.dt() * 2f64.powi(i)).collect();
            // at rest (no gravity or wind): a soft cloth sagging past the blow-up strain within
            // the horizon is the load, not the step; the loaded limit is in the table
            stability::map(&stability::unloaded(&lab), &methods, &ks, &dts)
        });
        (limits, cells)
    })
    .map_err(CmdError)?;
    if let (Some(path), Some(cells)) = (&args.png, &cells) {
        chart::stability_map(
            cells,
            &format!(
                "stability at rest: {} (green stable, {} steps)",
                args.lab.display(),
                stability::HORIZON_STEPS
            ),
            path,
        )
        .map_err(CmdError)?;
    }
    if args.json {
        let first = limits.first();
        let v = json!({
            "lab": args.lab.display().to_string(),
            "dt": lab.sim.dt(),
            "omega_max": first.map(|l| l.omega_max),
            "predicted_dt": first.map(|l| l.predicted_dt),
            "measured_dt": first.and_then(|l| l.measured_dt),
            "methods": limits,
            "map": cells,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&v).map_err(|e| CmdError(e.to_string()))?
        );
    } else {
        println!(
            "stability of {} (lab dt {:.4e} s)",
            args.lab.display(),
            lab.sim.dt()
        );
        println!(
            "{:<17} {:>11} {:>9} {:>9} | {:>12} {:>12} {:>8} | {:>11} {:>12} {:>12} {:>8}",
            "method",
            "omega_max",
            "drag",
            "gamma_s",
            "predicted_dt",
            "unloaded",
            "diff",
            "omega_load",
            "predicted_dt",
            "measured_dt",
            "diff"
        );
        let measured = |m: Option<f64>, p: f64| match m {
            Some(m) => (format!("{m:.5e}"), format!("{:+.2}%", 100.0 * (m - p) / p)),
            None => ("none < 4x".into(), String::new()),
        };
        for l in &limits {
            let (mu, du) = measured(l.measured_dt_unloaded, l.predicted_dt);
            let (ml, dl) = measured(l.measured_dt, l.predicted_dt_loaded);
            println!(
                "{:<17} {:>11.4e} {:>9.3} {:>9.3} | {:>12.5e} {:>12} {:>8} | {:>11.4e} {:>12.5e} {:>12} {:>8}",
                // + 0.0: no drag is −ln(1)/dt = −0, shown as 0
                l.method, l.omega_max, l.drag_rate + 0.0, l.spring_gamma, l.predicted_dt, mu, du,
                l.omega_max_loaded, l.predicted_dt_loaded, ml, dl
            );
        }
        print!("{}", LEGEND);
    }
    Ok(exit::OK)
}
