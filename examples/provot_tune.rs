//! Measures the Provot pass's knobs against each other on a lab (sweeps per step, fallbacks, µs):
//! `cargo run --release --features probes --example provot_tune --
//! labs/pinned2.toml 2.0 [sor slack max_sweeps _ N]`
//! (N: rescale the grid to N × N points as `clothlab bench --sizes` does).

use clothlab::sim::constraints::ProvotParams;
use clothlab::sim::run::{Duration, Run};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut lab = clothlab::lab::load(std::path::Path::new(&args[0])).expect("a lab");
    if let Some(n) = args.get(6) {
        lab = clothlab::cmd::bench::rescaled(&lab, n.parse().unwrap());
    }
    let seconds: f64 = args.get(1).map_or(2.0, |s| s.parse().unwrap());
    let d = ProvotParams::default();
    let arg = |i: usize, def: f64| args.get(i).map_or(def, |s| s.parse().unwrap());
    let params = ProvotParams {
        over_relax: arg(2, d.over_relax),
        slack: arg(3, d.slack),
        max_sweeps: arg(4, d.max_sweeps as f64) as u32,
        ..d
    };
    let mut run = Run::new(&lab);
    run.stepper.provot.params = params;
    let steps = Duration::Seconds(seconds).steps(run.scene.dt);
    let mut fixes = 0u64;
    for _ in 0..steps {
        run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
        fixes += run.stepper.provot.last.fixes;
        if run.stats.diverged.is_some() {
            break;
        }
    }
    let s = &run.stats;
    println!(
        "{}² {params:?}: sweeps mean {:.2} max {}, checks/step {:.0}, fixes/step {:.0} (springs {}), fallbacks {} (t min {:?}), cap hits {}, \
         Provot {:.0} µs/step, {:.0} steps/s, max strain {:.6}, KE {:.4}, min y {:.4}",
        lab.cloth.nx,
        s.provot_sweeps_total as f64 / s.steps as f64,
        s.provot_sweeps_max,
        s.provot_spring_checks_total as f64 / s.steps as f64,
        fixes as f64 / s.steps as f64,
        s.springs,
        s.provot_fallbacks,
        s.provot_fallback_t_min,
        s.provot_cap_hits,
        s.stage.constraints / s.steps as f64 * 1e6,
        s.steps as f64 / s.wall_time_s,
        s.max_strain,
        s.kinetic_energy,
        s.min_y
    );
}
