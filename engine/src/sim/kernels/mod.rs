//! The engine's one unsafe boundary: every `std::arch` intrinsic, `#[target_feature]` function
//! and raw-pointer access of the simulator lives under this folder, behind safe functions that
//! check what they rely on, so they are sound for any input.
//!
//! One vector level runs per process: the widest the CPU has, or the one `CLOTHLAB_SIMD` forces
//! (`portable`, `avx2`, `avx512`), so every path can be run and tested on a machine that has it.

pub mod hash;
pub mod integrate_rows;
pub mod level;
pub mod near;
pub mod one_sweep;
pub mod plane;
pub mod provot;
pub mod spring_rows;
pub mod sums;
pub mod sweep;
pub mod vector;
pub mod wind_rows;

pub use level::{level, vector_unit, Level};

/// The loop counter of the engine's hot loops, `start..end` by one: the dev profile builds the
/// engine at opt-level 1, where rustc links core's `Range<usize>::next` from a dependency's
/// unoptimized copy (generics are shared below opt-level 2) and calls it out of line on every
/// trip (docs/decisions.md); this type is the engine's own, so it is inlined. Release builds
/// compile both to the same loop.
#[derive(Clone, Debug)]
pub struct Counter {
    next: usize,
    end: usize,
}

impl Iterator for Counter {
    type Item = usize;
    #[inline(always)]
    fn next(&mut self) -> Option<usize> {
        if self.next < self.end {
            let i = self.next;
            // below `end`, so no overflow
            self.next = i + 1;
            Some(i)
        } else {
            None
        }
    }
    #[inline(always)]
    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = self.end.saturating_sub(self.next);
        (n, Some(n))
    }
}

/// `0..end` as a [`Counter`].
#[inline(always)]
pub fn upto(end: usize) -> Counter {
    Counter { next: 0, end }
}

/// `start..end` as a [`Counter`].
#[inline(always)]
pub fn span(start: usize, end: usize) -> Counter {
    Counter { next: start, end }
}

/// Defines `fn $name` that runs its body compiled for the process's vector [`level`] (AVX-512,
/// AVX2, or baseline): the same IEEE operations in the same order, no FMA, so every level gives
/// the same bits. Slices come in as arguments so the compiler knows they do not alias.
macro_rules! widest_simd {
    ($(#[$doc:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block) => {
        $(#[$doc])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn portable($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f")]
            unsafe fn avx512($($arg: $ty),*) $(-> $ret)? {
                portable($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            unsafe fn avx2($($arg: $ty),*) $(-> $ret)? {
                portable($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            match $crate::sim::kernels::level() {
                // SAFETY: the level is one the CPU has (`Level::supported`)
                $crate::sim::kernels::Level::Avx512 => return unsafe { avx512($($arg),*) },
                // SAFETY: as above
                $crate::sim::kernels::Level::Avx2 => return unsafe { avx2($($arg),*) },
                $crate::sim::kernels::Level::Portable => {}
            }
            portable($($arg),*)
        }
    };
}

pub(crate) use widest_simd;
