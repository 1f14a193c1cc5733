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
            Ok(_) => format!("(loaded without error)"),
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
