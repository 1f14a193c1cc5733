//! Terminal images from half blocks: each character cell shows two pixels stacked, the upper
//! half block U+2580 `▀` in the top pixel's colour (foreground) over the bottom pixel's colour
//! (background). 24-bit colour escapes when the terminal says it has them (`COLORTERM` is
//! `truecolor` or `24bit`), the xterm 256-colour palette otherwise. An escape is only written when
//! a colour changes along the row, and every line ends with a reset.

use image::RgbaImage;

/// The upper half block.
pub const UPPER_HALF: char = '\u{2580}';
/// Select Graphic Rendition reset, written at each line end.
pub const RESET: &str = "\x1b[0m";

/// How colours are written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColorMode {
    /// `ESC[38;2;R;G;Bm` / `ESC[48;2;R;G;Bm`
    TrueColor,
    /// `ESC[38;5;Nm` / `ESC[48;5;Nm`, N from the 6×6×6 cube or the grey ramp (16..=255)
    Palette256,
}

impl ColorMode {
    /// From the value of `COLORTERM`.
    pub fn from_colorterm(value: Option<&str>) -> ColorMode {
        match value {
            Some("truecolor") | Some("24bit") => ColorMode::TrueColor,
            _ => ColorMode::Palette256,
        }
    }

    /// From this process's environment.
    pub fn from_env() -> ColorMode {
        Self::from_colorterm(std::env::var("COLORTERM").ok().as_deref())
    }
}

/// The levels of the xterm colour cube's axes.
const CUBE: [u8; 6] = [0, 95, 135, 175, 215, 255];

fn nearest_cube_level(c: u8) -> usize {
    (0..6)
        .min_by_key(|&k| (CUBE[k] as i32 - c as i32).abs())
        .expect("six levels")
}

fn dist2(a: [u8; 3], b: [u8; 3]) -> i32 {
    (0..3).map(|k| (a[k] as i32 - b[k] as i32).pow(2)).sum()
}

/// The xterm-256 palette index nearest an RGB colour: the 6×6×6 cube (16..=231) or the 24 greys
/// (232..=255, 8 + 10·k), whichever is closer. The first 16 entries are skipped: terminals
/// choose their own values for them.
pub fn xterm256(rgb: [u8; 3]) -> u8 {
    let idx = rgb.map(nearest_cube_level);
    let cube_rgb = idx.map(|k| CUBE[k]);
    let cube_index = 16 + 36 * idx[0] + 6 * idx[1] + idx[2];
    let mean = (rgb.iter().map(|&c| c as i32).sum::<i32>() / 3).clamp(8, 238);
    let grey_k = ((mean - 8 + 5) / 10).min(23);
    let g = (8 + 10 * grey_k) as u8;
    if dist2(rgb, [g, g, g]) < dist2(rgb, cube_rgb) {
        (232 + grey_k) as u8
    } else {
        cube_index as u8
    }
}

/// Appends a byte in decimal (the encoder's hot path: avoids `fmt` machinery per cell).
fn push_u8(out: &mut String, v: u8) {
    if v >= 100 {
        out.push((b'0' + v / 100) as char);
    }
    if v >= 10 {
        out.push((b'0' + v / 10 % 10) as char);
    }
    out.push((b'0' + v % 10) as char);
}

/// The SGR parameters selecting `rgb` as foreground (`fg`) or background.
fn color_params(out: &mut String, rgb: [u8; 3], fg: bool, mode: ColorMode) {
    out.push_str(if fg { "38;" } else { "48;" });
    match mode {
        ColorMode::TrueColor => {
            out.push_str("2;");
            push_u8(out, rgb[0]);
            out.push(';');
            push_u8(out, rgb[1]);
            out.push(';');
            push_u8(out, rgb[2]);
        }
        ColorMode::Palette256 => {
            out.push_str("5;");
            push_u8(out, xterm256(rgb));
        }
    }
}

/// Encodes `img` as `ceil(height / 2)` lines of `width` half blocks. With an odd height the last
/// line's lower halves show the terminal's default background.
pub fn encode(img: &RgbaImage, mode: ColorMode) -> String {
    let (w, h) = img.dimensions();
    let mut out = String::with_capacity((w * h.div_ceil(2) * 24) as usize);
    let rgb = |x, y| {
        let p = img.get_pixel(x, y).0;
        [p[0], p[1], p[2]]
    };
    let mut params = String::with_capacity(40);
    for row in 0..h.div_ceil(2) {
        let (top_y, bottom_y) = (2 * row, 2 * row + 1);
        let mut fg: Option<[u8; 3]> = None;
        // None = not yet set on this line; Some(None) = terminal default.
        let mut bg: Option<Option<[u8; 3]>> = None;
        for x in 0..w {
            let top = rgb(x, top_y);
            let bottom = (bottom_y < h).then(|| rgb(x, bottom_y));
            params.clear();
            if fg != Some(top) {
                color_params(&mut params, top, true, mode);
                fg = Some(top);
            }
            if bg != Some(bottom) {
                if !params.is_empty() {
                    params.push(';');
                }
                match bottom {
                    Some(b) => color_params(&mut params, b, false, mode),
                    None => params.push_str("49"),
                }
                bg = Some(bottom);
            }
            if !params.is_empty() {
                out.push_str("\x1b[");
                out.push_str(&params);
                out.push('m');
            }
            out.push(UPPER_HALF);
        }
        out.push_str(RESET);
        out.push('\n');
    }
    out
}

/// The largest image (in pixels) of aspect `aspect` (width / height) that fits a terminal of
/// `cols` × `rows` cells, each cell showing 1 × 2 pixels; height is kept even.
pub fn fit_to_terminal(cols: u16, rows: u16, aspect: f64) -> (u32, u32) {
    let (max_w, max_h) = (cols.max(1) as f64, 2.0 * rows.max(1) as f64);
    let (w, h) = if max_w / max_h > aspect {
        (max_h * aspect, max_h)
    } else {
        (max_w, max_w / aspect)
    };
    let h = ((h.floor() as u32) / 2 * 2).max(2);
    ((w.floor() as u32).max(1), h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgba;

    fn img(w: u32, h: u32, px: &[[u8; 3]]) -> RgbaImage {
        RgbaImage::from_fn(w, h, |x, y| {
            let p = px[(y * w + x) as usize];
            Rgba([p[0], p[1], p[2], 255])
        })
    }

    const RED: [u8; 3] = [255, 0, 0];
    const BLUE: [u8; 3] = [0, 0, 255];
    const GREY: [u8; 3] = [128, 128, 128];

    #[test]
    fn truecolor_two_by_two() {
        let i = img(2, 2, &[RED, BLUE, GREY, GREY]);
        assert_eq!(
            encode(&i, ColorMode::TrueColor),
            "\x1b[38;2;255;0;0;48;2;128;128;128m▀\x1b[38;2;0;0;255m▀\x1b[0m\n"
        );
    }

    #[test]
    fn runs_of_one_colour_write_one_escape() {
        let i = img(3, 2, &[RED, RED, RED, BLUE, BLUE, BLUE]);
        assert_eq!(
            encode(&i, ColorMode::TrueColor),
            "\x1b[38;2;255;0;0;48;2;0;0;255m▀▀▀\x1b[0m\n"
        );
    }

    #[test]
    fn each_line_restates_its_colours_after_the_reset() {
        let i = img(1, 4, &[RED, BLUE, RED, BLUE]);
        let line = "\x1b[38;5;196;48;5;21m▀\x1b[0m\n";
        assert_eq!(encode(&i, ColorMode::Palette256), format!("{line}{line}"));
    }

    #[test]
    fn odd_height_leaves_the_last_lower_halves_default() {
        let i = img(2, 3, &[RED, RED, BLUE, BLUE, GREY, GREY]);
        let text = encode(&i, ColorMode::TrueColor);
        let last = text.lines().nth(1).unwrap();
        assert_eq!(last, "\x1b[38;2;128;128;128;49m▀▀\x1b[0m");
    }

    #[test]
    fn palette_picks_cube_and_grey_entries() {
        assert_eq!(xterm256([255, 0, 0]), 196);
        assert_eq!(xterm256([0, 0, 255]), 21);
        assert_eq!(xterm256([255, 255, 255]), 231);
        assert_eq!(xterm256([0, 0, 0]), 16);
        // mid grey is nearer the ramp (128 → 232 + 12 = 244 with value 128) than cube 102/145.
        assert_eq!(xterm256([128, 128, 128]), 244);
        assert_eq!(xterm256([95, 135, 175]), 16 + 36 + 12 + 3);
        let mut s = String::new();
        for v in [0, 7, 10, 99, 100, 255] {
            push_u8(&mut s, v);
            s.push(',');
        }
        assert_eq!(s, "0,7,10,99,100,255,");
    }

    #[test]
    fn colorterm_selects_the_mode() {
        assert_eq!(
            ColorMode::from_colorterm(Some("truecolor")),
            ColorMode::TrueColor
        );
        assert_eq!(
            ColorMode::from_colorterm(Some("24bit")),
            ColorMode::TrueColor
        );
        assert_eq!(
            ColorMode::from_colorterm(Some("yes")),
            ColorMode::Palette256
        );
        assert_eq!(ColorMode::from_colorterm(None), ColorMode::Palette256);
    }

    #[test]
    fn terminal_fit_keeps_aspect_with_two_pixels_per_cell() {
        // 80 × 24 cells = 80 × 48 pixels; a 4:3 image is limited by height: 64 × 48.
        assert_eq!(fit_to_terminal(80, 24, 4.0 / 3.0), (64, 48));
        // A wide image is limited by width: 80 × 20 at 4:1.
        assert_eq!(fit_to_terminal(80, 24, 4.0), (80, 20));
    }
}
