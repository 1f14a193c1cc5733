//! The UI's one event channel: keys and resizes from the terminal, settled file changes from the
//! watcher, "a frame is ready" from the simulation thread, and the signals that end the lab.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Sender;
use std::sync::Arc;
use std::time::Duration;

use crossterm::event::{self as ct, KeyEvent};

use crate::tui::watch::WatchEvent;

#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    Key(KeyEvent),
    Resize,
    LabFile(WatchEvent),
    /// the simulation thread published a snapshot
    FrameReady,
    /// SIGTERM, SIGHUP or SIGINT: end as `q` does (`signals`)
    Signal(i32),
}

/// Reads terminal input on its own thread until `stop` is set or the receiver is gone.
pub fn spawn_input(tx: Sender<Event>, stop: Arc<AtomicBool>) {
    std::thread::Builder::new()
        .name("clothlab-input".into())
        .spawn(move || loop {
            // Poll with a timeout so the thread notices `stop` and ends.
            if stop.load(Ordering::Relaxed) {
                return;
            }
            match ct::poll(Duration::from_millis(100)) {
                Ok(true) => {
                    let ev = match ct::read() {
                        Ok(ct::Event::Key(k)) => Event::Key(k),
                        Ok(ct::Event::Resize(..)) => Event::Resize,
                        Ok(_) => continue,
                        Err(_) => return,
                    };
                    if tx.send(ev).is_err() {
                        return;
                    }
                }
                Ok(false) => {}
                Err(_) => return,
            }
        })
        .expect("spawn input thread");
}
