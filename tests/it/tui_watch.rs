//! The lab watcher against real file-system events: an editor's rename-save and a burst of writes
//! each arrive as one settled reload with the final text.

use std::sync::mpsc;
use std::time::Duration;

use clothlab::tui::watch::{LabWatcher, WatchEvent};

/// Long next to a burst of writes, which takes milliseconds unless the machine stalls.
const DEBOUNCE: Duration = Duration::from_millis(500);
/// Generous: the machine is shared and slow; nothing asserts on how fast events come.
const PATIENCE: Duration = Duration::from_secs(15);

fn start(file: &std::path::Path, debounce: Duration) -> (LabWatcher, mpsc::Receiver<WatchEvent>) {
    let (tx, rx) = mpsc::channel();
    let w = LabWatcher::start(file, debounce, move |ev| {
        let _ = tx.send(ev);
    })
    .unwrap();
    (w, rx)
}

/// Collects every event until the watcher has been quiet for well over one debounce period.
fn settle(rx: &mpsc::Receiver<WatchEvent>, debounce: Duration) -> Vec<WatchEvent> {
    let mut got = vec![rx.recv_timeout(PATIENCE).expect("no reload reported")];
    // Bounded, so a watcher that never goes quiet fails instead of hanging.
    while got.len() < 10 {
        match rx.recv_timeout(debounce * 5) {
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
    let (_w, rx) = start(&lab, DEBOUNCE);

    // A file beside the lab changing is none of our business.
    std::fs::write(&other, "hello").unwrap();
    // vim-style save: write a temp file, rename it over the lab.
    let tmp = dir.path().join(".lab.toml.swp");
    std::fs::write(&tmp, "[cloth]\nks = 800.0\n").unwrap();
    std::fs::rename(&tmp, &lab).unwrap();

    let got = settle(&rx, DEBOUNCE);
    assert_eq!(got, [WatchEvent::Changed("[cloth]\nks = 800.0\n".into())]);

    // The watch survives the rename: a second save is seen too.
    std::fs::write(&tmp, "[cloth]\nks = 900.0\n").unwrap();
    std::fs::rename(&tmp, &lab).unwrap();
    assert_eq!(
        settle(&rx, DEBOUNCE),
        [WatchEvent::Changed("[cloth]\nks = 900.0\n".into())]
    );
}

#[test]
fn a_burst_of_writes_is_debounced_into_one_reload() {
    let dir = tempfile::tempdir().unwrap();
    let lab = dir.path().join("lab.toml");
    std::fs::write(&lab, "[cloth]\nks = 1.0\n").unwrap();
    let (_w, rx) = start(&lab, DEBOUNCE);
    for i in 2..=20 {
        // VS Code style: truncate, then write.
        std::fs::write(&lab, "").unwrap();
        std::fs::write(&lab, format!("[cloth]\nks = {i}.0\n")).unwrap();
    }
    assert_eq!(
        settle(&rx, DEBOUNCE),
        [WatchEvent::Changed("[cloth]\nks = 20.0\n".into())]
    );
}

#[test]
fn a_burst_longer_than_the_debounce_is_still_one_reload() {
    // Each write comes well inside the quiet period of the one before, but the burst lasts
    // twice the period: only a quiet period after the last write may report.
    let debounce = Duration::from_millis(1000);
    let dir = tempfile::tempdir().unwrap();
    let lab = dir.path().join("lab.toml");
    std::fs::write(&lab, "[cloth]\nks = 1.0\n").unwrap();
    let (_w, rx) = start(&lab, debounce);
    let begun = std::time::Instant::now();
    for i in 2..=21 {
        std::fs::write(&lab, format!("[cloth]\nks = {i}.0\n")).unwrap();
        std::thread::sleep(debounce / 10);
    }
    assert!(begun.elapsed() >= debounce * 2);
    assert_eq!(
        settle(&rx, debounce),
        [WatchEvent::Changed("[cloth]\nks = 21.0\n".into())]
    );
}

#[test]
fn an_emptied_file_is_not_reported() {
    let dir = tempfile::tempdir().unwrap();
    let lab = dir.path().join("lab.toml");
    std::fs::write(&lab, "[cloth]\nks = 1.0\n").unwrap();
    let (_w, rx) = start(&lab, DEBOUNCE);
    std::fs::write(&lab, "").unwrap();
    // Nothing within many debounce periods; then the real write arrives.
    assert!(rx.recv_timeout(DEBOUNCE * 5).is_err());
    std::fs::write(&lab, "[cloth]\nks = 2.0\n").unwrap();
    assert_eq!(
        settle(&rx, DEBOUNCE),
        [WatchEvent::Changed("[cloth]\nks = 2.0\n".into())]
    );
}

#[cfg(unix)]
#[test]
fn a_save_of_the_file_a_link_points_to_is_a_reload() {
    let dir = tempfile::tempdir().unwrap();
    let (labs, elsewhere) = (dir.path().join("labs"), dir.path().join("elsewhere"));
    std::fs::create_dir(&labs).unwrap();
    std::fs::create_dir(&elsewhere).unwrap();
    let real = elsewhere.join("real.toml");
    std::fs::write(&real, "[cloth]\nks = 5000.0\n").unwrap();
    let link = labs.join("lab.toml");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    let (_w, rx) = start(&link, DEBOUNCE);

    // an editor that opened the link saves the file it points to, by rename
    let tmp = elsewhere.join(".real.toml.swp");
    std::fs::write(&tmp, "[cloth]\nks = 800.0\n").unwrap();
    std::fs::rename(&tmp, &real).unwrap();
    assert_eq!(
        settle(&rx, DEBOUNCE),
        [WatchEvent::Changed("[cloth]\nks = 800.0\n".into())]
    );

    // and a write in place
    std::fs::write(&real, "[cloth]\nks = 900.0\n").unwrap();
    assert_eq!(
        settle(&rx, DEBOUNCE),
        [WatchEvent::Changed("[cloth]\nks = 900.0\n".into())]
    );
}
