//! Snapshot tests of the drawn terminal lab (ratatui TestBackend + insta), one per main state.
//! Every input is frozen (hand-made stats, image and history), so nothing depends on timing.

use clothlab::lab::schema::{Effect, Field};
use clothlab::lab::Lab;
use clothlab::sim::build::build_cloth;
use clothlab::sim::{Scene, Stats};
use clothlab::tui::app::{App, Conflict, PreviewMode};
use clothlab::tui::editor::{Editor, FieldRow};
use clothlab::tui::prompt::{LineEdit, LineInput};
use clothlab::tui::ui;
use ratatui::backend::TestBackend;
use ratatui::style::{Color, Modifier};
use ratatui::Terminal;

/// Two real schema fields, one live and one rebuild, keep the editor snapshot small.
fn fields() -> Vec<Field> {
    clothlab::lab::schema::fields()
        .iter()
        .filter(|f| matches!(f.path, "cloth.nx" | "cloth.ks"))
        .copied()
        .collect()
}

/// A frame: dark background top half, cloth-red bottom half.
fn image(w: u32, h: u32) -> image::RgbaImage {
    image::RgbaImage::from_fn(w, h, |_, y| {
        if y < h / 2 {
            image::Rgba([20, 20, 26, 255])
        } else {
            image::Rgba([204, 77, 77, 255])
        }
    })
}

fn app() -> App {
    let lab = Lab::default();
    let sc = Scene::from_lab(&lab);
    let mut app = App::new(
        lab.clone(),
        Some("labs/pinned2.toml".into()),
        Some(String::new()),
        sc,
        fields(),
    );
    app.cloth = Some(build_cloth(&lab));
    app.frame = Some(image(58, 54));
    let mut stats = Stats::default();
    stats.steps = 2700;
    stats.sim_time_s = 1.0;
    stats.points = 2500;
    stats.springs = 14602;
    stats.active_springs = 14590;
    stats.spring_breaks = 12;
    stats.spring_breaks_by_kind = [7, 4, 1];
    stats.last_break = Some((2650, 4711));
    stats.self_collision_pairs = 3;
    stats.self_collision_pairs_peak = 41;
    stats.max_strain = 0.0321;
    stats.kinetic_energy = 0.125;
    app.stats = stats;
    app.steps_per_s = 2700.0;
    app.ui_fps = 30.0;
    app.margin = 0.42;
    for i in 0..40 {
        app.energy_history.push_back((i % 10) as f64 * 0.01);
        app.rate_history.push_back(2600.0 + (i % 5) as f64 * 25.0);
    }
    app
}

fn draw(app: &App, w: u16, h: u16) -> Terminal<TestBackend> {
    let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
    t.draw(|f| ui::draw(f, app)).unwrap();
    t
}

fn text(t: &Terminal<TestBackend>) -> String {
    t.backend().to_string()
}

#[test]
fn running() {
    let t = draw(&app(), 100, 30);
    // The preview holds the frame as half blocks: top pixel in fg, bottom pixel in bg.
    let buf = t.backend().buffer();
    let top = &buf[(5, 3)];
    assert_eq!(top.symbol(), "▀");
    assert_eq!(top.fg, Color::Rgb(20, 20, 26));
    let low = &buf[(5, 25)];
    assert_eq!(low.bg, Color::Rgb(204, 77, 77));
    insta::assert_snapshot!(text(&t));
}

#[test]
fn paused() {
    let mut a = app();
    a.running = false;
    a.steps_per_s = 0.0;
    let s = text(&draw(&a, 100, 30));
    assert!(s.contains(" paused "));
    insta::assert_snapshot!(s);
}

#[test]
fn editor_open_with_value_prompt() {
    let mut a = app();
    let row = |path: &str, value: &str, unit: &str, doc: &str, effect| FieldRow {
        path: path.into(),
        unit: unit.into(),
        doc: doc.into(),
        effect,
        value: value.into(),
    };
    let mut ed = Editor::with_rows(vec![
        row("cloth.nx", "50", "", "points along width", Effect::Rebuild),
        row("cloth.ks", "5000.0", "N/m", "spring constant", Effect::Live),
    ]);
    ed.selected = 1;
    // Just opened on cloth.ks: the old value selected, the cursor after it.
    ed.input = Some(LineInput::with_selected("5000.0"));
    a.editor = Some(ed.clone());
    let t = draw(&a, 100, 30);
    let (x, y) = find(&t, "cloth.ks = 5000.0").expect("the prompt");
    let buf = t.backend().buffer();
    let value = x + "cloth.ks = ".len() as u16;
    for i in 0..6 {
        assert_eq!(
            buf[(value + i, y)].style().bg,
            ui::SELECTION_STYLE.bg,
            "selected"
        );
    }
    let cursor = &buf[(value + 6, y)];
    assert_eq!(cursor.symbol(), " ");
    assert!(
        cursor.modifier.contains(Modifier::REVERSED),
        "the cursor after the value"
    );
    assert!(text(&t).contains("Enter sets · Esc cancels"));
    insta::assert_snapshot!(text(&t));
    // After ← ←: nothing selected, the cursor on the `.`.
    let mut line = LineInput::with_selected("5000.0");
    line.apply(LineEdit::Left);
    line.apply(LineEdit::Left);
    ed.input = Some(line);
    a.editor = Some(ed);
    let t = draw(&a, 100, 30);
    let buf = t.backend().buffer();
    for i in 0..6 {
        let cell = &buf[(value + i, y)];
        assert_ne!(cell.style().bg, ui::SELECTION_STYLE.bg, "not selected");
        assert_eq!(
            cell.modifier.contains(Modifier::REVERSED),
            i == 4,
            "cursor at {i}"
        );
    }
    assert_eq!(buf[(value + 4, y)].symbol(), ".");
}

#[test]
fn a_long_value_scrolls_to_keep_the_cursor_in_sight() {
    let mut a = app();
    let long = format!(
        "[{}]",
        (0..40)
            .map(|i| format!("[{i}, 49]"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let mut ed = Editor::with_rows(vec![FieldRow {
        path: "cloth.pinned".into(),
        unit: String::new(),
        doc: "pinned points".into(),
        effect: Effect::Rebuild,
        value: long.clone(),
    }]);
    ed.input = Some(LineInput::new(&long));
    a.editor = Some(ed.clone());
    let prompt = |a: &App| -> String {
        let s = text(&draw(a, 100, 30));
        let line = s
            .lines()
            .find(|l| l.contains("cloth.pinned = "))
            .unwrap_or("");
        line.to_string()
    };
    // The end of the value and the cursor after it are in sight, the start is not.
    let p = prompt(&a);
    assert!(
        p.contains("cloth.pinned = 49], [39, 49]]   Enter sets"),
        "{p}"
    );
    let mut line = LineInput::new(&long);
    line.apply(LineEdit::Start);
    ed.input = Some(line);
    a.editor = Some(ed);
    let p = prompt(&a);
    assert!(
        p.contains("cloth.pinned = [[0, 49], [1, 4  Enter sets"),
        "{p}"
    );
}

/// Where `needle` starts on the screen (cell column, row).
fn find(t: &Terminal<TestBackend>, needle: &str) -> Option<(u16, u16)> {
    let buf = t.backend().buffer();
    let want: Vec<char> = needle.chars().collect();
    for y in 0..buf.area.height {
        let row: Vec<String> = (0..buf.area.width)
            .map(|x| buf[(x, y)].symbol().to_string())
            .collect();
        for x in 0..row.len().saturating_sub(want.len() - 1) {
            if want
                .iter()
                .enumerate()
                .all(|(i, c)| row[x + i] == c.to_string())
            {
                return Some((x as u16, y));
            }
        }
    }
    None
}

#[test]
fn the_side_charts_are_closed_boxes() {
    let t = draw(&app(), 100, 30);
    // The energy chart's bottom border is the row right above the speed chart's title.
    let (x, y) = find(&t, "┌ steps/s (peak 2700)").expect("the speed chart");
    let (ex, ey) = find(&t, "┌ kinetic energy").expect("the energy chart");
    assert_eq!(ex, x);
    let buf = t.backend().buffer();
    assert_eq!(buf[(x, y - 1)].symbol(), "└");
    assert_eq!(buf[(x + 39, y - 1)].symbol(), "┘");
    assert!(ey < y - 1);
    // And the speed chart's own bottom, above the status line.
    assert_eq!(buf[(x, 28)].symbol(), "└");
}

#[test]
fn error_banner_keeps_the_last_good_lab() {
    let mut a = app();
    a.banner = Some(
        "labs/pinned2.toml:4:6: cloth.ks: must be > 0, got -5.0 (still running the last good lab)"
            .into(),
    );
    let s = text(&draw(&a, 100, 30));
    assert!(s.contains("labs/pinned2.toml:4:6: cloth.ks"));
    insta::assert_snapshot!(s);
}

/// Every help line whole: key and description, none cut at the box's edge.
const HELP_TEXTS: [&str; 6] = [
    "work-precision study of this lab",
    "graphics: half-blocks, kitty, sixel",
    "q, Esc, Ctrl-C  quit",
    "replaces the selected old value",
    "delete the word / the number before",
    "Saving the file in an editor reloads it here.",
];

#[test]
fn help() {
    let mut a = app();
    a.help = true;
    let s = text(&draw(&a, 100, 30));
    for t in HELP_TEXTS {
        assert!(s.contains(t), "{t}\n{s}");
    }
    insta::assert_snapshot!(s);
}

#[test]
fn help_at_200_columns_fits_its_text_in_the_preview() {
    let mut a = app();
    a.help = true;
    let s = text(&draw(&a, 200, 60));
    for t in HELP_TEXTS {
        assert!(s.contains(t), "{t}\n{s}");
    }
    assert!(!s.contains("more "), "no scrolling needed");
    insta::assert_snapshot!(s);
}

#[test]
fn help_at_80_columns_takes_the_screen_and_scrolls() {
    let mut a = app();
    a.help = true;
    let area = ratatui::layout::Rect::new(0, 0, 80, 24);
    let max = ui::help_scroll_max(&a, area);
    assert!(max > 0, "24 rows are too few for the whole help");
    let s = text(&draw(&a, 80, 24));
    assert!(s.contains("work-precision study of this lab"), "{s}");
    assert!(s.contains(" ↓ more "), "{s}");
    insta::assert_snapshot!(s);
    // Scrolled to the end: the last lines are in sight.
    a.help_scroll = max;
    let s = text(&draw(&a, 80, 24));
    assert!(
        s.contains("Saving the file in an editor reloads it here."),
        "{s}"
    );
    assert!(s.contains(" ↑ more "), "{s}");
    assert!(!s.contains("space, p"), "{s}");
}

#[test]
fn conflict_asks_keep_mine_or_take_theirs() {
    let mut a = app();
    a.edits = vec![("cloth.ks".into(), "800.0".into())];
    a.conflict = Some(Conflict {
        text: "[cloth]\nks = 10.0\n".into(),
        lab: Lab::default(),
    });
    let s = text(&draw(&a, 100, 30));
    assert!(s.contains("keep mine") && s.contains("take theirs"));
    insta::assert_snapshot!(s);
}

#[test]
fn wireframe_without_a_graphics_adapter() {
    let mut a = app();
    a.preview = PreviewMode::Wireframe("no graphics adapter (No suitable adapter)".into());
    a.frame = None;
    let s = text(&draw(&a, 100, 30));
    assert!(s.contains("wireframe: no graphics adapter"));
    // The cloth's lines are braille dots on the canvas.
    assert!(s.chars().any(|c| ('\u{2801}'..='\u{28ff}').contains(&c)));
    insta::assert_snapshot!(s);
}

#[test]
fn too_small() {
    let s = text(&draw(&app(), 60, 15));
    assert!(s.contains("terminal too small: 60×15"));
    insta::assert_snapshot!(s);
}

#[test]
fn graphics_protocol_is_named_with_the_reason() {
    use clothlab::tui::graphics::{Capabilities, Graphics, GraphicsChoice};
    let mut a = app();
    // Asked for sixel; the terminal answered, without sixel: half-blocks, and the reason shown.
    let caps = Capabilities::answered(false, false, (10, 20));
    a.graphics = Graphics::new(GraphicsChoice::Sixel, caps);
    a.status = Some(format!("graphics: {}", a.graphics.why));
    let s = text(&draw(&a, 100, 30));
    assert!(s.contains("graphics: sixel not supported by this terminal: half-blocks"));
    assert!(s.contains("graphics    half-blocks (asked sixel)"));
    insta::assert_snapshot!(s);
}

#[test]
fn a_sixel_preview_gives_way_to_overlays() {
    use clothlab::tui::graphics::{Capabilities, Graphics, GraphicsChoice, Protocol};
    let mut a = app();
    let caps = Capabilities::answered(false, true, (2, 4));
    a.graphics = Graphics::new(GraphicsChoice::Auto, caps);
    assert_eq!(a.graphics.active, Protocol::Sixel);
    let inner = ui::areas(ratatui::layout::Rect::new(0, 0, 100, 30))
        .unwrap()
        .preview_inner;
    let (w, h) = a.graphics.frame_size(inner);
    a.frame = Some(image(w, h));
    a.encoded = Some(
        a.graphics
            .encode(a.frame.as_ref().unwrap(), inner)
            .unwrap()
            .unwrap(),
    );
    let t = draw(&a, 100, 30);
    let first = t.backend().buffer()[(inner.x, inner.y)]
        .symbol()
        .to_string();
    assert!(
        first.contains("\x1bP") && first.contains('q'),
        "sixel data in the first cell"
    );
    // With the help open, the preview is half-blocks again, so the overlay is not drawn over.
    a.help = true;
    let t = draw(&a, 100, 30);
    let first = &t.backend().buffer()[(inner.x, inner.y)];
    assert_eq!(first.symbol(), "▀");
}

/// A finished study as the pane would get it: four methods at three steps, one run exploded.
fn finished_study() -> clothlab::study::precision::Study {
    use clothlab::study::precision::{Point, Reference, Study};
    let mut points = vec![];
    let methods = ["verlet", "symplectic_euler", "implicit_euler", "xpbd"];
    for (i, m) in methods.iter().enumerate() {
        for (j, dt) in [1.48e-3, 7.4e-4, 3.7e-4].iter().enumerate() {
            let exploded = *m == "verlet" && j == 0;
            let order = if *m == "verlet" { 2 } else { 1 };
            let error = if exploded {
                f64::INFINITY
            } else {
                0.3 * (i as f64 + 1.0) * (dt / 1.48e-3_f64).powi(order) * 1e-2
            };
            points.push(Point {
                method: m,
                dt: *dt,
                steps: (0.1 / dt) as u64,
                error,
                error_frames: error,
                cost: 0.02 * (1.48e-3 / dt) * (1.0 + i as f64),
                exploded,
                reason: exploded.then(|| "speed above 1e3 m/s".to_string()),
            });
        }
    }
    Study {
        points,
        reference: Reference {
            method: "rk4",
            dt: 4.6e-5,
            error: 2.0e-7,
            error_frames: 2.0e-7,
        },
        threads: 1,
        until: 0.1,
        samples: 4,
        provot: false,
        by_statistics: false,
        min_error: 7.5e-4,
        reference_ok: true,
    }
}

#[test]
fn study_view_charts_each_method_and_marks_explosions() {
    use clothlab::tui::study_view::{plan_for, StudyView};
    let mut a = app();
    let plan = plan_for(&a.lab);
    a.study = Some(StudyView::finished(
        "labs/pinned2.toml",
        plan,
        finished_study(),
    ));
    let s = text(&draw(&a, 140, 40));
    for m in [
        "verlet",
        "symplectic_euler",
        "implicit_euler",
        "xpbd",
        "exploded",
    ] {
        assert!(s.contains(m), "{m} in the legend");
    }
    assert!(s.contains("exploded: verlet at dt 1.5e-3"));
    assert!(s.contains("1e-1") && s.contains("error (log)"));
    insta::assert_snapshot!(s);
}

#[test]
fn a_lab_past_its_stability_limit_warns_before_it_diverges() {
    use clothlab::sim::integrate::critical_dt_background;
    use clothlab::sim::run::Run;
    use clothlab::tui::sim_thread::Snapshot;
    // A small explicit lab whose step is a little past the predicted limit: it will blow up,
    // but not in its first steps, which is when the warning has to be on screen.
    let mut lab = Lab::default();
    lab.cloth.nx = 10;
    lab.cloth.ny = 10;
    lab.sim.integrator = clothlab::lab::Integrator::SymplecticEuler;
    // dt = 1/75 s against a predicted limit of about 1/81 s (`clothlab stability`)
    lab.sim.fps = 75.0;
    lab.sim.steps_per_frame = 1;
    let mut run = Run::new(&lab);
    for _ in 0..5 {
        run.stepper.step(&mut run.cloth, &run.scene, &mut run.stats);
    }
    run.stepper.publish(&run.cloth, &run.scene, &mut run.stats);
    assert!(run.stats.diverged.is_none(), "not yet diverged");
    // The engine's power-iteration limit, not the cheap bound, so the numbers are the engine's.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while critical_dt_background(&run.cloth, &run.scene).is_none() {
        assert!(
            std::time::Instant::now() < deadline,
            "critical dt not computed"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let mut a = App::new(
        lab.clone(),
        Some("labs/past_limit.toml".into()),
        Some(String::new()),
        run.scene.clone(),
        fields(),
    );
    a.accept_snapshot(Snapshot {
        cloth: run.cloth.clone(),
        stats: run.stats.clone(),
        steps_per_s: 0.0,
        running: true,
        generation: 0,
        handled: 0,
    });
    assert!(a.margin > 1.0, "margin {}", a.margin);
    let s = text(&draw(&a, 100, 30));
    assert!(s.contains("past the stability limit (dt 1.07×): may explode"));
    assert!(s.contains("lower dt: sim.steps_per_frame ↑, or ks ↓"));
    let t = draw(&a, 100, 30);
    let warn = &t.backend().buffer()[(2, 29)];
    assert_eq!(warn.bg, Color::Red, "the warning is coloured");
    insta::assert_snapshot!(s);
}

#[test]
fn study_view_shows_its_progress_while_it_runs() {
    use clothlab::tui::study_view::{plan_for, StudyState, StudyView};
    let mut a = app();
    let plan = plan_for(&a.lab);
    let mut v = StudyView::finished("labs/pinned2.toml", plan, finished_study());
    v.state = StudyState::Running {
        done: 5,
        total: 14,
        next: "implicit_euler at dt 7.41e-4 s".into(),
    };
    a.study = Some(v);
    let s = text(&draw(&a, 120, 30));
    assert!(s.contains("run 6/14: implicit_euler at dt 7.41e-4 s"));
    assert!(s.contains("closing this pane cancels the study"));
    insta::assert_snapshot!(s);
}

#[test]
fn at_80_by_24_every_number_shows_beside_one_row_charts() {
    let s = text(&draw(&app(), 80, 24));
    assert!(!s.contains("more in a taller window"), "{s}");
    for line in [
        "│ sim time    1.000 s",
        "│ self pairs  3 now · 41 peak",
        "│ edits       0 unsaved",
    ] {
        assert!(s.contains(line), "{line}\n{s}");
    }
    // the charts as a label and a row of bars each, no borders
    assert!(s.contains("│ kinetic E  ▁▂▃▄▅▆▇█"), "{s}");
    assert!(s.contains(" steps/s   ▇▇▇█"), "{s}");
    assert!(!s.contains("┌ kinetic energy"), "{s}");
}

#[test]
fn at_80_by_24_the_panel_puts_a_divergence_first_and_says_what_it_hides() {
    let mut a = app();
    a.stats.diverged = Some(clothlab::sim::Divergence {
        step: 812,
        time_s: 0.3,
        reason: "kinetic energy grew 1e6 × in one frame (from 1.2e-3 J to 4.5e3 J)".into(),
    });
    let s = text(&draw(&a, 80, 24));
    // the reason, word-wrapped in the panel's 38 columns, above the numbers
    assert!(
        s.contains("│ diverged at 0.300 s: kinetic energy  │"),
        "{s}"
    );
    assert!(
        s.contains("│ grew 1e6 × in one frame (from 1.2e-3 │"),
        "{s}"
    );
    assert!(
        s.contains("│ J to 4.5e3 J)                        │"),
        "{s}"
    );
    let (div, time) = (s.find("diverged at").unwrap(), s.find("sim time").unwrap());
    assert!(div < time, "{s}");
    // 3 rows of reason and 19 numbers in 19 rows (the charts one row each): the reason and 15
    // numbers, then a row for the 4 left out
    assert!(
        s.contains("│ wind        off                      │"),
        "{s}"
    );
    assert!(
        s.contains("│ … 4 more in a taller window          │"),
        "{s}"
    );
    assert!(!s.contains("edits"), "{s}");
    assert!(s.contains("│ kinetic E  ▁▂▃"), "{s}");
    // 33 rows leave the charts their 8 and the numbers their 22: all shown, nothing said
    let s = text(&draw(&a, 100, 33));
    assert!(!s.contains("more in a taller window"), "{s}");
    assert!(s.contains("│ edits       0 unsaved"), "{s}");
    assert!(s.contains("┌ kinetic energy"), "{s}");
}
