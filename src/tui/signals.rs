//! SIGTERM, SIGHUP (the terminal closed; `tui::main_with` ends the same way on a closed terminal
//! when no SIGHUP comes) and SIGINT end the terminal lab as `q` does: the event loop finishes
//! what it is doing (a save is never cut short), the terminal is restored, and the process exits
//! 128 + the signal's number (143, 129, 130), as a shell reports a process killed by it. A
//! second signal while the first is not yet handled (the loop is stuck) restores the terminal
//! from the signal thread and exits at once.

use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::mpsc::Sender;
use std::sync::Arc;

use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
use signal_hook::iterator::Signals;

use crate::tui::event::Event;

/// The signals that end the lab.
pub const ENDING: [i32; 3] = [SIGTERM, SIGHUP, SIGINT];

/// The exit status after `signal`: 128 + its number, the shell's convention.
pub fn exit_status(signal: i32) -> u8 {
    (128 + signal).clamp(0, 255) as u8
}

/// Watches for the ending signals on its own thread for as long as the process runs.
pub struct SignalWatch {
    received: Arc<AtomicI32>,
}

impl SignalWatch {
    /// Installs the handlers; each first signal becomes `Event::Signal` on `tx`.
    pub fn start(tx: Sender<Event>) -> std::io::Result<SignalWatch> {
        let mut signals = Signals::new(ENDING)?;
        let received = Arc::new(AtomicI32::new(0));
        let seen = received.clone();
        std::thread::Builder::new()
            .name("clothlab-signals".into())
            .spawn(move || {
                for sig in signals.forever() {
                    if seen.swap(sig, Ordering::SeqCst) == 0 {
                        let _ = tx.send(Event::Signal(sig));
                    } else {
                        restore_terminal();
                        std::process::exit(exit_status(sig).into());
                    }
                }
            })?;
        Ok(SignalWatch { received })
    }

    /// The first ending signal received, if any.
    pub fn received(&self) -> Option<i32> {
        match self.received.load(Ordering::SeqCst) {
            0 => None,
            s => Some(s),
        }
    }
}

/// Puts the terminal back as the shell had it: raw mode off, main screen, cursor shown. Every
/// step is tried even when one before fails; on a hung-up terminal they all fail, harmlessly.
pub fn restore_terminal() {
    use crossterm::{cursor, execute, terminal};
    let _ = terminal::disable_raw_mode();
    let _ = execute!(
        std::io::stdout(),
        terminal::LeaveAlternateScreen,
        cursor::Show
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_statuses_follow_the_shell() {
        assert_eq!(exit_status(SIGTERM), 143);
        assert_eq!(exit_status(SIGHUP), 129);
        assert_eq!(exit_status(SIGINT), 130);
    }
}
