//! The lab watcher against real file-system events: an editor's rename-save and a burst of writes
//! each arrive as one settled reload with the final text.

use std::sync::mpsc;
use std::time::Duration;

use clothlab::tui::watch::{LabWatcher, WatchEvent};

const DEBOUNCE: Duration = Duration::from_millis(200);
/// Generous: the machine is shared and slow; nothing asserts on how fast events come.
const PATIENCE: Duration = Duration::from_secs(15);

fn start(file: &std::path::Path) -> (LabWatcher, mpsc::Receiver<WatchEvent>) {
    let (tx, rx) = mpsc::channel();
    let w = LabWatcher::start(file, DEBOUNCE, move |ev| {
        let _ = tx.send(ev);
    })
    .unwrap();
    (w, rx)
}

/// Collects every event until the watcher has been quiet for well over one debounce period.
fn settle(rx: &mpsc::Receiver<WatchEvent>) -> Vec<WatchEvent> {
    let mut got = vec![rx.recv_timeout(PATIENCE).expect("no reload reported")];
    // Bounded, so a watcher that never goes quiet fails instead of hanging.
    while got.len() < 10 {
        match rx.recv_timeout(DEBOUNCE * 5) {
            Ok(ev) => got.push(ev),
            Err(_) => break,
        }
    }
    got
}

#[test]
fn rename_save_is_one_reload_with_the_new_text() {
    let dir = tempfile::tempdir().unwrap();
    let lab = dir.path().join("lab.toml");
    std::fs::write(&lab, "[cloth]\nks = 5000.0\n").unwrap();
    let other = dir.path().join("notes.txt");
    let (_w, rx) = start(&lab);

    // A file beside the lab changing is none of our business.
    std::fs::write(&other, "hello").unwrap();
    // vim-style save: write a temp file, rename it over the lab.
    let tmp = dir.path().join(".lab.toml.swp");
    std::fs::write(&tmp, "[cloth]\nks = 800.0\n").unwrap();
    std::fs::rename(&tmp, &lab).unwrap();

    let got = settle(&rx);
    assert_eq!(got, [WatchEvent::Changed("[cloth]\nks = 800.0\n".into())]);

    // The watch survives the rename: a second save is seen too.
    std::fs::write(&tmp, "[cloth]\nks = 900.0\n").unwrap();
    std::fs::rename(&tmp, &lab).unwrap();
    assert_eq!(
        settle(&rx),
        [WatchEvent::Changed("[cloth]\nks = 900.0\n".into())]
    );
}

#[test]
fn a_burst_of_writes_is_debounced_into_one_reload() {
    let dir = tempfile::tempdir().unwrap();
    let lab = dir.path().join("lab.toml");
    std::fs::write(&lab, "[cloth]\nks = 1.0\n").unwrap();
    let (_w, rx) = start(&lab);
    for i in 2..=20 {
        // VS Code style: truncate, then write.
        std::fs::write(&lab, "").unwrap();
        std::fs::write(&lab, format!("[cloth]\nks = {i}.0\n")).unwrap();
    }
    assert_eq!(
        settle(&rx),
        [WatchEvent::Changed("[cloth]\nks = 20.0\n".into())]
    );
}

#[test]
fn an_emptied_file_is_not_reported() {
    let dir = tempfile::tempdir().unwrap();
    let lab = dir.path().join("lab.toml");
    std::fs::write(&lab, "[cloth]\nks = 1.0\n").unwrap();
    let (_w, rx) = start(&lab);
    std::fs::write(&lab, "").unwrap();
    // Nothing within many debounce periods; then the real write arrives.
    assert!(rx.recv_timeout(DEBOUNCE * 5).is_err());
    std::fs::write(&lab, "[cloth]\nks = 2.0\n").unwrap();
    assert_eq!(
        settle(&rx),
        [WatchEvent::Changed("[cloth]\nks = 2.0\n".into())]
    );
}
