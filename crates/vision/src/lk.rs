//! Pyramidal Lucas–Kanade point tracking (Bouguet's formulation, as in OpenCV's
//! `calcOpticalFlowPyrLK`).
//!
//! For each point, from the coarsest level down: the template window around the point in the
//! previous frame (intensities and gradients, bilinearly interpolated) gives the 2 × 2 structure
//! matrix `G`; Gauss–Newton steps `δ = G⁻¹ Σ (I − J) ∇I` move the estimate in the next frame
//! until `|δ|` falls below ε (on the coarser levels, whose answer only seeds the next one, a
//! looser ε) or the iterations run out; the displacement found seeds the next finer level
//! (doubled). Pixel coordinates follow OpenCV (centres at integers), so results are
//! comparable point for point.
//!
//! A point is rejected when its window has too little texture (the smallest eigenvalue of `G`
//! per window pixel, in (grey levels / px)², below [`LkParams::min_eigenvalue`]), when it leaves
//! the image, or, with the forward–backward check on, when tracking back does not return to
//! where it started. All buffers live in [`LkScratch`] and the caller's vectors: a frame's
//! tracking allocates nothing once they have grown.

use nalgebra::Point2;

use crate::image::Plane;
use crate::pyramid::Pyramid;

/// Tracker settings. The defaults are OpenCV's usual ones: 21 × 21 window, 3 levels (OpenCV's
/// `maxLevel = 2`), 30 iterations, ε = 0.01 px; except that the coarser levels stop at 0.1 px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LkParams {
    /// Window side (px, odd).
    pub window_px: usize,
    /// Pyramid levels, the frame itself included.
    pub levels: usize,
    /// Gauss–Newton iterations per level, at most.
    pub max_iterations: usize,
    /// Stop when a step is shorter than this (px).
    pub epsilon_px: f32,
    /// The same, on the coarser levels (their px): their answer only seeds the next level,
    /// which starts within twice this (its px) of its own answer and refines from there, down
    /// to `epsilon_px` on the frame itself.
    pub coarse_epsilon_px: f32,
    /// Smallest eigenvalue of `G` divided by the window's pixel count, in (grey levels / px)²,
    /// below which a point is rejected. 0.1 corresponds to OpenCV's `minEigThreshold = 1e-4`.
    pub min_eigenvalue: f32,
    /// Forward–backward check: reject a point whose backward track misses its start by more
    /// than this (px). `None`: no check.
    pub forward_backward_px: Option<f32>,
}

impl Default for LkParams {
    fn default() -> Self {
        Self {
            window_px: 21,
            // OpenCV's maxLevel 2. Two levels are ~10 % faster in perception; without
            // predicted starts they lose points in the jolt of a manoeuvre's start
            // (paper-derotation's first frames gave W off by 2 1/s), with them they measure W as
            // well as three on the paper scenarios. Three keep a margin for motion the
            // prediction misses.
            levels: 3,
            max_iterations: 30,
            epsilon_px: 0.01,
            coarse_epsilon_px: 0.1,
            min_eigenvalue: 0.1,
            forward_backward_px: None,
        }
    }
}

/// The outcome for one point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TrackStatus {
    /// Tracked; the position is valid.
    Tracked,
    /// Too little texture in the window.
    LowTexture,
    /// The window left the image.
    OutOfImage,
    /// Tracking back did not return to the start.
    ForwardBackward,
}

/// Scratch buffers of the tracker.
#[derive(Debug, Clone, Default)]
pub struct LkScratch {
    /// Template intensities and gradients, one window each.
    template: Vec<f32>,
    template_u: Vec<f32>,
    template_v: Vec<f32>,
    backward: Vec<Point2<f32>>,
    backward_status: Vec<TrackStatus>,
    /// Samples of a window that crosses the image border.
    patch: Vec<f32>,
    /// Column mask of a window row.
    mask: Vec<f32>,
}

/// Bilinear weights and the integer corner of a window whose top-left sample is at `origin`.
#[inline]
fn corner_and_weights(origin: Point2<f32>) -> ((isize, isize), [f32; 4]) {
    let (x0, y0) = (origin.x.floor(), origin.y.floor());
    let (a, b) = (origin.x - x0, origin.y - y0);
    (
        (x0 as isize, y0 as isize),
        [(1.0 - a) * (1.0 - b), a * (1.0 - b), (1.0 - a) * b, a * b],
    )
}

/// Window rows are stored padded to a multiple of this many samples (the vector width), the
/// padding's gradients zero, so the inner loops run over whole vectors.
const LANES: usize = 8;

/// Padded row length of a window of `side` pixels.
fn padded(side: usize) -> usize {
    side.div_ceil(LANES) * LANES
}

/// Samples laid out in rows: sample `(i, j)` at `data[origin + i · row_stride + j]`. A window
/// of a plane, or a buffer of its own.
#[derive(Clone, Copy)]
pub(crate) struct View<'a> {
    /// The plane or buffer.
    pub data: &'a [f32],
    /// Index of sample (0, 0).
    pub origin: usize,
    /// Distance between rows.
    pub row_stride: usize,
}

impl View<'_> {
    /// Whether `rows × columns` samples from the origin are in `data`.
    pub(crate) fn holds(&self, rows: usize, columns: usize) -> bool {
        rows == 0 || self.origin + (rows - 1) * self.row_stride + columns <= self.data.len()
    }

    /// `len` samples of row `i`.
    #[inline(always)]
    fn row(&self, i: usize, len: usize) -> &[f32] {
        let start = self.origin + i * self.row_stride;
        &self.data[start..start + len]
    }
}

/// Whether a window of `side` pixels with top-left `corner` has left `plane` altogether
/// (OpenCV's test: the point is then lost).
fn window_off_image(plane: &Plane, corner: (isize, isize), side: usize) -> bool {
    let side = side as isize;
    corner.0 < -side
        || corner.0 >= plane.width() as isize
        || corner.1 < -side
        || corner.1 >= plane.height() as isize
}

/// Whether a window with top-left `corner` reading `rows × columns` samples lies inside
/// `plane`.
fn inside(plane: &Plane, corner: (isize, isize), rows: usize, columns: usize) -> bool {
    corner.0 >= 0
        && corner.1 >= 0
        && corner.0 + columns as isize <= plane.width() as isize
        && corner.1 + rows as isize <= plane.height() as isize
}

/// The `rows × columns` samples of `plane` from `corner`: a view of the plane itself when they
/// lie inside, otherwise a copy into `patch` with the border replicated (so windows across the
/// border cost one copy, not a clamp per tap).
#[inline(always)]
fn region<'a>(
    plane: &'a Plane,
    corner: (isize, isize),
    rows: usize,
    columns: usize,
    patch: &'a mut Vec<f32>,
) -> View<'a> {
    if inside(plane, corner, rows, columns) {
        return View {
            data: plane.data(),
            origin: corner.1 as usize * plane.width() + corner.0 as usize,
            row_stride: plane.width(),
        };
    }
    let (width, height) = (plane.width() as isize, plane.height() as isize);
    // Columns inside the plane, copied as a slice; those beyond either edge repeat it.
    let first = corner.0.clamp(0, width);
    let end = (corner.0 + columns as isize).clamp(0, width);
    let (left, right) = (
        (first - corner.0) as usize,
        (corner.0 + columns as isize - end) as usize,
    );
    patch.clear();
    for i in 0..rows as isize {
        let row = plane.row((corner.1 + i).clamp(0, height - 1) as usize);
        if end > first {
            let (a, b) = (first as usize, end as usize);
            patch.extend(std::iter::repeat_n(row[a], left));
            patch.extend_from_slice(&row[a..b]);
            patch.extend(std::iter::repeat_n(row[b - 1], right));
        } else {
            // The whole window beyond one edge: every column repeats that edge.
            let edge = row[corner.0.clamp(0, width - 1) as usize];
            patch.extend(std::iter::repeat_n(edge, columns));
        }
    }
    View {
        data: patch,
        origin: 0,
        row_stride: columns,
    }
}

/// Whether the AVX2 kernels run (the CPU has AVX2, and tests have not switched them off).
#[cfg(target_arch = "x86_64")]
fn use_vector_kernels() -> bool {
    crate::simd::widest() >= crate::simd::Vectors::Avx2
}

/// Scharr gradients (grey levels per pixel) of the `side × stride` window whose samples, with a
/// one-sample margin all round, `source` holds from its origin: into `gu` and `gv`, rows of
/// `stride`.
#[inline(never)]
fn gradient_windows(source: &View, side: usize, stride: usize, gu: &mut [f32], gv: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if use_vector_kernels() {
        crate::lk_avx2::gradient_windows(source, side, stride, gu, gv);
        return;
    }
    let scale = 1.0 / 32.0;
    {
        {
            let rows = gu.chunks_exact_mut(stride).zip(gv.chunks_exact_mut(stride));
            for (i, (out_u, out_v)) in rows.enumerate().take(side) {
                let (up, mid, down) = (
                    source.row(i, stride + 2),
                    source.row(i + 1, stride + 2),
                    source.row(i + 2, stride + 2),
                );
                let left = up.iter().zip(mid).zip(down);
                let right = up[2..].iter().zip(&mid[2..]).zip(&down[2..]);
                let centre = up[1..].iter().zip(&down[1..]);
                let taps = left.zip(right).zip(centre);
                for ((o_u, o_v), ((((ul, ml), dl), ((ur, mr), dr)), (uc, dc))) in
                    out_u.iter_mut().zip(out_v.iter_mut()).zip(taps)
                {
                    *o_u = scale * (3.0 * (ur - ul) + 10.0 * (mr - ml) + 3.0 * (dr - dl));
                    *o_v = scale * (3.0 * (dl - ul) + 10.0 * (dc - uc) + 3.0 * (dr - ur));
                }
            }
        }
    }
}

/// Fills `out` (`side` rows of `stride`) with the bilinear window of `source` (`side + 1` rows
/// of `stride + 1`), weights `w`.
fn sample_window(source: &View, w: [f32; 4], side: usize, stride: usize, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if use_vector_kernels() {
        crate::lk_avx2::sample_window(source, w, side, stride, out);
        return;
    }
    for (i, out_row) in out.chunks_exact_mut(stride).enumerate().take(side) {
        let (r0, r1) = (source.row(i, stride + 1), source.row(i + 1, stride + 1));
        // Zipped rows: no per-sample bounds checks, so the loop vectorises.
        let taps = r0[..stride]
            .iter()
            .zip(&r0[1..])
            .zip(&r1[..stride])
            .zip(&r1[1..]);
        for (o, (((a, b), c), d)) in out_row.iter_mut().zip(taps) {
            *o = w[0] * a + w[1] * b + w[2] * c + w[3] * d;
        }
    }
}

/// `(Σ (m u)², Σ (m u)(m v), Σ (m v)²)` over `side` rows of `stride` (`m` the column mask:
/// 1 inside the window, 0 on the padding): per-lane partial sums per row (a float sum in one
/// accumulator is a serial chain), rows added in order, lanes summed in order — the AVX2
/// kernel's order exactly.
fn structure_sums(u: &View, v: &View, mask: &[f32], side: usize, stride: usize) -> (f32, f32, f32) {
    #[cfg(target_arch = "x86_64")]
    if use_vector_kernels() {
        return crate::lk_avx2::structure_sums(u, v, mask, side, stride);
    }
    let (mut s11, mut s12, mut s22) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
    for i in 0..side {
        let (row_u, row_v) = (u.row(i, stride), v.row(i, stride));
        let (mut r11, mut r12, mut r22) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
        let chunks = row_u
            .chunks_exact(LANES)
            .zip(row_v.chunks_exact(LANES))
            .zip(mask.chunks_exact(LANES));
        for ((u, v), m) in chunks {
            for l in 0..LANES {
                let (a, b) = (u[l] * m[l], v[l] * m[l]);
                r11[l] += a * a;
                r12[l] += a * b;
                r22[l] += b * b;
            }
        }
        for l in 0..LANES {
            s11[l] += r11[l];
            s12[l] += r12[l];
            s22[l] += r22[l];
        }
    }
    (s11.iter().sum(), s12.iter().sum(), s22.iter().sum())
}

/// `(Σ (J − I) m I_u, Σ (J − I) m I_v)`: `J` the bilinear window of `next` (weights `w`),
/// `[I, I_u, I_v]` the template's views, `m` the column mask.
#[inline(never)]
fn mismatch(
    next: &View,
    w: [f32; 4],
    template: [&View; 3],
    mask: &[f32],
    side: usize,
    stride: usize,
) -> (f32, f32) {
    #[cfg(target_arch = "x86_64")]
    if use_vector_kernels() {
        return crate::lk_avx2::mismatch(next, w, template, mask, side, stride);
    }
    let [t, tu, tv] = template;
    // LANES partial sums, kept in vector lanes.
    let (mut su, mut sv) = ([0.0f32; LANES], [0.0f32; LANES]);
    for i in 0..side {
        let (r0, r1) = (next.row(i, stride + 1), next.row(i + 1, stride + 1));
        let (t, tu, tv) = (t.row(i, stride), tu.row(i, stride), tv.row(i, stride));
        // Per-row sums, added to the totals once per row (the AVX2 kernel's order).
        let (mut ru, mut rv) = ([0.0f32; LANES], [0.0f32; LANES]);
        for c in 0..stride / LANES {
            let j = c * LANES;
            let (Some(a0), Some(a1), Some(b0), Some(b1), Some(tj), Some(uj), Some(vj), Some(mj)) = (
                r0[j..].first_chunk::<LANES>(),
                r0[j + 1..].first_chunk::<LANES>(),
                r1[j..].first_chunk::<LANES>(),
                r1[j + 1..].first_chunk::<LANES>(),
                t[j..].first_chunk::<LANES>(),
                tu[j..].first_chunk::<LANES>(),
                tv[j..].first_chunk::<LANES>(),
                mask[j..].first_chunk::<LANES>(),
            ) else {
                continue;
            };
            for l in 0..LANES {
                let j_value = w[0] * a0[l] + w[1] * a1[l] + w[2] * b0[l] + w[3] * b1[l];
                let diff = j_value - tj[l];
                ru[l] += diff * (uj[l] * mj[l]);
                rv[l] += diff * (vj[l] * mj[l]);
            }
        }
        for l in 0..LANES {
            su[l] += ru[l];
            sv[l] += rv[l];
        }
    }
    (su.iter().sum(), sv.iter().sum())
}

/// Tracks `points` (previous frame, level-0 pixels) into the next frame. On return
/// `tracked[i]` and `status[i]` belong to `points[i]`; `initial` optionally gives a guess of
/// each point's position in the next frame (the previous position when `None`).
pub fn track(
    params: &LkParams,
    previous: &Pyramid,
    next: &Pyramid,
    points: &[Point2<f32>],
    initial: Option<&[Point2<f32>]>,
    tracked: &mut Vec<Point2<f32>>,
    status: &mut Vec<TrackStatus>,
    scratch: &mut LkScratch,
) {
    crate::simd::with_wide_vectors(
        #[inline(always)]
        || {
            track_one_way(
                params, previous, next, points, initial, tracked, status, scratch,
            )
        },
    );
    let Some(limit) = params.forward_backward_px else {
        return;
    };
    let mut backward = std::mem::take(&mut scratch.backward);
    let mut backward_status = std::mem::take(&mut scratch.backward_status);
    crate::simd::with_wide_vectors(
        #[inline(always)]
        || {
            track_one_way(
                params,
                next,
                previous,
                tracked,
                Some(points),
                &mut backward,
                &mut backward_status,
                scratch,
            )
        },
    );
    for (((s, back), back_status), start) in status
        .iter_mut()
        .zip(&backward)
        .zip(&backward_status)
        .zip(points)
    {
        if *s == TrackStatus::Tracked
            && (*back_status != TrackStatus::Tracked || (back - start).norm() > limit)
        {
            *s = TrackStatus::ForwardBackward;
        }
    }
    scratch.backward = backward;
    scratch.backward_status = backward_status;
}

#[inline(always)]
fn track_one_way(
    params: &LkParams,
    previous: &Pyramid,
    next: &Pyramid,
    points: &[Point2<f32>],
    initial: Option<&[Point2<f32>]>,
    tracked: &mut Vec<Point2<f32>>,
    status: &mut Vec<TrackStatus>,
    scratch: &mut LkScratch,
) {
    tracked.clear();
    status.clear();
    let side = params.window_px.max(3) | 1;
    let half = ((side - 1) / 2) as f32;
    let area = (side * side) as f32;
    let stride = padded(side);
    scratch
        .template
        .resize((side + 2) * padded(stride + 2), 0.0);
    scratch.template_u.resize(side * stride, 0.0);
    scratch.template_v.resize(side * stride, 0.0);
    // 1 on the window's columns, 0 on the padding that rounds rows up to whole vectors.
    scratch.mask.clear();
    scratch
        .mask
        .extend((0..stride).map(|j| if j < side { 1.0 } else { 0.0 }));
    let levels = params
        .levels
        .max(1)
        .min(previous.level_count())
        .min(next.level_count());
    for (index, &point) in points.iter().enumerate() {
        let start = initial.and_then(|g| g.get(index)).copied().unwrap_or(point);
        let top_scale = 1.0 / (1u32 << (levels - 1)) as f32;
        // Displacement guess at the current level.
        let mut displacement = (start - point) * top_scale;
        let mut outcome = TrackStatus::Tracked;
        for level in (0..levels).rev() {
            let scale = 1.0 / (1u32 << level) as f32;
            let here = Point2::from(point.coords * scale);
            let image = previous.level(level);
            let (corner, w) = corner_and_weights(here - nalgebra::Vector2::repeat(half));
            if window_off_image(image, corner, side) {
                if level == 0 {
                    outcome = TrackStatus::OutOfImage;
                }
                break;
            }
            let LkScratch {
                template,
                template_u,
                template_v,
                patch,
                mask,
                ..
            } = &mut *scratch;
            // The template's intensities, with a one-pixel margin for its gradients (Scharr
            // on the window: the same as interpolating gradient planes, since both filters
            // are linear and shift-invariant). On whole pixels (points chosen on the grid sit
            // on them at every level) the intensities are the plane's own samples, read in
            // place; otherwise they are interpolated.
            let margin_corner = (corner.0 - 1, corner.1 - 1);
            let wide = padded(stride + 2);
            let whole =
                w == [1.0, 0.0, 0.0, 0.0] && inside(image, margin_corner, side + 2, stride + 2);
            let with_margin = if whole {
                View {
                    data: image.data(),
                    origin: margin_corner.1 as usize * image.width() + margin_corner.0 as usize,
                    row_stride: image.width(),
                }
            } else {
                let source = region(image, margin_corner, side + 3, wide + 1, patch);
                sample_window(&source, w, side + 2, wide, template);
                View {
                    data: template,
                    origin: 0,
                    row_stride: wide,
                }
            };
            gradient_windows(&with_margin, side, stride, template_u, template_v);
            let views = [
                View {
                    origin: with_margin.origin + with_margin.row_stride + 1,
                    ..with_margin
                },
                View {
                    data: template_u,
                    origin: 0,
                    row_stride: stride,
                },
                View {
                    data: template_v,
                    origin: 0,
                    row_stride: stride,
                },
            ];
            let (a11, a12, a22) = structure_sums(&views[1], &views[2], mask, side, stride);
            let det = a11 * a22 - a12 * a12;
            let min_eigenvalue =
                (a11 + a22 - ((a11 - a22) * (a11 - a22) + 4.0 * a12 * a12).sqrt()) / (2.0 * area);
            if min_eigenvalue < params.min_eigenvalue || det < f32::EPSILON {
                if level == 0 {
                    outcome = TrackStatus::LowTexture;
                }
                // Keep the guess and try the finer level.
                if level > 0 {
                    displacement *= 2.0;
                }
                continue;
            }
            let inverse_det = 1.0 / det;
            let mut estimate = here + displacement;
            let mut previous_step = nalgebra::Vector2::zeros();
            for iteration in 0..params.max_iterations {
                let (corner, w) = corner_and_weights(estimate - nalgebra::Vector2::repeat(half));
                let next_image = next.level(level);
                if window_off_image(next_image, corner, side) {
                    if level == 0 {
                        outcome = TrackStatus::OutOfImage;
                    }
                    break;
                }
                let source = region(next_image, corner, side + 1, stride + 1, patch);
                let (bu, bv) = mismatch(
                    &source,
                    w,
                    [&views[0], &views[1], &views[2]],
                    mask,
                    side,
                    stride,
                );
                let step = nalgebra::Vector2::new(
                    (a12 * bv - a22 * bu) * inverse_det,
                    (a12 * bu - a11 * bv) * inverse_det,
                );
                estimate += step;
                let epsilon = if level == 0 {
                    params.epsilon_px
                } else {
                    params.coarse_epsilon_px
                };
                if step.norm_squared() <= epsilon * epsilon {
                    break;
                }
                // An estimate bouncing between two positions: settle halfway.
                if iteration > 0 && (step + previous_step).norm() < 0.01 {
                    estimate -= step * 0.5;
                    break;
                }
                previous_step = step;
            }
            displacement = estimate - here;
            if outcome == TrackStatus::OutOfImage {
                break;
            }
            if level > 0 {
                displacement *= 2.0;
            }
        }
        tracked.push(point + displacement);
        status.push(outcome);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GrayImageRef;
    use crate::simd::{Vectors, with_vectors_up_to};

    /// A smooth textured image, shifted by `(du, dv)`: pixel (u, v) shows f(u − du, v − dv).
    fn textured(width: usize, height: usize, du: f64, dv: f64) -> Vec<u8> {
        (0..width * height)
            .map(|i| {
                let (u, v) = ((i % width) as f64 - du, (i / width) as f64 - dv);
                let f = 128.0
                    + 40.0 * (0.21 * u + 0.05 * v).sin()
                    + 35.0 * (0.07 * u - 0.23 * v).cos()
                    + 25.0 * (0.13 * u + 0.17 * v + 1.0).sin() * (0.05 * v).cos();
                f.round().clamp(0.0, 255.0) as u8
            })
            .collect()
    }

    /// `track` with fresh buffers: the tracked positions and their status.
    fn track_points(
        params: &LkParams,
        before: &Pyramid,
        after: &Pyramid,
        points: &[Point2<f32>],
        initial: Option<&[Point2<f32>]>,
    ) -> (Vec<Point2<f32>>, Vec<TrackStatus>) {
        let (mut tracked, mut status, mut scratch) = (Vec::new(), Vec::new(), LkScratch::default());
        track(
            params,
            before,
            after,
            points,
            initial,
            &mut tracked,
            &mut status,
            &mut scratch,
        );
        (tracked, status)
    }

    fn pyramid(pixels: &[u8], width: usize, height: usize) -> Pyramid {
        let mut p = Pyramid::default();
        p.build(
            &GrayImageRef {
                width,
                height,
                pixels,
            },
            3,
        );
        p
    }

    #[test]
    fn known_shifts_are_recovered_to_a_few_hundredths_of_a_pixel() {
        let (w, h) = (200, 160);
        let before = pyramid(&textured(w, h, 0.0, 0.0), w, h);
        let points: Vec<Point2<f32>> = (0..6)
            .flat_map(|i| {
                (0..5).map(move |j| Point2::new(40.0 + 24.0 * i as f32, 30.0 + 24.0 * j as f32))
            })
            .collect();
        for (du, dv) in [(0.3, -0.2), (2.6, 1.4), (-6.3, 4.1), (9.0, -7.5)] {
            let after = pyramid(&textured(w, h, du, dv), w, h);
            let (tracked, status) =
                track_points(&LkParams::default(), &before, &after, &points, None);
            for ((p, t), s) in points.iter().zip(&tracked).zip(&status) {
                assert_eq!(*s, TrackStatus::Tracked, "shift ({du}, {dv}) at {p:?}");
                let error = ((t.x - p.x) as f64 - du).hypot((t.y - p.y) as f64 - dv);
                // 8-bit rounding of the images limits the accuracy.
                assert!(error < 0.03, "shift ({du}, {dv}) at {p:?}: error {error}");
            }
        }
    }

    #[test]
    fn vector_and_portable_loops_track_identically() {
        let (w, h) = (160, 120);
        let before = pyramid(&textured(w, h, 0.0, 0.0), w, h);
        let after = pyramid(&textured(w, h, 3.7, -2.2), w, h);
        // Inside, and near the border (windows across it go through the patch copy).
        // On whole pixels at every level (the template read in place) and off them (the
        // template interpolated).
        let points: Vec<Point2<f32>> = (0..40)
            .map(|k| Point2::new(3.0 + 3.9 * k as f32, 2.0 + 2.9 * k as f32))
            .chain((0..30).map(|k| Point2::new(12.0 + 4.0 * k as f32, 8.0 + 4.0 * (k % 25) as f32)))
            .collect();
        let run = |cap: Vectors| {
            with_vectors_up_to(cap, || {
                track_points(&LkParams::default(), &before, &after, &points, None)
            })
        };
        let vector = run(Vectors::Avx512);
        for cap in [Vectors::Avx2, Vectors::Portable] {
            let capped = run(cap);
            assert_eq!(vector.1, capped.1);
            assert!(vector.0 == capped.0, "the {cap:?} path differs");
        }
        assert!(
            vector
                .1
                .iter()
                .filter(|s| **s == TrackStatus::Tracked)
                .count()
                > 30
        );
    }

    #[test]
    fn flat_windows_and_points_leaving_the_image_are_rejected() {
        let (w, h) = (120, 100);
        let mut flat = textured(w, h, 0.0, 0.0);
        // A flat patch around (30, 30).
        for v in 10..50 {
            for u in 10..50 {
                flat[v * w + u] = 90;
            }
        }
        let before = pyramid(&flat, w, h);
        let after = pyramid(&flat, w, h);
        let points = [Point2::new(30.0, 30.0), Point2::new(80.0, 60.0)];
        let (_, status) = track_points(&LkParams::default(), &before, &after, &points, None);
        assert_eq!(status, [TrackStatus::LowTexture, TrackStatus::Tracked]);
        // Far off the image: out.
        let guess = [Point2::new(30.0, 30.0), Point2::new(80.0 + 500.0, 60.0)];
        let (_, status) =
            track_points(&LkParams::default(), &before, &after, &points, Some(&guess));
        assert_eq!(status[1], TrackStatus::OutOfImage);
    }

    #[test]
    fn forward_backward_check_flags_a_track_into_an_occluded_patch() {
        let (w, h) = (160, 120);
        let before_pixels = textured(w, h, 0.0, 0.0);
        let mut after_pixels = textured(w, h, 1.5, 0.5);
        // Something new covers the area around (100, 60) in the next frame.
        for v in 45..75 {
            for u in 85..115 {
                after_pixels[v * w + u] = ((u * 37 + v * 91) % 200) as u8;
            }
        }
        let (before, after) = (pyramid(&before_pixels, w, h), pyramid(&after_pixels, w, h));
        let points = [Point2::new(40.0, 40.0), Point2::new(100.0, 60.0)];
        let params = LkParams {
            forward_backward_px: Some(0.5),
            ..LkParams::default()
        };
        let (_, status) = track_points(&params, &before, &after, &points, None);
        assert_eq!(status[0], TrackStatus::Tracked);
        assert_eq!(status[1], TrackStatus::ForwardBackward);
        // Without the check the same point passes as tracked.
        let (_, status) = track_points(&LkParams::default(), &before, &after, &points, None);
        assert_eq!(status[1], TrackStatus::Tracked);
    }
}
