//! `clothlab stability` end to end: the JSON keys and units the issue names, and the `--png`
//! stability map decoded back (its size, and its green/red cells matching the JSON's map).

use std::process::Command;

use clothlab::lab::parse_toml;
use clothlab::sim::integrate::critical_dt;
use clothlab::sim::run::Run;

const TINY: &str = r#"
[cloth]
nx = 4
ny = 4
width = 0.3
height = 0.3
orientation = "vertical"
pinned = [[0, 3], [3, 3]]
ks = 100.0
point_mass = 0.01
damping = 0.0
[sim]
gravity = [0.0, 0.0, 0.0]
fps = 100.0
steps_per_frame = 10
provot = false
"#;

const STABLE: [u8; 3] = [90, 180, 90];
const UNSTABLE: [u8; 3] = [210, 70, 60];

#[test]
fn json_keys_and_png_map() {
    let dir = tempfile::tempdir().unwrap();
    let lab_path = dir.path().join("tiny.toml");
    std::fs::write(&lab_path, TINY).unwrap();
    let png = dir.path().join("map.png");
    let out = Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .arg("stability")
        .arg(&lab_path)
        .args(["--json", "--png"])
        .arg(&png)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();

    // the keys, for the first method (verlet), against the engine's own estimate
    let lab = parse_toml(TINY, "tiny.toml").unwrap();
    let run = Run::new(&lab);
    let engine = critical_dt(&run.cloth, &run.scene);
    let omega = v["omega_max"].as_f64().expect("omega_max (rad/s)");
    let predicted = v["predicted_dt"].as_f64().expect("predicted_dt (s)");
    let measured = v["measured_dt"].as_f64().expect("measured_dt (s)");
    assert!((omega - engine.omega_max).abs() <= 1e-9 * engine.omega_max);
    // undamped Verlet: dt = 2/ω
    assert!(
        (predicted - 2.0 / omega).abs() <= 1e-9 * predicted,
        "{predicted} vs 2/{omega}"
    );
    assert!(
        (measured - predicted).abs() <= 0.05 * predicted,
        "measured {measured} vs predicted {predicted}"
    );
    let methods = v["methods"].as_array().unwrap();
    let names: Vec<&str> = methods
        .iter()
        .map(|m| m["method"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["verlet", "symplectic_euler"]);

    // the map: one panel of 420 × 420 per method, cells green where stable, red where not
    let cells = v["map"].as_array().expect("map cells with --png");
    assert_eq!(cells.len(), 2 * 5 * 6, "2 methods × 5 ks × 6 dt");
    let stable = cells.iter().filter(|c| c["stable"] == true).count();
    assert!(
        stable > 0 && stable < cells.len(),
        "the map shows both sides of the limit"
    );
    let img = image::open(&png).expect("a PNG image").to_rgb8();
    assert_eq!(img.dimensions(), (840, 420));
    let count = |rgb: [u8; 3]| img.pixels().filter(|p| p.0 == rgb).count();
    let (green, red) = (count(STABLE), count(UNSTABLE));
    assert!(green > 0 && red > 0, "green {green}, red {red} pixels");
    // all cells have the same size, so the green share of the cell area is the stable share
    let share = green as f64 / (green + red) as f64;
    let want = stable as f64 / cells.len() as f64;
    assert!(
        (share - want).abs() < 0.02,
        "green share {share:.3}, stable cells {want:.3}"
    );
}
