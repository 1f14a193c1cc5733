//! Parallel-or-not loops: rayon only where the work is large enough to pay for itself, and every
//! output element computed by exactly one call of the same closure, so results never depend on
//! the number of threads.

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

/// `(a(), b())`, `b` possibly on another worker: rayon's join. (A hand-off to a worker kept
/// spinning between steps measured 2–7 % faster on a quiet two-core machine and much slower on a
/// busy one, where the spinner competes for the core: docs/decisions.md, "Speed".)
pub use rayon::join;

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

/// Calls `f(k, &mut a[k], &mut b[k])` for every k (a and b have equal length).
pub fn zip2<A: Send, B: Send>(a: &mut [A], b: &mut [B], f: impl Fn(usize, &mut A, &mut B) + Sync) {
    assert_eq!(a.len(), b.len(), "zip2 over slices of one length");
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
