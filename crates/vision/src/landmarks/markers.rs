//! The target's AprilTag 36h11 markers found in a frame: which of the layout's markers, and
//! their four corners to sub-pixel. They are the landmarks below the height where the red
//! square still fits in the view.
//!
//! # Method
//! 0. **Value plane.** The frame's largest channel (the HSV value) per pixel, once per frame;
//!    steps 1–3 run on it or, for tags several times the smallest side (as near the deck), on
//!    its half-resolution copy (2 × 2 means: a quarter of the pixels), steps 4–5 always at full
//!    resolution.
//! 1. **Dark mask.** A pixel is dark when its value is below a local threshold: halfway between
//!    the least and the largest value over the 3 × 3 tiles of 8 × 8 pixels around it, where
//!    they differ by at least `min_contrast` (elsewhere nothing is dark: a uniform patch of deck
//!    holds no tag). A tag's black cells are dark; its white cells, its white ring and the red
//!    square around it are bright. (A threshold for the whole frame fails where the target is a
//!    small part of it.)
//! 2. **Components.** The dark runs joined into 8-connected components (union–find over runs,
//!    as for the red square). A tag's black ring, with the black data cells that touch it, is one
//!    component; components too small for `min_side_px` or touching the image border are
//!    dropped.
//! 3. **Quadrilateral.** The convex hull of the component's row ends; its two points farthest
//!    apart are opposite corners, and the hull points farthest from their diagonal on either side
//!    the other two.
//! 4. **Decoding.** A homography maps the tag's square onto the quadrilateral (in ideal pixels,
//!    through the lens with one); the 10 × 10 cells are sampled at their centres. The black ring
//!    and the white ring give the black and white levels, and must read as such; the 36 data
//!    cells, read at the levels' midpoint in each of the four rotations, must match one of the
//!    layout's markers within `max_bit_errors` bits (the family's codes differ in 11 or more).
//!    The matching rotation puts the corners in the tag's order.
//! 5. **Sub-pixel corners.** Across each side, away from the corners, profiles of the value
//!    normalised between the black and white levels, spanning exactly ±reach; for a step
//!    blurred by any symmetric kernel (area sampling, optics) the profile's integral places the
//!    edge exactly. A total-least-squares line through the edge points (in ideal pixels with a
//!    lens, where the sides are straight, the lens linearised over each short profile; a
//!    second fit without outliers), and the corners at the lines' intersections. Two passes
//!    (three from a half-resolution quadrilateral), each across the sides the last refined, with
//!    the rings' levels read again from its corners; the passes before the last use fewer
//!    profiles.
//!
//! Pixel convention as for the red square: pixel centres at integer coordinates.

use nalgebra::{Matrix2, Matrix3, Point2, SMatrix, SVector, Vector3};

use super::components::{find_root, label_runs};
use super::mask::Run;
use super::{LensMap, RgbImageRef, V2};
use crate::target::{FiducialMarker, TAG36H11_CODES, tag36h11};

/// Marker detection settings. Defaults: sides of at least 16 px (2 px per cell), up to 2 bits
/// wrong, a contrast of at least 40 levels between the black and the white ring.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerConfig {
    /// The shortest side of a marker's black square that is decoded (px).
    pub min_side_px: f64,
    /// The most data bits that may read wrong.
    pub max_bit_errors: u32,
    /// The least difference between the white and the black ring's mean values (0–255).
    pub min_contrast: f64,
    /// 1, or 2 to search the quadrilaterals at half the resolution (each tag still decoded and
    /// its corners refined at full resolution): a quarter of the pixels for tags whose sides are
    /// several times `min_side_px`, as near the deck. Values above 2 act as 2.
    pub quad_decimation: usize,
}

impl Default for MarkerConfig {
    fn default() -> Self {
        Self {
            min_side_px: 16.0,
            max_bit_errors: 2,
            min_contrast: 40.0,
            quad_decimation: 1,
        }
    }
}

/// A marker found in a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectedMarker {
    /// Its index in the layout's markers.
    pub index: usize,
    /// Its tag id.
    pub id: usize,
    /// The corners of its black square (px), in the tag's order: top-left, top-right,
    /// bottom-right, bottom-left of the tag image (as [`FiducialMarker::corners_in_deck_m`]).
    pub corners_px: [Point2<f64>; 4],
    /// Data bits that read wrong.
    pub bit_errors: u32,
}

/// Reusable buffers of [`detect_markers`].
#[derive(Debug, Default)]
pub struct MarkerScratch {
    value_plane: Vec<u8>,
    half_plane: Vec<u8>,
    pair_sums: Vec<u16>,
    mask_row: Vec<u8>,
    runs: Vec<Run>,
    row_first: Vec<usize>,
    parent: Vec<usize>,
    tile_thresholds: Vec<u8>,
    tile_extremes: Vec<(u8, u8)>,
    column_extremes: (Vec<u8>, Vec<u8>),
    pixel_thresholds: Vec<u8>,
    bounds: Vec<Bounds>,
    candidate_of_root: Vec<usize>,
    row_ends: Vec<Vec<V2>>,
    hull: Vec<V2>,
    edge_points: Vec<V2>,
}

/// A component's pixel count and bounding box.
#[derive(Debug, Clone, Copy)]
struct Bounds {
    area: usize,
    u_min: usize,
    u_max: usize,
    v_min: usize,
    v_max: usize,
}

/// The frame's largest channel (the HSV value) at every pixel, row by row: computed once per
/// frame, it is what the mask, the cells and the side profiles all read.
#[derive(Clone, Copy)]
struct ValuePlane<'a> {
    width: usize,
    height: usize,
    values: &'a [u8],
}

impl<'a> ValuePlane<'a> {
    fn fill(image: &RgbImageRef, values: &'a mut Vec<u8>) -> Self {
        values.clear();
        values.resize(image.width * image.height, 0);
        crate::simd::with_wide_vectors(
            #[inline(always)]
            || {
                for (value, p) in values.iter_mut().zip(image.pixels.chunks_exact(3)) {
                    *value = p[0].max(p[1]).max(p[2]);
                }
            },
        );
        Self {
            width: image.width,
            height: image.height,
            values,
        }
    }

    /// The plane at half the resolution (each value the rounded mean of a 2 × 2 block; an odd
    /// last row or column is dropped), in `values`.
    fn half<'b>(&self, values: &'b mut Vec<u8>, pair_sums: &mut Vec<u16>) -> ValuePlane<'b> {
        let (width, height) = (self.width / 2, self.height / 2);
        values.clear();
        values.resize(width * height, 0);
        pair_sums.clear();
        pair_sums.resize(2 * width, 0);
        crate::simd::with_wide_vectors(
            #[inline(always)]
            || {
                for (v, out) in values.chunks_exact_mut(width).enumerate() {
                    // Rows summed first, then column pairs: both passes vectorise.
                    let (top, bottom) = (self.row(2 * v), self.row(2 * v + 1));
                    for ((sum, &a), &b) in pair_sums.iter_mut().zip(top).zip(bottom) {
                        *sum = u16::from(a) + u16::from(b);
                    }
                    for (value, pair) in out.iter_mut().zip(pair_sums.chunks_exact(2)) {
                        *value = ((pair[0] + pair[1] + 2) / 4) as u8;
                    }
                }
            },
        );
        ValuePlane {
            width,
            height,
            values,
        }
    }

    fn row(&self, v: usize) -> &'a [u8] {
        &self.values[v * self.width..][..self.width]
    }

    /// The value bilinearly interpolated at `pixel`; `None` outside the pixel centres.
    fn bilinear(&self, pixel: V2) -> Option<f64> {
        let (u, v) = (pixel.x, pixel.y);
        if !(u >= 0.0 && v >= 0.0) {
            return None;
        }
        let (u0, v0) = (u as usize, v as usize);
        if u0 + 1 >= self.width || v0 + 1 >= self.height {
            return None;
        }
        let (fu, fv) = (u - u0 as f64, v - v0 as f64);
        let i = v0 * self.width + u0;
        let top = &self.values[i..i + 2];
        let bottom = &self.values[i + self.width..i + self.width + 2];
        let (t0, t1) = (f64::from(top[0]), f64::from(top[1]));
        let (b0, b1) = (f64::from(bottom[0]), f64::from(bottom[1]));
        let top = t0 + (t1 - t0) * fu;
        let bottom = b0 + (b1 - b0) * fu;
        Some(top + (bottom - top) * fv)
    }
}

/// Image and ideal pixels, through the lens when there is one.
struct Pixels<'a> {
    lens: Option<&'a dyn LensMap>,
}

impl Pixels<'_> {
    fn ideal(&self, image_px: V2) -> Option<V2> {
        match self.lens {
            None => Some(image_px),
            Some(lens) => lens
                .ideal_from_image(Point2::from(image_px))
                .map(|p| p.coords),
        }
    }

    fn image(&self, ideal_px: V2) -> Option<V2> {
        match self.lens {
            None => Some(ideal_px),
            Some(lens) => lens
                .image_from_ideal(Point2::from(ideal_px))
                .map(|p| p.coords),
        }
    }
}

/// Finds the layout's `markers` in `image` into `found` (cleared first), at most one detection
/// per marker (the one with the fewest bits wrong).
pub fn detect_markers(
    image: &RgbImageRef,
    markers: &[FiducialMarker],
    config: &MarkerConfig,
    lens: Option<&dyn LensMap>,
    scratch: &mut MarkerScratch,
    found: &mut Vec<DetectedMarker>,
) {
    found.clear();
    let (w, h) = (image.width, image.height);
    if markers.is_empty() || w < 3 || h < 3 || image.pixels.len() != 3 * w * h {
        return;
    }
    let MarkerScratch {
        value_plane,
        half_plane,
        pair_sums,
        mask_row,
        runs,
        row_first,
        parent,
        bounds,
        candidate_of_root,
        row_ends,
        hull,
        edge_points,
        tile_thresholds,
        tile_extremes,
        column_extremes,
        pixel_thresholds,
    } = scratch;
    let plane = ValuePlane::fill(image, value_plane);
    // The plane the quadrilaterals are searched in: the frame's, or half its resolution.
    let decimation = if config.quad_decimation >= 2 && w >= 6 && h >= 6 {
        2
    } else {
        1
    };
    let search = if decimation == 2 {
        plane.half(half_plane, pair_sums)
    } else {
        plane
    };
    let (w, h) = (search.width, search.height);
    let min_side_px = config.min_side_px / decimation as f64;
    let tiles_across = tile_thresholds_of(
        &search,
        config.min_contrast,
        column_extremes,
        tile_extremes,
        tile_thresholds,
    );
    if tile_thresholds.iter().all(|&t| t == 0) {
        return;
    }
    // Each tile row's thresholds spread over its pixels, so the mask is one comparison per pixel.
    pixel_thresholds.clear();
    for tile_row in tile_thresholds.chunks_exact(tiles_across) {
        for &threshold in tile_row {
            pixel_thresholds.extend_from_slice(&[threshold; TILE_PX]);
        }
        pixel_thresholds.truncate(pixel_thresholds.len() - (tiles_across * TILE_PX - w));
    }
    let thresholds = &*pixel_thresholds;
    label_runs(
        (w, h),
        #[inline(always)]
        |v, mask| {
            let row_thresholds = &thresholds[(v / TILE_PX) * w..][..w];
            for ((m, &value), &threshold) in mask.iter_mut().zip(search.row(v)).zip(row_thresholds)
            {
                *m = u8::from(value < threshold);
            }
        },
        mask_row,
        runs,
        row_first,
        parent,
    );
    // Each run's component and the components' extents.
    bounds.clear();
    bounds.resize(
        runs.len(),
        Bounds {
            area: 0,
            u_min: usize::MAX,
            u_max: 0,
            v_min: usize::MAX,
            v_max: 0,
        },
    );
    for (i, run) in runs.iter().enumerate() {
        let root = find_root(parent, i);
        parent[i] = root;
        let b = &mut bounds[root];
        b.area += run.end - run.start;
        b.u_min = b.u_min.min(run.start);
        b.u_max = b.u_max.max(run.end - 1);
        b.v_min = b.v_min.min(run.v);
        b.v_max = b.v_max.max(run.v);
    }
    // Candidates: big enough for a decodable tag, clear of the border.
    let min_extent = (0.7 * min_side_px) as usize;
    // The black ring alone covers 7/16 of the tag's square.
    let min_area = (0.4 * min_side_px * min_side_px) as usize;
    candidate_of_root.clear();
    candidate_of_root.resize(runs.len(), usize::MAX);
    let mut candidates = 0;
    for (root, b) in bounds.iter().enumerate() {
        let fits = b.area >= min_area.max(1)
            && b.u_max - b.u_min >= min_extent
            && b.v_max - b.v_min >= min_extent
            && b.u_min > 0
            && b.v_min > 0
            && b.u_max + 1 < w
            && b.v_max + 1 < h;
        if fits {
            candidate_of_root[root] = candidates;
            candidates += 1;
        }
    }
    if row_ends.len() < candidates {
        row_ends.resize_with(candidates, Vec::new);
    }
    for ends in row_ends.iter_mut().take(candidates) {
        ends.clear();
    }
    for (i, run) in runs.iter().enumerate() {
        let candidate = candidate_of_root[parent[i]];
        if candidate != usize::MAX {
            let v = run.v as f64;
            row_ends[candidate].push(V2::new(run.start as f64, v));
            row_ends[candidate].push(V2::new((run.end - 1) as f64, v));
        }
    }
    let pixels = Pixels { lens };
    for ends in row_ends.iter().take(candidates) {
        convex_hull(ends, hull);
        let Some(quad) = quadrilateral(hull, min_side_px) else {
            continue;
        };
        // A half-resolution pixel i covers the frame's pixels 2i and 2i + 1.
        let quad = quad
            .map(|corner| corner * decimation as f64 + V2::repeat(0.5 * (decimation - 1) as f64));
        let Some(decoded) = decode(&plane, &pixels, &quad, markers, config) else {
            continue;
        };
        // A third pass for corners from the half-resolution search, which start farther off.
        let passes = 1 + decimation;
        let Some(corners_px) = refine_corners(&plane, &pixels, &decoded, passes, edge_points)
        else {
            continue;
        };
        let detection = DetectedMarker {
            index: decoded.index,
            id: markers[decoded.index].id,
            corners_px: corners_px.map(Point2::from),
            bit_errors: decoded.bit_errors,
        };
        match found.iter_mut().find(|m| m.index == detection.index) {
            Some(other) if other.bit_errors > detection.bit_errors => *other = detection,
            Some(_) => {}
            None => found.push(detection),
        }
    }
}

/// The most profiles across one side in the last refinement pass, and in the passes before it
/// (which only bring the sides close): a line through 32 edge points is already far inside the
/// corners' 0.3 px, and a tag close to the camera has sides of hundreds of pixels.
const MAX_PROFILES_PER_SIDE: usize = 32;
const MAX_PROFILES_PER_SIDE_EARLY: usize = 12;

/// Tile side of the local threshold (px).
const TILE_PX: usize = 8;

/// Each tile's threshold (module docs, step 1; 0 where nothing is dark) into `thresholds`, row
/// by row; returns the tiles across.
fn tile_thresholds_of(
    plane: &ValuePlane,
    min_contrast: f64,
    (column_low, column_high): &mut (Vec<u8>, Vec<u8>),
    extremes: &mut Vec<(u8, u8)>,
    thresholds: &mut Vec<u8>,
) -> usize {
    let (across, down) = (
        plane.width.div_ceil(TILE_PX),
        plane.height.div_ceil(TILE_PX),
    );
    extremes.clear();
    // Per tile row: each column's extremes over the rows (element-wise, vectorised), then each
    // tile's over its columns.
    for ty in 0..down {
        column_low.clear();
        column_low.resize(plane.width, u8::MAX);
        column_high.clear();
        column_high.resize(plane.width, 0);
        crate::simd::with_wide_vectors(
            #[inline(always)]
            || {
                for v in ty * TILE_PX..((ty + 1) * TILE_PX).min(plane.height) {
                    let row = plane.row(v);
                    for ((low, high), &value) in
                        column_low.iter_mut().zip(column_high.iter_mut()).zip(row)
                    {
                        *low = (*low).min(value);
                        *high = (*high).max(value);
                    }
                }
            },
        );
        extremes.extend(
            column_low
                .chunks(TILE_PX)
                .zip(column_high.chunks(TILE_PX))
                .map(|(low, high)| {
                    (
                        low.iter().fold(u8::MAX, |a, &b| a.min(b)),
                        high.iter().fold(0, |a, &b| a.max(b)),
                    )
                }),
        );
    }
    thresholds.clear();
    thresholds.resize(across * down, 0);
    for ty in 0..down {
        for tx in 0..across {
            let (mut low, mut high) = (u8::MAX, 0u8);
            for ny in ty.saturating_sub(1)..(ty + 2).min(down) {
                for nx in tx.saturating_sub(1)..(tx + 2).min(across) {
                    let (l, h) = extremes[ny * across + nx];
                    low = low.min(l);
                    high = high.max(h);
                }
            }
            if f64::from(high) - f64::from(low) >= min_contrast {
                thresholds[ty * across + tx] = ((u16::from(low) + u16::from(high)) / 2) as u8;
            }
        }
    }
    across
}

/// The convex hull of `points` sorted by row then column (Andrew's monotone chain), counter-
/// clockwise in (u, v) without repeating its first point.
fn convex_hull(points: &[V2], hull: &mut Vec<V2>) {
    hull.clear();
    if points.len() < 3 {
        hull.extend_from_slice(points);
        return;
    }
    let cross = |o: V2, a: V2, b: V2| (a - o).perp(&(b - o));
    for &p in points {
        while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    let lower = hull.len() + 1;
    for &p in points.iter().rev().skip(1) {
        while hull.len() >= lower && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    hull.pop();
}

/// Four corners from the hull, ordered as a tag's (top-left, top-right, bottom-right,
/// bottom-left when upright: clockwise on screen); `None` unless they make a quadrilateral
/// with sides of at least `min_side_px` within a ratio of 3.
fn quadrilateral(hull: &[V2], min_side_px: f64) -> Option<[V2; 4]> {
    if hull.len() < 4 {
        return None;
    }
    let (mut a, mut c, mut longest) = (0, 0, 0.0);
    for i in 0..hull.len() {
        for j in i + 1..hull.len() {
            let d = (hull[i] - hull[j]).norm_squared();
            if d > longest {
                (a, c, longest) = (i, j, d);
            }
        }
    }
    let diagonal = hull[c] - hull[a];
    let side = |p: &V2| diagonal.perp(&(p - hull[a]));
    let (b, d) = hull.iter().enumerate().fold((0, 0), |(b, d), (i, p)| {
        (
            if side(p) > side(&hull[b]) { i } else { b },
            if side(p) < side(&hull[d]) { i } else { d },
        )
    });
    // `b` lies where the perp product with the diagonal is positive: (a, d, c, b) turns
    // clockwise on screen (v down), the tag's order.
    let quad = [hull[a], hull[d], hull[c], hull[b]];
    // Both far off the diagonal: a quadrilateral, not a sliver.
    let length = longest.sqrt();
    if side(&hull[b]) < 0.25 * length * length || side(&hull[d]) > -0.25 * length * length {
        return None;
    }
    let sides = [0, 1, 2, 3].map(|k| (quad[(k + 1) % 4] - quad[k]).norm());
    let (shortest, longest_side) = sides.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &s| {
        (lo.min(s), hi.max(s))
    });
    if shortest + 1.0 < min_side_px || longest_side > 3.0 * shortest {
        return None;
    }
    Some(quad)
}

/// A decoded quadrilateral: which marker, its corners in the tag's order (ideal pixels), and
/// the black and white levels.
struct Decoded {
    index: usize,
    corners_ideal: [V2; 4],
    bit_errors: u32,
    black: f64,
    white: f64,
}

/// The homography taking the tag's square (corners (−1, −1), (1, −1), (1, 1), (−1, 1): x right,
/// y down) to `corners`; `None` when they are degenerate.
fn homography_from_tag(corners: &[V2; 4]) -> Option<Matrix3<f64>> {
    let source = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for (k, (&(x, y), p)) in source.iter().zip(corners).enumerate() {
        let (u, v) = (p.x, p.y);
        let r = 2 * k;
        a.row_mut(r)
            .copy_from_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]);
        a.row_mut(r + 1)
            .copy_from_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]);
        b[r] = u;
        b[r + 1] = v;
    }
    let h = a.lu().solve(&b)?;
    Some(Matrix3::new(
        h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0,
    ))
}

fn apply(h: &Matrix3<f64>, x: f64, y: f64) -> Option<V2> {
    let p = h * Vector3::new(x, y, 1.0);
    (p.z.abs() > 1e-12).then(|| V2::new(p.x / p.z, p.y / p.z))
}

/// The 10 × 10 cells' values at their centres, the tag's square mapped to `corners_ideal`;
/// `None` for a cell outside the image (or the lens model).
fn sample_cells(
    plane: &ValuePlane,
    pixels: &Pixels,
    corners_ideal: &[V2; 4],
) -> Option<[[Option<f64>; 10]; 10]> {
    let h = homography_from_tag(corners_ideal)?;
    let mut cells = [[None; 10]; 10];
    // The black square spans 8 cells over [−1, 1]: a cell is a quarter, the grid ±1.25.
    let centre = |i: usize| -1.25 + 0.25 * (i as f64 + 0.5);
    for (row, values) in cells.iter_mut().enumerate() {
        for (column, value) in values.iter_mut().enumerate() {
            *value = apply(&h, centre(column), centre(row))
                .and_then(|ideal| pixels.image(ideal))
                .and_then(|pixel| plane.bilinear(pixel));
        }
    }
    Some(cells)
}

/// Whether cell (row, column) of the 10 × 10 grid is on ring `k` (0: the white ring, 1: the
/// black one).
fn ring(k: usize, row: usize, column: usize) -> bool {
    (row == k || column == k || row == 9 - k || column == 9 - k)
        && (k..=9 - k).contains(&row)
        && (k..=9 - k).contains(&column)
}

/// The black ring's and the white ring's mean values from the sampled cells (the white ring's
/// cells in the image); `None` when a black-ring cell is outside it.
fn ring_levels(sampled: &[[Option<f64>; 10]; 10]) -> Option<(f64, f64)> {
    let (mut black, mut white, mut black_n, mut white_n) = (0.0, 0.0, 0.0, 0.0);
    for (row, values) in sampled.iter().enumerate() {
        for (column, &value) in values.iter().enumerate() {
            if ring(0, row, column) {
                if let Some(value) = value {
                    white += value;
                    white_n += 1.0;
                }
            } else if ring(1, row, column) {
                black += value?;
                black_n += 1.0;
            }
        }
    }
    (white_n > 0.0).then(|| (black / black_n, white / white_n))
}

/// Reads the quadrilateral (image pixels) as one of `markers`.
fn decode(
    plane: &ValuePlane,
    pixels: &Pixels,
    quad_px: &[V2; 4],
    markers: &[FiducialMarker],
    config: &MarkerConfig,
) -> Option<Decoded> {
    let ideal = [
        pixels.ideal(quad_px[0])?,
        pixels.ideal(quad_px[1])?,
        pixels.ideal(quad_px[2])?,
        pixels.ideal(quad_px[3])?,
    ];
    let sampled = sample_cells(plane, pixels, &ideal)?;
    // The white ring may reach beyond the image; the black square must be inside.
    let mut cells = [[0.0; 10]; 10];
    let mut white_seen = 0;
    for (row, values) in sampled.iter().enumerate() {
        for (column, value) in values.iter().enumerate() {
            match value {
                Some(v) => cells[row][column] = *v,
                None if (1..9).contains(&row) && (1..9).contains(&column) => return None,
                None => {}
            }
            if value.is_some() && !((1..9).contains(&row) && (1..9).contains(&column)) {
                white_seen += 1;
            }
        }
    }
    // A third of the white ring at least, for its level.
    if white_seen < 12 {
        return None;
    }
    let (black, white) = ring_levels(&sampled)?;
    if white - black < config.min_contrast {
        return None;
    }
    let middle = 0.5 * (black + white);
    let (mut wrong_black, mut wrong_white) = (0, 0);
    for (row, values) in cells.iter().enumerate() {
        for (column, &value) in values.iter().enumerate() {
            if ring(0, row, column) && sampled[row][column].is_some() && value < middle {
                wrong_white += 1;
            } else if ring(1, row, column) && value >= middle {
                wrong_black += 1;
            }
        }
    }
    // A quadrilateral from a dark blob that is not a tag fails here, before the code.
    if wrong_black > 0 || wrong_white > 3 {
        return None;
    }
    // The grid read with the tag's top-left at corner `k`: cell (row, column) of the rotated
    // tag is cell (row', column') of the grid as sampled.
    let mut best: Option<(usize, usize, u32)> = None;
    for k in 0..4 {
        let code = tag36h11::code_from_cells(|row, column| {
            let (r, c) = match k {
                0 => (row, column),
                1 => (column, 9 - row),
                2 => (9 - row, 9 - column),
                _ => (9 - column, row),
            };
            cells[r][c] >= middle
        });
        for (index, marker) in markers.iter().enumerate() {
            let Some(&expected) = TAG36H11_CODES.get(marker.id) else {
                continue;
            };
            let errors = (code ^ expected).count_ones();
            if best.is_none_or(|(_, _, e)| errors < e) {
                best = Some((index, k, errors));
            }
        }
    }
    let (index, k, bit_errors) = best?;
    (bit_errors <= config.max_bit_errors).then(|| Decoded {
        index,
        corners_ideal: [0, 1, 2, 3].map(|j| ideal[(j + k) % 4]),
        bit_errors,
        black,
        white,
    })
}

/// The corners to sub-pixel from profiles across the sides (module docs, step 5), in image
/// pixels, in the tag's order.
fn refine_corners(
    plane: &ValuePlane,
    pixels: &Pixels,
    decoded: &Decoded,
    passes: usize,
    edge_points: &mut Vec<V2>,
) -> Option<[V2; 4]> {
    let mut corners = decoded.corners_ideal;
    let mut levels = (decoded.black, decoded.white);
    for pass in 0..passes {
        let centre = corners.iter().sum::<V2>() / 4.0;
        let max_profiles = if pass + 1 < passes {
            MAX_PROFILES_PER_SIDE_EARLY
        } else {
            MAX_PROFILES_PER_SIDE
        };
        let mut lines = [(V2::zeros(), V2::zeros()); 4];
        for (side, line) in lines.iter_mut().enumerate() {
            let (from, to) = (corners[side], corners[(side + 1) % 4]);
            *line = side_line(
                plane,
                pixels,
                levels,
                max_profiles,
                from,
                to,
                centre,
                edge_points,
            )?;
        }
        let mut refined = corners;
        for (k, corner) in refined.iter_mut().enumerate() {
            // Corner k joins side k − 1 (ending there) and side k (starting there).
            *corner = intersect(lines[(k + 3) % 4], lines[k])?;
        }
        // A tag is a few cells across: a corner that moves by a cell was not this one.
        let cell = (corners[2] - corners[0]).norm() / (8.0 * std::f64::consts::SQRT_2);
        if refined
            .iter()
            .zip(&corners)
            .any(|(a, b)| (a - b).norm() > cell.max(1.5))
        {
            return None;
        }
        corners = refined;
        // The rings' levels again from the refined corners: the first corners' cells can reach
        // into the blur at the rings' edges, and wrong levels move every edge point.
        if pass + 1 < passes
            && let Some(refined_levels) =
                sample_cells(plane, pixels, &corners).and_then(|cells| ring_levels(&cells))
        {
            levels = refined_levels;
        }
    }
    Some([
        pixels.image(corners[0])?,
        pixels.image(corners[1])?,
        pixels.image(corners[2])?,
        pixels.image(corners[3])?,
    ])
}

/// The line (a point and a unit direction, ideal pixels) of the side from `from` to `to`
/// (ideal pixels), fitted through edge points found across it.
fn side_line(
    plane: &ValuePlane,
    pixels: &Pixels,
    (black, white): (f64, f64),
    max_profiles: usize,
    from: V2,
    to: V2,
    centre: V2,
    edge_points: &mut Vec<V2>,
) -> Option<(V2, V2)> {
    let length = (to - from).norm();
    let cell = length / 8.0;
    // Profiles reach across the black ring inside and the white ring outside, no further.
    let reach = (0.7 * cell).min(3.0);
    if reach < 1.0 {
        return None;
    }
    let contrast = white - black;
    // Away from the corners by more than a profile's reach; about one profile per pixel along
    // the side, at most `max_profiles` (a close tag's long sides need no more).
    let margin = (reach + 1.0) / length;
    let samples = ((length * (1.0 - 2.0 * margin)).floor().max(0.0) as usize).min(max_profiles);
    edge_points.clear();
    // The samples span exactly [−reach, reach] (a span the step does not divide would bias the
    // integral by the overshoot).
    const MAX_STEP_PX: f64 = 0.5;
    let steps = (2.0 * reach / MAX_STEP_PX).ceil() as usize;
    let step_px = 2.0 * reach / steps as f64;
    let inside = pixels.image(centre)?;
    let along_ideal = (to - from) / length;
    let across_ideal = V2::new(-along_ideal.y, along_ideal.x);
    let ideal_from_side = Matrix2::from_columns(&[along_ideal, across_ideal]);
    // The lens along the side, linearised per profile: a profile's few pixels are far too short
    // for its curvature to matter (≪ 0.01 px). Its Jacobian (image offsets per unit step along
    // and across the side) varies slowly along the side: evaluated at the side's ends and
    // middle and interpolated (a quadratic in t), it costs 9 forward maps a side instead of an
    // inverse map per profile.
    let image_from_side_at = |t: f64| {
        let on_side = from + (to - from) * t;
        let at = pixels.image(on_side)?;
        let ahead = pixels.image(on_side + 0.5 * along_ideal)?;
        let beside = pixels.image(on_side + 0.5 * across_ideal)?;
        Some(Matrix2::from_columns(&[
            2.0 * (ahead - at),
            2.0 * (beside - at),
        ]))
    };
    let (t_first, t_last) = (margin, 1.0 - margin);
    let t_middle = 0.5 * (t_first + t_last);
    let (j_first, j_middle, j_last) = (
        image_from_side_at(t_first)?,
        image_from_side_at(t_middle)?,
        image_from_side_at(t_last)?,
    );
    let half_span = 0.5 * (t_last - t_first);
    for i in 0..samples {
        let t = margin + (1.0 - 2.0 * margin) * (i as f64 + 0.5) / samples as f64;
        let on_side = from + (to - from) * t;
        let Some(at) = pixels.image(on_side) else {
            continue;
        };
        // Lagrange weights of the three nodes at x = (t − t_middle) / half_span ∈ [−1, 1].
        let x = (t - t_middle) / half_span;
        let image_from_side = j_first * (0.5 * x * (x - 1.0))
            + j_middle * (1.0 - x * x)
            + j_last * (0.5 * x * (x + 1.0));
        // Turned back from the side's axes to the ideal (u, v) axes.
        let Some(side_from_image) = image_from_side.try_inverse() else {
            continue;
        };
        let ideal_from_image = ideal_from_side * side_from_image;
        let Some(direction) = image_from_side.column(0).into_owned().try_normalize(1e-12) else {
            continue;
        };
        let mut normal = V2::new(-direction.y, direction.x);
        if normal.dot(&(at - inside)) < 0.0 {
            normal = -normal;
        }
        // ∫ n ds over [−reach, reach] of the value normalised 0 (black, inside) to 1 (white,
        // outside) is reach − s_edge for a step at s_edge (trapezoid rule: its weights sum to
        // `steps`, so the normalisation is applied once to the weighted sum).
        let mut weighted_sum = 0.0;
        let mut ok = true;
        for k in 0..=steps {
            let s = -reach + step_px * k as f64;
            let Some(value) = plane.bilinear(at + normal * s) else {
                ok = false;
                break;
            };
            let weight = if k == 0 || k == steps { 0.5 } else { 1.0 };
            weighted_sum += weight * value;
        }
        let integral = step_px * (weighted_sum - steps as f64 * black) / contrast;
        let s_edge = reach - integral;
        if ok && s_edge.abs() < reach - 0.5 {
            edge_points.push(on_side + ideal_from_image * (normal * s_edge));
        }
    }
    let mut line = fit_line(edge_points)?;
    // Second pass without the outliers.
    let residuals: Vec<f64> = edge_points
        .iter()
        .map(|p| (p - line.0).perp(&line.1).abs())
        .collect();
    let rms = (residuals.iter().map(|r| r * r).sum::<f64>() / residuals.len() as f64).sqrt();
    let keep = (3.0 * rms).max(0.2);
    let mut kept = 0;
    for i in 0..edge_points.len() {
        if residuals[i] <= keep {
            edge_points[kept] = edge_points[i];
            kept += 1;
        }
    }
    edge_points.truncate(kept);
    if kept * 2 >= residuals.len() {
        line = fit_line(edge_points)?;
    }
    Some(line)
}

/// The total-least-squares line through `points` (at least four): a point on it and its unit
/// direction.
fn fit_line(points: &[V2]) -> Option<(V2, V2)> {
    if points.len() < 4 {
        return None;
    }
    super::edges::fit_line(points, V2::x()).map(|line| (line.p, line.d))
}

/// Where two lines (point, unit direction) cross; `None` when nearly parallel.
fn intersect((p, d): (V2, V2), (q, e): (V2, V2)) -> Option<V2> {
    let denominator = d.perp(&e);
    if denominator.abs() < 1e-6 {
        return None;
    }
    let t = (q - p).perp(&e) / denominator;
    Some(p + d * t)
}
