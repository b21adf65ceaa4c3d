//! Runtime choice of the instruction set for the vectorised inner loops.
//!
//! A hot loop is written once, as plain Rust in an `#[inline(always)]` function, and compiled
//! twice: for baseline x86-64 (SSE2, 4 `f32` lanes) and inside a wrapper with
//! `#[target_feature(enable = "avx2")]` (8 lanes), which [`avx2`] selects at run time. The
//! loops use only element-wise additions, subtractions, multiplications, square roots and
//! comparisons in the order the source writes them, and FMA is not enabled, so both
//! variants round every operation the same way and give bit-identical results; the AVX2
//! one executes about half the instructions.

/// Whether the processor supports AVX2 (always `false` off x86-64). The detection result is
/// cached by the standard library, so this is a load and a test.
#[inline]
pub(crate) fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Defines `$name`, which runs the `#[inline(always)]` function `$body` compiled for AVX2
/// when the processor has it, and for the baseline otherwise (see the module documentation).
macro_rules! dispatch_avx2 {
    ($(#[$doc:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) => $body:ident) => {
        $(#[$doc])*
        $vis fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                fn with_avx2($($arg: $ty),*) {
                    $body($($arg),*)
                }
                if $crate::simd::avx2() {
                    // SAFETY: the processor supports AVX2 (checked just above), the only
                    // requirement of calling a `target_feature` function.
                    return unsafe { with_avx2($($arg),*) };
                }
            }
            $body($($arg),*)
        }
    };
}
pub(crate) use dispatch_avx2;
