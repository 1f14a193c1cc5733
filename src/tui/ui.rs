//! Drawing only: the whole screen from `App`, never changing it.

use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style, Stylize};
use ratatui::text::{Line, Span};
use ratatui::widgets::{
    Block, Borders, Cell, Clear, Paragraph, Row, Sparkline, Table, TableState, Wrap,
};
use ratatui::Frame;

use crate::lab::schema::Effect;
use crate::tui::app::{App, PreviewMode};
use crate::tui::preview::{self, Wireframe};
use crate::tui::{study_view, trim_view};

/// Smallest screen the layout fits.
pub const MIN_WIDTH: u16 = 80;
pub const MIN_HEIGHT: u16 = 24;
const PANEL_WIDTH: u16 = 40;
/// The two charts with their borders; below this they are drawn as one labelled row each.
const CHART_HEIGHT: u16 = 8;
/// The two charts as one row each: what a short window (80 × 24) leaves beside the numbers.
const COMPACT_CHART_HEIGHT: u16 = 2;
/// The statistics lines plus the block's borders.
const STATS_HEIGHT: u16 = 21;
/// Height of the error banner (borders included).
const BANNER_HEIGHT: u16 = 4;

/// Where each part of the screen goes.
pub struct Areas {
    pub preview: Rect,
    /// the preview's inside, where the frame's pixels go
    pub preview_inner: Rect,
    pub stats: Rect,
    pub chart: Rect,
    pub status: Rect,
}

/// The layout of a screen of `area`, or None when it is too small for one.
pub fn areas(area: Rect) -> Option<Areas> {
    areas_with(area, STATS_HEIGHT)
}

/// [`areas`] with `stats_height` rows wanted for the numbers (more while a divergence is told).
fn areas_with(area: Rect, stats_height: u16) -> Option<Areas> {
    if area.width < MIN_WIDTH || area.height < MIN_HEIGHT {
        return None;
    }
    let [main, status] = Layout::vertical([Constraint::Min(1), Constraint::Length(1)]).areas(area);
    let [preview, side] =
        Layout::horizontal([Constraint::Min(1), Constraint::Length(PANEL_WIDTH)]).areas(main);
    // The numbers get the room they need; the charts take whatever is left: their full height
    // when it is left, else one row each (so 24 rows show every number), never less.
    let charts = if side.height >= stats_height + CHART_HEIGHT {
        CHART_HEIGHT
    } else {
        COMPACT_CHART_HEIGHT
    };
    let stats_h = stats_height.min(side.height.saturating_sub(charts));
    let [stats, chart] =
        Layout::vertical([Constraint::Length(stats_h), Constraint::Min(1)]).areas(side);
    Some(Areas {
        preview,
        preview_inner: Block::bordered().inner(preview),
        stats,
        chart,
        status,
    })
}

pub fn draw(f: &mut Frame, app: &App) {
    let area = f.area();
    // the panel's inside is PANEL_WIDTH − 2 wide
    let lines = stat_lines(app, PANEL_WIDTH - 2);
    let Some(a) = areas_with(area, STATS_HEIGHT.max(lines.len() as u16 + 2)) else {
        draw_too_small(f, area);
        return;
    };
    draw_preview(f, app, &a);
    draw_stats(f, app, lines, a.stats);
    draw_chart(f, app, a.chart);
    draw_status(f, app, a.status);
    // Overlays cover the preview only, so the numbers stay in sight while editing; the error
    // banner stays on top of the editor, since an edit is what usually causes it. The help
    // box alone may take the whole screen, when the preview is too small for it.
    if let Some(msg) = &app.banner {
        let h = BANNER_HEIGHT.min(a.preview_inner.height);
        let r = Rect::new(
            a.preview_inner.x,
            a.preview_inner.y,
            a.preview_inner.width,
            h,
        );
        f.render_widget(Clear, r);
        f.render_widget(
            Paragraph::new(msg.as_str())
                .wrap(Wrap { trim: true })
                .block(Block::bordered().title(" error ").red())
                .white(),
            r,
        );
    }
    let below = overlay_area(app, &a);
    if app.editor.is_some() {
        draw_editor(f, app, below);
    } else if let Some(s) = &app.study {
        study_view::draw(f, s, below);
    } else if let Some(t) = &app.trim {
        trim_view::draw(f, t, below);
    } else if app.help {
        draw_help(f, help_layout(area, below), app.help_scroll);
    }
    if let Some(c) = &app.conflict {
        let r = centered(area, 60, 30);
        f.render_widget(Clear, r);
        let text = vec![
            Line::from(format!("{} changed on disk", app.file_label())),
            Line::from(format!(
                "while you have {} unsaved edit(s). Its version is valid ({}×{} cloth).",
                app.edits.len(),
                c.lab.cloth.nx,
                c.lab.cloth.ny
            )),
            Line::from(""),
            Line::from(vec![
                Span::styled(" m ", Style::new().reversed()),
                Span::raw(" keep mine    "),
                Span::styled(" t ", Style::new().reversed()),
                Span::raw(" take theirs"),
            ]),
        ];
        f.render_widget(
            Paragraph::new(text)
                .wrap(Wrap { trim: true })
                .block(Block::bordered().title(" conflict ").yellow()),
            r,
        );
    }
}

/// The preview's part below the error banner, where the overlays go.
fn overlay_area(app: &App, a: &Areas) -> Rect {
    let mut top = a.preview_inner.y;
    if app.banner.is_some() {
        top += BANNER_HEIGHT.min(a.preview_inner.height);
    }
    Rect::new(
        a.preview.x,
        top,
        a.preview.width,
        a.preview.bottom().saturating_sub(top),
    )
}

/// What a terminal below the minimum size shows instead of a squashed layout.
fn draw_too_small(f: &mut Frame, area: Rect) {
    let lines = vec![
        Line::from(format!(
            "terminal too small: {}×{}",
            area.width, area.height
        ))
        .bold(),
        Line::from(format!("clothlab needs at least {MIN_WIDTH}×{MIN_HEIGHT}")),
        Line::from("enlarge the window, or press q to quit"),
    ];
    let h = (lines.len() as u16).min(area.height);
    let r = Rect::new(area.x, area.y + (area.height - h) / 2, area.width, h);
    f.render_widget(
        Paragraph::new(lines)
            .centered()
            .wrap(Wrap { trim: true })
            .yellow(),
        r,
    );
}

/// A rectangle of `pw` % × `ph` % of `area`, centred.
fn centered(area: Rect, pw: u16, ph: u16) -> Rect {
    let w = area.width * pw / 100;
    let h = area.height * ph / 100;
    Rect::new(
        area.x + (area.width - w) / 2,
        area.y + (area.height - h) / 2,
        w,
        h,
    )
}

fn draw_preview(f: &mut Frame, app: &App, a: &Areas) {
    let (w, h) = app.graphics.frame_size(a.preview_inner);
    let title = match &app.preview {
        PreviewMode::Rendered => format!(
            " {} · {}×{} px · {} ",
            app.lab.view.shader.name(),
            w,
            h,
            app.graphics.active.name()
        ),
        PreviewMode::Wireframe(why) => format!(" wireframe: {why} "),
    };
    // "…" while the simulation thread has not yet confirmed the last request.
    let pending = if app.settled() { "" } else { "…" };
    let state = if app.stats.diverged.is_some() {
        " DIVERGED ".to_string()
    } else if app.running {
        format!(" running{pending} ")
    } else {
        format!(" paused{pending} ")
    };
    let block = Block::bordered()
        .title(Line::from(title).left_aligned())
        .title(Line::from(state).right_aligned().bold());
    match (&app.preview, &app.frame, &app.cloth) {
        (PreviewMode::Rendered, Some(img), _) => {
            f.render_widget(block, a.preview);
            // Kitty / sixel pixels would cover any overlay: half-blocks while one is open.
            match app.shown_frame() {
                Some(enc) => f.render_widget(enc, a.preview_inner),
                None => preview::draw_half_blocks(img, a.preview_inner, f.buffer_mut()),
            }
        }
        (PreviewMode::Wireframe(_), _, Some(cloth)) => f.render_widget(
            Wireframe {
                cloth,
                view: &app.lab.view,
                block,
            },
            a.preview,
        ),
        _ => f.render_widget(
            Paragraph::new("waiting for the first frame…").block(block),
            a.preview,
        ),
    }
}

/// Seconds with a unit that keeps 3-4 significant digits.
fn fmt_dt(s: f64) -> String {
    if !s.is_finite() {
        "∞".into()
    } else if s >= 1e-3 {
        format!("{:.3} ms", s * 1e3)
    } else {
        format!("{:.1} µs", s * 1e6)
    }
}

fn kv(k: &str, v: String) -> Line<'static> {
    Line::from(vec![
        Span::styled(format!(" {k:<12}"), Style::new().fg(Color::Gray)),
        Span::raw(v),
    ])
}

/// The panel's numbers, in rows of `width` columns: a divergence first (word-wrapped here, so
/// `fit_rows` can count its rows), then the statistics.
fn stat_lines(app: &App, width: u16) -> Vec<Line<'static>> {
    let s = &app.stats;
    let [st, sh, be] = s.spring_breaks_by_kind;
    let margin_style = if app.margin > crate::tui::app::WARN_MARGIN {
        Style::new().red().bold()
    } else if app.margin >= 0.5 {
        Style::new().yellow()
    } else {
        Style::new().green()
    };
    let mut lines = vec![
        kv("sim time", format!("{:.3} s", s.sim_time_s)),
        kv("steps", format!("{}", s.steps)),
        kv("steps/s", format!("{:.0}", app.steps_per_s)),
        kv(
            "real time",
            format!(
                "{:.3}× (target {}×)",
                app.real_time_factor(),
                crate::tui::app::fmt_speed(app.speed)
            ),
        ),
        kv("UI", format!("{:.1} fps", app.ui_fps)),
        // per step, and from the motion over the latest frame (jitter shows in the first only)
        kv(
            "kinetic E",
            format!(
                "{:.3e} J, frame {:.2e}",
                s.kinetic_energy, s.kinetic_energy_frame
            ),
        ),
        kv("max strain", format!("{:.2} %", s.max_strain * 100.0)),
        kv("integrator", app.scene.integrator.name().to_string()),
        kv("dt", fmt_dt(app.scene.dt)),
        Line::from(vec![
            Span::styled(
                format!(" {:<12}", "stability"),
                Style::new().fg(Color::Gray),
            ),
            Span::styled(format!("{:.3} dt/dt_crit", app.margin), margin_style),
        ]),
        kv(
            "springs",
            format!("{} / {} alive", s.active_springs, s.springs),
        ),
        kv(
            "breaks",
            format!("{} (st {st} · sh {sh} · be {be})", s.spring_breaks),
        ),
        kv(
            "last break",
            match s.last_break {
                Some((step, k)) => format!("step {step}, spring {k}"),
                None => "none".into(),
            },
        ),
        kv(
            "self pairs",
            format!(
                "{} now · {} peak",
                s.self_collision_pairs, s.self_collision_pairs_peak
            ),
        ),
        kv(
            "wind",
            if app.lab.wind.enabled {
                format!("on ({})", app.lab.wind.strength)
            } else {
                "off".into()
            },
        ),
        kv("shader", app.lab.view.shader.name().to_string()),
        kv("graphics", graphics_line(app)),
        kv(
            "camera",
            format!(
                "yaw {:.0}° pitch {:.0}° {}",
                app.lab.view.yaw,
                app.lab.view.pitch,
                if app.lab.view.fit {
                    "framed".to_string()
                } else {
                    format!("{:.2} m", app.lab.view.distance)
                }
            ),
        ),
        kv("edits", format!("{} unsaved", app.edits.len())),
    ];
    // first, so no window is too short for it
    if let Some(d) = &s.diverged {
        let text = format!("diverged at {:.3} s: {}", d.time_s, d.reason);
        let rows = wrap_words(&text, width.saturating_sub(1) as usize);
        let rows = rows.into_iter().map(|r| Line::from(format!(" {r}").red()));
        lines.splice(0..0, rows);
    }
    lines
}

fn draw_stats(f: &mut Frame, app: &App, mut lines: Vec<Line<'static>>, area: Rect) {
    let block = Block::bordered().title(format!(" {} ", app.file_label()));
    let inner = block.inner(area);
    fit_rows(&mut lines, inner.width, inner.height);
    f.render_widget(
        Paragraph::new(lines)
            .wrap(Wrap { trim: false })
            .block(block),
        area,
    );
}

/// Keeps the lines that fit in `height` rows of `width` columns (wrapped), and where some do not
/// fit, gives the last row to how many are left out, so a short window says it hides some.
fn fit_rows(lines: &mut Vec<Line<'static>>, width: u16, height: u16) {
    let rows = |l: &Line| l.width().div_ceil(width.max(1) as usize).max(1);
    if lines.iter().map(rows).sum::<usize>() <= height as usize {
        return;
    }
    let (mut kept, mut used) = (0, 0);
    // one row stays for the note
    while kept < lines.len() && used + rows(&lines[kept]) < height as usize {
        used += rows(&lines[kept]);
        kept += 1;
    }
    let hidden = lines.len() - kept;
    lines.truncate(kept);
    if height > 0 {
        lines.push(Line::from(
            format!(" … {hidden} more in a taller window").fg(Color::Gray),
        ));
    }
}

/// The protocol in use and, when it is not what was asked for, what was: fits the panel.
fn graphics_line(app: &App) -> String {
    use crate::tui::graphics::GraphicsChoice;
    let g = &app.graphics;
    match g.choice {
        GraphicsChoice::Halfblock => g.active.name().to_string(),
        GraphicsChoice::Auto => format!("{} (auto)", g.active.name()),
        asked if asked.name() == g.active.name() => g.active.name().to_string(),
        asked => format!("{} (asked {})", g.active.name(), asked.name()),
    }
}

/// Scales a series to the sparkline's integer bars (relative to its own maximum).
fn bars(v: &std::collections::VecDeque<f64>, width: usize) -> Vec<u64> {
    let tail: Vec<f64> = v.iter().rev().take(width).rev().copied().collect();
    let max = tail
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .fold(0.0, f64::max);
    tail.iter()
        .map(|&x| {
            if max > 0.0 && x.is_finite() {
                (x / max * 100.0).round() as u64
            } else {
                0
            }
        })
        .collect()
}

fn draw_chart(f: &mut Frame, app: &App, area: Rect) {
    let [e, r] = Layout::vertical([Constraint::Fill(1), Constraint::Fill(1)]).areas(area);
    let peak = |v: &std::collections::VecDeque<f64>| v.iter().copied().fold(0.0, f64::max);
    if area.height < CHART_HEIGHT {
        // one row each, a label where the title was (the numbers above give the values)
        let series = [
            (" kinetic E ", &app.energy_history, Color::LightYellow, e),
            (" steps/s   ", &app.rate_history, Color::LightCyan, r),
        ];
        for (label, history, color, row) in series {
            let [l, bars_at] = Layout::horizontal([
                Constraint::Length(label.chars().count() as u16),
                Constraint::Fill(1),
            ])
            .areas(row);
            f.render_widget(Paragraph::new(label).fg(Color::Gray), l);
            f.render_widget(
                Sparkline::default()
                    .data(bars(history, bars_at.width as usize))
                    .max(100)
                    .style(Style::new().fg(color)),
                bars_at,
            );
        }
        return;
    }
    let w = area.width.saturating_sub(2) as usize;
    f.render_widget(
        Sparkline::default()
            .block(Block::bordered().title(format!(
                " kinetic energy (peak {:.3e} J) ",
                peak(&app.energy_history)
            )))
            .data(bars(&app.energy_history, w))
            .max(100)
            .style(Style::new().fg(Color::LightYellow)),
        e,
    );
    f.render_widget(
        Sparkline::default()
            .block(
                Block::bordered().title(format!(" steps/s (peak {:.0}) ", peak(&app.rate_history))),
            )
            .data(bars(&app.rate_history, w))
            .max(100)
            .style(Style::new().fg(Color::LightCyan)),
        r,
    );
}

/// Key hints in order of importance; the status line shows as many as fit.
pub const HINTS: [(&str, &str); 16] = [
    ("?", "help"),
    ("q", "quit"),
    ("space", "pause"),
    ("e", "edit"),
    ("^S", "save"),
    ("w", "wind"),
    ("s", "shader"),
    ("n", "step"),
    ("r", "reset"),
    ("[]", "speed"),
    ("v", "study"),
    ("g", "graphics"),
    ("←→↑↓", "orbit"),
    ("+-", "zoom"),
    ("f", "frame"),
    ("t", "trim"),
];

/// The hints that fit in `width` columns, most important first, whole hints only.
pub fn hints_for(width: u16) -> Vec<(&'static str, &'static str)> {
    let mut used = 1; // leading space
    let mut out = vec![];
    for (k, what) in HINTS {
        let w = k.chars().count() + 1 + what.chars().count() + 2;
        if used + w > width as usize + 2 {
            break; // the last hint's trailing gap may fall off the edge
        }
        used += w;
        out.push((k, what));
    }
    out
}

fn draw_status(f: &mut Frame, app: &App, area: Rect) {
    // A failed save answers the key just pressed: it comes first.
    if let Some(err) = &app.status_error {
        let line = Line::from(Span::styled(
            format!(" ✗ {err} "),
            Style::new().white().on_red().bold(),
        ));
        f.render_widget(Paragraph::new(line), area);
        return;
    }
    // A coming explosion outranks hints and passing messages; the message still follows it.
    if let Some((warning, severe)) = app.warning() {
        let style = if severe {
            Style::new().white().on_red().bold()
        } else {
            Style::new().black().on_yellow().bold()
        };
        let mut spans = vec![Span::styled(format!(" ⚠ {warning} "), style)];
        if let Some(msg) = &app.status {
            spans.push(Span::raw(format!(" {msg}")));
        }
        f.render_widget(Paragraph::new(Line::from(spans)), area);
        return;
    }
    let line = match &app.status {
        Some(msg) => Line::from(format!(" {msg}")),
        None => {
            let mut spans = vec![Span::raw(" ")];
            for (k, what) in hints_for(area.width) {
                spans.push(Span::styled(k, Style::new().bold().fg(Color::LightCyan)));
                spans.push(Span::raw(format!(" {what}  ")));
            }
            Line::from(spans)
        }
    };
    f.render_widget(Paragraph::new(line), area);
}

fn draw_editor(f: &mut Frame, app: &App, area: Rect) {
    let Some(ed) = &app.editor else { return };
    f.render_widget(Clear, area);
    let block = Block::bordered().title(" parameters · Enter edit · S save · Esc close ");
    let inner = block.inner(area);
    f.render_widget(block, area);
    let [list, prompt] = Layout::vertical([Constraint::Min(1), Constraint::Length(2)]).areas(inner);
    let rows = ed.rows.iter().map(|r| {
        let edited = app.edits.iter().any(|(p, _)| *p == r.path);
        Row::new(vec![
            Cell::from(r.path.clone()),
            Cell::from(if edited {
                format!("{} *", r.value)
            } else {
                r.value.clone()
            }),
            Cell::from(r.unit.clone()),
            Cell::from(match r.effect {
                Effect::Live => "live",
                Effect::Rebuild => "rebuild",
            }),
        ])
    });
    // The field column fits the longest path, so `self_collision.thickness` is never cut.
    let path_w = ed.rows.iter().map(|r| r.path.len()).max().unwrap_or(5) as u16;
    let table = Table::new(
        rows,
        [
            Constraint::Length(path_w.min(list.width / 2)),
            Constraint::Fill(1),
            Constraint::Length(7),
            Constraint::Length(7),
        ],
    )
    .header(
        Row::new(["field", "value", "unit", "effect"])
            .bold()
            .underlined(),
    )
    .row_highlight_style(Style::new().add_modifier(Modifier::REVERSED));
    // A local selection state: drawing never changes the app.
    let mut state = TableState::default().with_selected(Some(ed.selected));
    f.render_stateful_widget(table, list, &mut state);
    let rule = Block::new().borders(Borders::TOP);
    let line_area = rule.inner(prompt);
    f.render_widget(rule, prompt);
    let prompt_line = match (&ed.input, ed.selected_row()) {
        (Some(input), Some(row)) => {
            // A hint at the right while there is room for it and some text.
            let hint = " Enter sets · Esc cancels ";
            let hint_w = hint.chars().count() as u16;
            let label = format!(" {} = ", row.path);
            let fits = line_area.width >= label.chars().count() as u16 + 12 + hint_w;
            if fits {
                let r = Rect::new(
                    line_area.right() - hint_w,
                    line_area.y,
                    hint_w,
                    line_area.height,
                );
                f.render_widget(Paragraph::new(hint).dark_gray(), r);
            }
            let text_w = line_area
                .width
                .saturating_sub(if fits { hint_w } else { 0 });
            let mut spans = vec![Span::raw(label.clone())];
            spans.extend(prompt_text(
                input,
                (text_w as usize).saturating_sub(label.chars().count() + 1),
            ));
            Line::from(spans)
        }
        (None, Some(row)) => Line::from(format!(" {}: {}", row.path, row.doc)).italic(),
        _ => Line::from(" (no fields)"),
    };
    f.render_widget(Paragraph::new(prompt_line), line_area);
}

/// The selection in the value prompt: the old value, which typing replaces.
pub const SELECTION_STYLE: Style = Style::new().fg(Color::Black).bg(Color::LightCyan);
/// The cursor in the value prompt: a reversed cell (a space past the end of the text).
pub const CURSOR_STYLE: Style = Style::new().add_modifier(Modifier::REVERSED);

/// The prompt's text in `width` columns: scrolled to keep the cursor in sight, the selection
/// and the cursor drawn (values are ASCII, so a char is a column).
fn prompt_text(input: &crate::tui::prompt::LineInput, width: usize) -> Vec<Span<'static>> {
    let chars = input.chars();
    let start = input.scroll_for(width);
    let mut spans = vec![];
    for (i, c) in chars.iter().enumerate().skip(start).take(width) {
        let style = if i == input.cursor() {
            CURSOR_STYLE
        } else if input.is_selected() {
            SELECTION_STYLE
        } else {
            Style::new().bold()
        };
        spans.push(Span::styled(c.to_string(), style));
    }
    if input.cursor() == chars.len() {
        spans.push(Span::styled(" ", CURSOR_STYLE));
    }
    spans
}

/// The help's key table: key(s), what they do.
const HELP_KEYS: [(&str, &str); 17] = [
    ("space, p", "pause / resume"),
    ("n", "one frame (while paused)"),
    ("r", "reset the cloth"),
    ("w", "wind on / off"),
    ("s", "next shader"),
    ("← →", "orbit around the target"),
    ("↑ ↓", "camera up / down"),
    ("+ -", "zoom in / out"),
    (
        "f",
        "frame the scene (cloth and colliders fill the preview)",
    ),
    ("[ ]", "half / double speed"),
    ("e", "parameter editor"),
    ("v", "work-precision study of this lab"),
    ("t", "trim: what the model can drop within 1e-2"),
    ("g", "graphics: half-blocks, kitty, sixel"),
    ("Ctrl-S", "save edits to the lab file"),
    ("?", "this help"),
    ("q, Esc, Ctrl-C", "quit"),
];

/// The value prompt's keys (the editor's Enter), after the main ones.
const HELP_PROMPT_KEYS: [(&str, &str); 5] = [
    ("typing", "replaces the selected old value"),
    ("← → Home End", "move the cursor, keeping the value"),
    ("Ctrl-U  Ctrl-K", "delete to the start / to the end"),
    ("Ctrl-W  Alt-⌫", "delete the word / the number before"),
    ("Enter  Esc", "set the value / cancel"),
];

const HELP_NOTE: &str = "Saving the file in an editor reloads it here.";
/// The key column's width: the longest key and a gap.
const HELP_KEY_W: usize = 16;

/// The help's lines for a box `width` columns inside: descriptions wrap at words under their
/// column when the box is narrower than the longest line.
fn help_lines(width: usize) -> Vec<Line<'static>> {
    let desc_w = width.saturating_sub(1 + HELP_KEY_W).max(8);
    let table = |out: &mut Vec<Line<'static>>, rows: &[(&str, &str)]| {
        for (k, v) in rows {
            for (i, part) in wrap_words(v, desc_w).into_iter().enumerate() {
                let key = if i == 0 { *k } else { "" };
                out.push(Line::from(vec![
                    Span::styled(format!(" {key:<HELP_KEY_W$}"), Style::new().bold()),
                    Span::raw(part),
                ]));
            }
        }
    };
    let mut out = vec![];
    table(&mut out, &HELP_KEYS);
    out.push(Line::from(""));
    out.push(Line::from(" In the value prompt:").italic());
    table(&mut out, &HELP_PROMPT_KEYS);
    out.push(Line::from(""));
    for part in wrap_words(HELP_NOTE, width.saturating_sub(1).max(8)) {
        out.push(Line::from(format!(" {part}")).italic());
    }
    out
}

/// `text` in lines of at most `width` columns, broken at spaces (a longer word stands alone).
fn wrap_words(text: &str, width: usize) -> Vec<String> {
    let mut lines = vec![];
    let mut line = String::new();
    for word in text.split(' ') {
        let needed = Span::raw(line.as_str()).width() + 1 + Span::raw(word).width();
        if !line.is_empty() && needed > width {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    lines.push(line);
    lines
}

/// Where the help goes, its lines, and how far it can scroll.
struct HelpLayout {
    rect: Rect,
    lines: Vec<Line<'static>>,
    max_scroll: u16,
}

/// The help sized to its text (longest line, a space, borders): centred on the preview where it
/// fits there, else over the whole screen but the status line, wrapped to its width and
/// scrolled when still taller.
fn help_layout(screen: Rect, below: Rect) -> HelpLayout {
    let natural = help_lines(usize::MAX / 2);
    let text_w = natural.iter().map(Line::width).max().unwrap_or(0) as u16 + 1;
    let (w, h) = (text_w + 2, natural.len() as u16 + 2);
    let room = if w <= below.width && h <= below.height {
        below
    } else {
        Rect::new(
            screen.x,
            screen.y,
            screen.width,
            screen.height.saturating_sub(1),
        )
    };
    let w = w.min(room.width);
    let lines = help_lines(w.saturating_sub(3) as usize);
    let h = (lines.len() as u16 + 2).min(room.height);
    let max_scroll = (lines.len() as u16).saturating_sub(h.saturating_sub(2));
    HelpLayout {
        rect: Rect::new(
            room.x + (room.width - w) / 2,
            room.y + (room.height - h) / 2,
            w,
            h,
        ),
        lines,
        max_scroll,
    }
}

/// How far the help can scroll on a screen of `area` (0 when it fits): the event loop keeps
/// `App::help_scroll` within it.
pub fn help_scroll_max(app: &App, area: Rect) -> u16 {
    match areas(area) {
        Some(a) => help_layout(area, overlay_area(app, &a)).max_scroll,
        None => 0,
    }
}

fn draw_help(f: &mut Frame, layout: HelpLayout, scroll: u16) {
    let scroll = scroll.min(layout.max_scroll);
    let mut block = Block::bordered().title(" keys · ? or Esc closes ");
    if layout.max_scroll > 0 {
        let more = match (scroll > 0, scroll < layout.max_scroll) {
            (true, true) => " ↑↓ more ",
            (false, _) => " ↓ more ",
            (true, false) => " ↑ more ",
        };
        block = block.title_bottom(Line::from(more).right_aligned());
    }
    f.render_widget(Clear, layout.rect);
    f.render_widget(
        Paragraph::new(layout.lines)
            .scroll((scroll, 0))
            .block(block),
        layout.rect,
    );
}
