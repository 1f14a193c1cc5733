//! Kitty / sixel in the preview: the start-up query against a terminal that never answers (it
//! must give up, not hang, and fall back to half-blocks), against a fake terminal that answers
//! sixel or kitty, and the escapes a tiny frame is encoded into.

#![cfg(unix)]

use std::io::{Read, Write};
use std::os::fd::{FromRawFd, OwnedFd};
use std::time::Duration;

use clothlab::tui::graphics::{self, Capabilities, Graphics, GraphicsChoice, Protocol};
use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::widgets::Widget;
use ratatui_image::picker::cap_parser::QueryStdioOptions;

/// A pseudo-terminal: (master, slave). The slave is what the UI would have as its terminal.
fn pty() -> (std::fs::File, OwnedFd) {
    let (mut master, mut slave) = (0, 0);
    // SAFETY: openpty writes two fresh descriptors, which we then own.
    let rc = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null(),
            std::ptr::null(),
        )
    };
    assert_eq!(rc, 0, "openpty failed");
    // SAFETY: both descriptors were just opened by openpty and are used nowhere else.
    unsafe {
        (
            std::fs::File::from_raw_fd(master),
            OwnedFd::from_raw_fd(slave),
        )
    }
}

fn options_on(slave: &OwnedFd, timeout_ms: i32) -> QueryStdioOptions {
    QueryStdioOptions {
        timeout_ms,
        stdio: Some((slave.try_clone().unwrap(), slave.try_clone().unwrap())),
        ..QueryStdioOptions::default()
    }
}

#[test]
fn a_terminal_that_never_answers_gives_half_blocks_not_a_hang() {
    let (_master, slave) = pty();
    // Nobody reads or answers on the master side: the query must time out by itself.
    let caps = graphics::query_with(options_on(&slave, 150));
    assert!(!caps.answered);
    assert!(!caps.kitty && !caps.sixel);
    for choice in [
        GraphicsChoice::Auto,
        GraphicsChoice::Kitty,
        GraphicsChoice::Sixel,
    ] {
        let g = Graphics::new(choice, caps.clone());
        assert_eq!(g.active, Protocol::Halfblock, "{choice:?}");
        assert!(
            g.why
                .contains("did not answer the graphics query with its cell size: half-blocks"),
            "{}",
            g.why
        );
    }
}

#[test]
fn a_pipe_instead_of_a_terminal_fails_the_query_cleanly() {
    let (r, w) = std::io::pipe().unwrap();
    let caps = graphics::query_with(QueryStdioOptions {
        timeout_ms: 150,
        stdio: Some((OwnedFd::from(r), OwnedFd::from(w))),
        ..QueryStdioOptions::default()
    });
    assert!(!caps.answered);
    let why = caps.error.clone().unwrap();
    assert!(why.starts_with("the graphics query failed"), "{why}");
    let g = Graphics::new(GraphicsChoice::Auto, caps);
    assert_eq!(g.active, Protocol::Halfblock);
    assert!(
        g.why.starts_with("auto: the graphics query failed"),
        "{}",
        g.why
    );
}

/// Plays a terminal on `master`: reads the query up to its closing status request (`ESC [5n`)
/// and answers with `reply`.
fn answer(mut master: std::fs::File, reply: &'static str) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let mut seen = Vec::new();
        let mut buf = [0u8; 256];
        while !seen.ends_with(b"\x1b[5n") {
            let n = master.read(&mut buf).unwrap();
            assert!(n > 0, "the query ended early: {seen:?}");
            seen.extend_from_slice(&buf[..n]);
        }
        master.write_all(reply.as_bytes()).unwrap();
        master.flush().unwrap();
        // Keep the master open until the reader is done with the reply.
        std::thread::sleep(Duration::from_millis(300));
        String::from_utf8_lossy(&seen).into_owned()
    })
}

/// DA1 with sixel (4), a 10×20 px cell, then the status report that ends the query.
const SIXEL_TERMINAL: &str = "\x1b[?62;4;22c\x1b[6;20;10t\x1b[0n";
/// The kitty graphics reply to the query's image id 31, DA1 without sixel, cell size, status.
const KITTY_TERMINAL: &str = "\x1b_Gi=31;OK\x1b\\\x1b[?62;22c\x1b[6;16;8t\x1b[0n";

#[test]
fn a_sixel_terminal_is_found_and_auto_takes_it() {
    let (master, slave) = pty();
    let terminal = answer(master, SIXEL_TERMINAL);
    let caps = graphics::query_with(options_on(&slave, 5000));
    let query = terminal.join().unwrap();
    // The query asked for kitty graphics and the device attributes (where sixel shows).
    assert!(
        query.contains("\x1b_Gi=31") && query.contains("\x1b[c"),
        "{query:?}"
    );
    assert!(caps.answered && caps.sixel && !caps.kitty, "{caps:?}");
    assert_eq!(caps.font, (10, 20));
    let g = Graphics::new(GraphicsChoice::Auto, caps.clone());
    assert_eq!(
        (g.active, g.why.as_str()),
        (Protocol::Sixel, "auto: the terminal answered sixel")
    );
    let g = Graphics::new(GraphicsChoice::Kitty, caps);
    assert_eq!(
        (g.active, g.why.as_str()),
        (
            Protocol::Halfblock,
            "kitty not supported by this terminal: half-blocks"
        )
    );
}

#[test]
fn a_kitty_terminal_is_found_and_auto_prefers_it() {
    let (master, slave) = pty();
    let terminal = answer(master, KITTY_TERMINAL);
    let caps = graphics::query_with(options_on(&slave, 5000));
    terminal.join().unwrap();
    assert!(caps.answered && caps.kitty && !caps.sixel, "{caps:?}");
    assert_eq!(caps.font, (8, 16));
    let g = Graphics::new(GraphicsChoice::Auto, caps);
    assert_eq!(g.active, Protocol::Kitty);
}

fn answered(kitty: bool, sixel: bool) -> Capabilities {
    Capabilities {
        answered: true,
        kitty,
        sixel,
        font: (4, 8),
        tmux: false,
        kitty_shm: false,
        error: None,
    }
}

/// A 2×2-cell frame: red above, blue below.
fn tiny() -> image::RgbaImage {
    image::RgbaImage::from_fn(8, 16, |_, y| {
        if y < 8 {
            image::Rgba([255, 0, 0, 255])
        } else {
            image::Rgba([0, 0, 255, 255])
        }
    })
}

/// What the encoded frame writes at the preview's first cell.
fn first_cell(g: &Graphics) -> String {
    let area = Rect::new(0, 0, 2, 2);
    let enc = g.encode(&tiny(), area).expect("a pixel protocol").unwrap();
    let mut buf = Buffer::empty(area);
    ratatui_image::Image::new(&enc).render(area, &mut buf);
    buf[(0, 0)].symbol().to_string()
}

/// Drops the CSI sequences (cursor moves, erase) that clear the image's cells before it.
fn strip_csi(s: &str) -> String {
    let mut out = String::new();
    let mut it = s.chars().peekable();
    while let Some(c) = it.next() {
        if c == '\x1b' && it.peek() == Some(&'[') {
            it.next();
            for d in it.by_ref() {
                if d.is_ascii_alphabetic() {
                    break;
                }
            }
        } else {
            out.push(c);
        }
    }
    out
}

#[test]
fn a_kitty_frame_is_a_kitty_graphics_escape() {
    let g = Graphics::new(GraphicsChoice::Kitty, answered(true, false));
    assert_eq!(g.active, Protocol::Kitty);
    let s = first_cell(&g);
    assert!(s.starts_with("\x1b_G"), "{:?}", &s[..s.len().min(40)]);
    // A transmit-and-display of 32-bit pixels, ended by the string terminator.
    assert!(s.contains("a=T") && s.contains("f=32"), "{s:?}");
    assert!(s.contains("\x1b\\"));
}

#[test]
fn a_sixel_frame_is_a_dcs_sixel_string() {
    let g = Graphics::new(GraphicsChoice::Sixel, answered(false, true));
    assert_eq!(g.active, Protocol::Sixel);
    let s = strip_csi(&first_cell(&g));
    assert!(s.starts_with("\x1bP"), "{:?}", &s[..s.len().min(40)]);
    // DCS parameters, then `q` opens the sixel data; ESC \ ends it.
    let q = s.find('q').expect("sixel introducer q");
    assert!(
        s[2..q].chars().all(|c| c.is_ascii_digit() || c == ';'),
        "{:?}",
        &s[..q + 1]
    );
    assert!(s.trim_end().ends_with("\x1b\\"), "{s:?}");
    // Half-blocks encode nothing: they are written straight into the cells.
    assert!(Graphics::halfblocks()
        .encode(&tiny(), Rect::new(0, 0, 2, 2))
        .is_none());
}
