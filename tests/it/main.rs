//! Every integration test in one binary, one module per area, so the crate and its dependencies
//! are linked into one test executable instead of one per file. All modules share
//! one process and the harness's threads, so no test may change process state (environment,
//! current directory, signal dispositions); a test that needs its own environment runs a child
//! process with it. Data lives beside: tests/golden, tests/invalid_labs, tests/cs184,
//! tests/false_checks; insta's snapshots in tests/it/snapshots.

mod check_interrupted_write;
mod check_labs;
mod check_random_labs;
mod cli_run;
mod export;
mod fuzz_regressions;
mod lab_cs184;
mod lab_edit;
mod lab_invalid;
mod lab_load;
mod lab_reference;
mod methods_integrators;
mod methods_no_alloc;
mod methods_stability;
mod methods_stability_cli;
mod render_cli;
mod render_contact;
mod render_golden;
mod render_looks;
mod render_memory;
mod render_no_adapter;
mod sim_hash_threads;
mod sim_physics;
mod sim_provot;
mod study_precision;
mod study_refine;
mod study_trim;
mod study_tune_cli;
mod sweep_sheet;
mod tui_app;
mod tui_e2e;
mod tui_graphics;
mod tui_real_terminals;
mod tui_snapshots;
mod tui_trim;
mod tui_watch;

/// Keeps the in-process renderers' graphics stack quiet as the binary's `main` does (Mesa's
/// device-select layer otherwise prints "XDG_RUNTIME_DIR is invalid or not set" straight to
/// stderr, past the harness's capture). Run from `.init_array`, before `main`, while the process
/// still has one thread: changing the environment once the tests' threads run would race.
#[cfg(target_os = "linux")]
#[used]
#[link_section = ".init_array"]
static QUIET_GRAPHICS_BEFORE_MAIN: extern "C" fn() = {
    extern "C" fn quiet() {
        clothlab::render::quiet_graphics_environment();
    }
    quiet
};
