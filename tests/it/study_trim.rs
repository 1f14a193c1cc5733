//! `clothlab trim`: a cloth compared with itself at another resolution (material-coordinate
//! resampling), coarsening that keeps the same cloth (mass per area, pins), the verdicts, and the
//! command's JSON, `--write` round trip and error messages.

use std::process::Command;

use clothlab::lab::{parse_toml, Lab};
use clothlab::out::progress::Progress;
use clothlab::sim::build::build_cloth;
use clothlab::sim::run::{simulate, Duration};
use clothlab::study::resample::{comparable, grid_edits, grid_of, onto};
use clothlab::study::trim::{edited, trim, Hooks, Part, Row, Settings, Trim};
use clothlab::study::tune::{self, frame_aligned};
use clothlab::study::{cloth_size, errors, rms_error, trajectory, Options};
use glam::DVec3;

/// A flat horizontal cloth (no jitter) on an nx × ny grid.
fn flat(nx: usize, ny: usize) -> Lab {
    let mut lab = Lab::default();
    lab.set("cloth.orientation", "horizontal").unwrap();
    lab.set("cloth.nx", &nx.to_string()).unwrap();
    lab.set("cloth.ny", &ny.to_string()).unwrap();
    lab
}

/// The rest positions of `lab`'s cloth moved by `d(u, v)` (material coordinates in [0, 1]²).
fn displaced(lab: &Lab, d: &dyn Fn(f64, f64) -> DVec3) -> Vec<DVec3> {
    let c = build_cloth(lab);
    c.rest_pos
        .iter()
        .map(|p| {
            let (u, v) = (p.x / lab.cloth.width, p.z / lab.cloth.height);
            *p + d(u, v)
        })
        .collect()
}

/// The error of the `coarse` grid's cloth against the `fine` one's, both displaced by `d`.
fn error_at(coarse: usize, fine: usize, d: &dyn Fn(f64, f64) -> DVec3) -> f64 {
    let (c, f) = (flat(coarse, coarse), flat(fine, fine));
    let resampled = onto(&displaced(&c, d), (coarse, coarse), (fine, fine));
    rms_error(
        &resampled,
        &displaced(&f, d),
        c.cloth.width.hypot(c.cloth.height),
    )
}

#[test]
fn a_cloth_matches_itself_at_another_resolution() {
    let affine = |u: f64, v: f64| DVec3::new(0.1 * u - 0.05 * v, 0.3 * u + 0.2 * v, 0.02 * v);
    for coarse in [7, 13, 25] {
        let e = error_at(coarse, 50, &affine);
        assert!(e < 1e-14, "an affine field is exact: {coarse}² vs 50²: {e}");
    }
    // a smooth fold: bilinear sampling is second order, so halving the spacing quarters it
    let fold = |u: f64, v: f64| {
        let pi = std::f64::consts::PI;
        DVec3::new(0.0, 0.1 * (pi * u).sin() * (2.0 * pi * v).cos(), 0.0)
    };
    let errors: Vec<f64> = [7, 13, 25]
        .iter()
        .map(|&n| error_at(n, 97, &fold))
        .collect();
    assert!(errors[0] < 1e-2, "{errors:?}");
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!((3.0..5.0).contains(&ratio), "{errors:?}: ratio {ratio}");
    }
}

#[test]
fn coarsening_keeps_the_mass_per_area_and_the_pins() {
    let mut lab = flat(50, 40);
    lab.set("cloth.pinned", "[[0, 39], [49, 39], [24, 0]]")
        .unwrap();
    let coarse = edited(&lab, &grid_edits(&lab, (25, 20))).unwrap();
    assert_eq!((coarse.cloth.nx, coarse.cloth.ny), (25, 20));
    let total = |l: &Lab| l.point_mass() * (l.cloth.nx * l.cloth.ny) as f64;
    assert!((total(&coarse) - total(&lab)).abs() < 1e-12 * total(&lab));
    assert_eq!(coarse.cloth.pinned, vec![[0, 19], [24, 19], [12, 0]]);
    // a lab that gives mass per point gets it scaled by the ratio of point counts
    lab.set("cloth.point_mass", "0.01").unwrap();
    let coarse = edited(&lab, &grid_edits(&lab, (25, 20))).unwrap();
    assert_eq!(coarse.cloth.point_mass, Some(0.01 * 4.0));
    assert!((total(&coarse) - total(&lab)).abs() < 1e-12 * total(&lab));
}

const HANGING: &str = "# a small hanging cloth
[cloth]
nx = 7   # points along the width
ny = 7
pinned = [[0, 6], [6, 6]]
";

fn trimmed(lab: &Lab, tolerance: f64, until: f64) -> Trim {
    trimmed_with(lab, tolerance, until, false)
}

/// [`trimmed`], with tune's search for the method and step when `method`.
fn trimmed_with(lab: &Lab, tolerance: f64, until: f64, method: bool) -> Trim {
    let on_row = |_: &Row| {};
    let hooks = Hooks {
        progress: &Progress::hidden(),
        cancel: None,
        on_row: &on_row,
    };
    let settings = Settings {
        tolerance,
        opts: Options {
            until,
            ..Options::default()
        },
        threads: 1,
        method,
    };
    trim(lab, &settings, &hooks).expect("not cancelled")
}

fn row<'a>(t: &'a Trim, change: &str) -> &'a Row {
    t.rows
        .iter()
        .find(|r| r.change == change)
        .unwrap_or_else(|| panic!("no row `{change}` in {:#?}", t.rows))
}

#[test]
fn bending_is_droppable_at_a_loose_tolerance_and_needed_at_a_tight_one() {
    let lab = parse_toml(HANGING, "hanging.toml").unwrap();
    let loose = trimmed(&lab, 0.5, 0.1);
    let bending = row(&loose, "bending springs off");
    assert_eq!(bending.verdict, "droppable");
    let e = bending.error.unwrap();
    assert!(e > 0.0 && e < 0.5, "{e}");
    let tight = trimmed(&lab, e / 2.0, 0.1);
    assert_eq!(row(&tight, "bending springs off").verdict, "needed");
    // the rows: the lab as written first, the chosen lab last, each candidate once
    assert_eq!(loose.rows[0].part, Part::AsWritten);
    assert_eq!(loose.chosen().part, Part::Chosen);
    assert!(loose.rows.iter().any(|r| r.change == "grid 4×4"));
    // a combination is run as a whole: its error is within the tolerance
    assert!(loose.chosen().error.unwrap() <= 0.5);
}

#[test]
fn a_candidate_that_explodes_is_marked_exploded() {
    // ks too stiff for Verlet at dt = 0.01 s on a 9² grid; a 5² grid's heavier points are not
    let lab = parse_toml(
        "[cloth]\nnx = 9\nny = 9\npinned = [[0, 8], [8, 8]]\nks = 15000.0\ndamping = 0.0\n\
         [sim]\nfps = 100.0\nsteps_per_frame = 1\nprovot = false\n",
        "stiff.toml",
    )
    .unwrap();
    let t = trimmed(&lab, 0.1, 0.3);
    let bending = row(&t, "bending springs off");
    assert_eq!(bending.verdict, "exploded");
    assert_eq!((bending.error, bending.cost), (None, None));
    assert!(bending.reason.is_some());
    assert_eq!(row(&t, "as written").verdict, "exploded");
    assert_eq!(row(&t, "grid 5×5").verdict, "droppable");
}

#[test]
fn the_chosen_lab_s_error_is_a_run_of_the_chosen_lab() {
    let lab = parse_toml(HANGING, "hanging.toml").unwrap();
    let (tolerance, until) = (5e-2, 0.1);
    let t = trimmed_with(&lab, tolerance, until, true);
    let chosen = t.chosen();
    assert_eq!(chosen.verdict, "within");
    // at 5e-2 the 7² cloth gets a coarser grid and tune's method: the chosen lab differs from
    // every row before it and its run is its own
    assert!(t.method.is_some(), "{:#?}", t.rows);
    let fields: Vec<&str> = chosen.edits.iter().map(|(f, _)| f.as_str()).collect();
    assert!(
        fields.contains(&"cloth.nx") && fields.contains(&"sim.integrator"),
        "{fields:?}"
    );
    // the chosen lab run from its edits, against the full model's reference, reads the same
    let model = edited(&lab, &chosen.edits).unwrap();
    let opts = frame_aligned(
        &lab,
        &Options {
            until,
            ..Options::default()
        },
    );
    let (size, springs) = (cloth_size(&lab), build_cloth(&lab).springs.len() as f64);
    let (reference, r) =
        tune::reference(&lab, tolerance, &opts, size, springs, &Progress::hidden());
    assert_eq!(r.dt, t.reference.dt);
    let run = trajectory(&model, model.sim.integrator, model.sim.dt(), &opts);
    let ratio = springs / build_cloth(&model).springs.len() as f64;
    let resampled = comparable(&run, grid_of(&model), grid_of(&lab), ratio);
    let (e, ef) = errors(&resampled, &reference, false, size, springs);
    let reported = chosen.error.unwrap();
    assert!(
        (reported - e.max(ef)).abs() <= 1e-9 * reported,
        "reported {reported}, the chosen lab's run {}",
        e.max(ef)
    );
    assert!(reported <= tolerance);
}

#[test]
fn a_reference_not_converged_at_the_tolerance_judges_nothing() {
    // RK4 at 1/32 of the step still differs from itself at half that step by far more than
    // 1e-17: no verdict at that tolerance is certain, so tune's search is not run
    let lab = parse_toml(HANGING, "hanging.toml").unwrap();
    let t = trimmed_with(&lab, 1e-17, 0.1, true);
    assert!(!t.judged());
    assert!(t.reference.error.max(t.reference.error_frames) > 1e-17);
    assert!(t.method.is_none());
    assert_eq!(t.chosen().change, "chosen (the lab's method and step)");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hanging.toml");
    std::fs::write(&path, HANGING).unwrap();
    let file = path.to_str().unwrap();
    let out = clothlab(&[
        "trim",
        file,
        "--tolerance",
        "1e-17",
        "--until",
        "0.1",
        "--write",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("is over 1.0e-17 (RK4 at half its step differs by that much): nothing can be judged at this tolerance"),
        "{stdout}"
    );
    // nothing is written from a trim that judged nothing
    assert_eq!(std::fs::read_to_string(&path).unwrap(), HANGING);
}

/// A small cloth (30 cm, points 2.7 cm apart, pushed apart closer than 2.4 cm) that falls onto
/// a plane and folds onto itself, self-collision on.
const FOLDING: &str = "[cloth]
nx = 12
ny = 12
width = 0.3
height = 0.3
thickness = 0.012
orientation = \"vertical\"
pinned = []
offset = [0.0, 0.3, 0.0]
[sim]
integrator = \"symplectic_euler\"
provot = false
[self_collision]
enabled = true
[[plane]]
";

#[test]
fn a_study_run_at_the_lab_s_step_is_the_lab_s_own_run() {
    // trim and tune score the lab as it runs: self-collision's push (spread over a frame's
    // steps) must be the lab's in a study run too, whatever the samples
    let lab = parse_toml(FOLDING, "folding.toml").unwrap();
    let opts = frame_aligned(
        &lab,
        &Options {
            until: 0.6,
            ..Options::default()
        },
    );
    let t = trajectory(&lab, lab.sim.integrator, lab.sim.dt(), &opts);
    assert_eq!(t.dt, lab.sim.dt());
    let own = simulate(&lab, Duration::Steps(t.steps));
    assert!(
        own.stats.self_collision_pairs_peak > 0,
        "the cloth must touch itself for this test to mean anything"
    );
    let e = rms_error(t.frames.last().unwrap(), &own.cloth.pos, cloth_size(&lab));
    assert!(e < 1e-12, "the study's run is {e} from the lab's own");
}

fn clothlab(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn json_has_every_row_and_write_puts_the_chosen_lab_into_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hanging.toml");
    std::fs::write(&path, HANGING).unwrap();
    let file = path.to_str().unwrap();
    let out = clothlab(&[
        "trim",
        file,
        "--tolerance",
        "5e-2",
        "--until",
        "0.1",
        "--json",
        "--write",
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(String::from_utf8_lossy(&out.stderr), "");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v["rows"].as_array().unwrap();
    let changes: Vec<&str> = rows.iter().map(|r| r["change"].as_str().unwrap()).collect();
    for c in [
        "as written",
        "structural springs off",
        "bending springs off",
        "grid 4×7",
    ] {
        assert!(changes.contains(&c), "{changes:?}");
    }
    let chosen = rows.last().unwrap();
    assert_eq!(chosen["part"], "chosen");
    assert!(chosen["error"].as_f64().unwrap() <= 5e-2);
    let edits: Vec<(String, String)> = chosen["edits"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            let pair = e.as_array().unwrap();
            (
                pair[0].as_str().unwrap().to_string(),
                pair[1].as_str().unwrap().to_string(),
            )
        })
        .collect();
    assert!(
        !edits.is_empty(),
        "a 7² cloth at 5e-2 has something to drop"
    );
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("# a small hanging cloth") && text.contains("# points along the width"));
    let written = parse_toml(&text, "hanging.toml").unwrap();
    let expected = edited(&parse_toml(HANGING, "hanging.toml").unwrap(), &edits).unwrap();
    assert_eq!(written, expected);
}

#[test]
fn bad_arguments_get_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hanging.toml");
    std::fs::write(&path, HANGING).unwrap();
    let file = path.to_str().unwrap();
    for (args, message) in [
        (
            vec!["--tolerance", "0"],
            "clothlab: --tolerance 0: must be > 0\n",
        ),
        (
            vec!["--tolerance", "-1e-3"],
            "clothlab: --tolerance -0.001: must be > 0\n",
        ),
        (
            vec!["--tolerance", "1e-2", "--until", "0"],
            "clothlab: --until 0: must be > 0\n",
        ),
    ] {
        let mut all = vec!["trim", file];
        all.extend(args);
        let out = clothlab(&all);
        assert_eq!(out.status.code(), Some(2));
        assert_eq!(String::from_utf8_lossy(&out.stderr), message);
    }
    let out = clothlab(&["trim", "no/such.toml", "--tolerance", "1e-2"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).starts_with("clothlab: no/such.toml: cannot read"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
