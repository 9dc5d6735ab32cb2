//! The two inner loops of Lucas–Kanade with AVX2: sampling a bilinear window, and the mismatch
//! sums of one Gauss–Newton step.
//!
//! Lane for lane the same arithmetic, in the same order, as the portable loops in `lk`
//! (products and sums left to right, per-lane partial sums per row, rows added in order, lanes
//! summed in order), with no fused multiply-add: both paths give identical results.
//!
//! `unsafe` here: the intrinsics need AVX2, which [`available`] checks at run time, and the
//! loads and stores use raw pointers; each function checks its slice lengths up front, so
//! every access lies inside them.

#![allow(unsafe_code)]

use std::arch::x86_64::{
    __m256, _mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_set1_ps, _mm256_setzero_ps,
    _mm256_storeu_ps, _mm256_sub_ps,
};

/// Lanes of a vector.
const LANES: usize = 8;

/// Whether the CPU runs these kernels.
pub(crate) fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

/// The samples a window reads, and their layout.
pub(crate) struct Taps<'a> {
    /// The plane or patch.
    pub data: &'a [f32],
    /// Index of the window's top-left sample.
    pub origin: usize,
    /// Distance between rows.
    pub row_stride: usize,
    /// Window rows.
    pub side: usize,
    /// Window row length, a multiple of 8 (padding included).
    pub stride: usize,
}

impl Taps<'_> {
    /// Whether every sample the window reads is in `data`.
    fn fits(&self) -> bool {
        self.stride.is_multiple_of(LANES)
            && self.origin + self.side * self.row_stride + self.stride < self.data.len()
    }
}

/// `out[i · stride + j] = w0 r_i[j] + w1 r_i[j + 1] + w2 r_{i+1}[j] + w3 r_{i+1}[j + 1]`.
pub(crate) fn sample_window(taps: &Taps, w: [f32; 4], out: &mut [f32]) {
    assert!(available() && taps.fits() && out.len() >= taps.side * taps.stride);
    // SAFETY: AVX2 is present and the lengths were checked above.
    unsafe { sample_window_avx2(taps, w, out) }
}

#[target_feature(enable = "avx2")]
unsafe fn sample_window_avx2(taps: &Taps, w: [f32; 4], out: &mut [f32]) {
    let weights = w.map(|x| _mm256_set1_ps(x));
    let base = taps.data.as_ptr();
    let target = out.as_mut_ptr();
    for i in 0..taps.side {
        let row0 = taps.origin + i * taps.row_stride;
        let row1 = row0 + taps.row_stride;
        for j in (0..taps.stride).step_by(LANES) {
            // SAFETY: row1 + j + 1 + 8 ≤ origin + side·row_stride + stride + 1 ≤ data.len(), and
            // i·stride + j + 8 ≤ side·stride ≤ out.len() (checked by the caller).
            unsafe {
                let a = _mm256_loadu_ps(base.add(row0 + j));
                let b = _mm256_loadu_ps(base.add(row0 + j + 1));
                let c = _mm256_loadu_ps(base.add(row1 + j));
                let d = _mm256_loadu_ps(base.add(row1 + j + 1));
                let value = bilinear(weights, a, b, c, d);
                _mm256_storeu_ps(target.add(i * taps.stride + j), value);
            }
        }
    }
}

/// `((w0 a + w1 b) + w2 c) + w3 d`, the portable loop's order.
#[target_feature(enable = "avx2")]
fn bilinear(w: [__m256; 4], a: __m256, b: __m256, c: __m256, d: __m256) -> __m256 {
    let ab = _mm256_add_ps(_mm256_mul_ps(w[0], a), _mm256_mul_ps(w[1], b));
    let abc = _mm256_add_ps(ab, _mm256_mul_ps(w[2], c));
    _mm256_add_ps(abc, _mm256_mul_ps(w[3], d))
}

/// `(Σ (J − I) I_u, Σ (J − I) I_v)` with the template and its gradients laid out as `out` of
/// [`sample_window`].
pub(crate) fn mismatch(
    taps: &Taps,
    w: [f32; 4],
    template: &[f32],
    template_u: &[f32],
    template_v: &[f32],
) -> (f32, f32) {
    let n = taps.side * taps.stride;
    assert!(
        available()
            && taps.fits()
            && template.len() >= n
            && template_u.len() >= n
            && template_v.len() >= n
    );
    // SAFETY: AVX2 is present and the lengths were checked above.
    unsafe { mismatch_avx2(taps, w, template, template_u, template_v) }
}

#[target_feature(enable = "avx2")]
unsafe fn mismatch_avx2(
    taps: &Taps,
    w: [f32; 4],
    template: &[f32],
    template_u: &[f32],
    template_v: &[f32],
) -> (f32, f32) {
    let weights = w.map(|x| _mm256_set1_ps(x));
    let base = taps.data.as_ptr();
    let (t, tu, tv) = (template.as_ptr(), template_u.as_ptr(), template_v.as_ptr());
    let (mut su, mut sv) = (_mm256_setzero_ps(), _mm256_setzero_ps());
    for i in 0..taps.side {
        let row0 = taps.origin + i * taps.row_stride;
        let row1 = row0 + taps.row_stride;
        let (mut ru, mut rv) = (_mm256_setzero_ps(), _mm256_setzero_ps());
        for j in (0..taps.stride).step_by(LANES) {
            let k = i * taps.stride + j;
            // SAFETY: as in `sample_window_avx2`; the templates hold side·stride samples.
            unsafe {
                let a = _mm256_loadu_ps(base.add(row0 + j));
                let b = _mm256_loadu_ps(base.add(row0 + j + 1));
                let c = _mm256_loadu_ps(base.add(row1 + j));
                let d = _mm256_loadu_ps(base.add(row1 + j + 1));
                let diff = _mm256_sub_ps(bilinear(weights, a, b, c, d), _mm256_loadu_ps(t.add(k)));
                ru = _mm256_add_ps(ru, _mm256_mul_ps(diff, _mm256_loadu_ps(tu.add(k))));
                rv = _mm256_add_ps(rv, _mm256_mul_ps(diff, _mm256_loadu_ps(tv.add(k))));
            }
        }
        su = _mm256_add_ps(su, ru);
        sv = _mm256_add_ps(sv, rv);
    }
    let (mut lanes_u, mut lanes_v) = ([0.0f32; LANES], [0.0f32; LANES]);
    // SAFETY: each array holds eight f32.
    unsafe {
        _mm256_storeu_ps(lanes_u.as_mut_ptr(), su);
        _mm256_storeu_ps(lanes_v.as_mut_ptr(), sv);
    }
    (lanes_u.iter().sum(), lanes_v.iter().sum())
}

/// `(Σ u², Σ u v, Σ v²)` over `side` rows of `stride` samples, in the portable loop's order.
pub(crate) fn structure_sums(u: &[f32], v: &[f32], side: usize, stride: usize) -> (f32, f32, f32) {
    assert!(
        available()
            && stride.is_multiple_of(LANES)
            && u.len() >= side * stride
            && v.len() >= side * stride
    );
    // SAFETY: AVX2 is present and the lengths were checked above.
    unsafe { structure_sums_avx2(u, v, side, stride) }
}

#[target_feature(enable = "avx2")]
unsafe fn structure_sums_avx2(u: &[f32], v: &[f32], side: usize, stride: usize) -> (f32, f32, f32) {
    let (pu, pv) = (u.as_ptr(), v.as_ptr());
    let (mut s11, mut s12, mut s22) = (
        _mm256_setzero_ps(),
        _mm256_setzero_ps(),
        _mm256_setzero_ps(),
    );
    for i in 0..side {
        let (mut r11, mut r12, mut r22) = (
            _mm256_setzero_ps(),
            _mm256_setzero_ps(),
            _mm256_setzero_ps(),
        );
        for j in (0..stride).step_by(LANES) {
            // SAFETY: i·stride + j + 8 ≤ side·stride ≤ both lengths.
            let (a, b) = unsafe {
                (
                    _mm256_loadu_ps(pu.add(i * stride + j)),
                    _mm256_loadu_ps(pv.add(i * stride + j)),
                )
            };
            r11 = _mm256_add_ps(r11, _mm256_mul_ps(a, a));
            r12 = _mm256_add_ps(r12, _mm256_mul_ps(a, b));
            r22 = _mm256_add_ps(r22, _mm256_mul_ps(b, b));
        }
        s11 = _mm256_add_ps(s11, r11);
        s12 = _mm256_add_ps(s12, r12);
        s22 = _mm256_add_ps(s22, r22);
    }
    let mut lanes = [[0.0f32; LANES]; 3];
    // SAFETY: each array holds eight f32.
    unsafe {
        _mm256_storeu_ps(lanes[0].as_mut_ptr(), s11);
        _mm256_storeu_ps(lanes[1].as_mut_ptr(), s12);
        _mm256_storeu_ps(lanes[2].as_mut_ptr(), s22);
    }
    let [l11, l12, l22] = lanes;
    (l11.iter().sum(), l12.iter().sum(), l22.iter().sum())
}
