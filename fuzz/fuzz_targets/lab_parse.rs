//! Fuzz target: arbitrary bytes through lab parsing, validation, write-back and check parsing
//! (`clothlab::check::fuzz::lab_input`; the saved seeds replay in `tests/it/fuzz_regressions.rs`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    clothlab::check::fuzz::lab_input(data);
});
