//! The fuzz target's body, shared by `fuzz/fuzz_targets/lab_parse.rs` (cargo fuzz) and
//! `tests/it/fuzz_regressions.rs` (the saved corpus, replayed by plain `cargo test`).

use crate::lab;

/// Feeds arbitrary bytes through lab parsing, validation, write-back and check parsing. Panics
/// (the fuzzer's "crash") when any of them panics or when a valid lab does not survive its own
/// write-back: `to_toml` then parse must give the same lab.
pub fn lab_input(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(parsed) = lab::parse_toml(text, "fuzz.toml") else {
        return;
    };
    // expectations are parsed against the lab (grid bounds), so they are part of the target
    let _ = super::parse_checks(&parsed);
    let again = lab::parse_toml(&parsed.to_toml(), "fuzz.toml")
        .unwrap_or_else(|e| panic!("a valid lab's write-back does not parse: {e}"));
    assert_eq!(again, parsed, "write-back changed the lab");
}
