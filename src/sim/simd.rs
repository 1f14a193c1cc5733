//! Hot loops compiled for the widest vector unit the CPU has, with the same results on every path.

/// Defines `fn $name` that runs its body compiled for the widest vector unit the CPU has
/// (AVX-512, AVX2, or baseline): the same IEEE operations in the same order, no FMA, so every
/// path gives the same bits. Slices come in as arguments so the compiler knows they do not alias.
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
            {
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has AVX-512F (checked above)
                    return unsafe { avx512($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2 (checked above)
                    return unsafe { avx2($($arg),*) };
                }
            }
            portable($($arg),*)
        }
    };
}

pub(crate) use widest_simd;

widest_simd! {
    /// `x[p], y[p], z[p] = src[p]` (each at least as long as `src`): the x/y/z copies the vector
    /// loops read.
    pub(crate) fn split_xyz(src: &[glam::DVec3], x: &mut [f64], y: &mut [f64], z: &mut [f64]) {
        let n = src.len();
        let (x, y, z) = (&mut x[..n], &mut y[..n], &mut z[..n]);
        for p in 0..n {
            (x[p], y[p], z[p]) = (src[p].x, src[p].y, src[p].z);
        }
    }
}
