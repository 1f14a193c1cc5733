//! `clothlab run`.

/// Arguments of `clothlab run`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The lab file (TOML, or a CS184 JSON scene)
    pub lab: std::path::PathBuf,
}

pub fn main(args: Args) -> super::CmdResult {
    let _ = args;
    todo!("clothlab run")
}
