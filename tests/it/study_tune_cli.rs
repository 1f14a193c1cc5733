//! `clothlab tune --write` end to end: the choice it reports in JSON (method, steps per frame,
//! substeps or iterations, damping) is what lands in the lab file, whose comments survive.

use std::process::Command;

use clothlab::lab::parse_toml;

const LAB: &str = r#"# a small hanging cloth
[cloth]
nx = 5
ny = 5
width = 0.4
height = 0.4
orientation = "vertical"
pinned = [[0, 4], [4, 4]]
ks = 100.0   # soft, so every method is stable
point_mass = 0.01
damping = 0.2
[sim]
fps = 100.0
steps_per_frame = 4
provot = false
"#;

#[test]
fn write_puts_the_reported_choice_into_the_lab() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("small.toml");
    std::fs::write(&path, LAB).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .arg("tune")
        .arg(&path)
        .args(["--tolerance", "1e-3", "--until", "0.1", "--json", "--write"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // stderr is a pipe, not a terminal: no progress line, so nothing at all
    assert_eq!(String::from_utf8_lossy(&out.stderr), "");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let c = &v["choice"];
    assert!(c["error"].as_f64().unwrap() <= 1e-3);
    let candidates = v["candidates"].as_array().unwrap();
    assert!(candidates.len() >= 5, "every method is a candidate");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("# a small hanging cloth") && text.contains("# soft, so every"));
    let lab = parse_toml(&text, "small.toml").unwrap();
    assert_eq!(lab.sim.integrator.name(), c["method"].as_str().unwrap());
    assert_eq!(
        lab.sim.steps_per_frame as u64,
        c["steps_per_frame"].as_u64().unwrap()
    );
    // serde_json parses floats to within an ulp or so, not exactly
    let damping = c["damping"].as_f64().unwrap();
    assert!(
        (lab.cloth.damping - damping).abs() <= 1e-12 * damping,
        "{}",
        lab.cloth.damping
    );
    match c["method"].as_str().unwrap() {
        "xpbd" => assert_eq!(lab.sim.substeps as u64, c["substeps"].as_u64().unwrap()),
        "vbd" => assert_eq!(lab.sim.iterations as u64, c["iterations"].as_u64().unwrap()),
        _ => {}
    }
}

fn clothlab(args: &[&str], lab: &std::path::Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_clothlab"))
        .arg(args[0])
        .arg(lab)
        .args(&args[1..])
        .output()
        .unwrap()
}

#[test]
fn study_and_tune_tables_explain_their_columns_and_print_short_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("small.toml");
    std::fs::write(&path, LAB).unwrap();

    let out = clothlab(
        &["study", "--until", "0.05", "--repeats", "1", "--json"],
        &path,
    );
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr),
        "",
        "no progress line off a terminal"
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(!v["points"].as_array().unwrap().is_empty());

    let out = clothlab(&["study", "--until", "0.05", "--repeats", "1"], &path);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("err frames"), "{table}");
    assert!(
        table.contains("\nerr frames: the same error, the largest over the sampled frames"),
        "{table}"
    );
    assert_eq!(String::from_utf8_lossy(&out.stderr), "");

    let out = clothlab(&["tune", "--tolerance", "1e-3", "--until", "0.1"], &path);
    assert_eq!(out.status.code(), Some(0));
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(report.contains("\nspf: steps per frame"), "{report}");
    // the damping line at 4 significant digits, never a 16-digit float
    let damping = report
        .lines()
        .find(|l| l.starts_with("damping 0.2% -> "))
        .unwrap_or_else(|| panic!("{report}"));
    let new = damping
        .strip_prefix("damping 0.2% -> ")
        .and_then(|r| r.split('%').next())
        .unwrap();
    let significant = new
        .trim_start_matches(['0', '.'])
        .chars()
        .filter(|c| c.is_ascii_digit())
        .count();
    assert!(significant <= 4 && new.parse::<f64>().is_ok(), "{damping}");
    assert_eq!(String::from_utf8_lossy(&out.stderr), "");
}
