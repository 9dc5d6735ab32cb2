//! Trilinear sampling of eight lanes at once with AVX2, the renderer's hot loop.
//!
//! Lane for lane the same integer arithmetic as the scalar [`MipTexture::trilinear`], so both
//! paths give identical texels (a test holds them to it). The packed-channel lerps run on 16-bit
//! lanes: with 8-bit channels and weights ≤ 256 no 16-bit lane overflows, so this is the scalar
//! 32-bit arithmetic without its (absent) carries.
//!
//! Texels are fetched with gathers, or, when a group's sixteen lie in one run of 16 texels (a
//! camera whose image rows run along the texture's rows), with two loads and permutes: the same
//! texels with less latency ([`Kernel::pairs`]).
//!
//! One of the workspace's few places with unsafe code (with `vision::simd` and `vision::lk_avx2`): the intrinsics need AVX2, which [`available`]
//! checks at run time, and the gathers read memory through raw pointers. Every gathered index
//! is in bounds by construction; see [`Kernel::bilinear`].

#![allow(unsafe_code)]

use std::arch::x86_64::{
    __m256, __m256i, _mm256_add_epi16, _mm256_add_epi32, _mm256_and_si256, _mm256_blendv_epi8,
    _mm256_cmpgt_epi32, _mm256_cvttps_epi32, _mm256_extract_epi32, _mm256_i32gather_epi32,
    _mm256_loadu_ps, _mm256_loadu_si256, _mm256_max_epi32, _mm256_max_ps, _mm256_min_epi32,
    _mm256_min_ps, _mm256_mul_ps, _mm256_mullo_epi16, _mm256_mullo_epi32, _mm256_or_si256,
    _mm256_permutevar8x32_epi32, _mm256_set1_epi32, _mm256_set1_ps, _mm256_slli_epi32,
    _mm256_srai_epi32, _mm256_srav_epi32, _mm256_srli_epi16, _mm256_srli_epi32, _mm256_srlv_epi32,
    _mm256_storeu_si256, _mm256_sub_epi32, _mm256_testz_si256,
};

use super::{COORDINATE_LIMIT, FRACTION_BITS, LOD_LIMIT, MAX_LEVELS, MipTexture, ONE, RunSearch};

/// Texels in the two vectors a run's texels are permuted from.
const RUN: usize = 16;

// The level table's in-register lookup reads sixteen entries.
const _: () = assert!(MAX_LEVELS >= 16);

/// Whether this CPU can run the kernel, and tests have not capped the vector width below it
/// (`deckland_vision::simd::with_vectors_up_to`).
pub(super) fn available() -> bool {
    deckland_vision::simd::widest() >= deckland_vision::simd::Vectors::Avx2
}

/// Samples `out.len()` lanes, eight at a time; the scalar path takes a remainder of under eight.
/// The input slices must be at least as long as `out`.
pub(super) fn sample_batch<const WRAP: bool>(
    texture: &MipTexture,
    u: &[f32],
    v: &[f32],
    lod: &[f32],
    out: &mut [u32],
) {
    assert!(available(), "AVX2 kernel called on a CPU without AVX2");
    // SAFETY: AVX2 is present (checked above).
    unsafe { sample_batch_avx2::<WRAP>(texture, u, v, lod, out) }
}

#[target_feature(enable = "avx2")]
fn sample_batch_avx2<const WRAP: bool>(
    texture: &MipTexture,
    u: &[f32],
    v: &[f32],
    lod: &[f32],
    out: &mut [u32],
) {
    let n = out.len().min(u.len()).min(v.len()).min(lod.len());
    let kernel = Kernel::<WRAP>::new(texture);
    let whole = n - n % 8;
    for start in (0..whole).step_by(8) {
        let lanes = start..start + 8;
        // SAFETY: each slice holds the eight floats of `lanes` (start + 8 ≤ n ≤ its length).
        let (u8, v8, lod8) = unsafe {
            (
                _mm256_loadu_ps(u[lanes.clone()].as_ptr()),
                _mm256_loadu_ps(v[lanes.clone()].as_ptr()),
                _mm256_loadu_ps(lod[lanes.clone()].as_ptr()),
            )
        };
        let texels = kernel.trilinear(u8, v8, lod8);
        // SAFETY: `out[lanes]` holds eight u32, the 32 bytes stored.
        unsafe { _mm256_storeu_si256(out[lanes].as_mut_ptr().cast::<__m256i>(), texels) };
    }
    for k in whole..n {
        out[k] = texture.trilinear::<WRAP>(u[k], v[k], lod[k]);
    }
}

/// The texture's tables, as pointers for the gathers.
struct Kernel<'a, const WRAP: bool> {
    texture: &'a MipTexture,
    runs: RunSearch,
}

impl<'a, const WRAP: bool> Kernel<'a, WRAP> {
    fn new(texture: &'a MipTexture) -> Self {
        // The gathers take i32 indices: the buffer must be addressable by them.
        assert!(texture.texels.len() <= i32::MAX as usize);
        Self {
            texture,
            runs: RunSearch::new(),
        }
    }

    /// One level's table entry for each lane's `level` (each in 0..=top_level, and so in
    /// 0..MAX_LEVELS).
    #[target_feature(enable = "avx2")]
    fn table(table: &[i32; MAX_LEVELS], top_level: usize, level: __m256i) -> __m256i {
        if top_level < 16 {
            // Sixteen entries cover every level: two in-register permutes and a blend, in
            // place of a gather.
            // SAFETY: the table holds MAX_LEVELS ≥ 16 entries; each load reads eight.
            let (low, high) = unsafe {
                (
                    _mm256_loadu_si256(table.as_ptr().cast::<__m256i>()),
                    _mm256_loadu_si256(table[8..].as_ptr().cast::<__m256i>()),
                )
            };
            let upper = _mm256_cmpgt_epi32(level, _mm256_set1_epi32(7));
            return _mm256_blendv_epi8(
                _mm256_permutevar8x32_epi32(low, level),
                _mm256_permutevar8x32_epi32(high, level),
                upper,
            );
        }
        // SAFETY: every lane of `level` is in 0..MAX_LEVELS (the callers clamp it), the table's
        // length.
        unsafe { _mm256_i32gather_epi32::<4>(table.as_ptr(), level) }
    }

    /// Per 16-bit lane `a + (b − a) · w/256` of packed texels, `w` in [0, 256] per 32-bit lane.
    #[target_feature(enable = "avx2")]
    fn lerp(a: __m256i, b: __m256i, w: __m256i) -> __m256i {
        let low = _mm256_set1_epi32(0x00ff_00ff);
        let half = _mm256_set1_epi32(0x0080_0080);
        // The weight in both 16-bit halves of each lane.
        let w = _mm256_or_si256(w, _mm256_slli_epi32::<16>(w));
        let inverse = _mm256_sub_epi32(_mm256_set1_epi32(0x0100_0100), w);
        let mix = |a: __m256i, b: __m256i| {
            let sum = _mm256_add_epi16(
                _mm256_add_epi16(_mm256_mullo_epi16(a, inverse), _mm256_mullo_epi16(b, w)),
                half,
            );
            _mm256_srli_epi16::<8>(sum)
        };
        let red_blue = mix(_mm256_and_si256(a, low), _mm256_and_si256(b, low));
        let green_alpha = mix(
            _mm256_and_si256(_mm256_srli_epi32::<8>(a), low),
            _mm256_and_si256(_mm256_srli_epi32::<8>(b), low),
        );
        _mm256_or_si256(red_blue, _mm256_slli_epi32::<8>(green_alpha))
    }

    /// A level's size for each lane's `level`: ⌈finest / 2^level⌉ = ((finest − 1) >> level) + 1,
    /// which is what repeated halving with rounding up gives (1 past the top).
    #[target_feature(enable = "avx2")]
    fn level_size(finest: i32, level: __m256i) -> __m256i {
        let one = _mm256_set1_epi32(1);
        _mm256_add_epi32(_mm256_srlv_epi32(_mm256_set1_epi32(finest - 1), level), one)
    }

    /// Bilinear samples at finest-level coordinates in 1/256 texel, of the level whose size
    /// and buffer offset each lane gives.
    ///
    /// Bounds: with `x0, x1` in `0..width` and `y0, y1` in `0..height` (clamped, or masked for
    /// wrapped power-of-two sizes), the index `offset + y · (width + 2) + 1 + x` lies inside
    /// the (padded) level, which lies inside the buffer.
    ///
    /// Safety: the CPU must have AVX2. (Always inlined, as [`Kernel::pairs`] is.)
    #[inline(always)]
    unsafe fn bilinear(
        &self,
        coarser: bool,
        level: __m256i,
        (width, height, offset): (__m256i, __m256i, __m256i),
        x: __m256i,
        y: __m256i,
    ) -> __m256i {
        // SAFETY: the CPU has AVX2 (the contract); `pairs` reads indices inside the buffer
        // (see below).
        unsafe {
            let one = _mm256_set1_epi32(1);
            let centre = _mm256_set1_epi32(ONE / 2);
            let mask = _mm256_set1_epi32(ONE - 1);
            let x = _mm256_sub_epi32(_mm256_srav_epi32(x, level), centre);
            let y = _mm256_sub_epi32(_mm256_srav_epi32(y, level), centre);
            let (xi, yi) = (
                _mm256_srai_epi32::<{ FRACTION_BITS as i32 }>(x),
                _mm256_srai_epi32::<{ FRACTION_BITS as i32 }>(y),
            );
            let (fx, fy) = (_mm256_and_si256(x, mask), _mm256_and_si256(y, mask));
            let (x1, y1) = (_mm256_add_epi32(xi, one), _mm256_add_epi32(yi, one));
            let (last_x, last_y) = (_mm256_sub_epi32(width, one), _mm256_sub_epi32(height, one));
            let fit = |v: __m256i, last: __m256i| {
                if WRAP {
                    _mm256_and_si256(v, last)
                } else {
                    _mm256_min_epi32(_mm256_max_epi32(v, _mm256_set1_epi32(0)), last)
                }
            };
            let (x0, x1, y0, y1) = (
                fit(xi, last_x),
                fit(x1, last_x),
                fit(yi, last_y),
                fit(y1, last_y),
            );
            let (start, stride) = (
                _mm256_add_epi32(offset, one),
                _mm256_add_epi32(width, _mm256_set1_epi32(2)),
            );
            let row0 = _mm256_add_epi32(start, _mm256_mullo_epi32(y0, stride));
            let row1 = _mm256_add_epi32(start, _mm256_mullo_epi32(y1, stride));
            // Every index is inside `texels` (see above), as `pairs` requires.
            let (a, b) = self.pairs(
                coarser,
                _mm256_add_epi32(row0, x0),
                _mm256_add_epi32(row0, x1),
            );
            let (c, d) = self.pairs(
                coarser,
                _mm256_add_epi32(row1, x0),
                _mm256_add_epi32(row1, x1),
            );
            Self::lerp(Self::lerp(a, b, fx), Self::lerp(c, d, fx), fy)
        }
    }

    /// The texels at indices `first` and `second` into the buffer, eight of each in lane
    /// order: from one run of 16 texels when all sixteen lie in one, else from two gathers.
    ///
    /// Safety: the CPU must have AVX2, and every index must lie inside the buffer. (Always
    /// inlined into its caller, which enables AVX2: as a function of its own the compiler may
    /// call it, and the vectors would cross the call through memory.)
    #[inline(always)]
    unsafe fn pairs(&self, coarser: bool, first: __m256i, second: __m256i) -> (__m256i, __m256i) {
        let texels = &self.texture.texels;
        // SAFETY: AVX2 is present, and the indices inside the buffer (the contract).
        unsafe {
            // As in the AVX-512 kernel: a row's neighbouring pixels often read one run of
            // texels, which two loads and a permute per half fetch with less latency than the
            // gathers ([`RunSearch`] says which levels are still searched).
            if self.runs.active(coarser) {
                let first_lane = _mm256_extract_epi32::<0>(first);
                let last_lane = _mm256_extract_epi32::<7>(first);
                let run_start = first_lane.min(last_lane);
                let origin = _mm256_set1_epi32(run_start);
                let (i, j) = (
                    _mm256_sub_epi32(first, origin),
                    _mm256_sub_epi32(second, origin),
                );
                // Both inside 0..16: no bit above the lowest four set, in either.
                let outside = _mm256_or_si256(i, j);
                let inside = _mm256_testz_si256(outside, _mm256_set1_epi32(!(RUN as i32 - 1))) != 0;
                if let Some(start) = self.runs.run(coarser, inside, run_start, RUN, texels.len()) {
                    let run = texels.as_ptr().add(start);
                    let low = _mm256_loadu_si256(run.cast::<__m256i>());
                    let high = _mm256_loadu_si256(run.add(8).cast::<__m256i>());
                    let upper_half = _mm256_set1_epi32(7);
                    let pick = |k: __m256i| {
                        _mm256_blendv_epi8(
                            _mm256_permutevar8x32_epi32(low, k),
                            _mm256_permutevar8x32_epi32(high, k),
                            _mm256_cmpgt_epi32(k, upper_half),
                        )
                    };
                    return (pick(i), pick(j));
                }
            }
            let base = texels.as_ptr().cast::<i32>();
            (
                _mm256_i32gather_epi32::<4>(base, first),
                _mm256_i32gather_epi32::<4>(base, second),
            )
        }
    }

    #[target_feature(enable = "avx2")]
    fn trilinear(&self, u: __m256, v: __m256, lod: __m256) -> __m256i {
        let scale = _mm256_set1_ps(ONE as f32);
        let fixed = |c: __m256, limit: f32| {
            let c = _mm256_mul_ps(c, scale);
            let c = _mm256_min_ps(
                _mm256_max_ps(c, _mm256_set1_ps(-limit)),
                _mm256_set1_ps(limit),
            );
            _mm256_cvttps_epi32(c)
        };
        let (x, y) = (
            fixed(u, COORDINATE_LIMIT as f32),
            fixed(v, COORDINATE_LIMIT as f32),
        );
        let top = _mm256_set1_epi32((self.texture.top_level as i32) << FRACTION_BITS);
        let lod = _mm256_min_epi32(
            _mm256_max_epi32(fixed(lod, LOD_LIMIT as f32), _mm256_set1_epi32(0)),
            top,
        );
        let level = _mm256_srai_epi32::<{ FRACTION_BITS as i32 }>(lod);
        let blend = _mm256_and_si256(lod, _mm256_set1_epi32(ONE - 1));
        let t = self.texture;
        // Sizes from the level number; offsets from the table for the finer level, and for the
        // coarser one by stepping over the finer (held at the top, which the top repeats).
        let coarser_level = _mm256_add_epi32(level, _mm256_set1_epi32(1));
        let (width, height) = (
            Self::level_size(t.width[0], level),
            Self::level_size(t.height[0], level),
        );
        let offset = Self::table(&t.offset, t.top_level, level);
        let coarser_offset = _mm256_min_epi32(
            _mm256_add_epi32(
                offset,
                _mm256_mullo_epi32(_mm256_add_epi32(width, _mm256_set1_epi32(2)), height),
            ),
            _mm256_set1_epi32(t.offset[t.top_level]),
        );
        // SAFETY: this function enables AVX2.
        let finer = unsafe { self.bilinear(false, level, (width, height, offset), x, y) };
        // Magnified texture (close to the deck) or the top level: every blend is 0, and the
        // lerp would return `finer` exactly; skip the coarser level's gathers.
        if _mm256_testz_si256(blend, blend) != 0 {
            return finer;
        }
        let coarser_size = (
            Self::level_size(t.width[0], coarser_level),
            Self::level_size(t.height[0], coarser_level),
            coarser_offset,
        );
        // SAFETY: as for `finer`.
        let coarser = unsafe { self.bilinear(true, coarser_level, coarser_size, x, y) };
        Self::lerp(finer, coarser, blend)
    }
}
