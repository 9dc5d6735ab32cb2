//! Running plain loops on the CPU's widest vector unit.
//!
//! The hot loops (Lucas–Kanade windows, pyramids, the renderer's ray pass) are straight-line
//! float code that the compiler vectorises; compiled for the baseline x86-64 they use 4-lane
//! SSE2. [`with_wide_vectors`] runs a closure inlined into a function compiled for AVX2 when the
//! CPU has it (checked at run time), so the same code uses 8 lanes. Plain IEEE arithmetic gives
//! identical results on both paths (no fused multiply-add is enabled).
//!
//! This module is one of the workspace's two places with `unsafe`: calling a function compiled
//! for a CPU feature is unsafe, and sound only after checking the feature, which is done here.

#![allow(unsafe_code)]

/// Runs `f` compiled for AVX2 when the CPU has it, and as is otherwise.
#[inline(always)]
pub fn with_wide_vectors<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn run<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { run(f) };
        }
    }
    f()
}
