//! Explicit stability limits: the engine's predicted critical step against bisection, both
//! checked against an independent dense eigen-solve; implicit methods far beyond the limit.

use clothlab::lab::{load, parse_toml, Integrator, Lab};
use clothlab::sim::build::build_cloth;
use clothlab::sim::integrate::{critical_dt, stable_step_for_tests as stable_step};
use clothlab::sim::Scene;
use clothlab::study::stability::{limit, survives};
use clothlab::study::{prepare, trajectory, Options};

const TINY: &str = r#"
[cloth]
nx = 4
ny = 4
width = 0.3
height = 0.3
orientation = "vertical"
pinned = [[0, 3], [3, 3]]
ks = 100.0
bending_scale = 1.0
point_mass = 0.01
damping = 0.0
[sim]
gravity = [0.0, 0.0, 0.0]
fps = 100.0
steps_per_frame = 10
provot = false
"#;

/// ω_max of M⁻¹K at rest by cyclic Jacobi rotations on the dense matrix (free points only).
// a rotation updates rows p and q and columns p and q of one matrix: indices read as the textbook
#[allow(clippy::needless_range_loop)]
fn dense_omega_max(lab: &Lab) -> f64 {
    let cloth = build_cloth(lab);
    let scene = Scene::from_lab(lab);
    let free: Vec<usize> = (0..cloth.point_count())
        .filter(|&p| !cloth.pinned[p])
        .collect();
    let index = |p: usize| free.iter().position(|&q| q == p);
    let n = 3 * free.len();
    let mut a = vec![vec![0.0f64; n]; n];
    let s = &cloth.springs;
    for e in 0..s.len() {
        let (pa, pb) = (s.a()[e] as usize, s.b()[e] as usize);
        let d = (cloth.rest_pos[pb] - cloth.rest_pos[pa])
            .normalize()
            .to_array();
        let k = scene.spring_k(s.kind()[e]) / scene.point_mass;
        for (p, q, sign) in [(pa, pa, 1.0), (pb, pb, 1.0), (pa, pb, -1.0), (pb, pa, -1.0)] {
            if let (Some(i), Some(j)) = (index(p), index(q)) {
                for r in 0..3 {
                    for c in 0..3 {
                        a[3 * i + r][3 * j + c] += sign * k * d[r] * d[c];
                    }
                }
            }
        }
    }
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i][j] * a[i][j])
            .sum();
        if off < 1e-20 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[k][p], a[k][q]);
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p][k], a[q][k]);
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
            }
        }
    }
    (0..n).map(|i| a[i][i]).fold(0.0, f64::max).sqrt()
}

fn tiny() -> Lab {
    parse_toml(TINY, "tiny.toml").unwrap()
}

#[test]
fn power_iteration_matches_a_dense_eigen_solve() {
    let lab = tiny();
    let dense = dense_omega_max(&lab);
    let run = prepare(
        &lab,
        Integrator::SymplecticEuler,
        lab.sim.dt(),
        &Options::default(),
    );
    let c = critical_dt(&run.cloth, &run.scene);
    assert!(
        (c.omega_max - dense).abs() < 1e-6 * dense,
        "{} vs {dense}",
        c.omega_max
    );
    assert!(
        (c.dt - 2.0 / dense).abs() < 1e-6 * c.dt,
        "undamped bound 2/ω"
    );
}

#[test]
fn predicted_and_measured_critical_steps_agree_within_five_percent() {
    let undamped = tiny();
    let omega = dense_omega_max(&undamped);
    // damped: drag rate c = 150/s through the per-step percentage at the lab's dt, and
    // spring damping giving the top mode γ = kd·ω²/k (bending_scale = 1, so D ∝ K)
    let mut dragged = tiny();
    let c = 150.0;
    dragged.cloth.damping = 100.0 * (1.0 - (-c * dragged.sim.dt()).exp());
    let mut spring_damped = tiny();
    spring_damped.cloth.spring_damping = 0.06;
    let gamma_s = 0.06 * omega * omega / 100.0;
    let cases = [
        (Integrator::Verlet, &undamped, 0.0, 0.0),
        (Integrator::SymplecticEuler, &undamped, 0.0, 0.0),
        (Integrator::Verlet, &dragged, c, 0.0),
        (Integrator::SymplecticEuler, &dragged, c, 0.0),
        (Integrator::SymplecticEuler, &spring_damped, 0.0, gamma_s),
    ];
    for (method, lab, c, gs) in cases {
        let l = limit(lab, method);
        // the prediction, from the independent eigenvalue and the formulas
        let independent = stable_step(method, omega, c, gs);
        assert!(
            (l.predicted_dt - independent).abs() < 1e-3 * independent,
            "{}: predicted {} vs independent {independent}",
            method.name(),
            l.predicted_dt
        );
        let measured = l
            .measured_dt
            .expect("an unstable step within 4x the prediction");
        let rel = (measured - l.predicted_dt).abs() / l.predicted_dt;
        eprintln!(
            "{} c={c} gs={gs:.1}: predicted {:.5e} measured {measured:.5e} ({rel:.2e})",
            method.name(),
            l.predicted_dt
        );
        assert!(
            rel < 0.05,
            "{}: predicted {} measured {measured}",
            method.name(),
            l.predicted_dt
        );
        assert!(
            !survives(lab, method, l.predicted_dt * 1.05, 1000),
            "5 % over the limit blows up"
        );
    }
}

#[test]
fn implicit_euler_and_xpbd_stay_bounded_at_100x_the_explicit_limit() {
    let lab = load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/labs/stiff.toml"
    )))
    .unwrap();
    let run = prepare(&lab, Integrator::Verlet, lab.sim.dt(), &Options::default());
    let explicit = critical_dt(&run.cloth, &run.scene).dt;
    let dt = 100.0 * explicit;
    for method in [Integrator::ImplicitEuler, Integrator::Xpbd] {
        let opts = Options {
            until: 12.0 * dt,
            samples: 4,
            ..Options::default()
        };
        let t = trajectory(&lab, method, dt, &opts);
        assert!(t.exploded.is_none(), "{}: {:?}", method.name(), t.exploded);
        let end = t.frames.last().unwrap();
        for p in end {
            assert!(
                p.is_finite() && p.length() < 3.0,
                "{}: point at {p}",
                method.name()
            );
        }
        let strain = t.stats.last().unwrap()[2];
        eprintln!("{}: dt {dt:.3e}, max strain {strain:.3}", method.name());
        // XPBD's single iteration leaves such a stiff cloth under-converged (stretchy), but
        // neither method gains energy: nothing runs away
        assert!(strain.is_finite(), "{}: max strain {strain}", method.name());
    }
}

/// A soft cloth hanging from two corners: gravity stretches its springs well past rest.
const HANGING: &str = r#"
[cloth]
nx = 8
ny = 8
width = 0.5
height = 0.5
orientation = "vertical"
pinned = [[0, 7], [7, 7]]
ks = 20.0
point_mass = 0.01
damping = 0.0
[sim]
fps = 100.0
steps_per_frame = 10
provot = false
"#;

#[test]
fn a_loaded_cloth_is_predicted_from_its_tangent_stiffness() {
    // the pinned2 gap: a hanging cloth's stretched springs add transverse stiffness k(1 − rest/l),
    // so its run blows up below the step predicted at rest; without gravity the rest prediction
    // holds, and with it the prediction from the largest tangent stiffness along the run does
    let undamped = parse_toml(HANGING, "hanging.toml").unwrap();
    let mut damped = undamped.clone();
    damped.cloth.damping = 0.5;
    damped.cloth.spring_damping = 0.01;
    for (lab, name) in [(&undamped, "undamped"), (&damped, "damped")] {
        for method in [Integrator::Verlet, Integrator::SymplecticEuler] {
            let l = limit(lab, method);
            let at_rest = l.measured_dt_unloaded.expect("an unstable step below 4x");
            let loaded = l.measured_dt.expect("an unstable step below 4x");
            let what = format!("{} {name}", method.name());
            assert!(
                (at_rest - l.predicted_dt).abs() <= 0.05 * l.predicted_dt,
                "{what}: at rest measured {at_rest:e}, predicted {:e}",
                l.predicted_dt
            );
            assert!(
                (loaded - l.predicted_dt_loaded).abs() <= 0.05 * l.predicted_dt_loaded,
                "{what}: loaded measured {loaded:e}, predicted {:e}",
                l.predicted_dt_loaded
            );
            assert!(
                l.omega_max_loaded > l.omega_max,
                "{what}: the load did not stiffen it"
            );
            if lab.cloth.damping == 0.0 {
                assert!(
                    loaded < 0.95 * l.predicted_dt,
                    "{what}: loaded {loaded:e} is not below the rest prediction {:e}",
                    l.predicted_dt
                );
            }
        }
    }
}
