//! Snapshot tests of the drawn terminal lab (ratatui TestBackend + insta), one per main state.
//! Every input is frozen (hand-made stats, image and history), so nothing depends on timing.

use clothlab::lab::schema::{Effect, Field};
use clothlab::lab::Lab;
use clothlab::sim::build::build_cloth;
use clothlab::sim::{Scene, Stats};
use clothlab::tui::app::{App, Conflict, PreviewMode};
use clothlab::tui::editor::{Editor, FieldRow};
use clothlab::tui::ui;
use ratatui::backend::TestBackend;
use ratatui::style::Color;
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
    ed.input = Some("800".into());
    a.editor = Some(ed);
    let s = text(&draw(&a, 100, 30));
    assert!(s.contains("cloth.ks = 800█"));
    insta::assert_snapshot!(s);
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

#[test]
fn help() {
    let mut a = app();
    a.help = true;
    insta::assert_snapshot!(text(&draw(&a, 100, 30)));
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
