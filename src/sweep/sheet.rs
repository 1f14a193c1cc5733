//! Contact sheets: panels in a grid, each with a caption strip under it, the caption drawn with an
//! embedded 8 × 8 bitmap font (font8x8, public domain) so no system font is needed.

use font8x8::UnicodeFonts;
use image::{Rgba, RgbaImage};

/// Caption glyph scale: 8 × 8 glyphs drawn at 2 × when the text fits, else 1 ×.
pub const MAX_SCALE: u32 = 2;
/// Pixels above and below the caption text.
pub const CAPTION_PAD: u32 = 4;
/// Height of every caption strip: the text at MAX_SCALE plus padding.
pub const CAPTION_HEIGHT: u32 = 8 * MAX_SCALE + 2 * CAPTION_PAD;

const CAPTION_BG: Rgba<u8> = Rgba([24, 24, 28, 255]);
const CAPTION_FG: Rgba<u8> = Rgba([235, 235, 235, 255]);
/// diverged combinations have their caption in red
const CAPTION_BAD: Rgba<u8> = Rgba([255, 90, 80, 255]);

/// The caption strip for a panel `width` pixels wide: text at the largest scale that fits,
/// cut with `~` when even 1 × is too wide.
pub fn caption_strip(text: &str, width: u32, bad: bool) -> RgbaImage {
    let mut img = RgbaImage::from_pixel(width, CAPTION_HEIGHT, CAPTION_BG);
    let chars: Vec<char> = text.chars().collect();
    let scale = if chars.len() as u32 * 8 * MAX_SCALE + 4 <= width {
        MAX_SCALE
    } else {
        1
    };
    let fit = (width.saturating_sub(4) / (8 * scale)) as usize;
    let shown: Vec<char> = if chars.len() > fit {
        let mut c: Vec<char> = chars[..fit.saturating_sub(1)].to_vec();
        c.push('~');
        c
    } else {
        chars
    };
    let y0 = (CAPTION_HEIGHT - 8 * scale) / 2;
    let x0 = 2;
    let fg = if bad { CAPTION_BAD } else { CAPTION_FG };
    for (n, ch) in shown.iter().enumerate() {
        let glyph = font8x8::BASIC_FONTS
            .get(*ch)
            .or_else(|| font8x8::BASIC_FONTS.get('?'))
            .unwrap_or([0; 8]);
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits & (1 << col) != 0 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            let x = x0 + (n as u32 * 8 + col) * scale + dx;
                            let y = y0 + row as u32 * scale + dy;
                            if x < width {
                                img.put_pixel(x, y, fg);
                            }
                        }
                    }
                }
            }
        }
    }
    img
}

/// One panel of the sheet.
pub struct Panel {
    pub image: RgbaImage,
    pub caption: String,
    /// drawn in red: the combination diverged
    pub bad: bool,
}

/// Sheet size for `count` panels of `w × h` in `cols` columns.
pub fn sheet_size(count: usize, cols: usize, w: u32, h: u32) -> (u64, u64) {
    let cols = cols.max(1);
    let rows = count.div_ceil(cols);
    (
        cols as u64 * w as u64,
        rows as u64 * (h as u64 + CAPTION_HEIGHT as u64),
    )
}

/// Lays the panels out row by row, `cols` to a row, each with its caption strip below it.
/// Every panel must be `w × h`.
pub fn contact_sheet(panels: &[Panel], cols: usize, w: u32, h: u32) -> RgbaImage {
    let (sw, sh) = sheet_size(panels.len(), cols, w, h);
    let mut sheet = RgbaImage::from_pixel(sw as u32, sh as u32, CAPTION_BG);
    for (k, p) in panels.iter().enumerate() {
        let (c, r) = ((k % cols) as u32, (k / cols) as u32);
        let (x, y) = (c * w, r * (h + CAPTION_HEIGHT));
        image::imageops::replace(&mut sheet, &p.image, x as i64, y as i64);
        let strip = caption_strip(&p.caption, w, p.bad);
        image::imageops::replace(&mut sheet, &strip, x as i64, (y + h) as i64);
    }
    sheet
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lit(img: &RgbaImage) -> usize {
        img.pixels().filter(|p| **p == CAPTION_FG).count()
    }

    #[test]
    fn captions_are_drawn_and_differ_by_text() {
        let a = caption_strip("ks=100", 160, false);
        let b = caption_strip("ks=5000", 160, false);
        assert_eq!(a.dimensions(), (160, CAPTION_HEIGHT));
        assert!(lit(&a) > 0 && lit(&b) > lit(&a));
        // the glyph of `k` at 2×: its pixel count is 4 × the font's bits
        let k_bits: u32 = font8x8::BASIC_FONTS
            .get('k')
            .unwrap()
            .iter()
            .map(|b| b.count_ones())
            .sum();
        assert_eq!(lit(&caption_strip("k", 160, false)), 4 * k_bits as usize);
        // too long for 2× (9 glyphs of 16 px > 160 - 4): drawn at 1×, a quarter of the pixels
        let x_bits: u32 = font8x8::BASIC_FONTS
            .get('x')
            .unwrap()
            .iter()
            .map(|b| b.count_ones())
            .sum();
        assert_eq!(
            lit(&caption_strip("xxxxxxxxxx", 160, false)),
            10 * x_bits as usize
        );
        // too long even at 1× (19 glyphs fit in 156 px): cut to 18 and a `~`
        let tilde: u32 = font8x8::BASIC_FONTS
            .get('~')
            .unwrap()
            .iter()
            .map(|b| b.count_ones())
            .sum();
        assert_eq!(
            lit(&caption_strip(&"x".repeat(100), 160, false)),
            (18 * x_bits + tilde) as usize
        );
    }

    #[test]
    fn panels_land_in_rows_with_captions_below() {
        let colors = [[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255]];
        let panels: Vec<Panel> = colors
            .iter()
            .map(|c| Panel {
                image: RgbaImage::from_pixel(10, 6, Rgba(*c)),
                caption: String::new(),
                bad: false,
            })
            .collect();
        let sheet = contact_sheet(&panels, 2, 10, 6);
        assert_eq!(sheet.dimensions(), (20, 2 * (6 + CAPTION_HEIGHT)));
        assert_eq!(sheet.get_pixel(0, 0).0, colors[0]);
        assert_eq!(sheet.get_pixel(10, 0).0, colors[1]);
        assert_eq!(sheet.get_pixel(0, 6 + CAPTION_HEIGHT).0, colors[2]);
        assert_eq!(*sheet.get_pixel(0, 6), CAPTION_BG);
    }
}
