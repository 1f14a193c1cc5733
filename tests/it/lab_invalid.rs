//! Every invalid lab in `tests/invalid_labs/` gives exactly the message in its `.expected` file.
//! Regenerate the expectations (then review them!) with `CLOTHLAB_BLESS=1`.

use std::path::{Path, PathBuf};

use clothlab::lab;

/// The invalid labs, as paths relative to the crate root (cargo runs tests there), so the
/// messages are the same on every machine.
fn invalid_labs() -> Vec<PathBuf> {
    let mut labs: Vec<PathBuf> = std::fs::read_dir("tests/invalid_labs")
        .unwrap()
        .map(|e| Path::new("tests/invalid_labs").join(e.unwrap().file_name()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    labs.sort();
    labs
}

#[test]
fn every_invalid_lab_gives_its_exact_message() {
    let labs = invalid_labs();
    assert!(labs.len() >= 30, "only {} invalid labs", labs.len());
    let bless = std::env::var_os("CLOTHLAB_BLESS").is_some();
    let mut wrong = Vec::new();
    for path in &labs {
        let got = match lab::load(path) {
            Ok(_) => "(loaded without error)".to_string(),
            Err(e) => e.to_string(),
        };
        let expected_path = path.with_extension("expected");
        if bless {
            clothlab::out::atomic::write_atomic(&expected_path, format!("{got}\n").as_bytes())
                .unwrap();
        }
        let want = std::fs::read_to_string(&expected_path).unwrap_or_default();
        if got != want.trim_end_matches('\n') {
            wrong.push(format!(
                "{}:\n  want {}\n  got  {got}",
                path.display(),
                want.trim_end()
            ));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn an_unreadable_file_names_the_file_and_the_os_error() {
    let e = lab::load(Path::new("tests/invalid_labs/no_such_lab.toml")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "tests/invalid_labs/no_such_lab.toml: cannot read: No such file or directory (os error 2)"
    );
    let e = lab::load(Path::new("tests/invalid_labs")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "tests/invalid_labs: cannot read: Is a directory (os error 21)"
    );
}

/// The real binary refuses each invalid lab with exit code 2 and the same message on stderr.
/// (`convert` reads labs exactly as `run` does; `run` joins this check once it exists.)
#[test]
fn the_binary_exits_2_with_the_message() {
    for path in invalid_labs() {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_clothlab"))
            .arg("convert")
            .arg(&path)
            .output()
            .unwrap();
        let want = std::fs::read_to_string(path.with_extension("expected")).unwrap();
        assert_eq!(out.status.code(), Some(2), "{}", path.display());
        assert_eq!(
            String::from_utf8_lossy(&out.stderr),
            format!("clothlab: {want}")
        );
        assert!(
            out.stdout.is_empty(),
            "nothing printed for {}",
            path.display()
        );
    }
}

#[test]
fn clothlab_max_points_raises_the_grid_limit() {
    let run = |limit: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_clothlab"))
            .args(["convert", "tests/invalid_labs/grid_too_large.toml"])
            .env("CLOTHLAB_MAX_POINTS", limit)
            .output()
            .unwrap()
    };
    let out = run("16000000");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("nx = 4000"));
    let out = run("15999999");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("over the limit of 15999999"));
}
