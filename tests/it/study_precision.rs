//! The work-precision study and the tuner on a small smooth lab: the reference is more accurate
//! than anything plotted, the CSV and PNG come out, and the tuner's choice meets its tolerance
//! when checked independently.

use clothlab::lab::{parse_toml, Integrator};
use clothlab::study::precision::{study, to_csv};
use clothlab::study::{chart, errors, trajectory, tune, Options};

const LAB: &str = r#"
[cloth]
nx = 5
ny = 5
width = 0.4
height = 0.4
orientation = "vertical"
pinned = [[0, 4], [4, 4]]
ks = 100.0
point_mass = 0.01
damping = 0.2
spring_damping = 0.01
[sim]
fps = 100.0
steps_per_frame = 4
provot = true
"#;

#[test]
fn reference_error_is_below_the_smallest_error_plotted_and_outputs_are_written() {
    let lab = parse_toml(LAB, "small.toml").unwrap();
    let opts = Options {
        until: 0.2,
        samples: 4,
        ..Options::default()
    };
    let methods = [
        Integrator::SymplecticEuler,
        Integrator::ImplicitEuler,
        Integrator::Xpbd,
    ];
    let s = study(&lab, &methods, &[2.5e-3, 1.25e-3, 6.25e-4], &opts, 1, 1);
    assert!(!s.provot, "the study runs without Provot unless asked");
    assert!(
        s.reference_ok,
        "reference error {} vs smallest {}",
        s.reference.error, s.min_error
    );
    assert!(s.reference.error < s.min_error);
    assert_eq!(s.points.len(), 9);
    let csv = to_csv(&s);
    assert!(csv.starts_with("method,dt,steps,error,error_frames,cost,exploded\n"));
    assert_eq!(csv.lines().count(), 10);
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("wp.png");
    chart::work_precision(&s, "test", &png).unwrap();
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (900, 640));
    // error falls with the step for each convergent method
    for m in methods {
        let e: Vec<f64> = s
            .points
            .iter()
            .filter(|p| p.method == m.name())
            .map(|p| p.error)
            .collect();
        assert!(e[0] > e[1] && e[1] > e[2], "{}: {e:?}", m.name());
    }
}

#[test]
fn tune_choice_meets_the_tolerance_when_checked_independently() {
    let lab = parse_toml(LAB, "small.toml").unwrap();
    let opts = Options {
        until: 0.2,
        samples: 4,
        ..Options::default()
    };
    let tolerance = 1e-3;
    let tuning = tune::tune(&lab, tolerance, &opts, 1);
    let c = tuning.choice.clone().expect("some method meets 1e-3");
    // apply the edits to the text, re-read the lab, and measure it against a fresh reference
    let text = clothlab::lab::edit::apply_edits(LAB, "small.toml", &c.edits).unwrap();
    let tuned = parse_toml(&text, "small.toml").unwrap();
    assert_eq!(tuned.sim.integrator.name(), c.method);
    assert_eq!(tuned.sim.steps_per_frame, c.steps_per_frame);
    match tuned.sim.integrator {
        Integrator::Xpbd => assert_eq!(tuned.sim.substeps, c.substeps),
        Integrator::Vbd => assert_eq!(tuned.sim.iterations, c.iterations),
        _ => {}
    }
    // the report says why: every method was considered, and the choice is the cheapest of the
    // settings that were run and came within the tolerance
    for m in tune::CANDIDATES {
        assert!(
            tuning.candidates.iter().any(|k| k.method == m.name()),
            "{} was never considered",
            m.name()
        );
    }
    let within: Vec<_> = tuning
        .candidates
        .iter()
        .filter(|k| k.verdict == "within")
        .collect();
    assert!(within.iter().all(|k| k.error.unwrap() <= tolerance));
    assert!(
        within.iter().all(|k| k.cost >= c.cost),
        "a cheaper setting was within"
    );
    assert!(tuning.reference.error.max(tuning.reference.error_frames) < 0.1 * tolerance);
    let reference = trajectory(&lab, Integrator::Rk4, 1e-5, &opts);
    let run = trajectory(&tuned, tuned.sim.integrator, tuned.sim.dt(), &opts);
    let size = clothlab::study::cloth_size(&lab);
    let (end, frames) = errors(&run, &reference, false, size, 1.0);
    assert!(
        end.max(frames) <= tolerance,
        "{}: error {end} / {frames}",
        c.method
    );
}
