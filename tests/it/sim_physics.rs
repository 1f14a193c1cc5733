//! Physical invariants of the engine on small hand-built labs: pins, Provot's bound, colliders,
//! tearing, wind, energy, divergence.

use clothlab::lab::{Collider, Integrator, Lab, Orientation, OrientedBox, Plane, Sphere};
use clothlab::sim::collide::{penetration, Capsule};
use clothlab::sim::constraints::{max_excess_strain, GUARANTEED_TOLERANCE};
use clothlab::sim::run::{simulate, Duration, Run};
use clothlab::sim::{Scene, SpringKind};

/// An n × n, 1 m cloth with the course's 0.06 kg points, pinned at its two top corners.
fn lab(n: usize) -> Lab {
    let mut lab = Lab::default();
    lab.cloth.nx = n;
    lab.cloth.ny = n;
    lab.cloth.pinned = vec![[0, n - 1], [n - 1, n - 1]];
    lab.cloth.point_mass = Some(0.06);
    lab
}

/// A horizontal n × n cloth at height y, nothing pinned.
fn falling(n: usize, y: f64) -> Lab {
    let mut lab = lab(n);
    lab.cloth.orientation = Orientation::Horizontal;
    lab.cloth.pinned.clear();
    lab.cloth.offset = [0.0, y - 1.0, 0.0];
    lab
}

#[test]
fn default_points_weigh_60_grams() {
    let lab = Lab::default();
    assert!((lab.point_mass() - 0.06).abs() < 1e-12);
    assert!((Scene::from_lab(&lab).point_mass - 0.06).abs() < 1e-12);
}

#[test]
fn spring_counts_match_physics_md_for_50_by_50() {
    let run = Run::new(&Lab::default());
    let s = &run.cloth.springs;
    let count = |kind| s.kind().iter().filter(|&&k| k == kind).count();
    assert_eq!(count(SpringKind::Structural), 4900);
    assert_eq!(count(SpringKind::Shearing), 4802);
    assert_eq!(count(SpringKind::Bending), 4800);
    assert_eq!(run.stats.springs, 14502);
}

#[test]
fn pins_never_move_and_no_spring_exceeds_provot_after_any_step() {
    let mut run = Run::new(&lab(20));
    let pinned: Vec<usize> = (0..run.cloth.point_count())
        .filter(|&k| run.cloth.pinned[k])
        .collect();
    assert_eq!(pinned.len(), 2);
    for _ in 0..600 {
        run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
        for &k in &pinned {
            assert_eq!(run.cloth.pos[k], run.cloth.rest_pos[k]);
        }
        let excess = max_excess_strain(&run.cloth, 0.1);
        assert!(
            excess <= GUARANTEED_TOLERANCE,
            "step {}: a spring is {excess:e} over Provot's limit",
            run.stats.steps
        );
    }
    assert_eq!(run.stats.provot_cap_hits, 0);
    assert_eq!(run.stats.pinned_drift, 0.0);
    // it did fall and swing
    assert!(run.stats.min_y < 0.0, "min y {}", run.stats.min_y);
}

/// Runs `steps`, returning the deepest penetration of any point into any collider after any step.
fn deepest(run: &mut Run, steps: usize) -> f64 {
    let mut worst = 0.0f64;
    for _ in 0..steps {
        run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
        for c in &run.scene.colliders {
            for &p in &run.cloth.pos {
                worst = worst.max(penetration(c, p));
            }
        }
    }
    worst
}

#[test]
fn a_cloth_dropped_on_a_sphere_stays_outside_it() {
    let mut lab = falling(20, 0.45);
    lab.colliders.push(Collider::from(Sphere {
        origin: [0.5, 0.2, 0.5],
        radius: 0.2,
        friction: 0.3,
    }));
    let mut run = Run::new(&lab);
    // the friction blend lands a point on the chord between its last and tangent positions, a
    // hair inside the surface; 1 mm bounds it with a wide margin
    let worst = deepest(&mut run, 900);
    assert!(worst < 1e-3, "a point went {worst} m into the sphere");
    // and it is resting on the sphere, not fallen through
    let top = run.cloth.pos[run.cloth.index(10, 10)];
    assert!(top.y > 0.39, "centre of the cloth at y = {}", top.y);
}

#[test]
fn a_cloth_dropped_on_a_plane_stays_above_it() {
    let mut lab = falling(16, 0.1);
    lab.colliders.push(Collider::from(Plane {
        point: [0.0, 0.0, 0.0],
        normal: [0.0, 1.0, 0.0],
        friction: 0.5,
    }));
    let mut run = Run::new(&lab);
    let worst = deepest(&mut run, 900);
    assert!(worst < 1e-6, "a point went {worst} m below the plane");
    assert!(run.stats.min_y > 0.0 && run.stats.min_y < 0.001);
}

fn box_lab(rotation: [f64; 3], top: f64) -> Lab {
    let mut lab = falling(20, top + 0.02);
    lab.colliders.push(Collider::from(OrientedBox {
        center: [0.5, 0.25, 0.5],
        half_extents: [0.25, 0.25, 0.25],
        rotation,
        friction: 0.5,
    }));
    lab.cloth.damping = 0.5;
    lab
}

#[test]
fn a_cloth_draped_over_a_box_comes_to_rest_outside_it() {
    let mut run = Run::new(&box_lab([0.0; 3], 0.5));
    let worst = deepest(&mut run, 2700 * 2);
    run.stepper.publish(&run.cloth, &run.scene, &mut run.stats);
    assert!(worst < 2e-4, "a point went {worst} m into the box");
    let ke = run.stats.kinetic_energy;
    assert!(ke < 1e-3, "still moving after 2 s: KE {ke} J");
    // the middle sits on the top face
    let mid = run.cloth.pos[run.cloth.index(10, 10)];
    assert!((mid.y - 0.5).abs() < 0.01, "middle at y = {}", mid.y);
}

#[test]
fn a_cloth_dropped_on_a_box_vertex_stays_outside_it() {
    // a corner pointing up (0.25·√3 above the centre): the cloth drapes over a vertex and
    // three edges
    let mut run = Run::new(&box_lab([45.0, 0.0, 35.264], 0.25 + 0.25 * 3f64.sqrt()));
    let worst = deepest(&mut run, 2700 * 2);
    run.stepper.publish(&run.cloth, &run.scene, &mut run.stats);
    // its faces slope at 35°, more than the friction holds, so the cloth slides off: only the
    // "never inside" half of the promise applies here
    assert!(worst < 2e-4, "a point went {worst} m into the box");
}

#[test]
fn a_cloth_draped_over_a_turned_box_rests_on_its_edges_and_corners() {
    // turned 30° about y: the cloth's grid lines cross the box's edges and corners obliquely
    let mut run = Run::new(&box_lab([0.0, 30.0, 0.0], 0.5));
    let worst = deepest(&mut run, 2700 * 2);
    run.stepper.publish(&run.cloth, &run.scene, &mut run.stats);
    assert!(worst < 2e-4, "a point went {worst} m into the box");
    let ke = run.stats.kinetic_energy;
    assert!(ke < 1e-3, "still moving after 2 s: KE {ke} J");
}

#[test]
fn tearing_breaks_springs_of_an_overloaded_cloth() {
    let mut lab = lab(16);
    lab.sim.provot = false;
    lab.tear.enabled = true;
    lab.tear.threshold = 1.5;
    lab.cloth.point_mass = Some(2.0);
    lab.cloth.ks = 500.0;
    let run = simulate(&lab, Duration::Seconds(0.5));
    let s = &run.stats;
    assert!(s.spring_breaks > 0, "nothing tore");
    assert_eq!(
        s.spring_breaks,
        s.spring_breaks_by_kind.iter().sum::<usize>()
    );
    assert_eq!(s.active_springs, s.springs - s.spring_breaks);
    assert!(s.last_break.is_some());
    assert!(run.cloth.triangles().len() < 2 * 15 * 15);
}

#[test]
fn a_pinned2_cloth_with_tearing_on_breaks_nothing() {
    let mut lab = lab(20);
    lab.tear.enabled = true;
    let run = simulate(&lab, Duration::Seconds(1.0));
    assert_eq!(run.stats.spring_breaks, 0);
    assert_eq!(run.cloth.triangles().len(), 2 * 19 * 19);
}

fn momentum(run: &Run) -> glam::DVec3 {
    run.cloth.vel.iter().sum::<glam::DVec3>() * run.scene.point_mass
}

#[test]
fn wind_moves_a_resting_cloth_and_stops_pushing_when_switched_off() {
    let mut lab = falling(12, 1.0);
    lab.sim.gravity = [0.0; 3];
    lab.cloth.damping = 0.0;
    lab.sim.provot = false;
    lab.wind.enabled = true;
    lab.wind.strength = 500.0;
    let mut run = Run::new(&lab);
    run.run_for(270, |_, _| std::ops::ControlFlow::Continue(()));
    let p1 = momentum(&run);
    assert!(p1.length() > 1e-3, "wind did not move the cloth: p = {p1}");
    // off: only internal forces remain, so total momentum stays put
    run.scene.wind = None;
    run.run_for(270, |_, _| std::ops::ControlFlow::Continue(()));
    let p2 = momentum(&run);
    assert!(
        (p2 - p1).length() < 1e-9 * p1.length().max(1.0),
        "momentum changed without wind: {p1} → {p2}"
    );
}

#[test]
fn without_wind_a_weightless_cloth_stays_at_rest() {
    let mut lab = falling(12, 1.0);
    lab.sim.gravity = [0.0; 3];
    let run = simulate(&lab, Duration::Steps(300));
    assert_eq!(run.stats.kinetic_energy, 0.0);
}

#[test]
fn symplectic_euler_with_spring_damping_loses_energy_and_stays_stable() {
    let mut lab = lab(12);
    lab.sim.integrator = Integrator::SymplecticEuler;
    lab.sim.provot = false;
    lab.cloth.spring_damping = 2.0;
    lab.cloth.damping = 0.0;
    let start = Run::new(&lab);
    let e0 = start.stats.kinetic_energy + start.stats.potential_energy;
    let run = simulate(&lab, Duration::Seconds(2.0));
    let s = &run.stats;
    assert!(s.diverged.is_none());
    assert!(s.kinetic_energy > 0.0);
    // damping along springs only removes energy
    let e = s.kinetic_energy + s.potential_energy;
    assert!(e < e0, "energy grew from {e0} J to {e} J");
}

#[test]
fn a_stiff_verlet_cloth_is_reported_as_diverged() {
    let mut lab = lab(20);
    lab.cloth.ks = 500_000.0;
    let run = simulate(&lab, Duration::Seconds(2.0));
    let d = run
        .stats
        .diverged
        .as_ref()
        .expect("ks = 500000 should diverge");
    assert!(d.step > 0 && d.step <= 5400);
    assert!(d.time_s > 0.0);
    assert!(!d.reason.is_empty());
}

fn capsule_lab(friction: f64) -> Lab {
    let mut lab = falling(20, 0.7);
    lab.colliders.push(Collider::from(Capsule {
        a: [0.1, 0.5, 0.5],
        b: [0.9, 0.5, 0.5],
        radius: 0.12,
        friction,
    }));
    lab
}

#[test]
fn a_cloth_dropped_on_a_capsule_stays_outside_it_and_drapes_over_it() {
    let mut run = Run::new(&capsule_lab(0.5));
    // as for the sphere, the friction blend may land a point a hair inside the surface
    let worst = deepest(&mut run, 2700);
    assert!(worst < 1e-3, "a point went {worst} m into the capsule");
    let p = |i, j| run.cloth.pos[run.cloth.index(i, j)];
    // the row over the axis rests on top, the free edges hang down on both sides
    assert!(
        p(10, 10).y > 0.5 + 0.12 - 0.01,
        "middle at y = {}",
        p(10, 10).y
    );
    for j in [0, 19] {
        assert!(p(10, j).y < 0.45, "edge row {j} at y = {}", p(10, j).y);
    }
}

#[test]
fn friction_holds_a_cloth_hung_off_centre_on_a_capsule_that_slides_off_without_it() {
    // hung 0.15 m to one side, the longer side pulls the cloth over the capsule unless friction
    // holds it; followed: the point that lands on top (z = 0.15 + 7/19 m, over the axis)
    let moved = |friction: f64| {
        let mut lab = capsule_lab(friction);
        lab.cloth.offset[2] = 0.15;
        let mut run = Run::new(&lab);
        let k = run.cloth.index(10, 7);
        let start = run.cloth.pos[k].z;
        deepest(&mut run, 2700);
        (run.cloth.pos[k].z - start).abs()
    };
    let (held, slipping) = (moved(1.0), moved(0.0));
    assert!(
        held < 0.03,
        "with friction 1 the cloth moved {held} m across"
    );
    assert!(
        slipping > 3.0 * held && slipping > 0.05,
        "without friction it moved {slipping} m, with {held} m"
    );
}
