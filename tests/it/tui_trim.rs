//! The trim pane (`t`): it trims the lab as it is now on its own thread, its table fills as rows
//! arrive, `a` applies the chosen combination as unsaved edits, and a cancelled trim stops
//! between runs.

use std::sync::atomic::{AtomicBool, Ordering};

use clothlab::lab::{self, Lab};
use clothlab::out::progress::Progress;
use clothlab::sim::scene::Scene;
use clothlab::study::trim::{edited, trim, Hooks, Row};
use clothlab::tui::app::App;
use clothlab::tui::keymap::{action_for, Action, InputMode};
use clothlab::tui::trim_view::{self, TrimState};
use crossterm::event::{KeyCode, KeyEvent};
use ratatui::backend::TestBackend;
use ratatui::Terminal;

const LAB: &str = "# a small hanging cloth\n[cloth]\nnx = 6   # points\nny = 6\n";

fn open(dir: &std::path::Path) -> App {
    let path = dir.join("lab.toml");
    std::fs::write(&path, LAB).unwrap();
    let lab = lab::load(&path).unwrap();
    let scene = Scene::from_lab(&lab);
    App::new(
        lab,
        Some(path),
        Some(LAB.to_string()),
        scene,
        lab::schema::fields().to_vec(),
    )
}

fn key(app: &App, code: KeyCode) -> Action {
    action_for(app.mode(), KeyEvent::from(code)).unwrap()
}

#[test]
fn t_trims_the_lab_in_the_background_and_a_applies_the_choice_as_unsaved_edits() {
    let dir = tempfile::tempdir().unwrap();
    let mut app = open(dir.path());
    // a live edit first: the trim must see the lab as it is now
    app.apply_edit("cloth.ks", "3000.0");
    let before: Lab = app.lab.clone();
    app.apply(key(&app, KeyCode::Char('t')));
    assert_eq!(app.mode(), InputMode::Trim);
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let t = loop {
        let view = app.trim.as_mut().unwrap();
        view.poll();
        match &view.state {
            TrimState::Done(t) => break t.clone(),
            TrimState::Failed(why) => panic!("trim failed: {why}"),
            TrimState::Running(rows) => assert!(rows.len() < 20),
        }
        assert!(std::time::Instant::now() < deadline, "no trim in 120 s");
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    assert_eq!(t.tolerance, trim_view::TOLERANCE);
    // over `clothlab trim`'s horizon: the lab's duration, at most 1 s (not 0.1 s, where a
    // hanging cloth has barely moved and every model reads as droppable)
    assert_eq!(t.until, before.sim.duration.min(1.0));
    assert_eq!(t.until, clothlab::study::trim::default_until(&before));
    assert_eq!(t.samples, clothlab::study::Options::default().samples);
    assert!(t.rows.iter().any(|r| r.change == "bending springs off"));
    // the pane shows the table and offers to apply it
    let mut term = Terminal::new(TestBackend::new(100, 30)).unwrap();
    term.draw(|f| clothlab::tui::ui::draw(f, &app)).unwrap();
    let screen = term.backend().to_string();
    assert!(screen.contains("bending springs off"), "{screen}");
    assert!(
        screen.contains("a: apply the chosen combination"),
        "{screen}"
    );
    let chosen = t.chosen().clone();
    assert_eq!(chosen.verdict, "within");
    app.apply(key(&app, KeyCode::Char('a')));
    assert!(app.trim.is_none(), "applying closes the pane");
    assert_eq!(app.mode(), InputMode::Normal);
    let expected = edited(&before, &chosen.edits).unwrap();
    assert_eq!(app.lab, expected);
    for (path, _) in &chosen.edits {
        assert!(app.edits.iter().any(|(p, _)| p == path), "{path} unsaved");
    }
    // nothing was written: the edits wait for Ctrl-S
    assert_eq!(
        std::fs::read_to_string(dir.path().join("lab.toml")).unwrap(),
        LAB
    );
}

#[test]
fn esc_closes_the_pane_and_a_cancelled_trim_stops_after_the_run_in_progress() {
    let dir = tempfile::tempdir().unwrap();
    let mut app = open(dir.path());
    app.apply(Action::ToggleTrim);
    app.apply(key(&app, KeyCode::Esc));
    assert!(app.trim.is_none());
    assert_eq!(app.mode(), InputMode::Normal);

    let lab = app.lab.clone();
    let cancel = AtomicBool::new(false);
    let rows = std::sync::Mutex::new(0);
    let on_row = |_: &Row| {
        *rows.lock().unwrap() += 1;
        cancel.store(true, Ordering::Relaxed);
    };
    let hooks = Hooks {
        progress: &Progress::hidden(),
        cancel: Some(&cancel),
        on_row: &on_row,
    };
    assert!(trim(&lab, &trim_view::settings(&lab), &hooks).is_none());
    assert_eq!(
        *rows.lock().unwrap(),
        1,
        "only the lab as written was measured"
    );
}
