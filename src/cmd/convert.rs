//! `clothlab convert`: prints a lab as TOML: a CS184 JSON scene as its equivalent lab (the course's
//! way of running it written out), a TOML lab with every field explicit.

use crate::lab;

/// Arguments of `clothlab convert`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The lab file (TOML, or a CS184 JSON scene)
    pub lab: std::path::PathBuf,
}

pub fn main(args: Args) -> super::CmdResult {
    print!("{}", convert(&args.lab)?);
    Ok(super::exit::OK)
}

/// The TOML text `convert` prints for `path`.
pub fn convert(path: &std::path::Path) -> Result<String, lab::LabError> {
    let is_json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if is_json {
        let file = path.display().to_string();
        let text = lab::read_text(path)?;
        // validate first, so a bad scene fails here as it would in `run`
        lab::cs184::parse_json(&text, &file)?;
        lab::cs184::to_toml(&text, &file)
    } else {
        Ok(lab::load(path)?.to_toml())
    }
}
