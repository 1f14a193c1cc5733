//! clothlab: a terminal lab for mass-spring cloth simulation.
//!
//! Data flows one way: `lab` (config) → `sim` (scene, cloth, step pipeline, statistics) →
//! `render` (offscreen wgpu frames) → `out` (sinks: half-block text, PNG, GIF, JSON) and `tui`.
//! `cmd` holds one module per subcommand of the binary; `outcome` is how they and the terminal
//! lab end.

pub mod check;
pub mod cmd;
pub mod out;
pub mod outcome;
pub mod render;
pub mod study;
pub mod sweep;
pub mod tui;

// The engine is its own crate (engine/); its modules keep their paths here.
pub use clothlab_engine::{lab, sim};
