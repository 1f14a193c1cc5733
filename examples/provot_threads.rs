//! Times the Provot pass alone on one and two threads, on the same input many times over, for a
//! thread-count comparison that survives a loaded machine (the minimum and median of each):
//! `cargo run --release --features probes --example provot_threads --
//! labs/pinned2.toml [steps before] [repeats]`.
//! The input: the lab's cloth after `steps before` steps, then one Verlet step under gravity
//! alone (the stretch the pass takes out each step).

use std::time::Instant;

use clothlab::sim::constraints::Provot;
use clothlab::sim::run::Run;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let lab = clothlab::lab::load(std::path::Path::new(&args[0])).expect("a lab");
    let before: usize = args.get(1).map_or(1350, |s| s.parse().unwrap());
    let repeats: usize = args.get(2).map_or(300, |s| s.parse().unwrap());
    let mut run = Run::new(&lab);
    let mut prev = run.cloth.pos.clone();
    for _ in 0..before {
        prev.clone_from(&run.cloth.pos);
        run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
    }
    let limit = run.scene.provot.expect("a lab with the Provot pass").limit;
    let mut input = run.cloth.clone();
    input.prev.clone_from(&input.pos);
    let fall = run.scene.gravity * run.scene.dt * run.scene.dt;
    for (p, x) in input.pos.iter_mut().enumerate() {
        if !input.pinned[p] {
            *x += (*x - prev[p]) + fall;
        }
    }
    let mut results = Vec::new();
    for threads in [1, 2] {
        let (times, report, out) = clothlab::sim::par::with_threads(threads, || {
            let mut pass = Provot::default();
            let mut times = Vec::new();
            let (mut report, mut out) = (Default::default(), input.clone());
            for _ in 0..repeats {
                let mut cloth = input.clone();
                let t = Instant::now();
                report = pass.run(&mut cloth, limit);
                times.push(t.elapsed().as_secs_f64() * 1e6);
                out = cloth;
            }
            (times, report, out)
        })
        .unwrap();
        let mut sorted = times.clone();
        sorted.sort_by(f64::total_cmp);
        println!(
            "{threads} thread(s): min {:.1} µs, median {:.1} µs ({} sweeps, {} fixes, {} checks)",
            sorted[0],
            sorted[sorted.len() / 2],
            report.sweeps,
            report.fixes,
            report.spring_checks
        );
        results.push((sorted[0], out.pos));
    }
    assert_eq!(results[0].1, results[1].1, "one and two threads differ");
    println!(
        "min ratio 1 / 2 threads: {:.2}",
        results[0].0 / results[1].0
    );
}
