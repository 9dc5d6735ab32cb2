//! Running plain loops on the CPU's widest vector unit.
//!
//! The hot loops (Lucas–Kanade windows, pyramids, the renderer's ray pass) are straight-line
//! float code that the compiler vectorises; compiled for the baseline x86-64 they use 4-lane
//! SSE2. [`with_wide_vectors`] runs a closure inlined into a function compiled for AVX-512 or
//! AVX2, whichever is the widest the CPU has (checked at run time), so the same code uses 16 or
//! 8 lanes. Plain IEEE arithmetic gives identical results on every path: no fused multiply-add
//! is formed (Rust does not contract `a * b + c`), and float reductions are not reordered.
//!
//! [`with_vectors_up_to`] caps the width on the calling thread, so tests and benchmarks can run
//! the narrower paths on a CPU that has the wider ones and compare them.
//!
//! This module is one of the workspace's few places with `unsafe`: calling a function compiled
//! for a CPU feature is unsafe, and sound only after checking the feature, which is done here.

#![allow(unsafe_code)]

use std::cell::Cell;

/// The vector units the hot loops can be compiled for, narrowest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Vectors {
    /// The baseline target's (SSE2 on x86-64), with no run-time check.
    Portable,
    /// AVX2: 8 lanes of 32 bits.
    Avx2,
    /// AVX-512 F, BW, DQ and VL: 16 lanes of 32 bits.
    Avx512,
}

thread_local! {
    /// The widest unit this thread may use ([`with_vectors_up_to`]).
    static CAP: Cell<Vectors> = const { Cell::new(Vectors::Avx512) };
}

/// The widest unit the CPU has (worked out once per process: the hot loops ask per chunk).
pub fn widest_available() -> Vectors {
    static WIDEST: std::sync::OnceLock<Vectors> = std::sync::OnceLock::new();
    *WIDEST.get_or_init(detect_widest)
}

fn detect_widest() -> Vectors {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx512f") && has!("avx512bw") && has!("avx512dq") && has!("avx512vl") {
            return Vectors::Avx512;
        }
        if has!("avx2") {
            return Vectors::Avx2;
        }
    }
    Vectors::Portable
}

/// The widest unit this thread uses: the CPU's, unless [`with_vectors_up_to`] caps it.
pub fn widest() -> Vectors {
    widest_available().min(CAP.get())
}

/// Runs `f` with this thread's vector width capped at `cap` (restored afterwards, even if `f`
/// panics). The cap is per thread: work `f` hands to other threads (rayon) is not capped.
pub fn with_vectors_up_to<R>(cap: Vectors, f: impl FnOnce() -> R) -> R {
    struct Restore(Vectors);
    impl Drop for Restore {
        fn drop(&mut self) {
            CAP.set(self.0);
        }
    }
    let _restore = Restore(CAP.replace(cap));
    f()
}

/// Runs `f` compiled for the widest unit of [`widest`], and as is on the portable path.
#[inline(always)]
pub fn with_wide_vectors<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn run_avx2<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        #[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl")]
        fn run_avx512<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        match widest() {
            // SAFETY: `widest` reports only units the CPU has.
            Vectors::Avx512 => return unsafe { run_avx512(f) },
            // SAFETY: as above.
            Vectors::Avx2 => return unsafe { run_avx2(f) },
            Vectors::Portable => {}
        }
    }
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cap_narrows_and_is_restored_even_after_a_panic() {
        let cpu = widest_available();
        assert_eq!(widest(), cpu);
        with_vectors_up_to(Vectors::Portable, || {
            assert_eq!(widest(), Vectors::Portable);
            // A cap above the CPU's unit does not widen past it.
            with_vectors_up_to(Vectors::Avx512, || assert_eq!(widest(), cpu));
            assert_eq!(widest(), Vectors::Portable);
        });
        assert_eq!(widest(), cpu);
        let caught = std::panic::catch_unwind(|| {
            with_vectors_up_to(Vectors::Portable, || panic!("inside"));
        });
        assert!(caught.is_err());
        assert_eq!(widest(), cpu);
    }

    #[test]
    fn every_width_computes_the_same_floats() {
        // A loop the compiler vectorises, with products, sums, divides and conversions.
        let run = || {
            with_wide_vectors(|| {
                (0..1003)
                    .map(|k| {
                        let x = k as f32 * 0.37 - 91.0;
                        let y = (x * 1.7 + 0.3) / (x * x + 1.0);
                        (y * 1e4) as i32 as f32 + y.sqrt().min(3.0)
                    })
                    .collect::<Vec<f32>>()
            })
        };
        let widest = run();
        for cap in [Vectors::Portable, Vectors::Avx2] {
            let capped = with_vectors_up_to(cap, run);
            assert!(
                capped
                    .iter()
                    .zip(&widest)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{cap:?} differs"
            );
        }
    }
}
