//! Renders the standard scene in every look to PNG files in a folder (default /tmp/clothlab-looks)
//! and, with `--bench N`, times N frames (render + readback + PNG encode) per size.
//!
//! cargo run --release --features probes --example render_looks -- [DIR] [--bench N]

use clothlab::lab::Shader;
use clothlab::out::halfblock::{self, ColorMode};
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
    figures(&mut r, &dir);
    if let Some(n) = bench {
        let view = standard::view(Shader::BlinnPhong);
        for (w, h) in [(160, 100), (320, 240), (1280, 720)] {
            // Per frame: render + readback, then PNG encode, then half-block encode (truecolour).
            let mut times: [Vec<f64>; 3] = Default::default();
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
                let t_render = t.elapsed();
                let png = clothlab::out::image_out::encode_png(&img).unwrap();
                let t_png = t.elapsed();
                let text = halfblock::encode(&img, ColorMode::TrueColor);
                let t_text = t.elapsed();
                std::hint::black_box((png, text));
                times[0].push(t_render.as_secs_f64() * 1e3);
                times[1].push((t_png - t_render).as_secs_f64() * 1e3);
                times[2].push((t_text - t_png).as_secs_f64() * 1e3);
            }
            let median = |v: &mut Vec<f64>| {
                v.sort_by(|a, b| a.total_cmp(b));
                v[v.len() / 2]
            };
            let [a, b, c] = &mut times;
            println!(
                "{w}x{h}: median over {n} frames: render+readback {:.2} ms, PNG encode {:.2} ms, \
                 half-block encode {:.2} ms",
                median(a),
                median(b),
                median(c)
            );
        }
    }
}

/// The write-up's comparison figures, 3 per sheet: wireframes by spring kind (1.1–1.3),
/// Blinn-Phong terms alone (5.2–5.4), bump vs displacement on a 16² and a 128² sphere (5.10–5.13).
fn figures(r: &mut Renderer, dir: &str) {
    use clothlab::lab::Lab;
    use clothlab::sim::build::build_cloth;
    let save = |name: &str, imgs: &[image::RgbaImage]| {
        let mut sheet = image::RgbaImage::new(320 * imgs.len() as u32, 240);
        for (k, i) in imgs.iter().enumerate() {
            image::imageops::overlay(&mut sheet, i, 320 * k as i64, 0);
        }
        let path = format!("{dir}/{name}.png");
        sheet.save(&path).unwrap();
        eprintln!("wrote {path}");
    };
    // Wireframes of a small vertical cloth, seen straight on.
    let mut v = Lab::default().view;
    v.shader = Shader::Wireframe;
    v.yaw = 0.0;
    v.pitch = 0.0;
    v.distance = 1.5;
    let mut imgs = Vec::new();
    for (structural, shearing, bending) in [
        (true, false, true),
        (false, true, false),
        (true, true, true),
    ] {
        let mut lab = Lab::default();
        lab.cloth.nx = 12;
        lab.cloth.ny = 12;
        lab.cloth.pinned.clear();
        lab.cloth.structural = structural;
        lab.cloth.shearing = shearing;
        lab.cloth.bending = bending;
        imgs.push(shot(r, &build_cloth(&lab), &[], &v));
    }
    save("fig-wireframes", &imgs);
    let cloth = standard::draped_cloth(32);
    let cs = standard::colliders();
    let mut imgs = Vec::new();
    for k in 0..3 {
        let mut v = standard::view(Shader::BlinnPhong);
        v.show_ambient = k == 0;
        v.show_specular = k == 1;
        v.show_diffuse = k == 2;
        imgs.push(shot(r, &cloth, &cs, &v));
    }
    save("fig-blinn-phong-terms", &imgs);
    for res in [16, 128] {
        let mut imgs = Vec::new();
        for s in [Shader::Bump, Shader::Displacement] {
            let mut v = standard::view(s);
            v.sphere_lat = res;
            v.sphere_lon = res;
            v.target = [1.2, -0.12, 0.45];
            v.distance = 0.9;
            imgs.push(shot(r, &cloth, &cs, &v));
        }
        save(&format!("fig-bump-vs-displacement-{res}"), &imgs);
    }
}

fn shot(
    r: &mut Renderer,
    cloth: &clothlab::sim::Cloth,
    colliders: &[clothlab::sim::Collider],
    view: &clothlab::lab::ViewSpec,
) -> image::RgbaImage {
    r.render(&FrameInput {
        cloth,
        colliders,
        view,
        width: 320,
        height: 240,
    })
    .unwrap()
}
