//! Parallel-or-not loops: rayon only where the work is large enough to pay for itself, and every
//! output element computed by exactly one call of the same closure, so results never depend on
//! the number of threads.

use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use rayon::prelude::*;

/// Below this many elements a loop runs on the calling thread: at 32 × 32 points rayon's
/// scheduling costs more than the work.
pub const PAR_MIN_LEN: usize = 4096;

/// Elements per rayon task.
const CHUNK: usize = 1024;

/// Runs `f` on a rayon pool of exactly `threads` threads (at least one): what `--threads` means,
/// and how the 1-vs-2-thread tests pin a thread count.
pub fn with_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> Result<T, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| format!("cannot start {threads} worker threads: {e}"))?;
    Ok(pool.install(f))
}

/// How long a [`keep_warm`] spinner looks for work in vain before it stops: far longer than any
/// step's serial part (a 256² step takes ~2 ms), so a step with parallel stages keeps it; a
/// 50 × 50 CS184 scene, below every parallel threshold, loses it after its first few steps. On
/// this session's AMD EPYC a spinner beside such a step cost it up to 12 % (docs/speed.md,
/// session 8), likely through a shared physical core.
pub const GIVE_UP: Duration = Duration::from_millis(50);

thread_local! {
    /// Whether this thread is inside [`keep_warm`] (as the caller or as a spinning worker).
    static WARM: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f` on the calling rayon worker while every other worker of its pool spins, taking any
/// work `f` offers at once, instead of going to sleep between parallel loops.
///
/// Why: a step is a few parallel loops with serial work between them (statistics, the Provot
/// sweeps, the run loop). Rayon puts an idle worker to sleep after a few tens of microseconds,
/// and waking it costs a wake-up of its virtual CPU: on this VM 5–230 µs, often longer than the
/// half of the work it was woken for, and then the caller does both halves itself (measured on
/// warp_bench 128², two threads: from 0 to a third of the steps' second halves run on the
/// calling thread, wall time 0.55–1.08 s for the same 2,000 steps). A spinning worker burns its
/// core for as long as `f` runs, as OpenMP's default wait policy does; so call this around a
/// batch of steps, not around a session that waits on a user. Which thread computes what is
/// unchanged, so results are the same bits.
///
/// A worker that has found no pool work for [`GIVE_UP`] stops spinning and sleeps as rayon's
/// workers do: a step with no parallel stage then runs without a second core busy beside it.
///
/// Runs `f` plainly when the caller is not a rayon worker, the pool has one thread, or a
/// `keep_warm` is already running on this thread.
pub fn keep_warm<T>(f: impl FnOnce() -> T) -> T {
    keep_warm_counted(Arc::default(), f)
}

/// [`keep_warm`], counting in `spinning` the workers spinning for it at the moment.
fn keep_warm_counted<T>(spinning: Arc<AtomicUsize>, f: impl FnOnce() -> T) -> T {
    let Some(me) = rayon::current_thread_index() else {
        return f();
    };
    if rayon::current_num_threads() < 2 || WARM.get() {
        return f();
    }
    /// Stops the spinners and clears the caller's flag, also when `f` panics.
    struct Warm(Arc<AtomicBool>);
    impl Drop for Warm {
        fn drop(&mut self) {
            self.0.store(true, Ordering::Release);
            WARM.set(false);
        }
    }
    let stop = Arc::new(AtomicBool::new(false));
    let spinners = Arc::clone(&stop);
    rayon::spawn_broadcast(move |ctx| {
        // The caller's own copy, and a worker already spinning for someone, do nothing.
        if ctx.index() == me || WARM.get() {
            return;
        }
        WARM.set(true);
        spinning.fetch_add(1, Ordering::Relaxed);
        // when the last pool work this spinner ran (or its start)
        let mut busy = Instant::now();
        let mut polls = 0u32;
        while !spinners.load(Ordering::Acquire) {
            if rayon::yield_now() == Some(rayon::Yield::Executed) {
                busy = Instant::now();
                continue;
            }
            std::hint::spin_loop();
            polls = polls.wrapping_add(1);
            // the clock every 64 idle polls: cheap next to a poll
            if polls % 64 == 0 && busy.elapsed() > GIVE_UP {
                break;
            }
        }
        spinning.fetch_sub(1, Ordering::Relaxed);
        WARM.set(false);
    });
    WARM.set(true);
    let _warm = Warm(stop);
    f()
}

/// Whether a loop over `len` elements should use rayon.
pub fn worth_it(len: usize) -> bool {
    len >= PAR_MIN_LEN && rayon::current_num_threads() > 1
}

/// `out[k] = f(start + k)` for every k.
pub fn fill<T: Send>(out: &mut [T], start: usize, f: impl Fn(usize) -> T + Sync) {
    if worth_it(out.len()) {
        out.par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(c, chunk)| {
                let base = start + c * CHUNK;
                for (k, o) in chunk.iter_mut().enumerate() {
                    *o = f(base + k);
                }
            });
    } else {
        for (k, o) in out.iter_mut().enumerate() {
            *o = f(start + k);
        }
    }
}

/// [`fill`] for costly elements: parallel from `min_len` elements on, in about four tasks per
/// thread so uneven elements (a point in a fold has many neighbours) still balance.
pub fn fill_heavy<T: Send>(
    out: &mut [T],
    start: usize,
    min_len: usize,
    f: impl Fn(usize) -> T + Sync,
) {
    let threads = rayon::current_num_threads();
    if out.len() >= min_len && threads > 1 {
        let chunk = out.len().div_ceil(4 * threads).clamp(64, CHUNK);
        out.par_chunks_mut(chunk).enumerate().for_each(|(c, ch)| {
            let base = start + c * chunk;
            for (k, o) in ch.iter_mut().enumerate() {
                *o = f(base + k);
            }
        });
    } else {
        for (k, o) in out.iter_mut().enumerate() {
            *o = f(start + k);
        }
    }
}

/// Calls `f(k, &mut a[k], &mut b[k])` for every k (a and b have equal length).
pub fn zip2<A: Send, B: Send>(a: &mut [A], b: &mut [B], f: impl Fn(usize, &mut A, &mut B) + Sync) {
    debug_assert_eq!(a.len(), b.len());
    if worth_it(a.len()) {
        a.par_chunks_mut(CHUNK)
            .zip(b.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (ca, cb))| {
                for (k, (x, y)) in ca.iter_mut().zip(cb.iter_mut()).enumerate() {
                    f(c * CHUNK + k, x, y);
                }
            });
    } else {
        for (k, (x, y)) in a.iter_mut().zip(b.iter_mut()).enumerate() {
            f(k, x, y);
        }
    }
}

/// Calls `f(k, &mut a[k])` for every k.
pub fn fill_in_place<A: Send>(a: &mut [A], f: impl Fn(usize, &mut A) + Sync) {
    if worth_it(a.len()) {
        a.par_chunks_mut(CHUNK).enumerate().for_each(|(c, ca)| {
            for (k, x) in ca.iter_mut().enumerate() {
                f(c * CHUNK + k, x);
            }
        });
    } else {
        for (k, x) in a.iter_mut().enumerate() {
            f(k, x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Waits up to 10 s for `spinning` to read `n` (the spinners start and stop asynchronously).
    fn becomes(spinning: &AtomicUsize, n: usize) -> bool {
        let until = Instant::now() + Duration::from_secs(10);
        while Instant::now() < until {
            if spinning.load(Ordering::Relaxed) == n {
                return true;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        false
    }

    #[test]
    fn keep_warm_spins_the_other_workers_while_it_runs_and_stops_them_after() {
        // a counter of its own, so other tests' spinners are not counted
        let spinning = Arc::new(AtomicUsize::new(0));
        let counter = || Arc::clone(&spinning);
        // outside a pool and on one thread it only runs f
        assert_eq!(keep_warm_counted(counter(), || 7), 7);
        assert_eq!(
            with_threads(1, || keep_warm_counted(counter(), || 8)).unwrap(),
            8
        );
        assert_eq!(spinning.load(Ordering::Relaxed), 0);

        with_threads(3, || {
            let (seen, nested) = keep_warm_counted(counter(), || {
                // offering work all along, so neither spinner gives up while the other starts
                let until = Instant::now() + Duration::from_secs(10);
                while spinning.load(Ordering::Relaxed) != 2 && Instant::now() < until {
                    let _: u64 = (0..1000u64).into_par_iter().sum();
                }
                let seen = spinning.load(Ordering::Relaxed) == 2;
                // the spinners take the work it offers, and a nested call runs plainly
                let sum: u64 = (0..10_000u64).into_par_iter().sum();
                (seen, keep_warm_counted(counter(), || sum))
            });
            assert!(seen, "the two other workers spin while f runs");
            assert_eq!(nested, 49_995_000);
            assert!(becomes(&spinning, 0), "and stop when it returns");

            let panicked =
                std::panic::catch_unwind(|| keep_warm_counted(counter(), || panic!("in f")));
            assert!(panicked.is_err());
            assert!(becomes(&spinning, 0), "a panic in f stops them too");
            assert_eq!(
                keep_warm_counted(counter(), || 9),
                9,
                "and the pool still works"
            );
        })
        .unwrap();
    }

    #[test]
    fn a_spinner_that_finds_no_work_gives_up_and_the_pool_still_runs_parallel_work() {
        let spinning = Arc::new(AtomicUsize::new(0));
        with_threads(2, || {
            keep_warm_counted(Arc::clone(&spinning), || {
                // work on offer until the other worker is seen spinning, then none: it stops
                let until = Instant::now() + Duration::from_secs(10);
                while spinning.load(Ordering::Relaxed) != 1 && Instant::now() < until {
                    let _: u64 = (0..1000u64).into_par_iter().sum();
                }
                assert_eq!(
                    spinning.load(Ordering::Relaxed),
                    1,
                    "the other worker spins"
                );
                assert!(becomes(&spinning, 0), "the idle spinner gave up");
                // and parallel work still gets done (by a woken worker)
                let sum: u64 = (0..10_000u64).into_par_iter().sum();
                assert_eq!(sum, 49_995_000);
            });
        })
        .unwrap();
        assert_eq!(spinning.load(Ordering::Relaxed), 0);
    }
}
