//! The terminal lab: preview, statistics panel, live editing and file watching.

use std::path::PathBuf;

/// Opens `lab` (or the built-in default lab) in the terminal UI until the user quits.
pub fn main(lab: Option<PathBuf>) -> crate::cmd::CmdResult {
    let _ = lab;
    todo!("tui::main")
}
