//! Mip-mapped RGB textures with trilinear sampling, the renderer's anti-aliasing.
//!
//! A texture is a chain of levels, each half the size of the one before, made by averaging
//! 2 × 2 texels. Sampling at a level of detail `lod` (log₂ of the footprint in texels) blends
//! bilinear samples of the two nearest levels, so a texture seen from far away is filtered
//! instead of aliased, and the filtering changes smoothly as the camera moves (no popping to
//! confuse optical flow).
//!
//! Texels are packed RGBA8 and filtered in integer arithmetic, two channels per multiply
//! (`0x00BB00RR` and `0x00AA00GG` lanes), with coordinates and weights in 1/256 of a texel and
//! of a level: no float↔int round trips and no library calls on the per-pixel path. All levels
//! live in one buffer with per-level tables, and every lookup is branch-free, so batches of
//! samples run sixteen at a time on AVX-512 (`avx512`) or eight on AVX2 (`avx2`), with exactly the
//! scalar results.

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;

use rayon::prelude::*;

#[cfg(test)]
thread_local! {
    /// Groups of texels the vector kernels read from runs on this thread (the tests check
    /// that the path is taken).
    static RUNS_READ: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
    /// Of those, the groups read from two runs (the AVX-512 kernel's).
    static TWO_RUNS_READ: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// The vector kernels' search for runs of texels in one batch: a group whose texels all lie in
/// one run of a texture row is read with loads and permutes instead of gathers, and on AVX-512
/// also a group whose texels lie in two runs (mostly one whose pixels cross from one texture
/// row to the next, as a camera turned a few degrees from the deck's axes sees them; also one
/// row's texels spread wider than one run). Each of the two
/// levels a sample blends (finer, coarser) is searched until its first miss: after one, the
/// batch's image rows cross the texture's rows too steeply, and the test would cost more than
/// the runs save. The coarser level's texels lie twice as close, so it may go on finding runs
/// where the finer does not.
#[cfg(target_arch = "x86_64")]
struct RunSearch([std::cell::Cell<bool>; 2]);

#[cfg(target_arch = "x86_64")]
impl RunSearch {
    fn new() -> Self {
        Self([const { std::cell::Cell::new(true) }; 2])
    }

    /// Whether the level (`coarser` or the finer) is still searched.
    #[inline(always)]
    fn active(&self, coarser: bool) -> bool {
        self.0[usize::from(coarser)].get()
    }

    /// The run of `len` texels from `start` when every lane lies in it (`lanes_inside`) and it
    /// lies inside the buffer of `texels` texels; otherwise `None`, and the level is no longer
    /// searched.
    #[inline(always)]
    fn run(
        &self,
        coarser: bool,
        lanes_inside: bool,
        start: i32,
        len: usize,
        texels: usize,
    ) -> Option<usize> {
        let run = Self::inside(start, len, texels).filter(|_| lanes_inside);
        match run {
            Some(_) => self.read(),
            None => self.stop(coarser),
        }
        run
    }

    /// The run of `len` texels from `start` if it lies inside the buffer of `texels` texels.
    #[inline(always)]
    fn inside(start: i32, len: usize, texels: usize) -> Option<usize> {
        usize::try_from(start)
            .ok()
            .filter(|&start| start + len <= texels)
    }

    /// Notes a group read from runs (counted in tests).
    #[inline(always)]
    fn read(&self) {
        #[cfg(test)]
        RUNS_READ.with(|runs| runs.set(runs.get() + 1));
    }

    /// Notes a group read from two runs (counted in tests).
    #[inline(always)]
    fn read_two(&self) {
        self.read();
        #[cfg(test)]
        TWO_RUNS_READ.with(|runs| runs.set(runs.get() + 1));
    }

    /// Stops searching the level (`coarser` or the finer) for the rest of the batch.
    #[inline(always)]
    fn stop(&self, coarser: bool) {
        self.0[usize::from(coarser)].set(false);
    }
}

/// How coordinates outside the texture are treated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Addressing {
    /// Repeat (sizes must be powers of two): the sea tile.
    Wrap,
    /// Hold the edge texel: the deck (whose edge the renderer blends with the sea).
    Clamp,
}

/// Sub-texel and sub-level resolution: 8 fractional bits.
pub const FRACTION_BITS: u32 = 8;
const ONE: i32 = 1 << FRACTION_BITS;
/// Texel coordinates are clamped to ± this (in 1/256 texel) before conversion to integers, so
/// that every finite coordinate converts the same way on every path.
const COORDINATE_LIMIT: i32 = 1 << 30;
/// Likewise for the level of detail (in 1/256 level), far past any chain's top.
const LOD_LIMIT: i32 = 1 << 20;

/// Packs RGB in [0, 1] into 0x00BBGGRR.
pub fn pack_rgb(rgb: [f32; 3]) -> u32 {
    let byte = |v: f32| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u32;
    byte(rgb[0]) | byte(rgb[1]) << 8 | byte(rgb[2]) << 16
}

/// Unpacks 0x00BBGGRR into bytes.
pub fn unpack_rgb(texel: u32) -> [u8; 3] {
    [texel as u8, (texel >> 8) as u8, (texel >> 16) as u8]
}

/// `a + (b − a) · w/256` on each byte of two packed texels, rounded, `w` in [0, 256].
#[inline(always)]
fn lerp_packed(a: u32, b: u32, w: u32) -> u32 {
    const LOW: u32 = 0x00ff_00ff;
    const HALF: u32 = 0x0080_0080;
    let inverse = 256 - w;
    let red_blue = (((a & LOW) * inverse + (b & LOW) * w + HALF) >> 8) & LOW;
    let green_alpha = ((((a >> 8) & LOW) * inverse + ((b >> 8) & LOW) * w + HALF) >> 8) & LOW;
    red_blue | green_alpha << 8
}

/// `a + (b − a) · w/256` per channel of two packed texels, `w` in [0, 256].
pub fn blend_packed(a: u32, b: u32, w: u32) -> u32 {
    lerp_packed(a, b, w.min(256))
}

/// One level, while the chain is built.
#[derive(Debug, Clone, PartialEq)]
struct Level {
    width: i32,
    height: i32,
    texels: Vec<u32>,
}

impl Level {
    fn downsampled(&self) -> Level {
        // Round up, so an odd last row or column is kept (averaged with the edge it repeats).
        let (width, height) = ((self.width + 1) / 2, (self.height + 1) / 2);
        let mut texels = vec![0u32; (width * height) as usize];
        // Rows in parallel: each texel depends on its own four alone.
        texels
            .par_chunks_mut(width as usize)
            .enumerate()
            .for_each(|(y, row)| {
                let y = y as i32;
                for (x, texel) in row.iter_mut().enumerate() {
                    let x = x as i32;
                    let mut sum = [0u32; 3];
                    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        let sx = (2 * x + dx).min(self.width - 1);
                        let sy = (2 * y + dy).min(self.height - 1);
                        let t = unpack_rgb(self.texels[(sy * self.width + sx) as usize]);
                        for c in 0..3 {
                            sum[c] += u32::from(t[c]);
                        }
                    }
                    let [r, g, b] = sum.map(|s| (s + 2) / 4);
                    *texel = r | g << 8 | b << 16;
                }
            });
        Level {
            width,
            height,
            texels,
        }
    }
}

/// Room for every level of the largest texture allowed (2²⁰ texels a side: 21 levels).
const MAX_LEVELS: usize = 32;

/// A mip chain: all levels in one buffer, with per-level tables indexed by level number, so
/// that a batch of samples at different levels is straight-line code the compiler vectorises.
#[derive(Debug, Clone, PartialEq)]
pub struct MipTexture {
    /// Every level's rows, each padded with one texel on either side: what lies past the row's
    /// ends for this addressing (the edge texel repeated when clamped, the other end when
    /// wrapped). So the texel pair `(x, x + 1)` that a bilinear sample reads is one 64-bit
    /// load for any `x` from −1 to `width − 1`, which the AVX-512 kernel gathers in one go. A
    /// level's row stride is `width + 2` and texel `(x, y)` is at `offset + y·(width + 2) + 1 + x`.
    texels: Vec<u32>,
    width: [i32; MAX_LEVELS],
    height: [i32; MAX_LEVELS],
    offset: [i32; MAX_LEVELS],
    /// Index of the coarsest level (1 × 1).
    top_level: usize,
    addressing: Addressing,
}

impl MipTexture {
    /// Builds the chain from a full-resolution image of packed texels (row-major).
    pub fn new(width: usize, height: usize, texels: Vec<u32>, addressing: Addressing) -> Self {
        assert_eq!(texels.len(), width * height, "texture size mismatch");
        assert!(width >= 1 && height >= 1, "empty texture");
        assert!(width <= 1 << 20 && height <= 1 << 20, "texture too large");
        // All levels together hold under 4/3 of the finest (and two texels a row more): their
        // offsets fit in i32.
        assert!(width * height <= 1 << 29, "texture too large");
        if addressing == Addressing::Wrap {
            assert!(
                width.is_power_of_two() && height.is_power_of_two(),
                "wrapped textures need power-of-two sizes"
            );
        }
        let mut level = Level {
            width: width as i32,
            height: height as i32,
            texels,
        };
        let mut chain = Self {
            texels: Vec::new(),
            width: [1; MAX_LEVELS],
            height: [1; MAX_LEVELS],
            offset: [0; MAX_LEVELS],
            top_level: 0,
            addressing,
        };
        for index in 0.. {
            chain.width[index] = level.width;
            chain.height[index] = level.height;
            chain.offset[index] = chain.texels.len() as i32;
            chain
                .texels
                .reserve((level.width as usize + 2) * level.height as usize);
            for row in level.texels.chunks_exact(level.width as usize) {
                let (first, last) = (row[0], row[row.len() - 1]);
                let (left, right) = match addressing {
                    Addressing::Clamp => (first, last),
                    Addressing::Wrap => (last, first),
                };
                chain.texels.push(left);
                chain.texels.extend_from_slice(row);
                chain.texels.push(right);
            }
            chain.top_level = index;
            if level.width == 1 && level.height == 1 {
                break;
            }
            level = level.downsampled();
        }
        // Levels past the top repeat it, so a lookup one level up from the top is valid.
        for index in chain.top_level + 1..MAX_LEVELS {
            chain.offset[index] = chain.offset[chain.top_level];
        }
        chain
    }

    /// Width of the finest level (texels).
    pub fn width(&self) -> usize {
        self.width[0] as usize
    }

    /// Height of the finest level (texels).
    pub fn height(&self) -> usize {
        self.height[0] as usize
    }

    /// Number of levels.
    pub fn level_count(&self) -> usize {
        self.top_level + 1
    }

    /// Bilinear sample of `level` at finest-level coordinates `(x, y)` in 1/256 texel.
    /// Branch-free, with every index clamped into the buffer, so a loop of these vectorises.
    #[inline(always)]
    fn bilinear<const WRAP: bool>(&self, level: usize, x: i32, y: i32) -> u32 {
        let level = level % MAX_LEVELS;
        let (width, height) = (self.width[level], self.height[level]);
        // This level's coordinates, shifted so texel centres fall on whole numbers.
        let (x, y) = ((x >> level) - ONE / 2, (y >> level) - ONE / 2);
        let (xi, yi) = (x >> FRACTION_BITS, y >> FRACTION_BITS);
        let (fx, fy) = ((x & (ONE - 1)) as u32, (y & (ONE - 1)) as u32);
        let (x0, x1, y0, y1) = if WRAP {
            let (mw, mh) = (width - 1, height - 1);
            (xi & mw, (xi + 1) & mw, yi & mh, (yi + 1) & mh)
        } else {
            let clamp = |v: i32, hi: i32| v.clamp(0, hi - 1);
            (
                clamp(xi, width),
                clamp(xi + 1, width),
                clamp(yi, height),
                clamp(yi + 1, height),
            )
        };
        let (base, stride) = (self.offset[level] + 1, width + 2);
        let (row0, row1) = (base + y0 * stride, base + y1 * stride);
        // Indices are in the buffer by construction; `get` keeps that unproven fact from
        // becoming a panic branch that would stop vectorisation.
        let texel = |i: i32| self.texels.get(i as usize).copied().unwrap_or(0);
        let top = lerp_packed(texel(row0 + x0), texel(row0 + x1), fx);
        let bottom = lerp_packed(texel(row1 + x0), texel(row1 + x1), fx);
        lerp_packed(top, bottom, fy)
    }

    #[inline(always)]
    fn trilinear<const WRAP: bool>(&self, u: f32, v: f32, lod: f32) -> u32 {
        let fixed = |c: f32, limit: i32| (c * ONE as f32).clamp(-limit as f32, limit as f32) as i32;
        let (x, y) = (fixed(u, COORDINATE_LIMIT), fixed(v, COORDINATE_LIMIT));
        let top = (self.top_level as i32) << FRACTION_BITS;
        let lod = fixed(lod, LOD_LIMIT).clamp(0, top);
        let level = (lod >> FRACTION_BITS) as usize;
        let blend = (lod & (ONE - 1)) as u32;
        // At the top level the blend is 0 and the level above repeats the top: the lerp then
        // returns the first sample exactly.
        lerp_packed(
            self.bilinear::<WRAP>(level, x, y),
            self.bilinear::<WRAP>(level + 1, x, y),
            blend,
        )
    }

    /// Trilinear sample at finest-level texel coordinates `(u, v)` (texel centres at
    /// integer + 0.5) and level of detail `lod` (0 = finest; clamped to the chain). Returns a
    /// packed texel.
    pub fn sample(&self, u: f32, v: f32, lod: f32) -> u32 {
        match self.addressing {
            Addressing::Wrap => self.trilinear::<true>(u, v, lod),
            Addressing::Clamp => self.trilinear::<false>(u, v, lod),
        }
    }

    /// [`sample`](Self::sample) for each `(u[k], v[k], lod[k])` into `out[k]`; as many samples
    /// as the shortest of the four slices.
    pub fn sample_batch(&self, u: &[f32], v: &[f32], lod: &[f32], out: &mut [u32]) {
        #[cfg(target_arch = "x86_64")]
        {
            type Kernel = fn(&MipTexture, &[f32], &[f32], &[f32], &mut [u32]);
            // The widest kernel the CPU has, for this texture's addressing.
            let (wrap, clamp): (Kernel, Kernel) = if avx512::available() {
                (avx512::sample_batch::<true>, avx512::sample_batch::<false>)
            } else if avx2::available() {
                (avx2::sample_batch::<true>, avx2::sample_batch::<false>)
            } else {
                (run::<true>, run::<false>)
            };
            let kernel = match self.addressing {
                Addressing::Wrap => wrap,
                Addressing::Clamp => clamp,
            };
            kernel(self, u, v, lod, out);
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.sample_batch_scalar(u, v, lod, out);
    }

    /// [`sample_batch`](Self::sample_batch) one lane at a time (the path on CPUs without AVX2,
    /// and the reference the vector path is tested against).
    pub fn sample_batch_scalar(&self, u: &[f32], v: &[f32], lod: &[f32], out: &mut [u32]) {
        match self.addressing {
            Addressing::Wrap => run::<true>(self, u, v, lod, out),
            Addressing::Clamp => run::<false>(self, u, v, lod, out),
        }
    }
}

fn run<const WRAP: bool>(texture: &MipTexture, u: &[f32], v: &[f32], lod: &[f32], out: &mut [u32]) {
    for (((out, &u), &v), &lod) in out.iter_mut().zip(u).zip(v).zip(lod) {
        *out = texture.trilinear::<WRAP>(u, v, lod);
    }
}

/// `log₂ x` for positive `x` from the float's bits: exact at powers of two, linear between,
/// continuous and increasing, within 0.09 of the true value. Enough to pick mip levels.
#[inline]
pub fn fast_log2(x: f32) -> f32 {
    (x.max(1e-30).to_bits() as f32) * (1.0 / (1u32 << 23) as f32) - 127.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use deckland_vision::simd::{Vectors, with_vectors_up_to};

    const WHITE: u32 = 0x00ff_ffff;

    fn checker(size: usize) -> MipTexture {
        let texels = (0..size * size)
            .map(|i| {
                if (i % size + i / size).is_multiple_of(2) {
                    WHITE
                } else {
                    0
                }
            })
            .collect();
        MipTexture::new(size, size, texels, Addressing::Wrap)
    }

    fn red(texel: u32) -> f32 {
        f32::from(unpack_rgb(texel)[0]) / 255.0
    }

    #[test]
    fn packed_lerp_matches_per_channel_arithmetic() {
        let (a, b) = (pack_rgb([0.1, 0.5, 0.9]), pack_rgb([0.8, 0.2, 0.0]));
        // Including all-0xFF lanes: the largest intermediate a lane can hold.
        let pairs = [
            (a, b),
            (0x00ff_ffff, 0x00ff_ffff),
            (0, 0x00ff_ffff),
            (0x00ff_ffff, 0),
        ];
        for (a, b) in pairs {
            for w in [0u32, 1, 77, 128, 255, 256] {
                let mixed = lerp_packed(a, b, w);
                assert_eq!(mixed >> 24, 0, "no carry out of the top lane");
                for (c, value) in unpack_rgb(mixed).iter().enumerate() {
                    let (x, y) = (f64::from(unpack_rgb(a)[c]), f64::from(unpack_rgb(b)[c]));
                    let exact = x + (y - x) * f64::from(w) / 256.0;
                    assert!(
                        (f64::from(*value) - exact).abs() <= 0.5 + 1e-9,
                        "w {w} channel {c}"
                    );
                }
            }
        }
    }

    #[test]
    fn chain_goes_down_to_one_texel_and_preserves_the_mean() {
        let t = checker(64);
        assert_eq!(t.level_count(), 7);
        assert!((red(t.sample(0.0, 0.0, 6.0)) - 0.5).abs() < 0.01);
    }

    #[test]
    fn sampling_at_texel_centres_returns_the_texels() {
        let t = checker(8);
        assert_eq!(t.sample(0.5, 0.5, 0.0), WHITE);
        assert_eq!(t.sample(1.5, 0.5, 0.0), 0);
        // Halfway between two texels: their average.
        assert!((red(t.sample(1.0, 0.5, 0.0)) - 0.5).abs() < 0.01);
    }

    #[test]
    fn a_checkerboard_seen_from_far_is_grey_not_aliased() {
        // Point sampling a fine checkerboard at a coarse stride aliases to all white or all
        // black; the mip chain gives the average.
        let t = checker(256);
        for k in 0..32 {
            let u = 0.5 + 8.0 * k as f32;
            assert!((red(t.sample(u, u, 3.0)) - 0.5).abs() < 0.01);
        }
    }

    #[test]
    fn fast_log2_is_exact_at_powers_of_two_and_close_between() {
        for k in -10..10 {
            let x = 2f32.powi(k);
            assert_eq!(fast_log2(x), k as f32);
            let mid = 1.5 * x;
            assert!((fast_log2(mid) - mid.log2()).abs() < 0.09);
            assert!(fast_log2(mid) > fast_log2(x) && fast_log2(mid) < fast_log2(2.0 * x));
        }
    }

    #[test]
    fn level_of_detail_blends_continuously() {
        // Random texels, so neighbouring levels differ and a jump at a level boundary would show.
        let mut state = 12345u64;
        let texels: Vec<u32> = (0..64 * 64)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 40) as u32 & 0x00ff_ffff
            })
            .collect();
        let t = MipTexture::new(64, 64, texels, Addressing::Wrap);
        let (level1, level2) = (
            red(t.sample(10.3, 20.7, 1.0)),
            red(t.sample(10.3, 20.7, 2.0)),
        );
        assert!(
            (level1 - level2).abs() > 0.01,
            "levels must differ for this test to mean anything"
        );
        for lod in [0.99, 1.5, 1.99] {
            let (a, b) = (
                red(t.sample(10.3, 20.7, lod)),
                red(t.sample(10.3, 20.7, lod + 0.02)),
            );
            assert!(
                (a - b).abs() < 0.02 * (level1 - level2).abs() + 0.005,
                "lod {lod}: {a} vs {b}"
            );
        }
    }

    /// A texture of random texels (so that every level differs from its neighbours).
    fn random_texture(width: usize, height: usize, addressing: Addressing) -> MipTexture {
        let mut state = 99u64;
        let texels = (0..width * height)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 40) as u32 & 0x00ff_ffff
            })
            .collect();
        MipTexture::new(width, height, texels, addressing)
    }

    #[test]
    fn batches_match_single_samples_bit_for_bit_on_every_path() {
        // Odd sizes (clamped) and power-of-two sizes (wrapped); coordinates inside, outside and
        // far outside the texture, levels below zero and past the top, and a lane count that
        // leaves a remainder after the eight-wide groups.
        // Tables of under 8 levels, of 8 to 15 (the vector path's in-register lookup, both
        // halves) and of 17 (its gather).
        for texture in [
            random_texture(37, 23, Addressing::Clamp),
            random_texture(64, 16, Addressing::Wrap),
            random_texture(1500, 3, Addressing::Clamp),
            random_texture(1 << 16, 2, Addressing::Wrap),
        ] {
            assert!(texture.top_level < 8 || texture.top_level >= 10);
            let mut state = 7u64;
            let mut uniform = |low: f32, high: f32| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                low + (high - low) * ((state >> 40) as f32 / (1u64 << 24) as f32)
            };
            let count = 1003;
            let mut u: Vec<f32> = (0..count).map(|_| uniform(-150.0, 150.0)).collect();
            let v: Vec<f32> = (0..count).map(|_| uniform(-100.0, 100.0)).collect();
            let lod: Vec<f32> = (0..count).map(|_| uniform(-2.0, 18.0)).collect();
            u[0] = 1e12;
            u[1] = -1e12;
            u[2] = 0.5;
            let singles: Vec<u32> = (0..count)
                .map(|k| texture.sample(u[k], v[k], lod[k]))
                .collect();
            for cap in [Vectors::Avx512, Vectors::Avx2, Vectors::Portable] {
                let mut batch = vec![0; count];
                with_vectors_up_to(cap, || texture.sample_batch(&u, &v, &lod, &mut batch));
                assert_eq!(batch, singles, "{cap:?} path");
            }
            let mut portable = vec![0; count];
            texture.sample_batch_scalar(&u, &v, &lod, &mut portable);
            assert_eq!(portable, singles, "portable path");
            // The levels really are mixed, and blends between them happen.
            assert!(lod.iter().any(|&l| l > 1.2 && l < 1.8) && lod.iter().any(|&l| l > 6.0));
        }
    }

    /// Groups read from runs, by vector path.
    #[derive(Debug, Default)]
    struct RunsRead {
        avx512: usize,
        /// Of the AVX-512 kernel's, those read from two runs.
        avx512_two: usize,
        avx2: usize,
    }

    impl std::ops::AddAssign for RunsRead {
        fn add_assign(&mut self, other: Self) {
            self.avx512 += other.avx512;
            self.avx512_two += other.avx512_two;
            self.avx2 += other.avx2;
        }
    }

    /// Samples a batch on every vector path (capped in turn), checks each against single
    /// samples (`context` says which batch failed), and counts the runs each path read.
    fn sample_on_every_path(
        texture: &MipTexture,
        (u, v, lod): (&[f32], &[f32], &[f32]),
        context: &str,
    ) -> RunsRead {
        let singles: Vec<u32> = (0..u.len())
            .map(|k| texture.sample(u[k], v[k], lod[k]))
            .collect();
        let counters = || {
            (
                RUNS_READ.with(std::cell::Cell::get),
                TWO_RUNS_READ.with(std::cell::Cell::get),
            )
        };
        let mut read = RunsRead::default();
        for cap in [Vectors::Avx512, Vectors::Avx2, Vectors::Portable] {
            let mut batch = vec![0; u.len()];
            let before = counters();
            with_vectors_up_to(cap, || texture.sample_batch(u, v, lod, &mut batch));
            let after = counters();
            let (runs, two) = (after.0 - before.0, after.1 - before.1);
            match cap {
                Vectors::Avx512 => {
                    read.avx512 += runs;
                    read.avx512_two += two;
                }
                Vectors::Avx2 => {
                    read.avx2 += runs;
                    assert_eq!(two, 0, "the AVX2 kernel reads no two runs");
                }
                Vectors::Portable => assert_eq!(runs, 0, "the portable loop reads no runs"),
            }
            assert_eq!(batch, singles, "{cap:?} path, {context}");
        }
        read
    }

    /// Batches of `count` lookups along straight lines through every level of each texture,
    /// with and without the coarser level's blend, sampled on every path. `lines` gives each
    /// level's lines from its size in finest texels and its texel: `(row, start, step,
    /// drift)`, lookup `k` at `u = start + k · step` and `v = row · height + (k − count/2) ·
    /// drift` (steps and drifts in the level's texels).
    fn sample_lines(
        textures: [MipTexture; 2],
        count: usize,
        lines: impl Fn(f32, f32) -> Vec<(f32, f32, f32, f32)>,
    ) -> RunsRead {
        let mut read = RunsRead::default();
        for texture in textures {
            for level in 0..=texture.top_level {
                let texel = (1u32 << level) as f32;
                let width = texture.width[level] as f32 * texel;
                let height = texture.height[level] as f32 * texel;
                for (row, start, step, drift) in lines(width, texel) {
                    for blend in [0.0, 0.5] {
                        let middle = (count / 2) as f32;
                        let u: Vec<f32> = (0..count)
                            .map(|k| start + k as f32 * step * texel)
                            .collect();
                        let v: Vec<f32> = (0..count)
                            .map(|k| row * height + (k as f32 - middle) * drift * texel)
                            .collect();
                        let lod = vec![level as f32 + blend; count];
                        read += sample_on_every_path(
                            &texture,
                            (&u, &v, &lod),
                            &format!("level {level}, start {start}, step {step}, drift {drift}"),
                        );
                    }
                }
            }
        }
        read
    }

    #[test]
    fn rows_of_neighbouring_texels_match_single_samples_on_every_path() {
        // Batches along texture rows, as an image row along the deck's axes reads them: runs of
        // neighbouring texels (the AVX-512 kernel's loads and permutes), forward and backward,
        // across the clamped edges and the wrapped seam, on every level up to the buffer's end;
        // steps too long for one run (two runs on AVX-512) and for two (the gathers).
        let mut runs_read = RunsRead::default();
        for textures in [
            [
                random_texture(37, 23, Addressing::Clamp),
                random_texture(64, 16, Addressing::Wrap),
            ],
            [
                random_texture(300, 5, Addressing::Clamp),
                random_texture(16, 8, Addressing::Wrap),
            ],
        ] {
            runs_read += sample_lines(textures, 64, |width, texel| {
                vec![
                    (0.5, -3.0, 0.3, 0.0),
                    (0.5, -3.0, 1.0, 0.0),
                    (0.2, width - 20.0 * texel, 1.9, 0.0),
                    (0.7, width + 2.0 * texel, -1.0, 0.0),
                    (0.9, 0.5 * width, -1.9, 0.0),
                    (0.5, -10.0, 3.0, 0.0),
                    (0.4, 0.2 * width, -5.0, 0.0),
                ]
            });
        }
        // The runs are read on every vector path the CPU has.
        let widest = deckland_vision::simd::widest();
        if widest >= Vectors::Avx512 {
            assert!(
                runs_read.avx512 - runs_read.avx512_two > 100,
                "{} AVX-512 groups read as one run",
                runs_read.avx512 - runs_read.avx512_two
            );
        }
        if widest >= Vectors::Avx2 {
            assert!(
                runs_read.avx2 > 100,
                "{} AVX2 groups read as runs",
                runs_read.avx2
            );
        }
    }

    #[test]
    fn slanted_rows_of_texels_read_as_two_runs_match_single_samples() {
        // Batches that drift across texture rows, as an image row a few degrees off the deck's
        // axes reads them: most groups of sixteen cross from one row to the next, whose pairs
        // the AVX-512 kernel takes from two runs. Forward and backward, rows up and down,
        // clamped and wrapped, on every level, with and without the coarser level's blend.
        let textures = [
            random_texture(61, 40, Addressing::Clamp),
            random_texture(64, 32, Addressing::Wrap),
        ];
        let read = sample_lines(textures, 96, |width, _| {
            vec![
                (0.5, -2.0, 0.9, 0.06),
                (0.5, 0.3 * width, 1.0, -0.05),
                (0.5, width + 1.0, -0.8, 0.04),
                (0.5, 0.7 * width, -1.0, -0.07),
            ]
        });
        // On a CPU with AVX-512, many groups cross rows and are read from two runs.
        if deckland_vision::simd::widest() >= Vectors::Avx512 {
            assert!(
                read.avx512_two > 100 && 3 * read.avx512_two > read.avx512,
                "{} AVX-512 groups read from runs, {} of them from two",
                read.avx512,
                read.avx512_two
            );
        }
    }

    #[test]
    fn odd_sizes_keep_their_last_texels() {
        let texels = vec![0x0000_00ff; 5 * 3];
        let t = MipTexture::new(5, 3, texels, Addressing::Clamp);
        // 5 × 3 → 3 × 2 → 2 × 1 → 1 × 1, all pure red.
        assert_eq!(t.level_count(), 4);
        assert_eq!(t.sample(4.5, 2.5, 1.0), 0x0000_00ff);
    }

    #[test]
    fn wrapping_repeats_and_clamping_holds_the_edge() {
        let t = checker(8);
        assert_eq!(
            t.sample(0.5 + 8.0, 0.5 - 16.0, 0.0),
            t.sample(0.5, 0.5, 0.0)
        );
        let ramp: Vec<u32> = (0..16)
            .map(|i| pack_rgb([i as f32 / 15.0, 0.0, 0.0]))
            .collect();
        let clamped = MipTexture::new(4, 4, ramp, Addressing::Clamp);
        assert_eq!(
            clamped.sample(-30.0, 0.5, 0.0),
            clamped.sample(0.5, 0.5, 0.0)
        );
    }
}
