//! The integrators against theory: convergence orders on a smooth scene, a spring-mass
//! oscillator's period, exact free fall for the position-based methods.

use clothlab::lab::{parse_toml, Integrator, Lab};
use clothlab::study::{errors, trajectory, Options};
use glam::DVec3;

/// A small hanging cloth with no contact: smooth, so every method shows its order.
const SMOOTH: &str = r#"
[cloth]
nx = 6
ny = 6
width = 0.5
height = 0.5
orientation = "vertical"
pinned = [[0, 5], [5, 5]]
ks = 100.0
point_mass = 0.01
damping = 0.1
spring_damping = 0.02
[sim]
fps = 100.0
steps_per_frame = 10
provot = false
"#;

fn smooth() -> Lab {
    parse_toml(SMOOTH, "smooth.toml").unwrap()
}

/// Error at the end time of `method` at `dt` against a fine RK4 reference.
fn error(lab: &Lab, method: Integrator, dt: f64, reference: &clothlab::study::Trajectory) -> f64 {
    let opts = Options {
        until: 0.3,
        samples: 3,
        ..Options::default()
    };
    let t = trajectory(lab, method, dt, &opts);
    assert!(
        t.exploded.is_none(),
        "{} exploded at dt {dt}",
        method.name()
    );
    errors(&t, reference, false, 1.0, 1.0).0
}

#[test]
fn measured_orders_match_theory() {
    // Verlet's damping acts on the backward difference x − x_prev, a first-order error of its
    // own, so its order is measured on the undamped cloth; the others carry both dampings
    let damped = smooth();
    let mut undamped = smooth();
    undamped.cloth.damping = 0.0;
    undamped.cloth.spring_damping = 0.0;
    let opts = Options {
        until: 0.3,
        samples: 3,
        ..Options::default()
    };
    let references =
        [&damped, &undamped].map(|lab| trajectory(lab, Integrator::Rk4, 1e-3 / 64.0, &opts));
    let cases = [
        (Integrator::Verlet, 2.0, 1e-3),
        (Integrator::SymplecticEuler, 1.0, 5e-4),
        (Integrator::ImplicitEuler, 1.0, 5e-4),
        (Integrator::Rk4, 4.0, 2e-3),
    ];
    for (method, theory, dt) in cases {
        let verlet = method == Integrator::Verlet;
        let (lab, reference) = if verlet {
            (&undamped, &references[1])
        } else {
            (&damped, &references[0])
        };
        let e1 = error(lab, method, dt, reference);
        let e2 = error(lab, method, dt / 2.0, reference);
        let order = (e1 / e2).log2();
        eprintln!(
            "{}: e({dt}) = {e1:.3e}, e({}) = {e2:.3e}, order {order:.3}",
            method.name(),
            dt / 2.0
        );
        assert!(
            (order - theory).abs() <= 0.2,
            "{}: measured order {order:.3}, theory {theory}",
            method.name()
        );
    }
}

/// One free point on a spring to a pinned one, no gravity: x(t) = x₀ + A cos(ωt) along the spring.
fn oscillator(method: Integrator, dt: f64, seconds: f64) -> Vec<f64> {
    use clothlab::sim::cloth::SpringList;
    use clothlab::sim::{Cloth, Scene, SpringKind, Springs, Stats, Stepper};
    // one colour holding spring 0 (a list of ranges, not the points 0 and 1)
    #[allow(clippy::single_range_in_vec_init)]
    let list = SpringList {
        a: vec![0],
        b: vec![1],
        rest: vec![1.0],
        kind: vec![SpringKind::Structural],
        colors: vec![0..1],
        grid_order: vec![0],
    };
    let springs = Springs::new(2, list, None);
    let pos = vec![DVec3::ZERO, DVec3::new(1.1, 0.0, 0.0)];
    let mut cloth = Cloth {
        nx: 2,
        ny: 1,
        prev: pos.clone(),
        vel: vec![DVec3::ZERO; 2],
        pinned: vec![true, false],
        rest_pos: pos.clone(),
        pos,
        springs,
    };
    let scene = Scene {
        dt,
        steps_per_frame: 1000,
        integrator: method,
        substeps: 1,
        iterations: 10,
        gravity: DVec3::ZERO,
        point_mass: 0.5,
        ks: 200.0,
        bending_scale: 1.0,
        damping_percent: 0.0,
        spring_damping: 0.0,
        provot: None,
        colliders: vec![],
        self_collision: None,
        wind: None,
        tear: None,
    };
    let mut stepper = Stepper::new();
    let mut stats = Stats::default();
    let steps = (seconds / dt).round() as usize;
    let mut xs = vec![cloth.pos[1].x];
    for _ in 0..steps {
        stepper.step(&mut cloth, &scene, &mut stats);
        xs.push(cloth.pos[1].x);
    }
    xs
}

#[test]
fn oscillator_period_within_a_tenth_of_a_percent() {
    let (m, k) = (0.5f64, 200.0f64);
    let period = 2.0 * std::f64::consts::PI * (m / k).sqrt();
    let dt = period / 4000.0;
    for &method in Integrator::ALL {
        let xs = oscillator(method, dt, 3.2 * period);
        // upward crossings of the rest length 1.0, linearly interpolated
        let crossings: Vec<f64> = xs
            .windows(2)
            .enumerate()
            .filter(|(_, w)| w[0] < 1.0 && w[1] >= 1.0)
            .map(|(i, w)| (i as f64 + (1.0 - w[0]) / (w[1] - w[0])) * dt)
            .collect();
        assert!(
            crossings.len() >= 3,
            "{}: {} crossings",
            method.name(),
            crossings.len()
        );
        let measured =
            (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
        let rel = (measured - period).abs() / period;
        assert!(
            rel < 1e-3,
            "{}: period {measured} vs {period} ({rel:.2e})",
            method.name()
        );
    }
}

#[test]
fn free_fall_is_exact_for_the_position_based_methods() {
    let lab = parse_toml(
        "[cloth]\nnx = 4\nny = 4\ndamping = 0.0\npinned = []\nwidth = 0.3\nheight = 0.3\n[sim]\nprovot = false\n",
        "fall.toml",
    )
    .unwrap();
    for method in [Integrator::Xpbd, Integrator::Vbd] {
        let opts = Options {
            until: 0.25,
            samples: 1,
            ..Options::default()
        };
        let dt = 1.0 / 200.0;
        let t = trajectory(&lab, method, dt, &opts);
        let start = clothlab::sim::build::build_cloth(&lab).pos;
        let g = DVec3::from_array(lab.sim.gravity);
        let time = t.steps as f64 * t.dt;
        let end = t.frames.last().unwrap();
        for (p, x0) in end.iter().zip(&start) {
            let exact = *x0 + g * (0.5 * time * time);
            assert!(
                p.distance(exact) < 1e-12,
                "{}: {p} vs {exact}",
                method.name()
            );
        }
    }
}

/// One frame of `lab` from its start, through the full stepper (as `clothlab run` does).
fn one_frame(lab: &Lab) -> Vec<DVec3> {
    let mut run = clothlab::sim::run::Run::new(lab);
    for _ in 0..run.scene.steps_per_frame {
        run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
    }
    run.cloth.pos
}

#[test]
fn xpbd_substeps_are_smaller_steps() {
    // no drag (its rate comes from the lab's step) and no contact: n substeps of a step are then
    // exactly n steps of a n times smaller step, spring damping included
    let mut lab = smooth();
    lab.cloth.damping = 0.0;
    lab.sim.integrator = Integrator::Xpbd;
    lab.sim.steps_per_frame = 3;
    lab.sim.substeps = 4;
    let mut fine = lab.clone();
    fine.sim.steps_per_frame = 12;
    fine.sim.substeps = 1;
    let mut coarse = lab.clone();
    coarse.sim.substeps = 1;
    let (sub, steps, one) = (one_frame(&lab), one_frame(&fine), one_frame(&coarse));
    assert_eq!(sub, steps, "4 substeps differ from 4 times the steps");
    assert_ne!(sub, one, "substeps had no effect");
}

#[test]
fn vbd_iterations_come_from_the_lab() {
    // more sweeps converge the implicit solve: the change from 8 to 16 sweeps is smaller than
    // from 1 to 8, and 1 sweep differs from the default
    let mut lab = smooth();
    lab.sim.integrator = Integrator::Vbd;
    let at = |sweeps: u32| {
        let mut l = lab.clone();
        l.sim.iterations = sweeps;
        one_frame(&l)
    };
    let dist = |a: &[DVec3], b: &[DVec3]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| x.distance(*y))
            .fold(0.0, f64::max)
    };
    let (one, eight, sixteen) = (at(1), at(8), at(16));
    let (d1, d2) = (dist(&one, &eight), dist(&eight, &sixteen));
    assert!(d1 > 0.0, "sim.iterations had no effect");
    assert!(d2 < d1, "no convergence: |1-8| = {d1:e}, |8-16| = {d2:e}");
    assert_eq!(
        Lab::default().sim.iterations,
        clothlab::sim::integrate::vbd::DEFAULT_ITERATIONS,
        "the schema's default of sim.iterations and vbd::DEFAULT_ITERATIONS differ"
    );
}

#[test]
fn substeps_and_iterations_are_validated_lab_fields() {
    let mut lab = Lab::default();
    lab.set("sim.substeps", "8").unwrap();
    lab.set("sim.iterations", "3").unwrap();
    assert_eq!((lab.sim.substeps, lab.sim.iterations), (8, 3));
    let err = lab.set("sim.iterations", "0").unwrap_err().to_string();
    assert_eq!(err, "--set sim.iterations: must be in [1, 1000], got 0");
    assert_eq!(lab.sim.iterations, 3, "a rejected --set changed the lab");
    let err = parse_toml("[sim]\nsubsteps = 1001\n", "x.toml")
        .unwrap_err()
        .to_string();
    assert_eq!(
        err,
        "x.toml:2:12: sim.substeps: must be in [1, 1000], got 1001"
    );
}
