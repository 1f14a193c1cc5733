//! CS184 JSON scenes: imported as the course runs them, errors with positions, and `convert`
//! output that loads back to the same lab.

use std::path::{Path, PathBuf};

use clothlab::lab::{self, Integrator, Orientation, Plane, Sphere};

fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/cs184")
        .join(name)
}

#[test]
fn scenes_import_as_the_course_runs_them() {
    let lab = lab::load(&scene("pinned2.json")).unwrap();
    assert_eq!(lab.cloth.orientation, Orientation::Vertical);
    assert_eq!(lab.cloth.pinned, vec![[0, 49], [49, 49]]);
    assert!(
        (lab.point_mass() - 0.06).abs() < 1e-15,
        "150 kg/m² over 2,500 points"
    );
    assert_eq!(
        (lab.sim.integrator, lab.sim.fps, lab.sim.steps_per_frame),
        (Integrator::Verlet, 90.0, 30)
    );
    assert!(lab.sim.provot && lab.self_collision.enabled);
    assert_eq!(lab.self_collision.thickness, lab.cloth.thickness);

    let lab = lab::load(&scene("sphere.json")).unwrap();
    assert_eq!(lab.cloth.orientation, Orientation::Horizontal);
    assert!(lab.cloth.pinned.is_empty(), "pinned is optional: none");
    assert!(!lab.cloth.bending && lab.cloth.shearing);
    assert!((lab.cloth.density - 15.5).abs() < 1e-12);
    assert_eq!(lab.self_collision.thickness, 0.01);
    assert_eq!(
        (
            lab.shapes::<Sphere>()[0].radius,
            lab.shapes::<Sphere>()[0].friction
        ),
        (0.2, 0.3)
    );

    let lab = lab::load(&scene("plane.json")).unwrap();
    assert_eq!(
        (
            lab.cloth.nx,
            lab.cloth.ny,
            lab.cloth.width,
            lab.cloth.height
        ),
        (30, 20, 1.2, 0.8)
    );
    assert_eq!(
        lab.shapes::<Plane>()[0].normal,
        [0.0, 1.0, 0.0],
        "normalised"
    );
}

#[test]
fn convert_then_load_gives_the_same_lab() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["pinned2.json", "sphere.json", "plane.json"] {
        let from_json = lab::load(&scene(name)).unwrap();
        let text = clothlab::cmd::convert::convert(&scene(name)).unwrap();
        let path = dir.path().join(name.replace(".json", ".toml"));
        std::fs::write(&path, &text).unwrap();
        let from_toml = lab::load(&path).unwrap();
        assert_eq!(
            from_toml.with_source(None),
            from_json.with_source(None),
            "{name}:\n{text}"
        );
    }
}

#[test]
fn json_errors_name_the_position() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "{\"wind\": 1}",
            "1:7: unknown field `wind`, expected one of `cloth`, `sphere`, `plane`",
        ),
        (
            "{\"sphere\": {\"origin\": [0, 0, 0], \"radius\": 1, \"friction\": 0}}",
            "1:61: missing field `cloth` (the format: docs/cs184-format.md)",
        ),
        (
            "{\"cloth\": {\"width\": \"wide\"}}",
            "1:26: invalid type: string \"wide\", expected f64",
        ),
        ("{\"cloth\": ", "1:10: EOF while parsing a value"),
    ];
    for (json, want) in cases {
        let path = dir.path().join("s.json");
        std::fs::write(&path, json).unwrap();
        let e = lab::load(&path).unwrap_err();
        assert_eq!(e.to_string(), format!("{}:{want}", path.display()));
    }
    // values are checked by the lab's own rules, named by the lab's field
    let text = std::fs::read_to_string(scene("pinned2.json"))
        .unwrap()
        .replace("\"ks\": 5000", "\"ks\": -5");
    let path = dir.path().join("neg.json");
    std::fs::write(&path, text).unwrap();
    let e = lab::load(&path).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!("{}: cloth.ks: must be > 0, got -5", path.display())
    );
}

#[test]
fn clothlab_convert_prints_the_lab() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .arg("convert")
        .arg(scene("sphere.json"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(
        text,
        clothlab::cmd::convert::convert(&scene("sphere.json")).unwrap()
    );
    let lab = lab::parse_toml(&text, "converted.toml").unwrap();
    assert_eq!(
        lab.with_source(None),
        lab::load(&scene("sphere.json")).unwrap().with_source(None)
    );
}
