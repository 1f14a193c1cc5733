//! The terminal lab: preview, statistics panel, live editing and file watching.
//!
//! Threads: the UI thread (this module's loop) owns the terminal and the renderer; the simulation
//! thread (`sim_thread`) owns the cloth; the input thread reads keys; the watcher reports settled
//! file changes. All of them feed one channel of `event::Event`.

pub mod app;
pub mod editor;
pub mod event;
pub mod graphics;
pub mod keymap;
pub mod kitty_plain;
pub mod news;
pub mod preview;
pub mod prompt;
pub mod signals;
pub mod sim_thread;
pub mod study_view;
pub mod term_query;
pub mod trim_view;
pub mod ui;
pub mod watch;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::lab::{self, Lab};
use crate::outcome::{exit, CmdError, CmdResult};
use crate::render::{FrameInput, Renderer};
use crate::sim::Scene;
use app::{App, PreviewMode};
use event::Event;
use graphics::{Graphics, GraphicsChoice};
use sim_thread::{RealEngine, SimHandle};

/// The UI redraws at most this often.
const FRAME: Duration = Duration::from_millis(33);
/// Quiet time after a file change before it is reloaded.
const DEBOUNCE: Duration = Duration::from_millis(150);

/// Restores the terminal when the UI ends, however it ends (ratatui's panic hook covers panics,
/// `signals` the signals that end it).
struct TerminalGuard;

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        signals::restore_terminal();
    }
}

/// How the UI starts.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// how the preview reaches the terminal (`--graphics`)
    pub graphics: GraphicsChoice,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            graphics: GraphicsChoice::Halfblock,
        }
    }
}

/// Opens `lab` (or the built-in default lab) in the terminal UI until the user quits.
pub fn main(lab_path: Option<PathBuf>) -> CmdResult {
    main_with(lab_path, Options::default())
}

/// `main` with start-up options.
pub fn main_with(lab_path: Option<PathBuf>, opts: Options) -> CmdResult {
    let (lab, text) = match &lab_path {
        Some(p) => {
            let lab = lab::load(p).map_err(|e| CmdError(e.to_string()))?;
            let text = std::fs::read_to_string(p)
                .map_err(|e| CmdError(format!("{}: {e}", p.display())))?;
            (lab, Some(text))
        }
        None => (Lab::default(), None),
    };
    let scene = Scene::from_lab(&lab);
    let mut app = App::new(
        lab.clone(),
        lab_path.clone(),
        text,
        scene,
        lab::schema::fields().to_vec(),
    );

    let (tx, rx) = mpsc::channel::<Event>();
    let wake = tx.clone();
    let sim = SimHandle::spawn(RealEngine::default(), lab, move || {
        let _ = wake.send(Event::FrameReady);
    });
    let _watcher = match &lab_path {
        Some(p) => {
            let t = tx.clone();
            match watch::LabWatcher::start(p, DEBOUNCE, move |ev| {
                let _ = t.send(Event::LabFile(ev));
            }) {
                Ok(w) => Some(w),
                Err(e) => {
                    app.status = Some(format!("not watching the lab: {e}"));
                    None
                }
            }
        }
        None => None,
    };
    let mut renderer = match Renderer::new() {
        Ok(r) => Some(r),
        Err(e) => {
            app.preview = PreviewMode::Wireframe(format!("no graphics adapter ({e})"));
            None
        }
    };

    // Before the terminal changes, so that a signal from here on finds it restored.
    let signal_watch = signals::SignalWatch::start(tx.clone())
        .map_err(|e| CmdError(format!("cannot watch for signals: {e}")))?;
    let mut terminal = ratatui::try_init()?;
    let _guard = TerminalGuard;
    // Ask the terminal for its graphics now, before the input thread reads stdin; the query
    // waits a bounded time, and a silent terminal just means half-blocks.
    app.graphics = Graphics::new(opts.graphics, graphics::query(graphics::QUERY_TIMEOUT));
    if app.status.is_none() {
        app.status = Some(format!("graphics: {}", app.graphics.why));
    }
    let stop_input = Arc::new(AtomicBool::new(false));
    event::spawn_input(tx.clone(), stop_input.clone());

    let result = run_loop(&mut terminal, &mut app, &sim, &mut renderer, &rx);
    if app.graphics.caps.kitty_plain().is_some() {
        // A plain-placement kitty frame outlives the UI otherwise (a closed terminal: no matter).
        use std::io::Write as _;
        let _ = write!(terminal.backend_mut(), "{}", app.graphics.kitty_delete());
        let _ = terminal.backend_mut().flush();
        if let Some(graphics::Frame::KittyPlain(k)) = &app.encoded {
            k.unlink_unread();
        }
    }
    stop_input.store(true, Ordering::Relaxed);
    // A terminal that was closed fails every write with EIO, with or without the SIGHUP (a
    // shell that ignores SIGHUP sends none): the lab ends as for SIGHUP.
    let hung_up = matches!(&result, Err(e) if e.raw_os_error() == Some(libc::EIO));
    // ratatui's Terminal shows the cursor when dropped and prints when it cannot, and a print to
    // a closed terminal panics (then aborts, in the panic hook): the guard shows it instead.
    if terminal.show_cursor().is_err() {
        std::mem::forget(terminal);
    }
    // After a signal the terminal may be gone and drawing on it fail: the signal is why the lab
    // ends, not that error.
    if let Some(sig) = signal_watch.received() {
        return Ok(signals::exit_status(sig));
    }
    if hung_up {
        return Ok(signals::exit_status(libc::SIGHUP));
    }
    result?;
    Ok(exit::OK)
}

fn run_loop(
    terminal: &mut ratatui::DefaultTerminal,
    app: &mut App,
    sim: &SimHandle,
    renderer: &mut Option<Renderer>,
    rx: &mpsc::Receiver<Event>,
) -> std::io::Result<()> {
    let mut draws: std::collections::VecDeque<Instant> = Default::default();
    let mut esc = keymap::EscMerge::default();
    let mut last_pixel_frame = Instant::now();
    let mut kitty_plain_on_screen = false;
    loop {
        if let Some(snap) = sim.take_latest() {
            app.accept_snapshot(snap);
        }
        if let Some(s) = &mut app.study {
            s.poll();
        }
        if let Some(t) = &mut app.trim {
            t.poll();
        }
        if sim.is_finished() && app.banner.is_none() {
            app.banner =
                Some("the simulation thread stopped (a bug: see stderr after exit)".into());
        }
        let size = terminal.size()?;
        let area = ratatui::layout::Rect::new(0, 0, size.width, size.height);
        app.help_scroll = app.help_scroll.min(ui::help_scroll_max(app, area));
        if let (Some(areas), Some(r), Some(cloth)) =
            (ui::areas(area), renderer.as_mut(), &app.cloth)
        {
            // An overlay just closed over a kitty / sixel preview: make its frame again.
            let pixels = app.graphics.active != graphics::Protocol::Halfblock;
            if pixels && app.encoded.is_none() && !app.preview_covered() {
                app.needs_render = true;
            }
            // Pixel-protocol frames are paced (see PIXEL_FRAME_INTERVAL); half-blocks are not.
            let paced = pixels && last_pixel_frame.elapsed() < graphics::PIXEL_FRAME_INTERVAL;
            if app.needs_render && !paced {
                if pixels {
                    last_pixel_frame = Instant::now();
                }
                let (width, height) = app.graphics.frame_size(areas.preview_inner);
                let input = FrameInput {
                    cloth,
                    colliders: &app.scene.colliders,
                    view: &app.lab.view,
                    width: width.max(1),
                    height: height.max(1),
                };
                if std::mem::take(&mut app.reframe) {
                    r.reframe();
                }
                let view = r.view_for(&input);
                app.camera = Some((view.target, view.distance));
                match r.render(&input) {
                    Ok(img) => {
                        // Under an overlay the preview is half-blocks: no encoding needed.
                        let encoded = if app.preview_covered() {
                            None
                        } else {
                            app.graphics.encode(&img, areas.preview_inner)
                        };
                        app.encoded = match encoded {
                            None => None,
                            Some(Ok(p)) => Some(p),
                            Some(Err(e)) => {
                                // Half-blocks always work: fall back, and say why.
                                let caps = app.graphics.caps.clone();
                                app.graphics = Graphics::new(GraphicsChoice::Halfblock, caps);
                                app.graphics.why = format!("{e}: half-blocks");
                                app.status = Some(format!("graphics: {}", app.graphics.why));
                                None
                            }
                        };
                        app.frame = Some(img);
                    }
                    Err(e) => {
                        app.preview = PreviewMode::Wireframe(format!("rendering failed ({e})"));
                        *renderer = None;
                    }
                }
                app.needs_render = false;
            }
        }
        // A plain-placement kitty image stays over whatever is drawn next (an overlay, half
        // blocks) until deleted; once deleted, a fresh frame is sent when it shows again.
        let plain = matches!(app.shown_frame(), Some(graphics::Frame::KittyPlain(_)));
        if kitty_plain_on_screen && !plain {
            use std::io::Write as _;
            write!(terminal.backend_mut(), "{}", app.graphics.kitty_delete())?;
            if matches!(app.encoded, Some(graphics::Frame::KittyPlain(_))) {
                app.encoded = None;
            }
        }
        kitty_plain_on_screen = plain;
        terminal.draw(|f| ui::draw(f, app))?;
        let now = Instant::now();
        draws.push_back(now);
        while draws.len() > 2 && now - draws[0] > Duration::from_secs(1) {
            draws.pop_front();
        }
        let span = (now - draws[0]).as_secs_f64();
        app.ui_fps = if span > 0.0 {
            (draws.len() - 1) as f64 / span
        } else {
            0.0
        };

        // Handle events until the next frame is due; the simulation never makes us wait.
        let due = now + FRAME;
        loop {
            let left = due.saturating_duration_since(Instant::now());
            match rx.recv_timeout(left) {
                Ok(Event::Key(k)) => {
                    if esc.swallow(&k, Instant::now()) {
                        continue;
                    }
                    if let Some(action) = keymap::action_for(app.mode(), k) {
                        app.status = None;
                        app.status_error = None;
                        app.apply(action);
                    }
                }
                Ok(Event::Signal(_)) => return Ok(()),
                Ok(Event::LabFile(ev)) => app.on_file_changed(ev),
                Ok(Event::Resize) => app.needs_render = true,
                Ok(Event::FrameReady) => {}
                Err(RecvTimeoutError::Timeout) => break,
                Err(RecvTimeoutError::Disconnected) => return Ok(()),
            }
            for msg in app.take_outbox() {
                sim.send(msg);
            }
            if app.quit {
                return Ok(());
            }
        }
    }
}
