//! Kitty and sixel frames in the preview: what the user asked for (`--graphics`, the `g` key),
//! what the terminal answered when asked once at start-up, and the protocol that follows from
//! both, with the reason in words. Half-blocks stay the default and the fallback.

use std::time::Duration;

use image::DynamicImage;
use ratatui::layout::{Rect, Size};
use ratatui_image::picker::cap_parser::QueryStdioOptions;
use ratatui_image::picker::{Capability, Picker};
use ratatui_image::protocol::kitty::Kitty;
use ratatui_image::protocol::sixel::Sixel;
use ratatui_image::protocol::Protocol as Encoded;

/// How long the start-up query waits for the terminal's answer: terminals answer in
/// milliseconds; one that does not answer at all (a dumb pipe, some multiplexers) costs this once.
pub const QUERY_TIMEOUT: Duration = Duration::from_millis(800);

/// The largest frame sent through kitty or sixel, in pixels per side: encoding and writing a
/// frame grows with its area, and a full-screen frame at font resolution would cost more per
/// frame than the simulation.
pub const MAX_PIXELS: (u32, u32) = (960, 720);

/// Kitty / sixel frames are made at most this often: each costs an encode on the UI thread
/// (sixel's colour quantisation is ~0.1 s for a 960 × 692 frame) and megabytes to the terminal,
/// so they go at 15 fps or the encoder's pace, and input is still read between them.
pub const PIXEL_FRAME_INTERVAL: Duration = Duration::from_millis(66);

/// The image id kitty frames reuse, so that each new frame replaces the last in the terminal's
/// memory instead of piling up.
const KITTY_IMAGE_ID: u32 = 0x00c1_07b1;

/// What the user asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum GraphicsChoice {
    /// kitty where the terminal has it, else sixel, else half-blocks
    Auto,
    /// Unicode half blocks, two pixels per cell (works everywhere)
    Halfblock,
    /// the kitty graphics protocol
    Kitty,
    /// DEC sixel graphics
    Sixel,
}

impl GraphicsChoice {
    /// The order the `g` key walks through.
    pub const CYCLE: [GraphicsChoice; 4] = [
        GraphicsChoice::Halfblock,
        GraphicsChoice::Kitty,
        GraphicsChoice::Sixel,
        GraphicsChoice::Auto,
    ];

    pub fn name(self) -> &'static str {
        match self {
            GraphicsChoice::Auto => "auto",
            GraphicsChoice::Halfblock => "halfblock",
            GraphicsChoice::Kitty => "kitty",
            GraphicsChoice::Sixel => "sixel",
        }
    }

    pub fn next(self) -> GraphicsChoice {
        let i = Self::CYCLE.iter().position(|&c| c == self).unwrap_or(0);
        Self::CYCLE[(i + 1) % Self::CYCLE.len()]
    }
}

/// How the preview's pixels reach the terminal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Protocol {
    Halfblock,
    Kitty,
    Sixel,
}

impl Protocol {
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Halfblock => "half-blocks",
            Protocol::Kitty => "kitty",
            Protocol::Sixel => "sixel",
        }
    }
}

/// What the terminal said when asked at start-up.
#[derive(Clone, Debug, PartialEq)]
pub struct Capabilities {
    /// it answered the query at all (with its cell size, which pixel protocols need)
    pub answered: bool,
    pub kitty: bool,
    pub sixel: bool,
    /// pixels per cell (width, height)
    pub font: (u16, u16),
    /// inside tmux: escapes go through its passthrough
    pub tmux: bool,
    /// kitty read a probe image from shared memory: frames go that way, not as base64 text
    /// (a 960 × 720 frame is 3.5 MB of escape text otherwise)
    pub kitty_shm: bool,
    /// why the query failed, when it did
    pub error: Option<String>,
}

impl Capabilities {
    /// A terminal that was not asked (or could not be): half-blocks only.
    pub fn unknown(why: &str) -> Capabilities {
        Capabilities {
            answered: false,
            kitty: false,
            sixel: false,
            font: (10, 20),
            tmux: false,
            kitty_shm: false,
            error: Some(why.to_string()),
        }
    }

    /// From ratatui-image's picker after its query. The picker falls back to half-blocks, without
    /// capabilities, when the terminal stays silent; a cell size in the list means it answered.
    pub fn from_picker(p: &Picker) -> Capabilities {
        let caps = p.capabilities();
        let answered = caps
            .iter()
            .any(|c| matches!(c, Capability::CellSize(Some(_))));
        let f = p.font_size();
        Capabilities {
            answered,
            kitty: caps.contains(&Capability::Kitty),
            sixel: caps.contains(&Capability::Sixel),
            font: (f.width.max(1), f.height.max(1)),
            tmux: p.tmux_detected(),
            kitty_shm: caps.contains(&Capability::KittySharedMemory),
            error: if answered {
                None
            } else {
                Some("the terminal did not answer the graphics query with its cell size".into())
            },
        }
    }
}

/// Asks the terminal which graphics it has, waiting at most `timeout` for the answer. Must run
/// before anything else reads stdin (the input thread). Never fails: any trouble means
/// half-blocks, with the reason kept.
pub fn query(timeout: Duration) -> Capabilities {
    query_with(QueryStdioOptions {
        timeout_ms: timeout.as_millis().min(i32::MAX as u128) as i32,
        kitty_shared_memory_object: QueryStdioOptions::probe_kitty_smo(),
        ..QueryStdioOptions::default()
    })
}

/// `query` on the given options (tests pass their own terminal in `stdio`).
pub fn query_with(options: QueryStdioOptions) -> Capabilities {
    match Picker::from_query_stdio_with_options(options) {
        Ok(p) => Capabilities::from_picker(&p),
        Err(e) => Capabilities::unknown(&format!("the graphics query failed ({e})")),
    }
}

/// The protocol that `choice` gives on a terminal with `caps`, and why, in words for the panel.
pub fn resolve(choice: GraphicsChoice, caps: &Capabilities) -> (Protocol, String) {
    let silent = || {
        caps.error.clone().unwrap_or_else(|| {
            "the terminal did not answer the graphics query with its cell size".into()
        })
    };
    match choice {
        GraphicsChoice::Halfblock => (
            Protocol::Halfblock,
            "half-blocks (the default; g tries kitty, sixel, auto)".into(),
        ),
        GraphicsChoice::Auto if !caps.answered => (
            Protocol::Halfblock,
            format!("auto: {}: half-blocks", silent()),
        ),
        GraphicsChoice::Auto if caps.kitty => {
            (Protocol::Kitty, "auto: the terminal answered kitty".into())
        }
        GraphicsChoice::Auto if caps.sixel => {
            (Protocol::Sixel, "auto: the terminal answered sixel".into())
        }
        GraphicsChoice::Auto => (
            Protocol::Halfblock,
            "auto: this terminal has neither kitty nor sixel: half-blocks".into(),
        ),
        GraphicsChoice::Kitty | GraphicsChoice::Sixel => {
            let (want, has) = if choice == GraphicsChoice::Kitty {
                (Protocol::Kitty, caps.kitty)
            } else {
                (Protocol::Sixel, caps.sixel)
            };
            if !caps.answered {
                (
                    Protocol::Halfblock,
                    format!("{}: {}: half-blocks", want.name(), silent()),
                )
            } else if has {
                (want, format!("{} (the terminal answered it)", want.name()))
            } else {
                (
                    Protocol::Halfblock,
                    format!(
                        "{} not supported by this terminal: half-blocks",
                        want.name()
                    ),
                )
            }
        }
    }
}

/// The user's choice, the terminal's answer and what follows.
#[derive(Clone, Debug, PartialEq)]
pub struct Graphics {
    pub choice: GraphicsChoice,
    pub caps: Capabilities,
    pub active: Protocol,
    pub why: String,
}

impl Graphics {
    pub fn new(choice: GraphicsChoice, caps: Capabilities) -> Graphics {
        let (active, why) = resolve(choice, &caps);
        Graphics {
            choice,
            caps,
            active,
            why,
        }
    }

    /// Half-blocks, the terminal not asked: tests and the built-in default.
    pub fn halfblocks() -> Graphics {
        Graphics::new(
            GraphicsChoice::Halfblock,
            Capabilities::unknown("the terminal was not asked"),
        )
    }

    /// Moves on to the next choice (the `g` key).
    pub fn cycle(&mut self) {
        *self = Graphics::new(self.choice.next(), self.caps.clone());
    }

    /// Pixel size of the frame for a preview of `area` cells.
    pub fn frame_size(&self, area: Rect) -> (u32, u32) {
        match self.active {
            Protocol::Halfblock => crate::tui::preview::frame_size(area),
            Protocol::Kitty | Protocol::Sixel => {
                let (fw, fh) = (self.caps.font.0 as u32, self.caps.font.1 as u32);
                let (w, h) = (area.width as u32 * fw, area.height as u32 * fh);
                // Keep the aspect when the cap shrinks it; kitty scales to the cells, sixel is
                // drawn at its own size from the top-left corner.
                let s = (MAX_PIXELS.0 as f64 / w.max(1) as f64)
                    .min(MAX_PIXELS.1 as f64 / h.max(1) as f64)
                    .min(1.0);
                (
                    ((w as f64 * s) as u32).max(1),
                    ((h as f64 * s) as u32).max(1),
                )
            }
        }
    }

    /// `img` encoded for the active protocol to fill `area` cells; None for half-blocks (drawn
    /// straight into the buffer) or when encoding fails (the caller falls back to half-blocks).
    pub fn encode(&self, img: &image::RgbaImage, area: Rect) -> Option<Result<Encoded, String>> {
        let size = Size::new(area.width, area.height);
        let img = DynamicImage::ImageRgba8(img.clone());
        let r = match self.active {
            Protocol::Halfblock => return None,
            Protocol::Kitty => Kitty::new(
                img,
                size,
                KITTY_IMAGE_ID,
                self.caps.tmux,
                false,
                self.caps.kitty_shm,
            )
            .map(Encoded::Kitty),
            Protocol::Sixel => Sixel::new(img, size, self.caps.tmux).map(Encoded::Sixel),
        };
        Some(r.map_err(|e| format!("{} encoding failed ({e})", self.active.name())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn caps(answered: bool, kitty: bool, sixel: bool) -> Capabilities {
        Capabilities {
            answered,
            kitty,
            sixel,
            font: (8, 16),
            tmux: false,
            kitty_shm: false,
            error: (!answered).then(|| {
                "the terminal did not answer the graphics query with its cell size".into()
            }),
        }
    }

    #[test]
    fn auto_prefers_kitty_then_sixel_then_half_blocks() {
        let auto = GraphicsChoice::Auto;
        assert_eq!(resolve(auto, &caps(true, true, true)).0, Protocol::Kitty);
        assert_eq!(resolve(auto, &caps(true, false, true)).0, Protocol::Sixel);
        let (p, why) = resolve(auto, &caps(true, false, false));
        assert_eq!(p, Protocol::Halfblock);
        assert_eq!(
            why,
            "auto: this terminal has neither kitty nor sixel: half-blocks"
        );
        let (p, why) = resolve(auto, &caps(false, false, false));
        assert_eq!(p, Protocol::Halfblock);
        assert_eq!(
            why,
            "auto: the terminal did not answer the graphics query with its cell size: half-blocks"
        );
    }

    #[test]
    fn an_unsupported_choice_falls_back_and_says_so() {
        let (p, why) = resolve(GraphicsChoice::Sixel, &caps(true, true, false));
        assert_eq!(p, Protocol::Halfblock);
        assert_eq!(why, "sixel not supported by this terminal: half-blocks");
        let (p, why) = resolve(GraphicsChoice::Kitty, &caps(true, true, false));
        assert_eq!(p, Protocol::Kitty);
        assert_eq!(why, "kitty (the terminal answered it)");
        // Half-blocks are what they are, whatever the terminal has.
        let (p, _) = resolve(GraphicsChoice::Halfblock, &caps(true, true, true));
        assert_eq!(p, Protocol::Halfblock);
    }

    #[test]
    fn g_walks_every_choice_and_comes_back() {
        let mut g = Graphics::new(GraphicsChoice::Halfblock, caps(true, false, true));
        let mut seen = vec![];
        for _ in 0..4 {
            g.cycle();
            seen.push((g.choice, g.active));
        }
        assert_eq!(
            seen,
            vec![
                (GraphicsChoice::Kitty, Protocol::Halfblock),
                (GraphicsChoice::Sixel, Protocol::Sixel),
                (GraphicsChoice::Auto, Protocol::Sixel),
                (GraphicsChoice::Halfblock, Protocol::Halfblock),
            ]
        );
    }

    #[test]
    fn pixel_frames_follow_the_font_and_keep_their_aspect_under_the_cap() {
        let g = Graphics::new(GraphicsChoice::Kitty, caps(true, true, false));
        assert_eq!(g.frame_size(Rect::new(0, 0, 10, 5)), (80, 80));
        let (w, h) = g.frame_size(Rect::new(0, 0, 200, 60));
        assert!(w <= MAX_PIXELS.0 && h <= MAX_PIXELS.1);
        let aspect = w as f64 / h as f64;
        assert!((aspect - 1600.0 / 960.0).abs() < 0.01, "{w}×{h}");
        let hb = Graphics::halfblocks();
        assert_eq!(hb.frame_size(Rect::new(0, 0, 10, 5)), (10, 10));
    }
}
