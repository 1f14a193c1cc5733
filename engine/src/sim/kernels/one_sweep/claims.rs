//! Which thread sweeps which region of a split single sweep: the stripes handed out longest
//! first (by the last run's times), each band as soon as the stripes it joins are swept, so two
//! threads share one pass with one hand-off and no barrier between stripes and bands. Which
//! thread takes a region never changes the result: regions swept at once share no point.

use std::cmp::Reverse;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// One split run's hand-out of regions, reset before each run ([`Claims::reset`]).
#[derive(Debug, Default)]
pub(super) struct Claims {
    /// the stripes in the order they are handed out
    order: Vec<usize>,
    /// how many of `order` have been handed out
    next: AtomicUsize,
    /// per stripe: swept, set with Release after its writes, so a band's Acquire sees them
    done: Vec<AtomicBool>,
    /// per band: the stripes whose points it may join (their ranges overlap its range)
    deps: Vec<Vec<usize>>,
    /// per band: whether a thread has taken it
    taken: Vec<AtomicBool>,
}

impl Clone for Claims {
    /// The same regions, nothing handed out.
    fn clone(&self) -> Self {
        Claims {
            order: self.order.clone(),
            next: AtomicUsize::new(0),
            done: self.done.iter().map(|_| AtomicBool::new(false)).collect(),
            deps: self.deps.clone(),
            taken: self.taken.iter().map(|_| AtomicBool::new(false)).collect(),
        }
    }
}

/// Spins before a thread waiting for a band yields its core (on a busy host the thread it
/// waits for may be the one that needs it).
const SPINS: u32 = 64;

impl Claims {
    /// The hand-out of stripes whose points are the ranges `stripes`, and of bands whose points
    /// are the ranges `bands` (an empty range: no points, ready at once).
    pub(super) fn new(stripes: &[Range<usize>], bands: &[Range<usize>]) -> Self {
        let overlaps = |a: &Range<usize>, b: &Range<usize>| a.start < b.end && b.start < a.end;
        let deps = bands
            .iter()
            .map(|band| {
                (0..stripes.len())
                    .filter(|&s| overlaps(&stripes[s], band))
                    .collect()
            })
            .collect();
        Claims {
            order: (0..stripes.len()).collect(),
            next: AtomicUsize::new(0),
            done: stripes.iter().map(|_| AtomicBool::new(false)).collect(),
            deps,
            taken: bands.iter().map(|_| AtomicBool::new(false)).collect(),
        }
    }

    /// Nothing handed out, the stripes to be handed out longest first by `nanos` (the last
    /// run's time of each; ties in stripe order).
    pub(super) fn reset(&mut self, nanos: impl Fn(usize) -> u64) {
        self.order.sort_by_key(|&s| (Reverse(nanos(s)), s));
        *self.next.get_mut() = 0;
        for flag in self.done.iter_mut().chain(&mut self.taken) {
            *flag.get_mut() = false;
        }
    }

    /// A stripe no thread has taken yet, now the caller's; None once all are taken.
    pub(super) fn next_stripe(&self) -> Option<usize> {
        let i = self.next.fetch_add(1, Ordering::Relaxed);
        self.order.get(i).copied()
    }

    /// Stripe `s`, taken by the caller, is swept: its writes are visible to whoever sees this.
    pub(super) fn finish_stripe(&self, s: usize) {
        self.done[s].store(true, Ordering::Release);
    }

    /// A band no thread has taken whose stripes are all swept, now the caller's, waiting for
    /// one while some are left; None once all are taken.
    pub(super) fn next_band(&self) -> Option<usize> {
        let mut spins = 0;
        loop {
            let mut left = false;
            for (b, taken) in self.taken.iter().enumerate() {
                if taken.load(Ordering::Relaxed) {
                    continue;
                }
                left = true;
                let ready = self.deps[b]
                    .iter()
                    .all(|&s| self.done[s].load(Ordering::Acquire));
                if ready && !taken.swap(true, Ordering::Relaxed) {
                    return Some(b);
                }
            }
            if !left {
                return None;
            }
            spins += 1;
            if spins < SPINS {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three stripes of 10 points, and the two bands between them.
    fn three() -> Claims {
        Claims::new(&[0..10, 10..20, 20..30], &[8..12, 18..22])
    }

    #[test]
    fn stripes_go_out_longest_first_each_once() {
        let mut c = three();
        c.reset(|s| [5, 9, 5][s]);
        let got: Vec<usize> = std::iter::from_fn(|| c.next_stripe()).collect();
        assert_eq!(got, [1, 0, 2], "longest first, ties in stripe order");
        c.reset(|_| 0);
        let got: Vec<usize> = std::iter::from_fn(|| c.next_stripe()).collect();
        assert_eq!(got, [0, 1, 2]);
    }

    #[test]
    fn a_band_goes_out_once_its_stripes_are_swept() {
        let mut c = three();
        assert_eq!(c.deps, [vec![0, 1], vec![1, 2]]);
        c.reset(|_| 0);
        for s in [0, 1] {
            c.finish_stripe(s);
        }
        // band 1 waits for stripe 2, so the only band out is 0
        assert_eq!(c.next_band(), Some(0));
        c.finish_stripe(2);
        assert_eq!(c.next_band(), Some(1));
        assert_eq!(c.next_band(), None);
        // a reset hands everything out again, a clone nothing
        let copy = c.clone();
        c.reset(|_| 0);
        assert_eq!(c.next_stripe(), Some(0));
        assert_eq!(copy.next_stripe(), Some(0));
        assert!(!copy.done.iter().any(|d| d.load(Ordering::Relaxed)));
    }

    #[test]
    fn two_threads_share_every_region_once() {
        let mut c = Claims::new(&[0..10, 10..20, 20..30, 30..40], &[8..12, 18..22, 28..32]);
        for round in 0..200u64 {
            c.reset(|s| (s as u64 * 7 + round) % 5);
            let done_before: Vec<AtomicBool> = (0..3).map(|_| AtomicBool::new(false)).collect();
            let work = || {
                let (mut stripes, mut bands) = (Vec::new(), Vec::new());
                while let Some(s) = c.next_stripe() {
                    stripes.push(s);
                    c.finish_stripe(s);
                }
                while let Some(b) = c.next_band() {
                    // every stripe the band joins was swept before it went out
                    let ready = c.deps[b].iter().all(|&s| c.done[s].load(Ordering::Acquire));
                    done_before[b].store(ready, Ordering::Relaxed);
                    bands.push(b);
                }
                (stripes, bands)
            };
            let ((mut s0, mut b0), (s1, b1)) =
                crate::sim::par::with_threads(2, || rayon::join(work, work)).unwrap();
            s0.extend(s1);
            b0.extend(b1);
            s0.sort();
            b0.sort();
            assert_eq!((s0, b0), (vec![0, 1, 2, 3], vec![0, 1, 2]));
            assert!(done_before.iter().all(|d| d.load(Ordering::Relaxed)));
        }
    }
}
