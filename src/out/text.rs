//! Text drawn into images (sweep captions, chart labels): one embedded typeface, DejaVu Sans, so
//! no system font is needed and every picture reads the same on every machine.

use std::sync::OnceLock;

use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};
use image::{Rgba, RgbaImage};

/// The typeface's file, for plotters' own text (charts) as for `draw`.
pub static SANS: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

fn font() -> &'static FontRef<'static> {
    static FONT: OnceLock<FontRef<'static>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(SANS).expect("the embedded font parses"))
}

/// Width in pixels of `text` set at `px` pixels (the em height), kerning included.
pub fn width(text: &str, px: f32) -> f32 {
    let f = font().as_scaled(PxScale::from(px));
    let mut w = 0.0;
    let mut last = None;
    for c in text.chars() {
        let id = f.glyph_id(c);
        if let Some(prev) = last {
            w += f.kern(prev, id);
        }
        w += f.h_advance(id);
        last = Some(id);
    }
    w
}

/// Draws `text` at `px` pixels with its baseline at `baseline` and its left edge at `x`,
/// blending `color` over the image by each pixel's coverage; what falls outside is dropped.
pub fn draw(img: &mut RgbaImage, text: &str, x: f32, baseline: f32, px: f32, color: Rgba<u8>) {
    let f = font().as_scaled(PxScale::from(px));
    let mut pen = x;
    let mut last = None;
    for c in text.chars() {
        let id = f.glyph_id(c);
        if let Some(prev) = last {
            pen += f.kern(prev, id);
        }
        let glyph = id.with_scale_and_position(px, point(pen, baseline));
        pen += f.h_advance(id);
        last = Some(id);
        let Some(outlined) = font().outline_glyph(glyph) else {
            continue; // a space
        };
        let b = outlined.px_bounds();
        outlined.draw(|gx, gy, coverage| {
            let (px_x, px_y) = (b.min.x as i64 + gx as i64, b.min.y as i64 + gy as i64);
            if px_x < 0 || px_y < 0 || px_x >= img.width() as i64 || px_y >= img.height() as i64 {
                return;
            }
            let dst = img.get_pixel_mut(px_x as u32, px_y as u32);
            let a = coverage.clamp(0.0, 1.0);
            for k in 0..3 {
                dst[k] = (dst[k] as f32 * (1.0 - a) + color[k] as f32 * a).round() as u8;
            }
        });
    }
}

/// Ascent above the baseline at `px` pixels.
pub fn ascent(px: f32) -> f32 {
    font().as_scaled(PxScale::from(px)).ascent()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_drawn_where_its_width_says_and_grows_with_its_size() {
        let bg = Rgba([0, 0, 0, 255]);
        let mut img = RgbaImage::from_pixel(200, 40, bg);
        draw(
            &mut img,
            "ks = 5000",
            4.0,
            28.0,
            20.0,
            Rgba([255, 255, 255, 255]),
        );
        let inked: Vec<(u32, u32)> = img
            .enumerate_pixels()
            .filter(|(_, _, p)| p[0] > 128)
            .map(|(x, y, _)| (x, y))
            .collect();
        assert!(inked.len() > 100, "{} pixels inked", inked.len());
        let right = inked.iter().map(|p| p.0).max().unwrap() as f32;
        let w = width("ks = 5000", 20.0);
        assert!(
            right <= 4.0 + w + 1.0 && right >= 4.0 + 0.8 * w,
            "{right} vs {w}"
        );
        assert!(
            inked.iter().all(|p| p.1 <= 29),
            "nothing below the baseline for these glyphs"
        );
        assert!((width("ks = 5000", 10.0) * 2.0 - w).abs() < 1.0);
    }
}
