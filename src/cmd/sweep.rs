//! `clothlab sweep`: every combination of `--vary` values, rendered at one moment onto a captioned
//! contact sheet (PNG), with one CSV row of statistics per combination.

use std::path::PathBuf;

use image::{Rgba, RgbaImage};

use super::{exit, CmdError, CmdResult};
use crate::lab::{self, Shader, ViewSpec};
use crate::out::atomic::write_atomic;
use crate::out::image_out;
use crate::out::num::fmt_num;
use crate::out::progress::Progress;
use crate::render::{self, FrameInput, Renderer};
use crate::sweep::{self, sheet};

/// Default most pixels a contact sheet may have; `CLOTHLAB_MAX_PIXELS` raises it.
pub const DEFAULT_MAX_PIXELS: u64 = 40_000_000;

/// Arguments of `clothlab sweep`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The lab file (TOML, or a CS184 JSON scene)
    pub lab: PathBuf,
    /// A field and its values, e.g. --vary cloth.ks=100,5000,20000 (repeatable; the last one
    /// varies along each row)
    #[arg(long, value_name = "FIELD=V1,V2,...", required = true, value_parser = sweep::parse_vary)]
    pub vary: Vec<sweep::Vary>,
    /// Simulated time of every panel, seconds (default: the lab's sim.duration)
    #[arg(long, value_name = "SECONDS")]
    pub at: Option<f64>,
    /// Look to render with, overriding view.shader
    #[arg(long, value_name = "NAME", value_parser = parse_shader)]
    pub shader: Option<Shader>,
    /// Size of each panel in pixels, e.g. 320x240
    #[arg(long, value_name = "WxH", value_parser = super::render::parse_size, default_value = "320x240")]
    pub size: (u32, u32),
    /// The contact sheet to write
    #[arg(long, value_name = "SHEET.png")]
    pub png: PathBuf,
    /// Also write the statistics of each combination as CSV
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
}

fn parse_shader(s: &str) -> Result<Shader, String> {
    Shader::from_name(s).ok_or_else(|| {
        let names: Vec<_> = Shader::ALL.iter().map(|s| s.name()).collect();
        format!("unknown shader `{s}`; one of: {}", names.join(", "))
    })
}

fn max_pixels() -> u64 {
    std::env::var("CLOTHLAB_MAX_PIXELS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(DEFAULT_MAX_PIXELS)
}

pub fn main(args: Args) -> CmdResult {
    let mut base = lab::load(&args.lab)?;
    if let Some(s) = args.shader {
        base.view.shader = s;
    }
    let at = args.at.unwrap_or(base.sim.duration);
    if !(at.is_finite() && at >= 0.0) {
        return Err(CmdError(format!("--at {at}: must be a time ≥ 0 seconds")));
    }
    let combos = sweep::combinations(&base, &args.vary).map_err(CmdError)?;

    // limits that protect the machine, before any work
    let (w, h) = args.size;
    let cols = args.vary.last().map_or(1, |v| v.values.len());
    let (sw, sh) = sheet::sheet_size(combos.len(), cols, w, h);
    let limit = max_pixels();
    if sw * sh > limit {
        return Err(CmdError(format!(
            "the contact sheet would be {sw} × {sh} = {} pixels ({} panels of {w}x{h}), over the \
             limit of {limit}; raise it with CLOTHLAB_MAX_PIXELS={}",
            sw * sh,
            combos.len(),
            sw * sh
        )));
    }
    let step_limit = crate::check::run::max_steps();
    for c in &combos {
        let steps = (at / c.lab.sim.dt()).round() as u64;
        if steps > step_limit {
            return Err(CmdError(format!(
                "{}: {steps} steps to reach {} s at dt = {} s, over the limit of {step_limit}; \
                 raise it with CLOTHLAB_MAX_STEPS={steps}",
                c.caption(),
                fmt_num(at),
                fmt_num(c.lab.sim.dt())
            )));
        }
    }

    // each combination is simulated, then rendered: two pieces of work
    let progress = Progress::new(
        &format!("sweep {}", args.lab.display()),
        2 * combos.len() as u64,
    );
    progress.set_message("simulating");
    let runs = sweep::run_all(&combos, at, &progress);
    progress.set_message("rendering");
    let mut renderer = Renderer::new()?;
    // A framed view frames every panel's scene together, so that the panels compare at one scale.
    let framed = combos.first().filter(|c| c.lab.view.fit).map(|c| {
        let points: Vec<glam::DVec3> = combos
            .iter()
            .zip(&runs)
            .filter(|(_, r)| r.stats.diverged.is_none())
            .flat_map(|(c, r)| render::scene_points(&r.cloth, &r.scene.colliders, &c.lab.view))
            .collect();
        render::camera::framed(&c.lab.view, &points, w, h)
    });
    let mut panels = Vec::with_capacity(combos.len());
    let mut diverged = 0;
    for (c, r) in combos.iter().zip(&runs) {
        let finite = r.cloth.pos.iter().all(|p| p.is_finite());
        let view = match &framed {
            Some(f) if c.lab.view.fit => ViewSpec {
                target: f.target,
                distance: f.distance,
                fit: false,
                ..c.lab.view.clone()
            },
            _ => c.lab.view.clone(),
        };
        let image = if finite {
            renderer.render(&FrameInput {
                cloth: &r.cloth,
                colliders: &r.scene.colliders,
                view: &view,
                width: w,
                height: h,
            })?
        } else {
            // nothing sensible to draw: the background colour, never NaN-derived pixels
            let b = c
                .lab
                .view
                .background
                .map(|x| (x.clamp(0.0, 1.0) * 255.0) as u8);
            RgbaImage::from_pixel(w, h, Rgba([b[0], b[1], b[2], 255]))
        };
        progress.tick();
        let mut caption = c.caption();
        if let Some(d) = &r.stats.diverged {
            diverged += 1;
            caption += &format!(" DIVERGED {}s", fmt_num(d.time_s));
            progress.suspend(|| {
                eprintln!(
                    "clothlab: {}: diverged at step {} ({} s): {}",
                    c.caption(),
                    d.step,
                    fmt_num(d.time_s),
                    d.reason
                )
            });
        }
        panels.push(sheet::Panel {
            image,
            caption,
            bad: r.stats.diverged.is_some(),
        });
    }
    progress.finish();
    let img = sheet::contact_sheet(&panels, cols, w, h);
    image_out::write_png(&args.png, &img)?;
    if let Some(path) = &args.csv {
        write_atomic(path, sweep::csv(&args.vary, &combos, &runs).as_bytes())
            .map_err(|e| CmdError(format!("{}: cannot write: {e}", path.display())))?;
    }
    Ok(if diverged > 0 {
        exit::DIVERGED
    } else {
        exit::OK
    })
}
