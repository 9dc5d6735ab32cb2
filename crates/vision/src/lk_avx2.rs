//! The inner loops of Lucas–Kanade with AVX2: sampling a bilinear window, the structure sums of
//! a template, and the mismatch sums of one Gauss–Newton step.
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

use crate::lk::View;

/// Lanes of a vector.
const LANES: usize = 8;

/// Whether the CPU runs these kernels.
pub(crate) fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

/// `out[i · stride + j] = w0 r_i[j] + w1 r_i[j + 1] + w2 r_{i+1}[j] + w3 r_{i+1}[j + 1]`.
pub(crate) fn sample_window(
    source: &View,
    w: [f32; 4],
    side: usize,
    stride: usize,
    out: &mut [f32],
) {
    assert!(
        available()
            && stride.is_multiple_of(LANES)
            && source.holds(side + 1, stride + 1)
            && out.len() >= side * stride
    );
    // SAFETY: AVX2 is present and the lengths were checked above.
    unsafe { sample_window_avx2(source, w, side, stride, out) }
}

#[target_feature(enable = "avx2")]
unsafe fn sample_window_avx2(
    source: &View,
    w: [f32; 4],
    side: usize,
    stride: usize,
    out: &mut [f32],
) {
    let weights = w.map(|x| _mm256_set1_ps(x));
    let base = source.data.as_ptr();
    let target = out.as_mut_ptr();
    for i in 0..side {
        let row0 = source.origin + i * source.row_stride;
        let row1 = row0 + source.row_stride;
        for j in (0..stride).step_by(LANES) {
            // SAFETY: row1 + j + 1 + 8 ≤ origin + side·row_stride + stride + 1 ≤ data.len(), and
            // i·stride + j + 8 ≤ side·stride ≤ out.len() (checked by the caller).
            unsafe {
                let a = _mm256_loadu_ps(base.add(row0 + j));
                let b = _mm256_loadu_ps(base.add(row0 + j + 1));
                let c = _mm256_loadu_ps(base.add(row1 + j));
                let d = _mm256_loadu_ps(base.add(row1 + j + 1));
                _mm256_storeu_ps(target.add(i * stride + j), bilinear(weights, a, b, c, d));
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

/// Sums of eight lanes, in lane order.
#[target_feature(enable = "avx2")]
fn lane_sum(v: __m256) -> f32 {
    let mut lanes = [0.0f32; LANES];
    // SAFETY: the array holds eight f32.
    unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), v) };
    lanes.iter().sum()
}

/// `(Σ (m u)², Σ (m u)(m v), Σ (m v)²)` over `side` rows of `stride` samples, `m` the column
/// mask (1 inside the window, 0 on the padding).
pub(crate) fn structure_sums(
    u: &View,
    v: &View,
    mask: &[f32],
    side: usize,
    stride: usize,
) -> (f32, f32, f32) {
    assert!(
        available()
            && stride.is_multiple_of(LANES)
            && mask.len() >= stride
            && u.holds(side, stride)
            && v.holds(side, stride)
    );
    // SAFETY: AVX2 is present and the lengths were checked above.
    unsafe { structure_sums_avx2(u, v, mask, side, stride) }
}

#[target_feature(enable = "avx2")]
unsafe fn structure_sums_avx2(
    u: &View,
    v: &View,
    mask: &[f32],
    side: usize,
    stride: usize,
) -> (f32, f32, f32) {
    let (pu, pv, pm) = (u.data.as_ptr(), v.data.as_ptr(), mask.as_ptr());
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
            // SAFETY: origin + i·row_stride + j + 8 ≤ the views' lengths and j + 8 ≤ stride ≤
            // mask.len() (checked by the caller).
            let (a, b) = unsafe {
                let m = _mm256_loadu_ps(pm.add(j));
                (
                    _mm256_mul_ps(_mm256_loadu_ps(pu.add(u.origin + i * u.row_stride + j)), m),
                    _mm256_mul_ps(_mm256_loadu_ps(pv.add(v.origin + i * v.row_stride + j)), m),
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
    (lane_sum(s11), lane_sum(s12), lane_sum(s22))
}

/// `(Σ (J − I) m I_u, Σ (J − I) m I_v)`: `J` the bilinear window of `next`, `I`, `I_u`, `I_v`
/// the template's views, `m` the column mask.
pub(crate) fn mismatch(
    next: &View,
    w: [f32; 4],
    template: [&View; 3],
    mask: &[f32],
    side: usize,
    stride: usize,
) -> (f32, f32) {
    assert!(
        available()
            && stride.is_multiple_of(LANES)
            && mask.len() >= stride
            && next.holds(side + 1, stride + 1)
            && template.iter().all(|t| t.holds(side, stride))
    );
    // SAFETY: AVX2 is present and the lengths were checked above.
    unsafe { mismatch_avx2(next, w, template, mask, side, stride) }
}

#[target_feature(enable = "avx2")]
unsafe fn mismatch_avx2(
    next: &View,
    w: [f32; 4],
    [t, tu, tv]: [&View; 3],
    mask: &[f32],
    side: usize,
    stride: usize,
) -> (f32, f32) {
    let weights = w.map(|x| _mm256_set1_ps(x));
    let base = next.data.as_ptr();
    let (pt, pu, pv, pm) = (
        t.data.as_ptr(),
        tu.data.as_ptr(),
        tv.data.as_ptr(),
        mask.as_ptr(),
    );
    let (mut su, mut sv) = (_mm256_setzero_ps(), _mm256_setzero_ps());
    for i in 0..side {
        let row0 = next.origin + i * next.row_stride;
        let row1 = row0 + next.row_stride;
        let (mut ru, mut rv) = (_mm256_setzero_ps(), _mm256_setzero_ps());
        for j in (0..stride).step_by(LANES) {
            // SAFETY: as in `sample_window_avx2` for `next`; the template views hold side rows
            // of stride samples, the mask stride samples (checked by the caller).
            unsafe {
                let a = _mm256_loadu_ps(base.add(row0 + j));
                let b = _mm256_loadu_ps(base.add(row0 + j + 1));
                let c = _mm256_loadu_ps(base.add(row1 + j));
                let d = _mm256_loadu_ps(base.add(row1 + j + 1));
                let m = _mm256_loadu_ps(pm.add(j));
                let template = _mm256_loadu_ps(pt.add(t.origin + i * t.row_stride + j));
                let gu = _mm256_mul_ps(
                    _mm256_loadu_ps(pu.add(tu.origin + i * tu.row_stride + j)),
                    m,
                );
                let gv = _mm256_mul_ps(
                    _mm256_loadu_ps(pv.add(tv.origin + i * tv.row_stride + j)),
                    m,
                );
                let diff = _mm256_sub_ps(bilinear(weights, a, b, c, d), template);
                ru = _mm256_add_ps(ru, _mm256_mul_ps(diff, gu));
                rv = _mm256_add_ps(rv, _mm256_mul_ps(diff, gv));
            }
        }
        su = _mm256_add_ps(su, ru);
        sv = _mm256_add_ps(sv, rv);
    }
    (lane_sum(su), lane_sum(sv))
}

/// Scharr gradients of a window from its samples with a one-sample margin, in the portable
/// loop's order: `gu = s · ((3 (ur − ul) + 10 (mr − ml)) + 3 (dr − dl))`,
/// `gv = s · ((3 (dl − ul) + 10 (dc − uc)) + 3 (dr − ur))`.
pub(crate) fn gradient_windows(
    source: &View,
    side: usize,
    stride: usize,
    gu: &mut [f32],
    gv: &mut [f32],
) {
    assert!(
        available()
            && stride.is_multiple_of(LANES)
            && source.holds(side + 2, stride + 2)
            && gu.len() >= side * stride
            && gv.len() >= side * stride
    );
    // SAFETY: AVX2 is present and the lengths were checked above.
    unsafe { gradient_windows_avx2(source, side, stride, gu, gv) }
}

#[target_feature(enable = "avx2")]
unsafe fn gradient_windows_avx2(
    source: &View,
    side: usize,
    stride: usize,
    gu: &mut [f32],
    gv: &mut [f32],
) {
    let base = source.data.as_ptr();
    let (out_u, out_v) = (gu.as_mut_ptr(), gv.as_mut_ptr());
    let (three, ten, scale) = (
        _mm256_set1_ps(3.0),
        _mm256_set1_ps(10.0),
        _mm256_set1_ps(1.0 / 32.0),
    );
    for i in 0..side {
        let up = source.origin + i * source.row_stride;
        let (mid, down) = (up + source.row_stride, up + 2 * source.row_stride);
        for j in (0..stride).step_by(LANES) {
            // SAFETY: the last load ends at row i + 2, column j + 2 + 8 ≤ stride + 2, inside
            // the checked `side + 2` rows of `stride + 2`; the outputs hold side·stride.
            unsafe {
                let load = |k: usize| _mm256_loadu_ps(base.add(k));
                let (ul, ur, uc) = (load(up + j), load(up + j + 2), load(up + j + 1));
                let (ml, mr) = (load(mid + j), load(mid + j + 2));
                let (dl, dr, dc) = (load(down + j), load(down + j + 2), load(down + j + 1));
                let su = _mm256_add_ps(
                    _mm256_add_ps(
                        _mm256_mul_ps(three, _mm256_sub_ps(ur, ul)),
                        _mm256_mul_ps(ten, _mm256_sub_ps(mr, ml)),
                    ),
                    _mm256_mul_ps(three, _mm256_sub_ps(dr, dl)),
                );
                let sv = _mm256_add_ps(
                    _mm256_add_ps(
                        _mm256_mul_ps(three, _mm256_sub_ps(dl, ul)),
                        _mm256_mul_ps(ten, _mm256_sub_ps(dc, uc)),
                    ),
                    _mm256_mul_ps(three, _mm256_sub_ps(dr, ur)),
                );
                _mm256_storeu_ps(out_u.add(i * stride + j), _mm256_mul_ps(scale, su));
                _mm256_storeu_ps(out_v.add(i * stride + j), _mm256_mul_ps(scale, sv));
            }
        }
    }
}
