//! Golden images: the standard scene in every look at 160 × 120, compared with
//! `tests/golden/<look>.png`. Update them only on purpose:
//!
//!     CLOTHLAB_UPDATE_GOLDEN=1 cargo test --test it render_golden
//!
//! Tolerance: a channel may differ by up to 6 levels anywhere (float rounding in lighting and
//! `pow` differs between Mesa's GL and Vulkan paths and across LLVM versions), and up to 1 % of
//! pixels may differ by more (rasterisation rules at silhouette edges and line ends differ
//! between drivers by a pixel). A real change of look moves far more than that. On failure the
//! rendered image is written next to the golden as `<look>.actual.png`.
//!
//! Needs a graphics adapter; Mesa's software one is enough (`apt-get install mesa-vulkan-drivers`).

use std::path::PathBuf;

use clothlab::lab::Shader;
use clothlab::render::{standard, FrameInput, Renderer};

const W: u32 = 160;
const H: u32 = 120;
const CHANNEL_TOLERANCE: u8 = 6;
const OUTLIER_FRACTION: f64 = 0.01;

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

#[test]
fn every_look_matches_its_golden_image() {
    let update = std::env::var_os("CLOTHLAB_UPDATE_GOLDEN").is_some_and(|v| v == "1");
    let mut r = Renderer::new()
        .unwrap_or_else(|e| panic!("golden tests need a graphics adapter (software is fine): {e}"));
    let cloth = standard::draped_cloth(32);
    let colliders = standard::colliders();
    let mut failures = Vec::new();
    for &s in Shader::ALL {
        let view = standard::view(s);
        let img = r
            .render(&FrameInput {
                cloth: &cloth,
                colliders: &colliders,
                view: &view,
                width: W,
                height: H,
            })
            .expect("render");
        let golden = golden_dir().join(format!("{}.png", s.name()));
        let actual = golden_dir().join(format!("{}.actual.png", s.name()));
        if update {
            clothlab::out::image_out::write_png(&golden, &img).unwrap();
            let _ = std::fs::remove_file(&actual);
            continue;
        }
        let want = match image::open(&golden) {
            Ok(i) => i.to_rgba8(),
            Err(e) => {
                failures.push(format!(
                    "{}: no golden image ({e}); create it with \
                     CLOTHLAB_UPDATE_GOLDEN=1 cargo test --test it render_golden",
                    golden.display()
                ));
                continue;
            }
        };
        assert_eq!(want.dimensions(), (W, H), "{}", golden.display());
        let mut outliers = 0usize;
        let mut worst = 0u8;
        for (p, q) in img.pixels().zip(want.pixels()) {
            let d = (0..4).map(|k| p[k].abs_diff(q[k])).max().unwrap();
            worst = worst.max(d);
            if d > CHANNEL_TOLERANCE {
                outliers += 1;
            }
        }
        let allowed = ((W * H) as f64 * OUTLIER_FRACTION) as usize;
        if outliers > allowed {
            clothlab::out::image_out::write_png(&actual, &img).unwrap();
            failures.push(format!(
                "{}: {outliers} pixels differ by more than {CHANNEL_TOLERANCE} (allowed \
                 {allowed}, worst {worst}); rendered image in {}",
                s.name(),
                actual.display()
            ));
        } else {
            let _ = std::fs::remove_file(&actual);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
