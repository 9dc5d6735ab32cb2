//! Trilinear sampling of sixteen lanes at once with AVX-512, where the CPU has it.
//!
//! The AVX2 kernel (`avx2`) at twice the width: the same integer arithmetic lane for lane, so
//! the two, and the scalar [`MipTexture::trilinear`], give identical texels (a test holds all
//! three to it). Two things change with the width: a 16-entry level table is one register
//! permute, and whether any lane blends two levels is one mask test. Texel pairs come from
//! 64-bit gathers, or from one run of 32 texels with two loads and permutes when a group's
//! pairs all lie in one, or from two runs blended by lane when they lie in two
//! ([`Kernel::pairs`]).
//!
//! `unsafe` here for the same reasons as in `avx2`: the intrinsics need AVX-512 F and BW, which
//! [`available`] checks at run time (through `deckland_vision::simd`, whose AVX-512 has them), and the gathers read memory through raw pointers, every
//! index in bounds by construction (see [`Kernel::bilinear`]).

#![allow(unsafe_code)]

use std::arch::x86_64::{
    __m512, __m512i, __mmask16, _mm_cvtsi128_si32, _mm_extract_epi32, _mm512_add_epi16,
    _mm512_add_epi32, _mm512_and_si512, _mm512_castsi512_si128, _mm512_castsi512_si256,
    _mm512_cmple_epu32_mask, _mm512_cvttps_epi32, _mm512_extracti32x4_epi32,
    _mm512_extracti64x4_epi64, _mm512_i32gather_epi32, _mm512_i32gather_epi64, _mm512_loadu_ps,
    _mm512_loadu_si512, _mm512_mask_blend_epi32, _mm512_mask_storeu_epi32, _mm512_maskz_loadu_ps,
    _mm512_max_epi32, _mm512_max_ps, _mm512_min_epi32, _mm512_min_ps, _mm512_mul_ps,
    _mm512_mullo_epi16, _mm512_mullo_epi32, _mm512_or_si512, _mm512_permutex2var_epi32,
    _mm512_permutexvar_epi32, _mm512_set_epi32, _mm512_set1_epi32, _mm512_set1_ps,
    _mm512_slli_epi32, _mm512_srai_epi32, _mm512_srav_epi32, _mm512_srli_epi16, _mm512_srli_epi32,
    _mm512_srlv_epi32, _mm512_storeu_si512, _mm512_sub_epi32, _mm512_test_epi32_mask,
};

use super::{COORDINATE_LIMIT, FRACTION_BITS, LOD_LIMIT, MAX_LEVELS, MipTexture, ONE, RunSearch};

/// Lanes of a vector.
const LANES: usize = 16;

/// Texels in the two vectors a run's pairs are permuted from.
const RUN: usize = 2 * LANES;

// The level table's in-register lookup reads sixteen entries.
const _: () = assert!(MAX_LEVELS >= LANES);

/// Whether this CPU can run the kernel, and tests have not capped the vector width below it.
pub(super) fn available() -> bool {
    deckland_vision::simd::widest() >= deckland_vision::simd::Vectors::Avx512
}

/// Samples `out.len()` lanes, sixteen at a time and a remainder of under sixteen as one masked
/// group. The input slices must be at least as long as `out`.
pub(super) fn sample_batch<const WRAP: bool>(
    texture: &MipTexture,
    u: &[f32],
    v: &[f32],
    lod: &[f32],
    out: &mut [u32],
) {
    assert!(
        available(),
        "AVX-512 kernel called on a CPU without AVX-512"
    );
    // SAFETY: AVX-512 F and BW are present (checked above).
    unsafe { sample_batch_avx512::<WRAP>(texture, u, v, lod, out) }
}

#[target_feature(enable = "avx512f,avx512bw")]
fn sample_batch_avx512<const WRAP: bool>(
    texture: &MipTexture,
    u: &[f32],
    v: &[f32],
    lod: &[f32],
    out: &mut [u32],
) {
    let n = out.len().min(u.len()).min(v.len()).min(lod.len());
    let kernel = Kernel::<WRAP>::new(texture);
    let whole = n - n % LANES;
    for start in (0..whole).step_by(LANES) {
        let lanes = start..start + LANES;
        // SAFETY: each slice holds the sixteen floats of `lanes` (start + 16 ≤ n ≤ its length).
        let (u16, v16, lod16) = unsafe {
            (
                _mm512_loadu_ps(u[lanes.clone()].as_ptr()),
                _mm512_loadu_ps(v[lanes.clone()].as_ptr()),
                _mm512_loadu_ps(lod[lanes.clone()].as_ptr()),
            )
        };
        let texels = kernel.trilinear(u16, v16, lod16);
        // SAFETY: `out[lanes]` holds sixteen u32, the 64 bytes stored.
        unsafe { _mm512_storeu_si512(out[lanes].as_mut_ptr().cast::<__m512i>(), texels) };
    }
    let rest = n - whole;
    if rest > 0 {
        // The first `rest` lanes: masked loads read (and the masked store writes) only those;
        // the others are 0.0, a valid coordinate, and are dropped.
        let keep: __mmask16 = (1 << rest) - 1;
        // SAFETY: each slice holds `rest` floats from `whole`, the lanes the mask keeps; masked
        // lanes are not accessed.
        let (u16, v16, lod16) = unsafe {
            (
                _mm512_maskz_loadu_ps(keep, u[whole..].as_ptr()),
                _mm512_maskz_loadu_ps(keep, v[whole..].as_ptr()),
                _mm512_maskz_loadu_ps(keep, lod[whole..].as_ptr()),
            )
        };
        let texels = kernel.trilinear(u16, v16, lod16);
        // SAFETY: as for the loads.
        unsafe { _mm512_mask_storeu_epi32(out[whole..].as_mut_ptr().cast::<i32>(), keep, texels) };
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
    #[target_feature(enable = "avx512f,avx512bw")]
    fn table(table: &[i32; MAX_LEVELS], top_level: usize, level: __m512i) -> __m512i {
        if top_level < LANES {
            // Sixteen entries cover every level: one in-register permute.
            // SAFETY: the table holds MAX_LEVELS ≥ 16 entries; the load reads sixteen.
            let entries = unsafe { _mm512_loadu_si512(table.as_ptr().cast::<__m512i>()) };
            return _mm512_permutexvar_epi32(level, entries);
        }
        // SAFETY: every lane of `level` is in 0..MAX_LEVELS (the callers clamp it), the table's
        // length.
        unsafe { _mm512_i32gather_epi32::<4>(level, table.as_ptr()) }
    }

    /// Per 16-bit lane `a + (b − a) · w/256` of packed texels, `w` in [0, 256] per 32-bit lane.
    #[target_feature(enable = "avx512f,avx512bw")]
    fn lerp(a: __m512i, b: __m512i, w: __m512i) -> __m512i {
        let low = _mm512_set1_epi32(0x00ff_00ff);
        let half = _mm512_set1_epi32(0x0080_0080);
        // The weight in both 16-bit halves of each lane.
        let w = _mm512_or_si512(w, _mm512_slli_epi32::<16>(w));
        let inverse = _mm512_sub_epi32(_mm512_set1_epi32(0x0100_0100), w);
        let mix = |a: __m512i, b: __m512i| {
            let sum = _mm512_add_epi16(
                _mm512_add_epi16(_mm512_mullo_epi16(a, inverse), _mm512_mullo_epi16(b, w)),
                half,
            );
            _mm512_srli_epi16::<8>(sum)
        };
        let red_blue = mix(_mm512_and_si512(a, low), _mm512_and_si512(b, low));
        let green_alpha = mix(
            _mm512_and_si512(_mm512_srli_epi32::<8>(a), low),
            _mm512_and_si512(_mm512_srli_epi32::<8>(b), low),
        );
        _mm512_or_si512(red_blue, _mm512_slli_epi32::<8>(green_alpha))
    }

    /// A level's size for each lane's `level`: ⌈finest / 2^level⌉ = ((finest − 1) >> level) + 1.
    #[target_feature(enable = "avx512f,avx512bw")]
    fn level_size(finest: i32, level: __m512i) -> __m512i {
        let one = _mm512_set1_epi32(1);
        _mm512_add_epi32(_mm512_srlv_epi32(_mm512_set1_epi32(finest - 1), level), one)
    }

    /// The texel pairs `(x, x + 1)` at indices `at` into the buffer: sixteen of the first and
    /// sixteen of the second, in lane order, from one run of 32 texels when they all lie in
    /// one, from two runs when they lie in two, else from two 64-bit gathers of eight pairs.
    ///
    /// Safety: every lane's `at` and `at + 1` must index the buffer.
    #[target_feature(enable = "avx512f,avx512bw")]
    unsafe fn pairs(&self, coarser: bool, at: __m512i) -> (__m512i, __m512i) {
        let texels = &self.texture.texels;
        // Neighbouring pixels of an image row often read neighbouring texels of one texture row
        // (a camera whose rows run along the deck's axes): when all sixteen pairs lie in a run
        // of 32 texels, two loads and two permutes fetch the same texels as the gathers, with
        // less latency. The run starts at the first or the last lane's pair (a row's texels
        // run one way or the other), and every lane must lie in it; else a group that crosses
        // from one texture row to the next may lie in two runs. [`RunSearch`] says which
        // levels are still searched.
        if self.runs.active(coarser) {
            let first_lane = _mm_cvtsi128_si32(_mm512_castsi512_si128(at));
            let last_lane = _mm_extract_epi32::<3>(_mm512_extracti32x4_epi32::<3>(at));
            let first_at = first_lane.min(last_lane);
            let index = _mm512_sub_epi32(at, _mm512_set1_epi32(first_at));
            let in_run = _mm512_cmple_epu32_mask(index, _mm512_set1_epi32(RUN as i32 - 2));
            if in_run == u16::MAX {
                if let Some(start) = RunSearch::inside(first_at, RUN, texels.len()) {
                    self.runs.read();
                    // SAFETY: the run lies inside the buffer (checked); each lane's pair is
                    // inside the run.
                    return unsafe { self.pairs_in_run(start, index) };
                }
            } else if let Some(pairs) = self.pairs_in_two_runs(at, first_lane, last_lane) {
                self.runs.read_two();
                return pairs;
            }
            self.runs.stop(coarser);
        }
        let base = texels.as_ptr().cast::<i64>();
        // SAFETY: per the contract, both texels of every pair are inside the buffer; the
        // gathers read them as one i64 at a 4-byte scale, which needs no alignment.
        let (low, high) = unsafe {
            (
                _mm512_i32gather_epi64::<4>(_mm512_castsi512_si256(at), base),
                _mm512_i32gather_epi64::<4>(_mm512_extracti64x4_epi64::<1>(at), base),
            )
        };
        // `low` holds lanes 0–7 as (first, second) u32 pairs, `high` lanes 8–15.
        let even = _mm512_set_epi32(30, 28, 26, 24, 22, 20, 18, 16, 14, 12, 10, 8, 6, 4, 2, 0);
        let odd = _mm512_add_epi32(even, _mm512_set1_epi32(1));
        (
            _mm512_permutex2var_epi32(low, even, high),
            _mm512_permutex2var_epi32(low, odd, high),
        )
    }

    /// The pairs at `index` (each in 0..=30) into the run of 32 texels from `start`.
    ///
    /// Safety: the run must lie inside the buffer.
    #[target_feature(enable = "avx512f,avx512bw")]
    unsafe fn pairs_in_run(&self, start: usize, index: __m512i) -> (__m512i, __m512i) {
        // SAFETY: the run `start..start + 32` lies inside the buffer (the contract).
        let (low, high) = unsafe { self.load_run(start) };
        let next = _mm512_add_epi32(index, _mm512_set1_epi32(1));
        (
            _mm512_permutex2var_epi32(low, index, high),
            _mm512_permutex2var_epi32(low, next, high),
        )
    }

    /// The 32 texels from `start`, in two vectors.
    ///
    /// Safety: `start..start + 32` must lie inside the buffer.
    #[target_feature(enable = "avx512f,avx512bw")]
    unsafe fn load_run(&self, start: usize) -> (__m512i, __m512i) {
        // SAFETY: the contract.
        unsafe {
            let run = self.texture.texels.as_ptr().add(start);
            (
                _mm512_loadu_si512(run.cast::<__m512i>()),
                _mm512_loadu_si512(run.add(LANES).cast::<__m512i>()),
            )
        }
    }

    /// The pairs at `at` from two runs of 32 texels, when every pair lies in one of them: a
    /// group whose pixels cross from one texture row to the next, or one row's pairs spread
    /// over up to 62 texels. The first lane's pair is at one end of the first run and the last
    /// lane's at the other end of the second, the ends the way the first two lanes' pairs run
    /// (both runs centred on them when those two pairs are the same, as for steps under a
    /// texel).
    #[target_feature(enable = "avx512f,avx512bw")]
    fn pairs_in_two_runs(
        &self,
        at: __m512i,
        first_lane: i32,
        last_lane: i32,
    ) -> Option<(__m512i, __m512i)> {
        let texels = self.texture.texels.len();
        // A pair lies in a run when its index into it is at most `reach`.
        let reach = RUN as i32 - 2;
        let last = _mm512_set1_epi32(reach);
        let second_lane = _mm_extract_epi32::<1>(_mm512_castsi512_si128(at));
        let (first_start, second_start) = match second_lane.cmp(&first_lane) {
            std::cmp::Ordering::Greater => (first_lane, last_lane - reach),
            std::cmp::Ordering::Less => (first_lane - reach, last_lane),
            std::cmp::Ordering::Equal => (first_lane - reach / 2, last_lane - reach / 2),
        };
        let first_index = _mm512_sub_epi32(at, _mm512_set1_epi32(first_start));
        let in_first = _mm512_cmple_epu32_mask(first_index, last);
        let second_index = _mm512_sub_epi32(at, _mm512_set1_epi32(second_start));
        let in_second = _mm512_cmple_epu32_mask(second_index, last);
        if in_first | in_second != u16::MAX {
            return None;
        }
        let first = RunSearch::inside(first_start, RUN, texels)?;
        let second = RunSearch::inside(second_start, RUN, texels)?;
        // SAFETY: both runs lie inside the buffer (checked); each lane's pair lies in the
        // first run or the second, from which the blend takes it (the other's permute reads
        // registers only).
        let ((first_low, first_high), (second_low, second_high)) =
            unsafe { (self.load_run(first), self.load_run(second)) };
        let one = _mm512_set1_epi32(1);
        let pick = |first_index: __m512i, second_index: __m512i| {
            _mm512_mask_blend_epi32(
                in_first,
                _mm512_permutex2var_epi32(second_low, second_index, second_high),
                _mm512_permutex2var_epi32(first_low, first_index, first_high),
            )
        };
        Some((
            pick(first_index, second_index),
            pick(
                _mm512_add_epi32(first_index, one),
                _mm512_add_epi32(second_index, one),
            ),
        ))
    }

    /// Bilinear samples at finest-level coordinates in 1/256 texel, of the level whose size
    /// and buffer offset each lane gives.
    ///
    /// Each row's two texels are one pair read at `x0` from −1 to `width − 1`: clamped so, a
    /// pair past an edge holds the edge texel and its padding copy, which is what clamping
    /// `x0` and `x0 + 1` separately gives; wrapped (`x0` in `0..width`), the last pair holds
    /// the padding copy of texel 0. Bounds: with `y0, y1` in `0..height`, the pair at
    /// `offset + y · (width + 2) + 1 + x0` lies inside the (padded) level, which lies inside
    /// the buffer.
    ///
    /// Safety: the CPU must have AVX-512 F and BW. (Always inlined into its caller, which
    /// enables them: as a function of its own the compiler may call it, and the vectors would
    /// cross the call through memory.)
    #[inline(always)]
    unsafe fn bilinear(
        &self,
        coarser: bool,
        level: __m512i,
        (width, height, offset): (__m512i, __m512i, __m512i),
        x: __m512i,
        y: __m512i,
    ) -> __m512i {
        // SAFETY: the CPU has AVX-512 F and BW (the contract); `pairs` is called on pairs
        // inside the buffer (see below).
        unsafe {
            let one = _mm512_set1_epi32(1);
            let centre = _mm512_set1_epi32(ONE / 2);
            let mask = _mm512_set1_epi32(ONE - 1);
            let x = _mm512_sub_epi32(_mm512_srav_epi32(x, level), centre);
            let y = _mm512_sub_epi32(_mm512_srav_epi32(y, level), centre);
            let (xi, yi) = (
                _mm512_srai_epi32::<FRACTION_BITS>(x),
                _mm512_srai_epi32::<FRACTION_BITS>(y),
            );
            let (fx, fy) = (_mm512_and_si512(x, mask), _mm512_and_si512(y, mask));
            let y1 = _mm512_add_epi32(yi, one);
            let (last_x, last_y) = (_mm512_sub_epi32(width, one), _mm512_sub_epi32(height, one));
            let (x0, y0, y1) = if WRAP {
                (
                    _mm512_and_si512(xi, last_x),
                    _mm512_and_si512(yi, last_y),
                    _mm512_and_si512(y1, last_y),
                )
            } else {
                let zero = _mm512_set1_epi32(0);
                (
                    _mm512_min_epi32(_mm512_max_epi32(xi, _mm512_set1_epi32(-1)), last_x),
                    _mm512_min_epi32(_mm512_max_epi32(yi, zero), last_y),
                    _mm512_min_epi32(_mm512_max_epi32(y1, zero), last_y),
                )
            };
            let start = _mm512_add_epi32(_mm512_add_epi32(offset, one), x0);
            let stride = _mm512_add_epi32(width, _mm512_set1_epi32(2));
            // Both pairs lie inside the buffer (see above), as `pairs` requires.
            let (a, b) = self.pairs(
                coarser,
                _mm512_add_epi32(start, _mm512_mullo_epi32(y0, stride)),
            );
            let (c, d) = self.pairs(
                coarser,
                _mm512_add_epi32(start, _mm512_mullo_epi32(y1, stride)),
            );
            Self::lerp(Self::lerp(a, b, fx), Self::lerp(c, d, fx), fy)
        }
    }

    #[target_feature(enable = "avx512f,avx512bw")]
    fn trilinear(&self, u: __m512, v: __m512, lod: __m512) -> __m512i {
        let scale = _mm512_set1_ps(ONE as f32);
        let fixed = |c: __m512, limit: f32| {
            let c = _mm512_mul_ps(c, scale);
            let c = _mm512_min_ps(
                _mm512_max_ps(c, _mm512_set1_ps(-limit)),
                _mm512_set1_ps(limit),
            );
            _mm512_cvttps_epi32(c)
        };
        let (x, y) = (
            fixed(u, COORDINATE_LIMIT as f32),
            fixed(v, COORDINATE_LIMIT as f32),
        );
        let t = self.texture;
        let top = _mm512_set1_epi32((t.top_level as i32) << FRACTION_BITS);
        let lod = _mm512_min_epi32(
            _mm512_max_epi32(fixed(lod, LOD_LIMIT as f32), _mm512_set1_epi32(0)),
            top,
        );
        let level = _mm512_srai_epi32::<FRACTION_BITS>(lod);
        let blend = _mm512_and_si512(lod, _mm512_set1_epi32(ONE - 1));
        // Sizes from the level number; offsets from the table for the finer level, and for the
        // coarser one by stepping over the finer (held at the top, which the top repeats).
        let coarser_level = _mm512_add_epi32(level, _mm512_set1_epi32(1));
        let (width, height) = (
            Self::level_size(t.width[0], level),
            Self::level_size(t.height[0], level),
        );
        let offset = Self::table(&t.offset, t.top_level, level);
        let coarser_offset = _mm512_min_epi32(
            _mm512_add_epi32(
                offset,
                _mm512_mullo_epi32(_mm512_add_epi32(width, _mm512_set1_epi32(2)), height),
            ),
            _mm512_set1_epi32(t.offset[t.top_level]),
        );
        // SAFETY: this function enables AVX-512 F and BW.
        let finer = unsafe { self.bilinear(false, level, (width, height, offset), x, y) };
        // Magnified texture or the top level: every blend is 0, and the lerp would return
        // `finer` exactly; skip the coarser level's gathers.
        if _mm512_test_epi32_mask(blend, blend) == 0 {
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
