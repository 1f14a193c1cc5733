//! A pane's background thread as the UI sees it: the news it has sent, taken once per frame
//! without waiting, and a thread that ended without its last word told as a failure.

use std::sync::mpsc::{Receiver, TryRecvError};

/// What a piece of news was to the pane that took it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Taken {
    /// more may follow
    More,
    /// the thread's result (or failure): the channel is closed after it
    Last,
}

/// Hands each piece of news waiting on `rx` to `take`, in order, and returns when none is left;
/// after the last one (`take` says so) or once the thread is gone, `rx` becomes None. Whether
/// the thread is gone without its last word (a bug in it: its panic is on stderr).
#[must_use = "a thread gone without its last word is the pane's to tell"]
pub fn take_news<N>(rx: &mut Option<Receiver<N>>, mut take: impl FnMut(N) -> Taken) -> bool {
    while let Some(r) = rx.as_ref() {
        match r.try_recv() {
            Ok(news) => {
                if take(news) == Taken::Last {
                    *rx = None;
                }
            }
            Err(TryRecvError::Empty) => return false,
            Err(TryRecvError::Disconnected) => {
                *rx = None;
                return true;
            }
        }
    }
    false
}

/// What a pane shows when its thread `what` is gone without a result.
pub fn lost(what: &str) -> String {
    format!("the {what} thread stopped without a result (a bug: see stderr)")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn news_is_taken_in_order_until_the_last_and_a_lost_thread_is_told() {
        let (tx, rx) = std::sync::mpsc::channel();
        let mut rx = Some(rx);
        for n in [1, 2, 3, 0, 9] {
            tx.send(n).unwrap();
        }
        let mut got = Vec::new();
        let last = |n: i32| if n == 0 { Taken::Last } else { Taken::More };
        let gone = take_news(&mut rx, |n| {
            got.push(n);
            last(n)
        });
        assert_eq!(got, [1, 2, 3, 0], "nothing after the last");
        assert!(!gone && rx.is_none());

        let (tx, rx) = std::sync::mpsc::channel::<i32>();
        let mut rx = Some(rx);
        assert!(!take_news(&mut rx, |_| Taken::More));
        assert!(rx.is_some(), "no news yet: still listening");
        drop(tx);
        assert!(
            take_news(&mut rx, |_| Taken::More),
            "gone without its last word"
        );
        assert!(rx.is_none());
    }
}
