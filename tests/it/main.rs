//! Every integration test in one binary, one module per area: linking wgpu and the crate once
//! instead of once per file is most of what a fresh `cargo test` used to spend. All modules share
//! one process and the harness's threads, so no test may change process state (environment,
//! current directory, signal dispositions); a test that needs its own environment runs a child
//! process with it. Data lives beside: tests/golden, tests/invalid_labs, tests/cs184,
//! tests/false_checks; insta's snapshots in tests/it/snapshots.

mod check_interrupted_write;
mod check_labs;
mod check_random_labs;
mod cli_run;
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
mod render_golden;
mod render_looks;
mod render_no_adapter;
mod sim_hash_threads;
mod sim_physics;
mod sim_provot;
mod study_precision;
mod study_tune_cli;
mod sweep_sheet;
mod tui_app;
mod tui_e2e;
mod tui_graphics;
mod tui_snapshots;
mod tui_watch;
