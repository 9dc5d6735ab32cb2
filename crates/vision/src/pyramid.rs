//! Image pyramids with gradients, for pyramidal Lucas–Kanade.
//!
//! Level 0 is the frame itself; each next level is blurred with the 5-tap binomial kernel
//! `[1 4 6 4 1]/16` in each direction and keeps every second pixel (OpenCV's `pyrDown`, border
//! reflected about the edge pixel), so level `L` pixel `(u, v)` sits at `(2^L u, 2^L v)` of level 0.
//! Gradients are Scharr's `[3 10 3] ⊗ [−1 0 1] / 32`, in grey levels per pixel, border
//! replicated, taken where needed ([`scharr_at`]; Lucas–Kanade filters its windows).

use crate::image::{GrayImageRef, Plane};

/// The levels of one frame; buffers are reused from frame to frame. Gradients are taken where
/// they are needed ([`scharr_at`], and over tracking windows in `lk`), not over whole levels.
#[derive(Debug, Clone, Default)]
pub struct Pyramid {
    levels: Vec<Plane>,
    /// Row scratch for the separable blur.
    scratch: Plane,
}

/// Reflects an index about the edge pixel into `0..n` (`…2 1 | 0 1 2 … n−1 | n−2…`).
#[inline]
fn reflect(i: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    let mut i = i;
    if i < 0 {
        i = -i;
    }
    if i >= n {
        i = 2 * (n - 1) - i;
    }
    i.clamp(0, n - 1) as usize
}

impl Pyramid {
    /// Builds `levels` levels (≥ 1) of `frame`. Levels stop early when the image would shrink
    /// below 8 pixels a side.
    pub fn build(&mut self, frame: &GrayImageRef, levels: usize) {
        crate::simd::with_wide_vectors(
            #[inline(always)]
            || self.build_levels(frame, levels),
        );
    }

    #[inline(always)]
    fn build_levels(&mut self, frame: &GrayImageRef, levels: usize) {
        let levels = levels.max(1);
        self.levels.resize_with(levels, Plane::default);
        let base = &mut self.levels[0];
        base.resize(frame.width, frame.height);
        for (out, &p) in base.data_mut().iter_mut().zip(frame.pixels) {
            *out = f32::from(p);
        }
        let mut built = 1;
        while built < levels {
            let (finer, coarser) = self.levels.split_at_mut(built);
            let finer = &finer[built - 1];
            if finer.width() < 16 || finer.height() < 16 {
                break;
            }
            downsample(finer, &mut coarser[0], &mut self.scratch);
            built += 1;
        }
        self.levels.truncate(built);
    }

    /// Number of levels built.
    pub fn level_count(&self) -> usize {
        self.levels.len()
    }

    /// Level `l`'s intensities.
    pub fn level(&self, l: usize) -> &Plane {
        &self.levels[l]
    }
}

/// `pyrDown`: binomial blur, then every second pixel; size `⌈w/2⌉ × ⌈h/2⌉`.
#[inline(always)]
fn downsample(finer: &Plane, coarser: &mut Plane, rows: &mut Plane) {
    let (w, h) = (finer.width(), finer.height());
    let (cw, ch) = (w.div_ceil(2), h.div_ceil(2));
    // Vertical pass at the coarse rows, full width; then horizontal at the coarse columns.
    rows.resize(w, ch);
    for cv in 0..ch {
        let v = 2 * cv as isize;
        let [r0, r1, r2, r3, r4] = [-2, -1, 0, 1, 2].map(|d| finer.row(reflect(v + d, h)));
        let out = &mut rows.data_mut()[cv * w..(cv + 1) * w];
        // Zipped rows: no per-sample bounds checks, so the loop vectorises.
        let taps = r0.iter().zip(r1).zip(r2).zip(r3).zip(r4);
        for (o, ((((a, b), c), d), e)) in out.iter_mut().zip(taps) {
            *o = a + e + 4.0 * (b + d) + 6.0 * c;
        }
    }
    coarser.resize(cw, ch);
    let scale = 1.0 / 256.0;
    for cv in 0..ch {
        let row = &rows.data()[cv * w..(cv + 1) * w];
        let out = &mut coarser.data_mut()[cv * cw..(cv + 1) * cw];
        // Output `cu` is centred on column 2cu: with the row in pairs (2k, 2k + 1), its taps
        // are pair cu − 1, pair cu and the first of pair cu + 1. Zipped pairs keep the loop
        // free of bounds checks, so it vectorises.
        let pairs = row.chunks_exact(2);
        let interior = pairs.clone().zip(pairs.clone().skip(1)).zip(pairs.skip(2));
        for (o, ((before, centre), after)) in out.iter_mut().skip(1).zip(interior) {
            *o = scale * (before[0] + after[0] + 4.0 * (before[1] + centre[1]) + 6.0 * centre[0]);
        }
        // The outputs whose taps reach past an edge (the first, and the last one or two),
        // reflected.
        let at = |u: isize| row[reflect(u, w)];
        let interior_end = (w / 2).saturating_sub(1).max(1);
        for cu in std::iter::once(0).chain(interior_end..cw) {
            let u = 2 * cu as isize;
            out[cu] = scale * (at(u - 2) + at(u + 2) + 4.0 * (at(u - 1) + at(u + 1)) + 6.0 * at(u));
        }
    }
}

/// Scharr's gradient `(∂/∂u, ∂/∂v)` of `plane` at pixel `(u, v)` (grey levels per pixel),
/// border replicated.
pub fn scharr_at(plane: &Plane, u: usize, v: usize) -> (f32, f32) {
    let (w, h) = (plane.width(), plane.height());
    let (l, r) = (u.saturating_sub(1), (u + 1).min(w - 1));
    let (up, mid, down) = (
        plane.row(v.saturating_sub(1)),
        plane.row(v),
        plane.row((v + 1).min(h - 1)),
    );
    let scale = 1.0 / 32.0;
    (
        scale * (3.0 * (up[r] - up[l]) + 10.0 * (mid[r] - mid[l]) + 3.0 * (down[r] - down[l])),
        scale * (3.0 * (down[l] - up[l]) + 10.0 * (down[u] - up[u]) + 3.0 * (down[r] - up[r])),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(width: usize, height: usize, f: impl Fn(usize, usize) -> f32) -> Vec<u8> {
        (0..width * height)
            .map(|i| f(i % width, i / width).round().clamp(0.0, 255.0) as u8)
            .collect()
    }

    #[test]
    fn a_ramp_has_its_slope_as_gradient_on_every_level() {
        // I = 2u + 0.5v: Scharr is exact on a plane; pyrDown keeps a plane a plane, with the
        // slope doubled per level (coarse pixels are twice as wide).
        let pixels = frame(64, 48, |u, v| 2.0 * u as f32 + 0.5 * v as f32);
        let mut pyramid = Pyramid::default();
        pyramid.build(
            &GrayImageRef {
                width: 64,
                height: 48,
                pixels: &pixels,
            },
            3,
        );
        assert_eq!(pyramid.level_count(), 3);
        for l in 0..3 {
            let scale = (1 << l) as f32;
            let (w, h) = (pyramid.level(l).width(), pyramid.level(l).height());
            assert_eq!((w, h), (64 >> l, 48 >> l));
            // Away from the borders, where replication and reflection bend the plane.
            for v in 3..h - 3 {
                for u in 3..w - 3 {
                    let (gu, gv) = scharr_at(pyramid.level(l), u, v);
                    assert!(
                        (gu - 2.0 * scale).abs() < 0.06,
                        "level {l} ({u}, {v}): {gu}"
                    );
                    assert!(
                        (gv - 0.5 * scale).abs() < 0.06,
                        "level {l} ({u}, {v}): {gv}"
                    );
                }
            }
        }
    }

    #[test]
    fn downsampling_is_the_binomial_kernel_with_reflected_borders_at_every_pixel() {
        // Against the 5 × 5 kernel summed directly, for even and odd sizes (the edge outputs
        // take the reflecting path, the rest the paired one).
        for (width, height) in [(40, 30), (33, 17), (16, 16), (21, 18)] {
            let pixels = frame(width, height, |u, v| {
                ((u * 37 + v * 91 + u * v) % 251) as f32
            });
            let mut pyramid = Pyramid::default();
            pyramid.build(
                &GrayImageRef {
                    width,
                    height,
                    pixels: &pixels,
                },
                2,
            );
            let coarse = pyramid.level(1);
            assert_eq!(
                (coarse.width(), coarse.height()),
                (width.div_ceil(2), height.div_ceil(2))
            );
            let taps = [1.0f32, 4.0, 6.0, 4.0, 1.0];
            for cv in 0..coarse.height() {
                for cu in 0..coarse.width() {
                    let mut sum = 0.0;
                    for (j, ty) in taps.iter().enumerate() {
                        for (i, tx) in taps.iter().enumerate() {
                            let u = reflect(2 * cu as isize + i as isize - 2, width);
                            let v = reflect(2 * cv as isize + j as isize - 2, height);
                            sum += tx * ty * f32::from(pixels[v * width + u]);
                        }
                    }
                    let expected = sum / 256.0;
                    let got = coarse.row(cv)[cu];
                    assert!(
                        (got - expected).abs() < 1e-3,
                        "{width}×{height} at ({cu}, {cv}): {got} vs {expected}"
                    );
                }
            }
        }
    }

    #[test]
    fn downsampling_keeps_the_mean_and_rounds_sizes_up() {
        let pixels = frame(33, 17, |u, v| ((u * 7 + v * 13) % 256) as f32);
        let mean = pixels.iter().map(|&p| f64::from(p)).sum::<f64>() / pixels.len() as f64;
        let mut pyramid = Pyramid::default();
        pyramid.build(
            &GrayImageRef {
                width: 33,
                height: 17,
                pixels: &pixels,
            },
            2,
        );
        let coarse = pyramid.level(1);
        assert_eq!((coarse.width(), coarse.height()), (17, 9));
        let coarse_mean =
            coarse.data().iter().map(|&p| f64::from(p)).sum::<f64>() / coarse.data().len() as f64;
        assert!(
            (coarse_mean - mean).abs() < 0.05 * mean,
            "{coarse_mean} vs {mean}"
        );
    }

    #[test]
    fn tiny_images_stop_the_pyramid_early_without_panicking() {
        let pixels = vec![100u8; 10 * 10];
        let mut pyramid = Pyramid::default();
        pyramid.build(
            &GrayImageRef {
                width: 10,
                height: 10,
                pixels: &pixels,
            },
            4,
        );
        assert_eq!(pyramid.level_count(), 1);
        let pixels = vec![7u8; 1];
        pyramid.build(
            &GrayImageRef {
                width: 1,
                height: 1,
                pixels: &pixels,
            },
            3,
        );
        assert_eq!(scharr_at(pyramid.level(0), 0, 0), (0.0, 0.0));
    }
}
