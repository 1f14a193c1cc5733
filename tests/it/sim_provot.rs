//! Provot's guarantee on the shipped heavy cloths: every spring within (1 + limit) · rest + 1e-4
//! strain after every step, never a step that misses it, at a few sweeps' cost; and the pass's
//! cached constraints follow the springs when they tear.

use clothlab::lab::{Lab, Orientation};
use clothlab::sim::constraints::{max_excess_strain, GUARANTEED_TOLERANCE};
use clothlab::sim::run::Run;
use clothlab::sim::scene::PROVOT_LIMIT;

fn shipped(name: &str) -> Lab {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("labs")
        .join(name);
    clothlab::lab::load(&path).expect("a shipped lab")
}

/// `f` on a pool of `threads` threads.
fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    clothlab::sim::par::with_threads(threads, f).unwrap()
}

#[test]
fn pinned4_keeps_every_spring_within_the_bound_after_every_step() {
    let mut run = Run::new(&shipped("pinned4.toml"));
    assert_eq!(run.scene.provot.map(|p| p.limit), Some(PROVOT_LIMIT));
    // 0.15 s: the cloth falls from flat into its four-corner bowl, the hardest part for the pass
    for _ in 0..400 {
        run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
        let excess = max_excess_strain(&run.cloth, PROVOT_LIMIT);
        assert!(
            excess <= GUARANTEED_TOLERANCE,
            "step {}: a spring is {excess:e} over the limit",
            run.stats.steps
        );
    }
    let s = &run.stats;
    assert_eq!(s.provot_cap_hits, 0);
    assert_eq!(s.provot_fallbacks, 0, "the sweeps finish without the blend");
    assert_eq!(s.pinned_drift, 0.0);
    // it sagged (so the pass had work to do) ...
    let middle = run.cloth.pos[run.cloth.index(25, 25)];
    assert!(middle.y < 0.97, "the middle is at {}", middle.y);
    // ... at the cost of a few full sweeps' worth of spring checks per step
    let full_sweeps = s.provot_spring_checks_total as f64 / (s.steps as f64 * s.springs as f64);
    assert!(full_sweeps < 3.0, "{full_sweeps:.2} full sweeps per step");
}

/// A 10 × 10 vertical cloth hung by its whole top row, without damping, so a loose piece falls
/// freely.
fn hanging_sheet() -> Lab {
    let mut lab = Lab::default();
    (lab.cloth.nx, lab.cloth.ny) = (10, 10);
    lab.cloth.orientation = Orientation::Vertical;
    lab.cloth.pinned = (0..10).map(|i| [i, 9]).collect();
    lab.cloth.damping = 0.0;
    lab
}

#[test]
fn a_strip_cut_off_falls_freely_instead_of_hanging_from_stale_constraints() {
    let mut run = Run::new(&hanging_sheet());
    // a few steps first, so the pass has built its cached springs for the whole cloth
    for _ in 0..30 {
        run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
    }
    // cut every spring between rows 0..=4 and rows 5..=9
    let nx = run.cloth.nx;
    let s = &mut run.cloth.springs;
    for k in 0..s.len() {
        let (ja, jb) = (s.a()[k] as usize / nx, s.b()[k] as usize / nx);
        if ja.min(jb) <= 4 && ja.max(jb) >= 5 {
            s.kill(k);
        }
    }
    let strip: Vec<usize> = (0..5 * nx).collect();
    let mean_y =
        |run: &Run| strip.iter().map(|&p| run.cloth.pos[p].y).sum::<f64>() / strip.len() as f64;
    let before = mean_y(&run);
    let steps = 540; // 0.2 s
    for _ in 0..steps {
        run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
        assert!(max_excess_strain(&run.cloth, PROVOT_LIMIT) <= GUARANTEED_TOLERANCE);
    }
    let t = steps as f64 * run.scene.dt;
    let fall = before - mean_y(&run);
    // free fall drops ½ g t² = 0.196 m; springs cached from before the cut would hold the strip
    // where it hung
    assert!(
        fall > 0.9 * 0.5 * 9.8 * t * t,
        "the cut strip fell only {fall} m in {t} s"
    );
    // the upper half still hangs from its pins
    let top_row_low = (5 * nx..6 * nx)
        .map(|p| run.cloth.pos[p].y)
        .fold(f64::INFINITY, f64::min);
    assert!(
        top_row_low > 0.4,
        "the kept half's lowest row is at {top_row_low}"
    );
    assert_eq!(run.stats.provot_cap_hits, 0);
}

#[test]
fn a_slit_across_the_middle_keeps_the_bound_and_the_same_bits_on_one_and_two_threads() {
    // pinned2 at 64² (from SPLIT_MIN_POINTS on) is swept as two halves and the band between
    // them; a slit through the band's columns leaves holes in both, which the pass must skip
    // alike on any thread count
    let mut lab = shipped("pinned2.toml");
    (lab.cloth.nx, lab.cloth.ny) = (64, 64);
    lab.cloth.pinned = vec![[0, 63], [63, 63]];
    const { assert!(64 * 64 >= clothlab::sim::constraints::SPLIT_MIN_POINTS) };
    let run_on = |threads: usize| {
        on_threads(threads, || {
            let mut run = Run::new(&lab);
            let nx = run.cloth.nx;
            for step in 0..160 {
                if step == 40 {
                    // cut every spring with an end in columns 30..=34 of rows 26..=38
                    let s = &mut run.cloth.springs;
                    for k in 0..s.len() {
                        let cut = |p: u32| {
                            let (i, j) = (p as usize % nx, p as usize / nx);
                            (30..=34).contains(&i) && (26..=38).contains(&j)
                        };
                        if cut(s.a()[k]) || cut(s.b()[k]) {
                            s.kill(k);
                        }
                    }
                }
                run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
                let excess = max_excess_strain(&run.cloth, PROVOT_LIMIT);
                assert!(excess <= GUARANTEED_TOLERANCE, "step {step}: {excess:e}");
            }
            assert_eq!(run.stats.provot_cap_hits, 0);
            (run.cloth.pos, run.stats.provot_spring_checks_total)
        })
    };
    let (one, checks) = run_on(1);
    assert!(
        checks > 160 * 23_000,
        "the pass checked every spring each step ({checks})"
    );
    assert_eq!(one, run_on(2).0);
}

/// A 20 × 20 sheet hanging from its top corners (pinned2's set-up, smaller), run `seconds`.
fn hanging(sweeps: u32, velocity: &str, seconds: f64) -> Run {
    let mut lab = shipped("pinned2.toml");
    lab.set("cloth.nx", "20").unwrap();
    lab.set("cloth.ny", "20").unwrap();
    lab.set("cloth.pinned", "[[0, 19], [19, 19]]").unwrap();
    lab.set("sim.provot_sweeps", &sweeps.to_string()).unwrap();
    lab.set("sim.provot_velocity", &format!("\"{velocity}\""))
        .unwrap();
    let mut run = Run::new(&lab);
    let steps = (seconds / run.scene.dt).round() as u64;
    while run.stats.steps < steps && run.stats.diverged.is_none() {
        run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
    }
    run
}

#[test]
fn a_single_sweep_runs_one_sweep_a_step_and_reports_the_strain_it_reached() {
    // the course's plain projections, one sweep a step: stable, but not within the bound
    let run = hanging(1, "course", 0.1);
    let s = &run.stats;
    assert!(s.diverged.is_none(), "{:?}", s.diverged);
    // a plain projection adds no energy (over-relaxed, one sweep a step diverged at 0.18 s)
    let later = hanging(1, "course", 0.5);
    assert!(later.stats.diverged.is_none(), "{:?}", later.stats.diverged);
    assert_eq!(s.provot_sweeps_total, s.steps, "one sweep every step");
    assert_eq!(s.provot_sweeps_max, 1);
    assert_eq!((s.provot_fallbacks, s.provot_fallback_t_min), (0, None));
    // the bound is not promised: the sweep leaves springs over it, and max_strain shows it
    let excess = max_excess_strain(&run.cloth, PROVOT_LIMIT);
    assert!(excess > GUARANTEED_TOLERANCE, "{excess:e}");
    assert!((s.max_strain - (PROVOT_LIMIT + excess)).abs() < 1e-9);
    let exact = hanging(0, "course", 0.1);
    assert!(max_excess_strain(&exact.cloth, PROVOT_LIMIT) <= GUARANTEED_TOLERANCE);
    assert!(exact.stats.provot_sweeps_max > 1);
}

#[test]
fn the_course_velocity_jitters_at_rest_while_the_frame_energy_shows_it_is_still() {
    // course (today's default): the cloth hangs still over a frame, yet each step's velocity
    // carries Provot's corrections, so the per-step energy stays several times the frame's
    let run = hanging(0, "course", 6.0);
    let s = &run.stats;
    assert!(s.kinetic_energy_frame < 0.2, "{s:?}");
    assert!(s.kinetic_energy > 3.0 * s.kinetic_energy_frame, "{s:?}");
}

#[test]
fn keep_moves_the_previous_positions_with_the_correction_so_it_adds_no_velocity() {
    // one step from rest: the same positions either way; keep's velocity is the integrator's
    // alone (what the step would carry with the pass off), course's includes the correction
    let step = |velocity: &str, provot: bool| {
        let mut lab = shipped("pinned2.toml");
        lab.set("sim.provot_velocity", &format!("\"{velocity}\""))
            .unwrap();
        lab.set("sim.provot", &provot.to_string()).unwrap();
        let mut run = Run::new(&lab);
        // a start stretched 20 % downwards from the pinned top edge, at rest, so the first
        // step's pass has corrections to make
        for p in run.cloth.pos.iter_mut() {
            p.y = 1.0 - (1.0 - p.y) * 1.2;
        }
        run.cloth.prev.clone_from(&run.cloth.pos);
        run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
        run.cloth
    };
    let (keep, course, off) = (
        step("keep", true),
        step("course", true),
        step("keep", false),
    );
    assert_eq!(keep.pos, course.pos);
    assert_ne!(course.pos, off.pos, "the pass corrected something");
    let velocity = |c: &clothlab::sim::Cloth, k: usize| c.pos[k] - c.prev[k];
    let mut corrected = 0;
    for k in 0..keep.pos.len() {
        let (v_keep, v_off) = (velocity(&keep, k), velocity(&off, k));
        assert!(
            (v_keep - v_off).length() < 1e-12,
            "point {k}: {v_keep} vs {v_off}"
        );
        corrected += ((velocity(&course, k) - v_off).length() > 1e-9) as usize;
    }
    assert!(
        corrected > 10,
        "{corrected} points' course velocity took a correction"
    );
}

#[test]
fn the_provot_fields_are_validated_with_their_limits_and_choices() {
    let mut lab = Lab::default();
    lab.set("sim.provot_sweeps", "3").unwrap();
    lab.set("sim.provot_velocity", "\"keep\"").unwrap();
    assert_eq!(lab.sim.provot_sweeps, 3);
    assert_eq!(lab.sim.provot_velocity, clothlab::lab::ProvotVelocity::Keep);
    let err = lab
        .set("sim.provot_sweeps", "2001")
        .unwrap_err()
        .to_string();
    assert_eq!(
        err,
        "--set sim.provot_sweeps: must be in [0, 2000], got 2001"
    );
    assert_eq!(lab.sim.provot_sweeps, 3, "a rejected --set changed the lab");
    let err = clothlab::lab::parse_toml("[sim]\nprovot_velocity = \"fast\"\n", "x.toml")
        .unwrap_err()
        .to_string();
    assert_eq!(
        err,
        "x.toml:2:19: sim.provot_velocity: unknown provot_velocity \"fast\"; valid: course, keep"
    );
    let defaults = Lab::default();
    assert_eq!(defaults.sim.provot_sweeps, 0);
    assert_eq!(
        defaults.sim.provot_velocity,
        clothlab::lab::ProvotVelocity::Course
    );
}
