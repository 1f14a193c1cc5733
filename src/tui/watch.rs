//! Watching the lab file: the parent folder is watched (editors that save by rename end a watch
//! on the file itself), and for a symbolic link the folder of the file it points to as well;
//! events are filtered on the file names and debounced into one reload.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::{Duration, Instant};

use notify::event::{AccessKind, AccessMode, EventKind};
use notify::{Event, RecommendedWatcher, RecursiveMode, Watcher};

/// What the watcher tells the UI.
#[derive(Clone, Debug, PartialEq)]
pub enum WatchEvent {
    /// the file settled with this (non-empty) text
    Changed(String),
    /// the watcher itself failed (shown in the status line)
    Error(String),
}

/// Keeps the watch alive; dropping it stops watching (and ends the debouncing thread, whose
/// event channel closes with the watcher).
pub struct LabWatcher {
    _watcher: RecommendedWatcher,
}

impl LabWatcher {
    /// Watches `file`; once the file has had no change for `debounce` after a change, calls
    /// `send` once with its text. An empty or missing file (VS Code truncates before it writes; a
    /// rename-save briefly removes the name) is not reported: the next change will be. When
    /// `file` is a symbolic link, a save of the file it points to at the start counts too (an
    /// editor opening the link saves that file; clothlab's own saves replace it, keeping the
    /// link).
    ///
    /// The quiet period restarts at every change, however long the burst: a debouncer that
    /// expires each event `debounce` after it happened (notify-debouncer-full does) reports a
    /// burst longer than `debounce` in pieces, with a half-edited file among them.
    pub fn start(
        file: &Path,
        debounce: Duration,
        send: impl Fn(WatchEvent) + Send + 'static,
    ) -> Result<LabWatcher, String> {
        let file: PathBuf = std::path::absolute(file).map_err(|e| e.to_string())?;
        if file.file_name().is_none() {
            return Err(format!("{} is not a file", file.display()));
        }
        // the paths whose changes are the lab's: the name given, and what a link points to
        let mut paths = vec![file.clone()];
        let is_link = std::fs::symlink_metadata(&file).is_ok_and(|m| m.file_type().is_symlink());
        if let Some(target) = is_link.then(|| std::fs::canonicalize(&file).ok()).flatten() {
            paths.push(target);
        }
        let mut dirs: Vec<PathBuf> = paths
            .iter()
            .map(|p| {
                p.parent()
                    .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
            })
            .collect();
        dirs.dedup();
        // The text last reported (initially what is on disk): a touch or a rewrite with the same
        // bytes is no change.
        let last = std::fs::read_to_string(&file).unwrap_or_default();

        let (tx, rx) = mpsc::channel::<notify::Result<Event>>();
        let mut watcher = notify::recommended_watcher(move |res| {
            let _ = tx.send(res);
        })
        .map_err(|e| format!("cannot watch {}: {e}", dirs[0].display()))?;
        for dir in &dirs {
            watcher
                .watch(dir, RecursiveMode::NonRecursive)
                .map_err(|e| format!("cannot watch {}: {e}", dir.display()))?;
        }
        std::thread::Builder::new()
            .name("lab-watch".into())
            .spawn(move || {
                let names = paths
                    .iter()
                    .filter_map(|p| p.file_name())
                    .map(Into::into)
                    .collect();
                settle_and_report(rx, debounce, &paths[0], names, last, send)
            })
            .map_err(|e| format!("cannot start the lab watcher: {e}"))?;
        Ok(LabWatcher { _watcher: watcher })
    }
}

/// The debouncing loop: waits for a change to an entry named as one of `names` (the lab's, and
/// what it links to) in the watched folders, then for `debounce` without one, then reads the
/// lab `file`. Returns when the watcher is dropped.
fn settle_and_report(
    rx: mpsc::Receiver<notify::Result<Event>>,
    debounce: Duration,
    file: &Path,
    names: Vec<OsString>,
    mut last: String,
    send: impl Fn(WatchEvent),
) {
    // Whether a raw event may have changed the file (by name: some back ends report canonical
    // paths, not the folder as watched; an entry of the same name in the other folder only costs
    // a read that finds the text unchanged); watcher errors are reported as they come.
    let concerns = |res: &notify::Result<Event>| match res {
        Ok(ev) => {
            is_write(&ev.kind)
                && ev
                    .paths
                    .iter()
                    .any(|p| p.file_name().is_some_and(|n| names.iter().any(|m| m == n)))
        }
        Err(e) => {
            send(WatchEvent::Error(format!("watching the lab: {e}")));
            false
        }
    };
    loop {
        match rx.recv() {
            Ok(res) if concerns(&res) => {}
            Ok(_) => continue,
            Err(_) => return,
        }
        let mut quiet_from = Instant::now() + debounce;
        loop {
            let wait = quiet_from.saturating_duration_since(Instant::now());
            match rx.recv_timeout(wait) {
                Ok(res) if concerns(&res) => quiet_from = Instant::now() + debounce,
                // Events beside the file (and our own reads of it) do not restart the wait.
                Ok(_) => {}
                Err(RecvTimeoutError::Timeout) => break,
                Err(RecvTimeoutError::Disconnected) => return,
            }
        }
        match std::fs::read_to_string(file) {
            Ok(text) if !text.trim().is_empty() && text != last => {
                last = text.clone();
                send(WatchEvent::Changed(text));
            }
            _ => {}
        }
    }
}

/// Whether an event can have changed the file's content (creation, modification, removal,
/// rename, or closing after a write); reads and opens cannot.
fn is_write(kind: &EventKind) -> bool {
    match kind {
        EventKind::Access(AccessKind::Close(AccessMode::Write)) => true,
        EventKind::Access(_) => false,
        _ => true,
    }
}
