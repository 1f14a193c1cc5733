//! Loading labs: the schema's defaults are the course's (PHYSICS.md), every shipped lab is valid
//! and says what its name promises, and `--set` validates like the file and rolls back on error.

use std::path::Path;

use clothlab::lab::{self, Integrator, Lab, Orientation, OrientedBox, Plane, Shader, Sphere};

fn shipped(name: &str) -> Lab {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("labs")
        .join(name);
    lab::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn defaults_are_the_course_defaults() {
    let lab = Lab::default();
    let c = &lab.cloth;
    assert_eq!((c.width, c.height, c.nx, c.ny), (1.0, 1.0, 50, 50));
    assert_eq!(c.orientation, Orientation::Vertical);
    assert_eq!(c.pinned, vec![[0, 49], [49, 49]]);
    assert_eq!(
        (c.ks, c.bending_scale, c.density, c.damping),
        (5000.0, 0.2, 15.0, 0.2)
    );
    assert_eq!(c.thickness, 0.0095);
    assert_eq!(c.point_mass, None);
    assert!(c.structural && c.shearing && c.bending);
    // 15 g/cm² over 1 m² and 2,500 points: 0.06 kg a point
    assert!((lab.point_mass() - 0.06).abs() < 1e-15);
    assert_eq!((lab.sim.fps, lab.sim.steps_per_frame), (90.0, 30));
    assert_eq!(lab.sim.dt(), 1.0 / 2700.0);
    assert_eq!(lab.sim.gravity, [0.0, -9.8, 0.0]);
    assert_eq!(lab.sim.integrator, Integrator::Verlet);
    assert!(lab.sim.provot);
    assert_eq!(lab.wind.strength, 500.0);
    assert_eq!(lab.tear.threshold, 2.0);
    assert_eq!(lab.self_collision.thickness, 0.0095);
    assert_eq!(lab.view.shader, Shader::BlinnPhong);
    assert!(
        lab.shapes::<Sphere>().is_empty()
            && lab.shapes::<Plane>().is_empty()
            && lab.shapes::<OrientedBox>().is_empty()
    );
}

#[test]
fn a_sphere_table_without_keys_is_the_course_sphere_and_plane() {
    let lab = lab::parse_toml("[[sphere]]\n[[plane]]\n", "t.toml").unwrap();
    let s = &lab.shapes::<Sphere>()[0];
    assert_eq!(
        (s.origin, s.radius, s.friction),
        ([0.5, 0.2, 0.5], 0.2, 0.3)
    );
    let p = &lab.shapes::<Plane>()[0];
    assert_eq!(
        (p.point, p.normal, p.friction),
        ([0.0; 3], [0.0, 1.0, 0.0], 0.5)
    );
}

#[test]
fn every_shipped_lab_loads() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("labs");
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    names.sort();
    for want in [
        "box",
        "pinned2",
        "pinned4",
        "plane",
        "self_collision",
        "sphere",
        "stiff",
        "tear",
        "warp_bench",
        "wind",
        "reference",
    ] {
        assert!(
            names.contains(&format!("{want}.toml")),
            "labs/{want}.toml missing"
        );
    }
    for name in &names {
        let lab = shipped(name);
        assert_eq!(lab.source.as_deref(), Some(dir.join(name).as_path()));
    }
}

#[test]
fn shipped_labs_set_up_what_their_names_say() {
    let l = shipped("pinned2.toml");
    assert_eq!(
        (l.cloth.orientation, &l.cloth.pinned[..]),
        (Orientation::Vertical, &[[0, 49], [49, 49]][..])
    );
    let l = shipped("pinned4.toml");
    assert_eq!(l.cloth.orientation, Orientation::Horizontal);
    assert_eq!(l.cloth.pinned.len(), 4);
    assert_eq!(l, lab::builtin().with_source(l.source.clone()));
    let l = shipped("sphere.toml");
    assert!(l.cloth.pinned.is_empty() && l.shapes::<Sphere>().len() == 1);
    let l = shipped("plane.toml");
    assert!(l.cloth.pinned.is_empty() && l.shapes::<Plane>().len() == 1);
    let l = shipped("self_collision.toml");
    assert!(
        l.self_collision.enabled && l.shapes::<Plane>().len() == 1 && l.cloth.pinned.is_empty()
    );
    let l = shipped("box.toml");
    assert!(l.shapes::<OrientedBox>().len() == 1 && l.shapes::<Plane>().len() == 1);
    assert!(shipped("wind.toml").wind.enabled);
    let l = shipped("tear.toml");
    assert!(l.tear.enabled && !l.sim.provot);
    let l = shipped("stiff.toml");
    assert_eq!(
        (l.cloth.ks, l.sim.integrator, l.sim.dt()),
        (500000.0, Integrator::Verlet, 1.0 / 2700.0)
    );
    let w = shipped("warp_bench.toml");
    let c = &w.cloth;
    assert_eq!((c.nx, c.ny, c.width / (c.nx - 1) as f64), (32, 32, 0.1));
    assert_eq!(
        (
            w.point_mass(),
            c.ks,
            c.bending_scale,
            c.spring_damping,
            c.damping
        ),
        (0.1, 1000.0, 1.0, 10.0, 0.0)
    );
    assert_eq!(c.offset[1] + 1.0, 0.0, "Warp's cloth lies at y = 0");
    assert_eq!(c.pinned, vec![[0, 0], [31, 0]]);
    assert_eq!(
        (w.sim.integrator, w.sim.dt(), w.sim.provot),
        (Integrator::SymplecticEuler, 1.0 / 960.0, false)
    );
    assert_eq!(w.sim.gravity, [0.0, -9.81, 0.0]);
    assert!(
        w.shapes::<Sphere>().is_empty()
            && w.shapes::<Plane>().is_empty()
            && w.shapes::<OrientedBox>().is_empty()
    );
}

#[test]
fn get_returns_toml_text() {
    let lab = lab::parse_toml("[[sphere]]\nradius = 0.25\n", "t.toml").unwrap();
    assert_eq!(lab.get("cloth.ks").as_deref(), Some("5000.0"));
    assert_eq!(lab.get("cloth.nx").as_deref(), Some("50"));
    assert_eq!(lab.get("sim.gravity").as_deref(), Some("[0.0, -9.8, 0.0]"));
    assert_eq!(lab.get("view.shader").as_deref(), Some("\"blinn_phong\""));
    assert_eq!(lab.get("sphere[0].radius").as_deref(), Some("0.25"));
    assert_eq!(lab.get("sphere[1].radius"), None);
    assert_eq!(lab.get("cloth.point_mass"), None);
    assert_eq!(lab.get("cloth.nope"), None);
}

#[test]
fn set_applies_with_file_validation() {
    let mut lab = Lab::default();
    lab.set("cloth.ks", "6000").unwrap();
    assert_eq!(lab.cloth.ks, 6000.0);
    lab.set("view.shader", "comic").unwrap();
    assert_eq!(lab.view.shader, Shader::Comic);
    lab.set("sim.integrator", "\"symplectic_euler\"").unwrap();
    assert_eq!(lab.sim.integrator, Integrator::SymplecticEuler);
    // default corner pins follow the grid
    lab.set("cloth.nx", "20").unwrap();
    assert_eq!(lab.cloth.pinned, vec![[0, 49], [19, 49]]);
    let mut lab = lab::parse_toml("[[sphere]]\n[[sphere]]\n", "t.toml").unwrap();
    lab.set("sphere[1].radius", "0.5").unwrap();
    assert_eq!(
        (
            lab.shapes::<Sphere>()[0].radius,
            lab.shapes::<Sphere>()[1].radius
        ),
        (0.2, 0.5)
    );
}

#[test]
fn set_rejects_and_leaves_the_lab_unchanged() {
    let mut lab = lab::parse_toml("[cloth]\npinned = [[0, 49], [10, 10]]\n", "t.toml").unwrap();
    let before = lab.clone();
    let cases = [
        ("cloth.ks", "-1", "--set cloth.ks: must be > 0, got -1"),
        ("cloth.ks", "\"stiff\"", "--set cloth.ks: expected a number, found string"),
        ("cloth.ks", "nan", "--set cloth.ks: must be finite, got NaN"),
        ("cloth.nx", "5", "--set cloth.nx: cloth.pinned: pin [10, 10] is outside the 5 × 50 grid (i in 0..=4, j in 0..=49)"),
        ("cloth.kz", "1", "--set cloth.kz: unknown field; did you mean `cloth.ks`?"),
        ("view.shader", "toon", "--set view.shader: unknown shader \"toon\"; valid: wireframe, normal, diffuse, blinn_phong, texture, bump, displacement, mirror, comic"),
        ("sphere[0].radius", "1", "--set sphere[0].radius: the lab has 0 [[sphere]] table(s); indices start at 0"),
        ("sim.steps_per_frame", "0", "--set sim.steps_per_frame: must be >= 1, got 0"),
        ("cloth.ks", "1 2", "--set cloth.ks: `1 2` is not a TOML value: string values must be quoted, expected literal string"),
    ];
    for (path, value, want) in cases {
        let e = lab.set(path, value).unwrap_err();
        assert_eq!(e.to_string(), want);
        assert_eq!(lab, before, "after {path} = {value}");
    }
}

#[test]
fn to_toml_round_trips() {
    for name in ["warp_bench.toml", "box.toml", "self_collision.toml"] {
        let lab = shipped(name);
        let back = lab::parse_toml(&lab.to_toml(), "back.toml").unwrap();
        assert_eq!(back.with_source(lab.source.clone()), lab, "{name}");
    }
}

#[test]
fn self_collision_thickness_follows_the_cloth_unless_given() {
    let mut lab = Lab::default();
    lab.set("cloth.thickness", "0.02").unwrap();
    assert_eq!(lab.self_collision.thickness, 0.02);
    let mut lab = lab::parse_toml("[self_collision]\nthickness = 0.005\n", "t.toml").unwrap();
    lab.set("cloth.thickness", "0.02").unwrap();
    assert_eq!(lab.self_collision.thickness, 0.005);
}

proptest::proptest! {
    /// Any in-range value set through `--set` reads back through `get` and survives a TOML round trip.
    #[test]
    fn set_get_round_trip(ks in 1e-3f64..1e7, damping in 0.0f64..100.0, nx in 2usize..80) {
        let mut lab = Lab::default();
        lab.set("cloth.ks", &ks.to_string()).unwrap();
        lab.set("cloth.damping", &format!("{damping:?}")).unwrap();
        lab.set("cloth.nx", &nx.to_string()).unwrap();
        proptest::prop_assert_eq!(lab.cloth.ks, ks);
        proptest::prop_assert_eq!(lab.cloth.damping, damping);
        proptest::prop_assert_eq!(lab.get("cloth.nx"), Some(nx.to_string()));
        let back = lab::parse_toml(&lab.to_toml(), "back.toml").unwrap();
        proptest::prop_assert_eq!(back, lab);
    }
}
