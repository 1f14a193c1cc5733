//! Renders the standard scene in every look to PNG files in a folder (default /tmp/clothlab-looks)
//! and, with `--bench N`, times N frames (render + readback + PNG encode) per size.
//!
//! cargo run --release --example render_looks -- [DIR] [--bench N]

use clothlab::lab::Shader;
use clothlab::render::{standard, FrameInput, Renderer};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let bench = args
        .iter()
        .position(|a| a == "--bench")
        .map(|k| args[k + 1].parse::<usize>().expect("--bench N"));
    let dir = args
        .first()
        .filter(|a| !a.starts_with("--"))
        .cloned()
        .unwrap_or_else(|| "/tmp/clothlab-looks".into());
    std::fs::create_dir_all(&dir).expect("output folder");
    let mut r = Renderer::new().unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });
    eprintln!("adapter: {}", r.adapter());
    let cloth = standard::draped_cloth(32);
    let colliders = standard::colliders();
    // All looks side by side, 3 per row, to look at in one go.
    let mut sheet = image::RgbaImage::new(3 * 320, 3 * 240);
    for (k, &s) in Shader::ALL.iter().enumerate() {
        let view = standard::view(s);
        let img = r
            .render(&FrameInput {
                cloth: &cloth,
                colliders: &colliders,
                view: &view,
                width: 320,
                height: 240,
            })
            .unwrap();
        let path = format!("{dir}/{}.png", s.name());
        img.save(&path).unwrap();
        eprintln!("wrote {path}");
        image::imageops::overlay(&mut sheet, &img, (k as i64 % 3) * 320, (k as i64 / 3) * 240);
    }
    sheet.save(format!("{dir}/sheet.png")).unwrap();
    if let Some(n) = bench {
        let view = standard::view(Shader::BlinnPhong);
        for (w, h) in [(160, 100), (320, 240), (1280, 720)] {
            let mut times = Vec::with_capacity(n);
            for _ in 0..n {
                let t = std::time::Instant::now();
                let img = r
                    .render(&FrameInput {
                        cloth: &cloth,
                        colliders: &colliders,
                        view: &view,
                        width: w,
                        height: h,
                    })
                    .unwrap();
                let png = clothlab::out::image_out::encode_png(&img).unwrap();
                std::hint::black_box(png);
                times.push(t.elapsed().as_secs_f64() * 1e3);
            }
            times.sort_by(|a, b| a.total_cmp(b));
            println!(
                "{w}x{h}: median {:.2} ms, min {:.2} ms, max {:.2} ms over {n} frames",
                times[n / 2],
                times[0],
                times[n - 1]
            );
        }
    }
}
