//! Replays the fuzz corpus (`fuzz/seeds/lab_parse/`: shipped and invalid labs plus every crash the
//! fuzzer found) through the fuzz target's body under plain `cargo test`.

use std::path::PathBuf;

fn seeds() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fuzz/seeds/lab_parse");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
}

#[test]
fn every_saved_input_parses_or_fails_cleanly_and_round_trips() {
    let files = seeds();
    assert!(
        files.len() >= 50,
        "the corpus lost its seeds: {}",
        files.len()
    );
    let mut valid = 0;
    for f in &files {
        let data = std::fs::read(f).unwrap();
        // a panic here names the input that brought it back
        let outcome = std::panic::catch_unwind(|| clothlab::check::fuzz::lab_input(&data));
        assert!(outcome.is_ok(), "{} panics in the fuzz target", f.display());
        if std::str::from_utf8(&data)
            .ok()
            .is_some_and(|t| clothlab::lab::parse_toml(t, "seed").is_ok())
        {
            valid += 1;
        }
    }
    // both sides of validation are exercised: shipped labs parse, invalid ones do not
    assert!(
        valid >= 10 && valid < files.len(),
        "{valid} of {} valid",
        files.len()
    );
}
