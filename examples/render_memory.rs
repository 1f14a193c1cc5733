//! Renders the standard scene N times through `Renderer::render` and prints the resident memory
//! every 50 frames: the probe for issue 23 (memory per frame on each wgpu backend). SHADER picks
//! the look (e.g. `normal`), SHADER_DIR reads the WGSL from a folder instead of the built-in files.
//!
//! cargo run --release --features probes --example render_memory -- [FRAMES] [WxH]

use clothlab::lab::Shader;
use clothlab::render::{standard, FrameInput, Renderer};

fn rss_mb() -> f64 {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap_or_default();
    let pages: f64 = statm
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.0);
    pages * 4096.0 / 1e6
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let frames: usize = args.first().map(|s| s.parse().unwrap()).unwrap_or(300);
    let (w, h) = args
        .get(1)
        .and_then(|s| s.split_once('x'))
        .map(|(a, b)| (a.parse().unwrap(), b.parse().unwrap()))
        .unwrap_or((160, 120));
    let mut r = match std::env::var("SHADER_DIR") {
        Ok(d) => Renderer::with_shaders(&clothlab::render::ShaderSource::Dir(d.into())),
        Err(_) => Renderer::new(),
    }
    .expect("renderer");
    eprintln!("adapter: {}", r.adapter());
    let cloth = standard::draped_cloth(32);
    let colliders = standard::colliders();
    let shader = std::env::var("SHADER")
        .ok()
        .and_then(|s| {
            Shader::ALL
                .iter()
                .copied()
                .find(|x| format!("{x:?}").eq_ignore_ascii_case(&s))
        })
        .unwrap_or(Shader::BlinnPhong);
    let view = standard::view(shader);
    for k in 0..=frames {
        r.render(&FrameInput {
            cloth: &cloth,
            colliders: &colliders,
            view: &view,
            width: w,
            height: h,
        })
        .expect("frame");
        if k % 50 == 0 {
            println!("frame {k:5}  rss {:8.1} MB", rss_mb());
        }
    }
}
