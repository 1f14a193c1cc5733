//! The trim pane (`t`): which parts of the lab as it is now can be dropped or coarsened within
//! `TOLERANCE`, measured on its own thread with one worker (the simulation keeps the other core),
//! cancellable between runs, its table filling as rows arrive; `a` applies the chosen
//! combination as unsaved edits.
//!
//! Rows are `clothlab trim --tolerance 1e-2`'s (the same horizon, reference, error and
//! verdicts); tune's method search is left to the command, so the pane ends within a minute on
//! the shipped labs.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver};
use std::sync::Arc;

use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Style, Stylize};
use ratatui::text::Line;
use ratatui::widgets::{Block, Clear, Paragraph, Wrap};
use ratatui::Frame;

use crate::lab::Lab;
use crate::out::progress::Progress;
use crate::study::trim::{default_until, trim, Hooks, Row, Settings, Trim};
use crate::study::{with_threads, Options};
use crate::tui::news::{lost, take_news, Taken};

/// The error tolerance the pane trims to (`clothlab trim --tolerance` for any other).
pub const TOLERANCE: f64 = 1e-2;

/// News from the trim thread.
#[derive(Clone, Debug)]
enum News {
    Row(Box<Row>),
    Done(Box<Trim>),
    Failed(String),
}

/// Where the pane's trim is.
#[derive(Clone, Debug)]
pub enum TrimState {
    /// the rows finished so far
    Running(Vec<Row>),
    Done(Box<Trim>),
    Failed(String),
}

/// The open pane: the trim of one lab, running or finished.
pub struct TrimView {
    /// the lab file's name, for the title
    pub label: String,
    /// the simulated seconds compared
    pub until: f64,
    pub state: TrimState,
    cancel: Arc<AtomicBool>,
    rx: Option<Receiver<News>>,
}

/// What the pane runs on `lab`: `clothlab trim --tolerance 1e-2`'s settings but tune's method
/// search.
pub fn settings(lab: &Lab) -> Settings {
    Settings {
        tolerance: TOLERANCE,
        opts: Options {
            until: default_until(lab),
            ..Options::default()
        },
        threads: 1,
        method: false,
    }
}

impl TrimView {
    /// Starts trimming `lab` on its own thread (one rayon worker, so costs compare).
    pub fn start(lab: &Lab, label: &str) -> TrimView {
        let cancel = Arc::new(AtomicBool::new(false));
        let (tx, rx) = mpsc::channel::<News>();
        let settings = settings(lab);
        let until = settings.opts.until;
        let (lab, c) = (lab.clone(), cancel.clone());
        let spawned = std::thread::Builder::new()
            .name("clothlab-trim".into())
            .spawn(move || {
                let on_row = |r: &Row| {
                    let _ = tx.send(News::Row(Box::new(r.clone())));
                };
                let hooks = Hooks {
                    progress: &Progress::hidden(),
                    cancel: Some(&c),
                    on_row: &on_row,
                };
                match with_threads(1, || trim(&lab, &settings, &hooks)) {
                    Ok(Some(t)) => {
                        let _ = tx.send(News::Done(Box::new(t)));
                    }
                    Ok(None) => {} // cancelled: nobody is waiting
                    Err(e) => {
                        let _ = tx.send(News::Failed(e));
                    }
                }
            });
        let state = match spawned {
            Ok(_) => TrimState::Running(vec![]),
            Err(e) => TrimState::Failed(format!("cannot start the trim thread: {e}")),
        };
        TrimView {
            label: label.to_string(),
            until,
            state,
            cancel,
            rx: Some(rx),
        }
    }

    /// A pane showing a finished trim (snapshot tests).
    pub fn finished(label: &str, t: Trim) -> TrimView {
        TrimView {
            label: label.to_string(),
            until: t.until,
            state: TrimState::Done(Box::new(t)),
            cancel: Arc::new(AtomicBool::new(false)),
            rx: None,
        }
    }

    /// Takes the thread's news; call once per UI frame.
    pub fn poll(&mut self) {
        let state = &mut self.state;
        let gone = take_news(&mut self.rx, |news| match news {
            News::Row(r) => {
                if let TrimState::Running(rows) = state {
                    rows.push(*r);
                }
                Taken::More
            }
            News::Done(t) => {
                *state = TrimState::Done(t);
                Taken::Last
            }
            News::Failed(why) => {
                *state = TrimState::Failed(why);
                Taken::Last
            }
        });
        if gone && matches!(self.state, TrimState::Running(_)) {
            self.state = TrimState::Failed(lost("trim"));
        }
    }

    pub fn is_running(&self) -> bool {
        matches!(self.state, TrimState::Running(_))
    }

    /// The edits that put the chosen combination into the lab, once the trim is done and the
    /// combination is within the tolerance.
    pub fn chosen_edits(&self) -> Option<&[(String, String)]> {
        match &self.state {
            // a reference not converged at the tolerance judges nothing, so offers nothing
            TrimState::Done(t) if t.judged() && t.chosen().verdict == "within" => {
                Some(&t.chosen().edits)
            }
            _ => None,
        }
    }

    /// Asks the thread to stop after the run in progress.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }
}

impl Drop for TrimView {
    /// Closing the pane cancels its trim; the thread ends after its current run, unwaited for.
    fn drop(&mut self) {
        self.cancel();
    }
}

/// One row as a line of the pane's table.
fn row_line(r: &Row) -> Line<'static> {
    let e = r.error.map_or("-".to_string(), |e| format!("{e:.2e}"));
    let s = r.speedup.map_or("-".to_string(), |s| format!("{s:.2}×"));
    let text = format!(" {:<38} {:>9} {:>8}  {}", r.change, e, s, r.verdict);
    let colour = match r.verdict {
        "droppable" | "within" => Color::LightGreen,
        "exploded" | "over" => Color::LightRed,
        _ => Color::Reset,
    };
    Line::styled(text, Style::new().fg(colour))
}

/// Draws the pane into `area` (it covers the preview).
pub fn draw(f: &mut Frame, view: &TrimView, area: Rect) {
    f.render_widget(Clear, area);
    let block = Block::bordered().title(format!(
        " trim of {} to {TOLERANCE:.0e} (t = {} s, 1 thread) ",
        view.label, view.until
    ));
    let inner = block.inner(area);
    f.render_widget(block, area);
    let [table, notes] = Layout::vertical([Constraint::Min(3), Constraint::Length(3)]).areas(inner);
    let header = Line::from(format!(
        " {:<38} {:>9} {:>8}  verdict",
        "change", "error", "speed-up"
    ))
    .bold();
    let (rows, note): (&[Row], String) = match &view.state {
        TrimState::Running(rows) => (
            rows,
            format!(
                " measuring ({} row(s) so far); the simulation keeps running; closing this pane cancels the trim",
                rows.len()
            ),
        ),
        TrimState::Done(t) if t.chosen().verdict == "within" => (
            &t.rows,
            " a: apply the chosen combination as unsaved edits (Ctrl-S saves)   Enter: again   t: close"
                .to_string(),
        ),
        TrimState::Done(t) => (
            &t.rows,
            " the lab as written is not within the tolerance at its own step: try `clothlab tune`"
                .to_string(),
        ),
        TrimState::Failed(why) => {
            f.render_widget(
                Paragraph::new(format!(" the trim failed: {why}"))
                    .red()
                    .wrap(Wrap { trim: true }),
                inner,
            );
            return;
        }
    };
    let lines: Vec<Line> = std::iter::once(header)
        .chain(rows.iter().map(row_line))
        .collect();
    f.render_widget(Paragraph::new(lines), table);
    f.render_widget(
        Paragraph::new(note).italic().wrap(Wrap { trim: true }),
        notes,
    );
}
