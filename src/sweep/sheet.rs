//! Contact sheets: panels in a grid, each with a caption strip under it, every caption of a sheet
//! set at one size in the embedded typeface (`out::text`).

use image::{Rgba, RgbaImage};

use crate::out::text;

/// Caption sizes in pixels (em height): the largest at which every caption of the sheet fits,
/// between these; below the smallest, captions are cut with `…`.
pub const MAX_PX: f32 = 16.0;
pub const MIN_PX: f32 = 9.0;
/// Pixels left and right of the caption text.
const MARGIN: f32 = 3.0;
/// Height of every caption strip: room for the largest size and its descenders.
pub const CAPTION_HEIGHT: u32 = 24;

const CAPTION_BG: Rgba<u8> = Rgba([24, 24, 28, 255]);
const CAPTION_FG: Rgba<u8> = Rgba([235, 235, 235, 255]);
/// diverged combinations have their caption in red
const CAPTION_BAD: Rgba<u8> = Rgba([255, 90, 80, 255]);

/// The one caption size for a sheet of panels `width` pixels wide.
pub fn caption_px<'a>(captions: impl IntoIterator<Item = &'a str>, width: u32) -> f32 {
    let room = width as f32 - 2.0 * MARGIN;
    let widest = captions
        .into_iter()
        .map(|c| text::width(c, MAX_PX))
        .fold(0.0, f32::max);
    if widest <= room {
        MAX_PX
    } else {
        // Width is proportional to size; round down to half pixels so every caption fits.
        ((MAX_PX * room / widest) * 2.0).floor().max(2.0 * MIN_PX) / 2.0
    }
}

/// `text` as it is shown at `px` in `width` pixels: whole, or cut and ended with `…`.
pub fn fitted(text: &str, width: u32, px: f32) -> String {
    let room = width as f32 - 2.0 * MARGIN;
    if text::width(text, px) <= room {
        return text.to_string();
    }
    let mut shown: String = text.to_string();
    while !shown.is_empty() && text::width(&format!("{shown}…"), px) > room {
        shown.pop();
    }
    format!("{shown}…")
}

/// The caption strip for a panel `width` pixels wide, its text at `px` (see `caption_px`).
pub fn caption_strip(text: &str, width: u32, px: f32, bad: bool) -> RgbaImage {
    let mut img = RgbaImage::from_pixel(width, CAPTION_HEIGHT, CAPTION_BG);
    let fg = if bad { CAPTION_BAD } else { CAPTION_FG };
    // Centre the capitals' height in the strip.
    let cap = text::ascent(px) * 0.75;
    let baseline = (CAPTION_HEIGHT as f32 + cap) / 2.0;
    text::draw(
        &mut img,
        &fitted(text, width, px),
        MARGIN,
        baseline.round(),
        px,
        fg,
    );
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
    let px = caption_px(panels.iter().map(|p| p.caption.as_str()), w);
    for (k, p) in panels.iter().enumerate() {
        let (c, r) = ((k % cols) as u32, (k / cols) as u32);
        let (x, y) = (c * w, r * (h + CAPTION_HEIGHT));
        image::imageops::replace(&mut sheet, &p.image, x as i64, y as i64);
        let strip = caption_strip(&p.caption, w, px, p.bad);
        image::imageops::replace(&mut sheet, &strip, x as i64, (y + h) as i64);
    }
    sheet
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inked(img: &RgbaImage) -> usize {
        img.pixels().filter(|p| p[0] > 128).count()
    }

    #[test]
    fn captions_are_drawn_and_differ_by_text() {
        let a = caption_strip("ks=100", 160, MAX_PX, false);
        let b = caption_strip("ks=5000", 160, MAX_PX, false);
        assert_eq!(a.dimensions(), (160, CAPTION_HEIGHT));
        assert!(inked(&a) > 20 && inked(&b) > inked(&a));
        let red = caption_strip("ks=100", 160, MAX_PX, true);
        assert!(red.pixels().any(|p| p[0] > 200 && p[2] < 120));
    }

    #[test]
    fn one_size_for_the_whole_sheet_set_by_its_longest_caption() {
        let short = "ks=100";
        let long = "cloth.ks=5000 cloth.damping=0.2";
        assert_eq!(caption_px([short], 240), MAX_PX);
        let px = caption_px([short, long], 240);
        assert!((MIN_PX..MAX_PX).contains(&px), "{px}");
        // At that size the long caption fits whole, and so does every other.
        assert_eq!(fitted(long, 240, px), long);
        assert_eq!(fitted(short, 240, px), short);
        // Too long even at the smallest size: cut, ending in an ellipsis, within the strip.
        let huge = "x".repeat(200);
        assert_eq!(caption_px([huge.as_str()], 160), MIN_PX);
        let cut = fitted(&huge, 160, MIN_PX);
        assert!(cut.ends_with('…') && cut.len() < huge.len());
        assert!(text::width(&cut, MIN_PX) <= 160.0 - 2.0 * MARGIN);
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
