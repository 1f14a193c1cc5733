//! Watching the lab file: the parent folder is watched (editors that save by rename end a watch
//! on the file itself), events are filtered on the file name and debounced into one reload.

use std::path::{Path, PathBuf};
use std::time::Duration;

use notify_debouncer_full::notify::event::{AccessKind, AccessMode, EventKind};
use notify_debouncer_full::notify::{RecommendedWatcher, RecursiveMode};
use notify_debouncer_full::{new_debouncer, DebounceEventResult, Debouncer, RecommendedCache};

/// What the watcher tells the UI.
#[derive(Clone, Debug, PartialEq)]
pub enum WatchEvent {
    /// the file settled with this (non-empty) text
    Changed(String),
    /// the watcher itself failed (shown in the status line)
    Error(String),
}

/// Keeps the watch alive; dropping it stops watching.
pub struct LabWatcher {
    _debouncer: Debouncer<RecommendedWatcher, RecommendedCache>,
}

impl LabWatcher {
    /// Watches `file`; after each quiet period of `debounce` following changes to it, calls
    /// `send` once with the file's text. An empty or missing file (VS Code truncates before it
    /// writes; a rename-save briefly removes the name) is not reported: the next event will be.
    pub fn start(
        file: &Path,
        debounce: Duration,
        send: impl Fn(WatchEvent) + Send + 'static,
    ) -> Result<LabWatcher, String> {
        let file: PathBuf = std::path::absolute(file).map_err(|e| e.to_string())?;
        let name = file
            .file_name()
            .ok_or_else(|| format!("{} is not a file", file.display()))?
            .to_os_string();
        let dir = file
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        let target = file.clone();
        // The text last reported (initially what is on disk): a touch or a rewrite with the same
        // bytes is no change.
        let mut last = std::fs::read_to_string(&file).unwrap_or_default();
        let mut debouncer =
            new_debouncer(debounce, None, move |res: DebounceEventResult| match res {
                Ok(events) => {
                    // Our own read of the file raises open/close events: only writes count.
                    let ours = events.iter().any(|ev| {
                        is_write(&ev.kind) && ev.paths.iter().any(|p| p.file_name() == Some(&name))
                    });
                    if !ours {
                        return;
                    }
                    match std::fs::read_to_string(&target) {
                        Ok(text) if !text.trim().is_empty() && text != last => {
                            last = text.clone();
                            send(WatchEvent::Changed(text));
                        }
                        _ => {}
                    }
                }
                Err(errors) => {
                    let msg = errors
                        .iter()
                        .map(|e| e.to_string())
                        .collect::<Vec<_>>()
                        .join("; ");
                    send(WatchEvent::Error(format!("watching the lab: {msg}")));
                }
            })
            .map_err(|e| format!("cannot watch {}: {e}", dir.display()))?;
        debouncer
            .watch(&dir, RecursiveMode::NonRecursive)
            .map_err(|e| format!("cannot watch {}: {e}", dir.display()))?;
        Ok(LabWatcher {
            _debouncer: debouncer,
        })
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
