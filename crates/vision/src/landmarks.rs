//! Detection of the landing target's red square and of its four corners (the landmarks).
//!
//! # Method
//! 1. **Red mask.** Every pixel is tested against HSV thresholds ([`RedThresholds`]) in 16-bit
//!    integer lanes (no trigonometry, no division); mask rows are run-length encoded.
//! 2. **Components.** The runs are joined into 8-connected components (union–find over runs);
//!    the largest component is kept.
//! 3. **Outer boundary.** Moore-neighbour tracing from the component's first pixel in raster
//!    order follows only the outer boundary, so holes (the fiducial tags) are ignored.
//! 4. **Polygon.** The closed contour is simplified by Douglas–Peucker (seeded at extreme
//!    points). Polygon edges that lie on the image border, are short (< 16 px), curved, or not
//!    supporting lines of the region (concavities) are discarded. The rest are grouped by
//!    direction into the square's four sides; collinear pieces of one side are merged, and a side
//!    with conflicting pieces keeps the piece that matches the other sides, or is dropped.
//! 5. **Sub-pixel sides.** Across each side, short pixel columns (or rows, for steep sides) of the
//!    redness `R − G` are normalised between the local outside level and the red level and
//!    summed. For an anti-aliased (area-sampled) straight edge that sum is exactly how far the edge
//!    lies inside the column, whatever the edge's angle. A robust total-least-squares line is
//!    fitted to those edge points (two passes). The columns reach ±4 px across the edge, or ±3 and
//!    ±2 px where the red band inside the edge is narrower than that (a distant target, whose tags
//!    come within a few pixels of its edges).
//! 6. **Corners** are intersections of consecutive sides. A corner is reported only if both sides
//!    were traced up to it, the traced boundary passes within 1.8 px of it, it lies inside the
//!    image by at least [`LandmarkConfig::border_margin_px`], and the sides are plausible: the
//!    corner angle is within 90 ± 22°, opposite sides are within 15° of parallel, the side lines
//!    form a quadrilateral whose side lengths agree within ×1.4, neither side is interrupted by a
//!    notch (something covering part of it), and no other red component lies just beyond either
//!    side (an occluder splitting the target). Otherwise the corner is `None`.
//!
//! # Pixel convention
//! Pixel (u, v) is column u, row v. Its centre is at (u, v) and it covers
//! [u − 0.5, u + 0.5] × [v − 0.5, v + 0.5]; the image spans [−0.5, width − 0.5] × [−0.5, height − 0.5].
//!
//! # Corner order
//! Sides are numbered counter-clockwise as seen on screen (v points down): for an upright square
//! side 0 = top, 1 = left, 2 = bottom, 3 = right. Side 0 is the side whose outward normal points
//! most nearly toward −v (up). Slot j of [`DetectedSquare::corners_px`] is the corner between side j
//! and side j + 1 (mod 4), so for an upright square slot 0 = top-left, 1 = bottom-left,
//! 2 = bottom-right, 3 = top-right. Slots are defined by the sides (an unseen side's direction is
//! inferred from the seen ones), so corners keep their slots when others are missing. When the
//! square is rotated by almost exactly 45° the two upper sides are equally "up" and the choice of
//! side 0 may differ between frames (all slots then shift by one).
//!
//! # Assumptions and limitations
//! - Pixel values are linear in coverage (8-bit values mixed by area, as a renderer with
//!   supersampling produces). Gamma-encoded (sRGB) camera frames bias the sub-pixel edges
//!   (≈ 0.3 px measured); sharp images are assumed (blur σ ≲ 0.7 px, the windows are ±3 px).
//! - Mild perspective only (the angle and ratio limits above); beyond it corners are dropped.
//! - The target is the largest red component in the frame.
//! - A side whose visible part is shorter than ~16 px cannot be measured. An occluder edge within
//!   ~20° of such a side's direction can then pass for it and give wrong corners; no geometric
//!   test separates that from a slightly smaller square. A corner covered by an occluder by less
//!   than ~2 px may still be reported (its position comes from the visible sides).

use nalgebra::{Point2, Vector2};
use std::fmt;

type V2 = Vector2<f64>;

pub use crate::image::RgbImageRef;

/// HSV thresholds of the target's red. Defaults: hue within ±20° of 0° (red),
/// saturation ≥ 0.45, value ≥ 0.15 (saturation and value in 0..=1).
///
/// Thresholds are applied in fixed point: saturation to 1/256, value to 1/255, hue tolerance to
/// 0.25° (tolerances of 60° or more use a slower floating-point hue).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RedThresholds {
    /// Largest accepted hue distance from pure red, degrees.
    pub hue_tolerance_deg: f32,
    /// Smallest accepted HSV saturation `(max − min) / max`, 0..=1.
    pub min_saturation: f32,
    /// Smallest accepted HSV value `max / 255`, 0..=1.
    pub min_value: f32,
}

impl Default for RedThresholds {
    fn default() -> Self {
        Self {
            hue_tolerance_deg: 20.0,
            min_saturation: 0.45,
            min_value: 0.15,
        }
    }
}

/// Detector settings. Defaults: `RedThresholds::default()`, `min_area_px = 40`,
/// `border_margin_px = 1.5`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandmarkConfig {
    /// Colour test for "red" pixels.
    pub red: RedThresholds,
    /// Smallest red component (pixels) that counts as the target.
    pub min_area_px: usize,
    /// A corner is reported only if it lies at least this far inside the image area
    /// [−0.5, width − 0.5] × [−0.5, height − 0.5], pixels.
    pub border_margin_px: f64,
}

impl Default for LandmarkConfig {
    fn default() -> Self {
        Self {
            red: RedThresholds::default(),
            min_area_px: 40,
            border_margin_px: 1.5,
        }
    }
}

/// The red square as found in one image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectedSquare {
    /// Corner positions in pixel coordinates (u = column, v = row, sub-pixel), in the slot order
    /// described in the module docs; `None` = that corner is not (reliably) in the image:
    /// cut by the border, occluded, or its sides were not measured.
    pub corners_px: [Option<Point2<f64>>; 4],
    /// Number of pixels in the red region (holes excluded).
    pub area_px: usize,
}

impl DetectedSquare {
    /// Number of corners reported (`Some`) in `corners_px`.
    pub fn corners_seen(&self) -> usize {
        self.corners_px.iter().filter(|c| c.is_some()).count()
    }
}

/// Errors of [`detect_red_square`].
#[derive(Debug, Clone, PartialEq)]
pub enum LandmarkError {
    /// The image buffer length does not match width × height × 3 (`expected` saturates at `usize::MAX`).
    BufferSize {
        /// width × height × 3, bytes.
        expected: usize,
        /// Length of the given buffer, bytes.
        actual: usize,
    },
}

impl fmt::Display for LandmarkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LandmarkError::BufferSize { expected, actual } => write!(
                f,
                "RGB8 image buffer has {actual} bytes, expected width * height * 3 = {expected}"
            ),
        }
    }
}

impl std::error::Error for LandmarkError {}

/// Reusable buffers, so that detecting in a stream of frames allocates nothing after the first
/// frame of a given size (buffers only grow when a frame needs more than any earlier one).
#[derive(Debug, Default)]
pub struct LandmarkScratch {
    mask_row: Vec<u8>,
    runs: Vec<Run>,
    row_first: Vec<usize>,
    parent: Vec<usize>,
    area: Vec<usize>,
    contour: Vec<(isize, isize)>,
    stack: Vec<(usize, usize)>,
    vertices: Vec<usize>,
    edges: Vec<Edge>,
    samples: Vec<Sample>,
    pts: Vec<V2>,
    edge_pts: Vec<V2>,
    edge_ideal_pts: Vec<V2>,
    values: Vec<f64>,
}

/// Douglas–Peucker tolerance, pixels. Digitised straight edges deviate < ~1.5 px.
const DP_EPS_PX: f64 = 2.5;
/// Shortest polygon edge considered as a possible side, pixels.
const MIN_SIDE_PX: f64 = 16.0;
/// Smallest red-minus-outside contrast of `R − G` for a side to be measured.
const MIN_CONTRAST: f64 = 15.0;
/// Largest RMS residual of a side's edge points about its line, pixels (rejects curves).
const MAX_SIDE_RMS_PX: f64 = 0.25;
/// How far contour pixels may stick out beyond a side line (concavity test), pixels.
const MAX_OUTSIDE_PX: f64 = 1.5;
/// Largest deviation of a side's normal from the square's 90° grid, degrees (mild perspective).
const CLASS_TOL_DEG: f64 = 20.0;
/// Largest deviation of a corner's angle from 90°, degrees.
const CORNER_ANGLE_TOL_DEG: f64 = 22.0;
/// Largest angle between opposite sides (perspective convergence), degrees.
const OPPOSITE_TOL_DEG: f64 = 15.0;
/// A conflicting piece may be chosen as a side only within this angle of the direction predicted
/// from the other sides, degrees…
const RESOLVE_MAX_DEV_DEG: f64 = 12.0;
/// …and only if every rival piece deviates from that prediction by this much more, degrees.
const RESOLVE_MARGIN_DEG: f64 = 8.0;
/// Largest ratio of two side lengths of the quadrilateral formed by the side lines.
const MAX_SIDE_RATIO: f64 = 1.4;
/// Pieces of one side separated by a notch deeper than this are an interrupted side, pixels.
const NOTCH_DEPTH_PX: f64 = 3.0;
/// A corner needs a polygon vertex of both its sides within this distance, pixels.
const CORNER_VERTEX_PX: f64 = DP_EPS_PX + 2.0;
/// A corner needs a traced boundary pixel within this distance, pixels (visible corners are
/// within ~1.45 px, see the tests).
const CORNER_CONTOUR_PX: f64 = 1.8;
/// Sides longer than this are refitted through the lens, pixels.
const LENS_REFIT_MIN_SIDE_PX: f64 = 150.0;
/// Smallest other red component that can reveal an occluder edge posing as a side, pixels.
const MIN_OTHER_RED_PX: usize = 3;

/// The lens between image pixels and ideal (distortion-free) pixels: with it, the square's
/// sides, straight in ideal pixels but bowed by the lens in the image, are tested for
/// straightness and fitted where they are straight.
pub trait LensMap {
    /// The ideal pixel of an image pixel; `None` where the lens cannot be inverted.
    fn ideal_from_image(&self, pixel: Point2<f64>) -> Option<Point2<f64>>;
    /// The image pixel of an ideal pixel; `None` outside the lens model.
    fn image_from_ideal(&self, pixel: Point2<f64>) -> Option<Point2<f64>>;
}

/// Detects the red square and its corners in `image`.
///
/// Returns `Ok(None)` when the image is empty or no red component of at least
/// `config.min_area_px` pixels exists. A red region that is not a square (e.g. a disk) is
/// returned as `Some` with no (or only well-supported) corners.
pub fn detect_red_square(
    image: &RgbImageRef,
    config: &LandmarkConfig,
    scratch: &mut LandmarkScratch,
) -> Result<Option<DetectedSquare>, LandmarkError> {
    detect_red_square_through(image, config, scratch, None)
}

/// [`detect_red_square`] for a camera with lens distortion: sides are tested for straightness
/// and fitted in ideal pixels, and the corners mapped back to the image.
pub fn detect_red_square_through(
    image: &RgbImageRef,
    config: &LandmarkConfig,
    scratch: &mut LandmarkScratch,
    lens: Option<&dyn LensMap>,
) -> Result<Option<DetectedSquare>, LandmarkError> {
    let expected = image.width.saturating_mul(image.height).saturating_mul(3);
    if image.pixels.len() != expected {
        return Err(LandmarkError::BufferSize {
            expected,
            actual: image.pixels.len(),
        });
    }
    if image.width == 0 || image.height == 0 {
        return Ok(None);
    }
    let LandmarkScratch {
        mask_row,
        runs,
        row_first,
        parent,
        area,
        contour,
        stack,
        vertices,
        edges,
        samples,
        pts,
        edge_pts,
        edge_ideal_pts,
        values,
    } = scratch;

    let test = RedTest::new(&config.red);
    label_runs(image, &test, mask_row, runs, row_first, parent);
    let Some((best, area_px)) = largest_component(runs, parent, area) else {
        return Ok(None);
    };
    if area_px < config.min_area_px.max(1) {
        return Ok(None);
    }
    let comp = Component {
        runs,
        row_first,
        root: parent,
        sizes: area,
        best,
        width: image.width as isize,
        height: image.height as isize,
    };
    let start = runs[best];
    trace_outer(
        &comp,
        (start.start as isize, start.v as isize),
        4 * area_px + 16,
        contour,
    );
    orient_ccw_on_screen(contour);
    let mut square = DetectedSquare {
        corners_px: [None; 4],
        area_px,
    };
    simplify_closed(contour, DP_EPS_PX, stack, vertices);
    if vertices.len() < 2 {
        return Ok(Some(square));
    }
    let img = Img {
        w: image.width,
        h: image.height,
        px: image.pixels,
    };
    let mut bufs = FitBufs {
        samples,
        values,
        pts,
    };
    measure_sides(
        &img,
        contour,
        vertices,
        &mut bufs,
        edges,
        (edge_pts, edge_ideal_pts),
        lens,
    );
    if edges.is_empty() {
        return Ok(Some(square));
    }
    let Some(mut sides) = group_sides(edges, edge_pts, contour, bufs.pts) else {
        return Ok(Some(square));
    };
    flag_red_beyond_sides(&mut sides, edges, &comp);
    // The lens bows a side by a fraction of a pixel below ~150 px: refit only longer ones.
    let lens = lens.filter(|_| {
        edges
            .iter()
            .any(|e| e.class.is_some() && e.len > LENS_REFIT_MIN_SIDE_PX)
    });
    square.corners_px = corners_from_sides(
        &sides,
        edges,
        edge_ideal_pts,
        contour,
        &img,
        config.border_margin_px,
        lens,
    );
    Ok(Some(square))
}

// ---------------------------------------------------------------------------------------------
// Step 1–2: red mask, runs, components.

#[derive(Debug, Clone, Copy)]
struct Run {
    v: usize,
    start: usize,
    /// Exclusive.
    end: usize,
}

/// Fixed-point form of [`RedThresholds`].
struct RedTest {
    v_min: u16,
    /// Saturation threshold × 256.
    s_q8: u16,
    /// Hue tolerance × 4 (quarter-degree resolution).
    h_q2: u16,
    /// Hue tolerance below 60°: red must be the largest channel, which allows a division-free
    /// test in 16-bit lanes.
    fast: bool,
    /// `min_saturation > 1`: nothing can pass.
    never: bool,
    tol_deg: f32,
}

impl RedTest {
    fn new(t: &RedThresholds) -> Self {
        // `as` saturates and maps NaN to 0, so odd settings cannot overflow below.
        let v_min = ((t.min_value * 255.0).ceil() as i32).clamp(0, 256) as u16;
        let s_q8 = ((t.min_saturation * 256.0).round() as i32).clamp(0, 256) as u16;
        let h_q2 = ((t.hue_tolerance_deg * 4.0).round() as i32).clamp(0, 240) as u16;
        Self {
            v_min,
            s_q8,
            h_q2,
            fast: t.hue_tolerance_deg.is_nan() || t.hue_tolerance_deg < 60.0,
            never: t.min_saturation > 1.0,
            tol_deg: t.hue_tolerance_deg,
        }
    }

    #[inline(always)]
    fn fill_row(&self, row: &[u8], mask: &mut [u8]) {
        if self.never {
            mask.fill(0);
        } else if self.fast {
            let (v_min, s_q8, h_q2) = (self.v_min, self.s_q8, self.h_q2);
            for (m, p) in mask.iter_mut().zip(row.chunks_exact(3)) {
                let (r, g, b) = (u16::from(p[0]), u16::from(p[1]), u16::from(p[2]));
                let (lo, hi) = (g.min(b), g.max(b));
                // With r the maximum: d = r − min, S = d / r, hue = 60° (g − b) / d, so
                // |hue| ≤ tol ⇔ 240 |g − b| ≤ 4 tol d. All products stay below 2^16.
                let d = r.saturating_sub(lo);
                let ok = (r >= hi)
                    & (r >= v_min)
                    & (d > 0)
                    & (d * 256 >= s_q8 * r)
                    & ((hi - lo) * 240 <= h_q2 * d);
                *m = u8::from(ok);
            }
        } else {
            for (m, p) in mask.iter_mut().zip(row.chunks_exact(3)) {
                *m = u8::from(self.slow_is_red(p[0], p[1], p[2]));
            }
        }
    }

    /// General hue test for tolerances of 60° and more (rarely used).
    fn slow_is_red(&self, r: u8, g: u8, b: u8) -> bool {
        let (r, g, b) = (i32::from(r), i32::from(g), i32::from(b));
        let mx = r.max(g).max(b);
        let d = mx - r.min(g).min(b);
        if mx < i32::from(self.v_min) || d <= 0 || d * 256 < i32::from(self.s_q8) * mx {
            return false;
        }
        let (r, g, b, d) = (r as f32, g as f32, b as f32, d as f32);
        let mut hue = if r >= g && r >= b {
            60.0 * (g - b) / d
        } else if g >= b {
            60.0 * (2.0 + (b - r) / d)
        } else {
            60.0 * (4.0 + (r - g) / d)
        };
        if hue > 180.0 {
            hue -= 360.0;
        }
        hue.abs() <= self.tol_deg
    }
}

fn find_root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        let up = parent[parent[i]];
        parent[i] = up;
        i = up;
    }
    i
}

/// Run-length encodes the red mask row by row and unions 8-connected runs of adjacent rows.
/// The lower index always becomes the root, so a component's root is its first run in raster order.
fn label_runs(
    image: &RgbImageRef,
    test: &RedTest,
    mask_row: &mut Vec<u8>,
    runs: &mut Vec<Run>,
    row_first: &mut Vec<usize>,
    parent: &mut Vec<usize>,
) {
    let w = image.width;
    mask_row.clear();
    mask_row.resize(w, 0);
    runs.clear();
    row_first.clear();
    parent.clear();
    let mut prev_first = 0;
    for (v, row) in image.pixels.chunks_exact(3 * w).enumerate() {
        // The mask's 16-bit min/max need SSE4.1 at least: on the wide vector unit.
        crate::simd::with_wide_vectors(
            #[inline(always)]
            || test.fill_row(row, mask_row),
        );
        let first = runs.len();
        row_first.push(first);
        // Most rows hold no red; an OR-reduction (vectorised) is cheaper than scanning for runs.
        let any = mask_row.iter().fold(0u8, |acc, &m| acc | m) != 0;
        let mut u = if any { 0 } else { w };
        while let Some(off) = mask_row[u..].iter().position(|&m| m != 0) {
            let s = u + off;
            let e = mask_row[s..]
                .iter()
                .position(|&m| m == 0)
                .map_or(w, |k| s + k);
            parent.push(runs.len());
            runs.push(Run {
                v,
                start: s,
                end: e,
            });
            u = e;
        }
        if v > 0 {
            // Runs [s1, e1) and [s2, e2) of adjacent rows touch (8-connectivity) iff s1 ≤ e2 and s2 ≤ e1.
            let (mut i, mut j) = (prev_first, first);
            while i < first && j < runs.len() {
                let (a, b) = (runs[i], runs[j]);
                if a.start <= b.end && b.start <= a.end {
                    let ra = find_root(parent, i);
                    let rb = find_root(parent, j);
                    if ra != rb {
                        parent[ra.max(rb)] = ra.min(rb);
                    }
                }
                if a.end < b.end {
                    i += 1;
                } else {
                    j += 1;
                }
            }
        }
        prev_first = first;
    }
    row_first.push(runs.len());
}

/// Flattens the union–find (parent becomes the root of every run) and returns the root and pixel
/// count of the largest component (first in raster order on ties).
fn largest_component(
    runs: &[Run],
    parent: &mut [usize],
    area: &mut Vec<usize>,
) -> Option<(usize, usize)> {
    area.clear();
    area.resize(runs.len(), 0);
    let mut best: Option<(usize, usize)> = None;
    for (i, run) in runs.iter().enumerate() {
        let r = find_root(parent, i);
        parent[i] = r;
        area[r] += run.end - run.start;
    }
    for (i, &a) in area.iter().enumerate() {
        if a > 0 && best.is_none_or(|(_, b)| a > b) {
            best = Some((i, a));
        }
    }
    best
}

/// Membership test for the kept component.
struct Component<'a> {
    runs: &'a [Run],
    row_first: &'a [usize],
    root: &'a [usize],
    /// Pixel count per root run index.
    sizes: &'a [usize],
    best: usize,
    width: isize,
    height: isize,
}

impl Component<'_> {
    fn contains(&self, u: isize, v: isize) -> bool {
        if u < 0 || v < 0 || u >= self.width || v >= self.height {
            return false;
        }
        let (u, v) = (u as usize, v as usize);
        let (lo, hi) = (self.row_first[v], self.row_first[v + 1]);
        let row = &self.runs[lo..hi];
        let k = row.partition_point(|r| r.start <= u);
        k > 0 && u < row[k - 1].end && self.root[lo + k - 1] == self.best
    }
}

// ---------------------------------------------------------------------------------------------
// Step 3–4: boundary tracing and polygon.

/// Neighbour offsets, index increasing counter-clockwise on screen starting east.
const DIRS: [(isize, isize); 8] = [
    (1, 0),
    (1, -1),
    (0, -1),
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// Moore-neighbour tracing (8-connected) of the outer boundary, starting at the component's first
/// pixel in raster order, with Jacob's stopping criterion (back at the start about to repeat the
/// first step).
fn trace_outer(
    comp: &Component,
    start: (isize, isize),
    max_len: usize,
    contour: &mut Vec<(isize, isize)>,
) {
    contour.clear();
    contour.push(start);
    let mut cur = start;
    // Pretend we arrived moving south-east: west, north-west, north and north-east are background.
    let mut dir = 7usize;
    while contour.len() <= max_len {
        let first = if dir.is_multiple_of(2) {
            (dir + 7) % 8
        } else {
            (dir + 6) % 8
        };
        let next = (0..8).map(|k| (first + k) % 8).find_map(|d| {
            let q = (cur.0 + DIRS[d].0, cur.1 + DIRS[d].1);
            comp.contains(q.0, q.1).then_some((q, d))
        });
        let Some((q, d)) = next else {
            break; // isolated pixel
        };
        if contour.len() >= 2 && cur == contour[0] && q == contour[1] {
            contour.pop(); // the repeated start pixel
            break;
        }
        contour.push(q);
        cur = q;
        dir = d;
    }
}

/// Makes the traversal counter-clockwise on screen (negative shoelace sum in (u, v)), keeping the
/// start pixel first. Then the outward normal of a step `d` is `(−d.v, d.u)`.
fn orient_ccw_on_screen(contour: &mut [(isize, isize)]) {
    let n = contour.len();
    let mut twice_area: i64 = 0;
    for i in 0..n {
        let (a, b) = (contour[i], contour[(i + 1) % n]);
        twice_area += a.0 as i64 * b.1 as i64 - b.0 as i64 * a.1 as i64;
    }
    if twice_area > 0 && n > 1 {
        contour[1..].reverse();
    }
}

fn cpt(contour: &[(isize, isize)], i: usize) -> V2 {
    let (u, v) = contour[i % contour.len()];
    V2::new(u as f64, v as f64)
}

fn seg_dist2(p: V2, a: V2, b: V2) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    if l2 <= 0.0 {
        return (p - a).norm_squared();
    }
    let t = ((p - a).dot(&ab) / l2).clamp(0.0, 1.0);
    (p - a - ab * t).norm_squared()
}

/// Index of the contour point farthest from contour point `from`.
fn farthest_from(contour: &[(isize, isize)], from: usize) -> usize {
    let p0 = cpt(contour, from);
    let mut far = (from, 0.0);
    for i in 0..contour.len() {
        let d = (cpt(contour, i) - p0).norm_squared();
        if d > far.1 {
            far = (i, d);
        }
    }
    far.0
}

/// Douglas–Peucker on the closed contour; `vertices` receives sorted contour indices.
/// The contour is rotated so that it starts at an extreme point (a true vertex of a convex
/// shape), which keeps the seeds off the middle of a side.
fn simplify_closed(
    contour: &mut [(isize, isize)],
    eps: f64,
    stack: &mut Vec<(usize, usize)>,
    vertices: &mut Vec<usize>,
) {
    vertices.clear();
    let n = contour.len();
    if n < 4 {
        return;
    }
    let a = farthest_from(contour, 0);
    contour.rotate_left(a);
    let i1 = farthest_from(contour, 0);
    if i1 == 0 {
        return;
    }
    vertices.push(0);
    vertices.push(i1);
    stack.clear();
    stack.push((0, i1));
    stack.push((i1, n)); // index n is the start pixel again
    let eps2 = eps * eps;
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (pa, pb) = (cpt(contour, a), cpt(contour, b));
        let mut worst = (a, 0.0);
        for k in a + 1..b {
            let d = seg_dist2(cpt(contour, k), pa, pb);
            if d > worst.1 {
                worst = (k, d);
            }
        }
        if worst.1 > eps2 {
            vertices.push(worst.0);
            stack.push((a, worst.0));
            stack.push((worst.0, b));
        }
    }
    vertices.sort_unstable();
    // The two seed points are extreme points but may sit in the middle of a nearly axis-parallel
    // side; drop them when the polygon does not need them.
    drop_if_redundant(contour, vertices, 0, eps2);
    if let Some(pos) = vertices.iter().position(|&x| x == i1) {
        drop_if_redundant(contour, vertices, pos, eps2);
    }
}

fn drop_if_redundant(contour: &[(isize, isize)], vertices: &mut Vec<usize>, pos: usize, eps2: f64) {
    let m = vertices.len();
    let n = contour.len();
    if m <= 3 || pos >= m {
        return;
    }
    let prev = vertices[(pos + m - 1) % m];
    let next = vertices[(pos + 1) % m];
    let end = if next > prev { next } else { next + n };
    let (a, b) = (cpt(contour, prev), cpt(contour, next));
    if (prev + 1..end).all(|i| seg_dist2(cpt(contour, i), a, b) <= eps2) {
        vertices.remove(pos);
    }
}

// ---------------------------------------------------------------------------------------------
// Step 5: sub-pixel sides.

/// A line through `p` with unit outward normal `n` and unit direction `d = (n.v, −n.u)`, which
/// runs along the counter-clockwise (on screen) traversal of the region.
#[derive(Debug, Clone, Copy)]
struct Line {
    p: V2,
    d: V2,
    n: V2,
}

impl Line {
    fn from_normal(p: V2, n: V2) -> Self {
        Self {
            p,
            n,
            d: V2::new(n.y, -n.x),
        }
    }
    /// Signed distance, positive outside the red region.
    fn dist(&self, q: V2) -> f64 {
        (q - self.p).dot(&self.n)
    }
}

/// One polygon edge accepted as (a piece of) a side of the square.
#[derive(Debug, Clone, Copy)]
struct Edge {
    /// Contour index range `ia..=ib` (`ib` may exceed the contour length: it wraps).
    ia: usize,
    ib: usize,
    /// Polygon vertex where the traversal enters the edge.
    start: V2,
    /// Polygon vertex where the traversal leaves the edge.
    end: V2,
    /// Distance between `start` and `end`, pixels.
    len: f64,
    line: Line,
    /// The line fitted in ideal pixels, with a lens: pieces of one side the lens bows are
    /// collinear there, not in the image.
    ideal_line: Option<Line>,
    /// The same points in ideal pixels, with a lens, in `edge_ideal_pts[ideal_lo..ideal_hi]`.
    ideal_lo: usize,
    ideal_hi: usize,
    /// Inlier edge points in `edge_pts[pts_lo..pts_hi]`.
    pts_lo: usize,
    pts_hi: usize,
    /// Which side of the square (see [`Sides`]), if any.
    class: Option<usize>,
}

/// Per-column (or per-row) measurement across a side.
#[derive(Debug, Clone, Copy)]
struct Sample {
    /// Column u (or row v) of the window.
    a: f64,
    /// First pixel of the window along the other axis.
    w0: isize,
    /// Sum of redness over the window.
    sum: f64,
    /// Mean redness of the two pixels at the red end, and at the outside end.
    inner: f64,
    outer: f64,
    /// Largest difference within either end pair (non-uniform surroundings).
    spread: f64,
}

struct Img<'a> {
    w: usize,
    h: usize,
    px: &'a [u8],
}

impl Img<'_> {
    /// `R − G`: linear in the pixel colour, so linear in anti-aliasing coverage; high on the red
    /// paint and within a few tens of levels of zero on every non-red surface (neutral deck, blue
    /// sea and sky), so a change of background right at an edge biases the edge little.
    fn redness(&self, u: usize, v: usize) -> f64 {
        let i = 3 * (v * self.w + u);
        f64::from(i32::from(self.px[i]) - i32::from(self.px[i + 1]))
    }
}

struct FitBufs<'a> {
    samples: &'a mut Vec<Sample>,
    values: &'a mut Vec<f64>,
    pts: &'a mut Vec<V2>,
}

struct EdgeFit {
    line: Line,
    rms: f64,
    inliers: usize,
    valid: usize,
}

fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    *m
}

/// Total-least-squares line through `pts`, normal oriented like `n_ref`.
fn fit_line(pts: &[V2], n_ref: V2) -> Option<Line> {
    if pts.len() < 2 {
        return None;
    }
    let k = pts.len() as f64;
    let c = pts.iter().sum::<V2>() / k;
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in pts {
        let q = p - c;
        sxx += q.x * q.x;
        syy += q.y * q.y;
        sxy += q.x * q.y;
    }
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let mut n = V2::new(-theta.sin(), theta.cos());
    if n.dot(&n_ref) < 0.0 {
        n = -n;
    }
    (c.x.is_finite() && c.y.is_finite() && n.x.is_finite()).then(|| Line::from_normal(c, n))
}

/// Robust line fit: TLS, then twice reject points beyond max(3σ, 0.15 px) (σ from the median
/// absolute residual) and refit. Keeps the inliers in `pts`.
fn robust_fit(pts: &mut Vec<V2>, values: &mut Vec<f64>, n_ref: V2) -> Option<(Line, f64)> {
    let mut line = fit_line(pts, n_ref)?;
    for _ in 0..2 {
        values.clear();
        values.extend(pts.iter().map(|&p| line.dist(p).abs()));
        let thr = (3.0 * 1.4826 * median(values)).max(0.15);
        pts.retain(|&p| line.dist(p).abs() <= thr);
        line = fit_line(pts, n_ref)?;
    }
    let ss: f64 = pts.iter().map(|&p| line.dist(p).powi(2)).sum();
    Some((line, (ss / pts.len() as f64).sqrt()))
}

/// One area-sampling pass along `guide` for the arc-length range `[t0, t1]`, with windows of
/// `2 * half + 1` pixels across the edge. Leaves the inlier edge points in `bufs.pts`.
fn refine_pass(
    img: &Img,
    guide: &Line,
    (t0, t1): (f64, f64),
    half: isize,
    bufs: &mut FitBufs,
) -> Option<EdgeFit> {
    // Sample along u (columns) for sides closer to horizontal, along v (rows) otherwise, so the
    // window crosses the edge at ≥ 45° and |slope| ≤ 1 inside it.
    let along_u = guide.n.y.abs() >= guide.n.x.abs();
    let (pa, pb, da, db, nb, len_a, len_b) = if along_u {
        (
            guide.p.x, guide.p.y, guide.d.x, guide.d.y, guide.n.y, img.w, img.h,
        )
    } else {
        (
            guide.p.y, guide.p.x, guide.d.y, guide.d.x, guide.n.x, img.h, img.w,
        )
    };
    let (a0, a1) = (pa + t0 * da, pa + t1 * da);
    let lo = a0.min(a1).ceil().max(0.0);
    let hi = a0.max(a1).floor().min(len_a as f64 - 1.0);
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return None;
    }
    let (lo, hi) = (lo as isize, hi as isize);
    // Outward normal pointing to +b means the red side is at lower b.
    let red_low = nb > 0.0;
    let n = 2 * half + 1;
    let at = |a: isize, b: isize| {
        if along_u {
            img.redness(a as usize, b as usize)
        } else {
            img.redness(b as usize, a as usize)
        }
    };
    bufs.samples.clear();
    for a in lo..=hi {
        let b_pred = pb + (a as f64 - pa) / da * db;
        if !b_pred.is_finite() {
            continue;
        }
        let w0 = b_pred.round() as isize - half;
        let w1 = w0 + n - 1;
        if w0 < 0 || w1 >= len_b as isize {
            continue;
        }
        let sum: f64 = (w0..=w1).map(|b| at(a, b)).sum();
        let (lo0, lo1, hi0, hi1) = (at(a, w0), at(a, w0 + 1), at(a, w1), at(a, w1 - 1));
        let (i0, i1, o0, o1) = if red_low {
            (lo0, lo1, hi0, hi1)
        } else {
            (hi0, hi1, lo0, lo1)
        };
        bufs.samples.push(Sample {
            a: a as f64,
            w0,
            sum,
            inner: 0.5 * (i0 + i1),
            outer: 0.5 * (o0 + o1),
            spread: (i0 - i1).abs().max((o0 - o1).abs()),
        });
    }
    if bufs.samples.len() < 6 {
        return None;
    }
    // Red paint is uniform: one inside level per side; the deck varies: outside level per column.
    bufs.values.clear();
    bufs.values.extend(bufs.samples.iter().map(|s| s.inner));
    let in_level = median(bufs.values);
    bufs.values.clear();
    bufs.values.extend(bufs.samples.iter().map(|s| s.outer));
    let contrast = in_level - median(bufs.values);
    if contrast.is_nan() || contrast <= MIN_CONTRAST {
        return None;
    }
    let nf = n as f64;
    bufs.pts.clear();
    for s in bufs.samples.iter() {
        let local = in_level - s.outer;
        // Skip columns crossing a tag, an occluder, the horizon or another edge.
        if (s.inner - in_level).abs() > 0.15 * contrast
            || s.spread > 0.15 * contrast
            || local < 0.6 * contrast
        {
            continue;
        }
        // Red fraction of the window, in pixels: the edge's offset from the window's red end.
        let red_px = (s.sum - nf * s.outer) / local;
        if !(1.0..=nf - 1.0).contains(&red_px) {
            continue;
        }
        let e = if red_low {
            s.w0 as f64 - 0.5 + red_px
        } else {
            (s.w0 + n - 1) as f64 + 0.5 - red_px
        };
        bufs.pts.push(if along_u {
            V2::new(s.a, e)
        } else {
            V2::new(e, s.a)
        });
    }
    let valid = bufs.pts.len();
    if valid < 6 {
        return None;
    }
    let (line, rms) = robust_fit(bufs.pts, bufs.values, guide.n)?;
    Some(EdgeFit {
        line,
        rms,
        inliers: bufs.pts.len(),
        valid,
    })
}

/// Measures every polygon edge that can be a side of the square; accepted ones go to `edges`
/// with their inlier points appended to `edge_pts`.
fn measure_sides(
    img: &Img,
    contour: &[(isize, isize)],
    vertices: &[usize],
    bufs: &mut FitBufs,
    edges: &mut Vec<Edge>,
    (edge_pts, edge_ideal_pts): (&mut Vec<V2>, &mut Vec<V2>),
    lens: Option<&dyn LensMap>,
) {
    edges.clear();
    edge_pts.clear();
    edge_ideal_pts.clear();
    let n = contour.len();
    let m = vertices.len();
    let (wm, hm) = (img.w as isize - 1, img.h as isize - 1);
    let on_image_edge = |(u, v): (isize, isize)| u == 0 || v == 0 || u == wm || v == hm;
    for k in 0..m {
        let ia = vertices[k];
        let ib = if k + 1 < m {
            vertices[k + 1]
        } else {
            vertices[0] + n
        };
        let (start, end) = (cpt(contour, ia), cpt(contour, ib));
        let len = (end - start).norm();
        if len < MIN_SIDE_PX {
            continue;
        }
        // Runs along the image border are where the frame cuts the region, not sides.
        let on_border = (ia..=ib).filter(|&i| on_image_edge(contour[i % n])).count();
        if 2 * on_border > ib - ia + 1 {
            continue;
        }
        // Initial line from the central boundary pixels, moved out by ~0.3 px because boundary
        // pixels lie on the red side of the edge.
        let skip = (ib - ia) / 10;
        bufs.pts.clear();
        bufs.pts
            .extend((ia + skip..=ib - skip).map(|i| cpt(contour, i)));
        let dir = (end - start) / len;
        let Some(mut guide) = fit_line(bufs.pts, V2::new(-dir.y, dir.x)) else {
            continue;
        };
        guide.p += guide.n * 0.3;
        // Stay clear of the neighbouring side or an occluder near both ends; where the side runs
        // into the image border there is nothing to avoid (windows are kept inside the image).
        let margin = (0.08 * len).max(6.0);
        let end_margin = |i: usize| {
            if on_image_edge(contour[i % n]) {
                1.0
            } else {
                margin
            }
        };
        let t0 = (start - guide.p).dot(&guide.d) + end_margin(ia);
        let t1 = (end - guide.p).dot(&guide.d) - end_margin(ib);
        if (t1 - t0).is_nan() || t1 - t0 < 6.0 {
            continue;
        }
        // Windows of ±4 px across the edge first; narrower ones where the red band inside the
        // edge is thinner than that (a distant target: the tags come within 4 px of the edge).
        let Some((first, half)) = [4, 3, 2]
            .into_iter()
            .find_map(|half| refine_pass(img, &guide, (t0, t1), half, bufs).map(|f| (f, half)))
        else {
            continue;
        };
        let Some(fit) = refine_pass(img, &first.line, (t0, t1), half.min(3), bufs) else {
            continue;
        };
        // Straightness is judged where the side is straight: in ideal pixels, with a lens
        // (only needed when the side looks bowed in the image: the lens bends long sides).
        let ideal = lens.map(|lens| to_ideal(bufs.pts, lens));
        let ideal_line = ideal.as_ref().and_then(|pts| fit_line(pts, fit.line.n));
        let rms = match (&ideal, ideal_line) {
            (Some(pts), Some(line)) if fit.rms > MAX_SIDE_RMS_PX => rms_about(pts, &line),
            _ => fit.rms,
        };
        if fit.inliers < 6 || (fit.inliers as f64) < 0.6 * fit.valid as f64 || rms > MAX_SIDE_RMS_PX
        {
            continue;
        }
        // A side of a convex square must have the whole region on its inner side.
        let sticks_out = contour
            .iter()
            .any(|&(u, v)| fit.line.dist(V2::new(u as f64, v as f64)) > MAX_OUTSIDE_PX);
        if sticks_out {
            continue;
        }
        let pts_lo = edge_pts.len();
        edge_pts.extend_from_slice(bufs.pts);
        let ideal_lo = edge_ideal_pts.len();
        edge_ideal_pts.extend_from_slice(ideal.as_deref().unwrap_or_default());
        edges.push(Edge {
            ia,
            ib,
            start,
            end,
            len,
            line: fit.line,
            ideal_line,
            pts_lo,
            pts_hi: edge_pts.len(),
            ideal_lo,
            ideal_hi: edge_ideal_pts.len(),
            class: None,
        });
    }
}

// ---------------------------------------------------------------------------------------------
// Step 6: sides, order, corners.

/// Edge points in ideal pixels (points the lens cannot map are left out).
fn to_ideal(pts: &[V2], lens: &dyn LensMap) -> Vec<V2> {
    pts.iter()
        .filter_map(|p| lens.ideal_from_image(Point2::new(p.x, p.y)))
        .map(|p| p.coords)
        .collect()
}

/// RMS distance of `pts` from `line`.
fn rms_about(pts: &[V2], line: &Line) -> f64 {
    (pts.iter().map(|p| line.dist(*p).powi(2)).sum::<f64>() / pts.len() as f64).sqrt()
}

/// Each side's line fitted in ideal pixels, through the ideal points of all its pieces.
/// Straight lines fitted in the image to sides the lens bows meet off the corner by a fraction
/// of the bow (a few pixels for sides several hundred pixels long), enough to fail the corner's
/// tests; these lines meet at the corner.
fn ideal_side_lines(sides: &Sides, edges: &[Edge], edge_ideal_pts: &[V2]) -> [Option<Line>; 4] {
    std::array::from_fn(|k| {
        let pts: Vec<V2> = edges
            .iter()
            .filter(|e| e.class == Some(k))
            .flat_map(|e| edge_ideal_pts[e.ideal_lo..e.ideal_hi].iter().copied())
            .collect();
        fit_line(&pts, sides.lines[k]?.n)
    })
}

fn normal_angle_deg(n: V2) -> f64 {
    n.y.atan2(n.x).to_degrees()
}

/// Smallest absolute difference of two angles, degrees.
fn ang_dist_deg(a: f64, b: f64) -> f64 {
    ((a - b + 180.0).rem_euclid(360.0) - 180.0).abs()
}

/// The square's sides, indexed by class k: class k's outward normal is the reference normal
/// rotated k × 90° counter-clockwise on screen (normal angle − 90° k in (u, v)).
struct Sides {
    lines: [Option<Line>; 4],
    /// The side is doubtful, so its corners are not reported: its pieces are separated by a notch
    /// (something covers part of it, the pieces may even be an occluder's edge), or it is not
    /// parallel enough to the opposite side.
    doubtful: [bool; 4],
    /// Class of side 0 (the "top" side).
    top_class: usize,
}

fn group_sides(
    edges: &mut [Edge],
    edge_pts: &[V2],
    contour: &[(isize, isize)],
    pts: &mut Vec<V2>,
) -> Option<Sides> {
    // Reference orientation: the edge agreeing (mod 90°) with the most edge length.
    let mut best = (0usize, f64::NEG_INFINITY);
    for (i, e) in edges.iter().enumerate() {
        let ai = normal_angle_deg(e.line.n);
        let score: f64 = edges
            .iter()
            .filter(|f| {
                let d = (ai - normal_angle_deg(f.line.n)).rem_euclid(90.0);
                d.min(90.0 - d) <= 10.0
            })
            .map(|f| f.len)
            .sum();
        if score > best.1 || (score == best.1 && e.len > edges[best.0].len) {
            best = (i, score);
        }
    }
    let ref_angle = normal_angle_deg(edges[best.0].line.n);
    for e in edges.iter_mut() {
        let delta = (ref_angle - normal_angle_deg(e.line.n)).rem_euclid(360.0);
        let k = (delta / 90.0).round();
        e.class = ((delta - 90.0 * k).abs() <= CLASS_TOL_DEG).then_some(k as usize % 4);
    }
    // Pieces of one side (split by a notch or a noisy vertex) must be collinear. A class with
    // conflicting pieces (e.g. an occluder's edge roughly parallel to the side) is resolved below
    // or dropped.
    let mut lines: [Option<Line>; 4] = [None; 4];
    let mut conflict = [false; 4];
    for k in 0..4 {
        let Some(main) = longest_of_class(edges, k) else {
            continue;
        };
        if edges
            .iter()
            .filter(|e| e.class == Some(k))
            .all(|e| collinear(e, &main))
        {
            lines[k] = merge_pieces(edges, edge_pts, k, &main, pts);
        } else {
            conflict[k] = true;
        }
    }
    for k in (0..4).filter(|&k| conflict[k]) {
        // Direction this side should have according to the unambiguous sides.
        let pred = if let Some(l) = lines[(k + 2) % 4] {
            normal_angle_deg(-l.n)
        } else if let Some(l) = lines[(k + 1) % 4] {
            normal_angle_deg(l.n) + 90.0
        } else if let Some(l) = lines[(k + 3) % 4] {
            normal_angle_deg(l.n) - 90.0
        } else {
            continue;
        };
        let dev = |e: &Edge| ang_dist_deg(normal_angle_deg(e.line.n), pred);
        let mut best: Option<Edge> = None;
        for e in edges.iter().filter(|e| e.class == Some(k)) {
            if best.as_ref().is_none_or(|b| dev(e) < dev(b)) {
                best = Some(*e);
            }
        }
        let Some(best) = best else { continue };
        let clear_winner = dev(&best) <= RESOLVE_MAX_DEV_DEG
            && edges
                .iter()
                .filter(|e| e.class == Some(k) && !collinear(e, &best))
                .all(|e| dev(e) >= dev(&best) + RESOLVE_MARGIN_DEG);
        if !clear_winner {
            continue;
        }
        for e in edges.iter_mut() {
            if e.class == Some(k) && !collinear(e, &best) {
                e.class = None;
            }
        }
        lines[k] = merge_pieces(edges, edge_pts, k, &best, pts);
    }
    // Predicted normal angle of every class, seen or not, to pick the top side.
    let mut predicted = [None; 4];
    for (k, pred) in predicted.iter_mut().enumerate() {
        *pred = if let Some(l) = lines[k] {
            Some(normal_angle_deg(l.n))
        } else if let Some(l) = lines[(k + 2) % 4] {
            Some(normal_angle_deg(-l.n))
        } else if let Some(l) = lines[(k + 1) % 4] {
            Some(normal_angle_deg(l.n) + 90.0)
        } else {
            lines[(k + 3) % 4].map(|l| normal_angle_deg(l.n) - 90.0)
        };
    }
    let mut top = None;
    for (k, pred) in predicted.iter().enumerate() {
        if let Some(a) = *pred {
            let d = ang_dist_deg(a, -90.0);
            if top.is_none_or(|(_, bd)| d < bd) {
                top = Some((k, d));
            }
        }
    }
    let mut doubtful = [false; 4];
    for k in 0..4 {
        if let Some(line) = lines[k] {
            doubtful[k] |= has_notch(edges, k, &line, contour);
            if let Some(opp) = lines[(k + 2) % 4] {
                let angle = ang_dist_deg(normal_angle_deg(line.n), normal_angle_deg(-opp.n));
                doubtful[k] |= angle > OPPOSITE_TOL_DEG;
            }
        }
    }
    top.map(|(top_class, _)| Sides {
        lines,
        doubtful,
        top_class,
    })
}

/// Whether the boundary dives more than [`NOTCH_DEPTH_PX`] inside `line` between two pieces of
/// class `k`. The largest gap between pieces is the way round the rest of the square; skip it.
fn has_notch(edges: &[Edge], k: usize, line: &Line, contour: &[(isize, isize)]) -> bool {
    let n = contour.len();
    // Edges are stored in traversal order, so pieces come sorted by `ia`.
    let pieces = || edges.iter().filter(|e| e.class == Some(k));
    let count = pieces().count();
    if count < 2 {
        return false;
    }
    let gap = |i: usize| {
        let a = pieces().nth(i).map_or(0, |e| e.ib);
        let b = pieces()
            .nth((i + 1) % count)
            .map_or(0, |e| if i + 1 == count { e.ia + n } else { e.ia });
        (a, b.max(a))
    };
    let widest = (0..count).max_by_key(|&i| {
        let (a, b) = gap(i);
        b - a
    });
    (0..count).filter(|&i| Some(i) != widest).any(|i| {
        let (a, b) = gap(i);
        (a..=b).any(|j| -line.dist(cpt(contour, j)) > NOTCH_DEPTH_PX)
    })
}

/// u-interval of `lo < a + c u ≤ hi` intersected into `(u0, u1)`.
fn clip_interval(a: f64, c: f64, lo: f64, hi: f64, (u0, u1): (f64, f64)) -> (f64, f64) {
    if c.abs() < 1e-12 {
        return if a > lo && a <= hi {
            (u0, u1)
        } else {
            (1.0, 0.0)
        };
    }
    let (x, y) = ((lo - a) / c, (hi - a) / c);
    (u0.max(x.min(y)), u1.min(x.max(y)))
}

/// The square is convex, so no part of it lies beyond a true side. Red of another component
/// just beyond a side (within one side length, alongside it) means the "side" is the edge of an
/// occluder splitting the target; mark it doubtful.
fn flag_red_beyond_sides(sides: &mut Sides, edges: &[Edge], comp: &Component) {
    let reach = edges
        .iter()
        .filter(|e| e.class.is_some())
        .map(|e| e.len)
        .fold(0.0, f64::max);
    for k in 0..4 {
        let Some(line) = sides.lines[k] else { continue };
        if sides.doubtful[k] {
            continue;
        }
        let (mut t_min, mut t_max) = (f64::INFINITY, f64::NEG_INFINITY);
        for e in edges.iter().filter(|e| e.class == Some(k)) {
            for q in [e.start, e.end] {
                let t = (q - line.p).dot(&line.d);
                t_min = t_min.min(t);
                t_max = t_max.max(t);
            }
        }
        let (t_lo, t_hi) = (t_min - 0.5 * reach, t_max + 0.5 * reach);
        let beyond = comp.runs.iter().zip(comp.root).any(|(run, &root)| {
            if root == comp.best || comp.sizes[root] < MIN_OTHER_RED_PX {
                return false;
            }
            let (du, dv) = (-line.p.x, run.v as f64 - line.p.y);
            let span = (run.start as f64, (run.end - 1) as f64);
            let span = clip_interval(
                du * line.n.x + dv * line.n.y,
                line.n.x,
                MAX_OUTSIDE_PX,
                reach,
                span,
            );
            let span = clip_interval(du * line.d.x + dv * line.d.y, line.d.x, t_lo, t_hi, span);
            span.0.ceil() <= span.1.floor()
        });
        sides.doubtful[k] |= beyond;
    }
}

fn longest_of_class(edges: &[Edge], k: usize) -> Option<Edge> {
    let mut longest: Option<Edge> = None;
    for e in edges.iter().filter(|e| e.class == Some(k)) {
        if longest.as_ref().is_none_or(|l| e.len > l.len) {
            longest = Some(*e);
        }
    }
    longest
}

/// Two measured edges lie on one line (within 2° and 1 px), in ideal pixels when there is a lens.
fn collinear(a: &Edge, b: &Edge) -> bool {
    let (la, lb) = match (a.ideal_line, b.ideal_line) {
        (Some(la), Some(lb)) => (la, lb),
        _ => (a.line, b.line),
    };
    la.n.dot(&lb.n) >= 2f64.to_radians().cos()
        && la.dist(lb.p).abs() <= 1.0
        && lb.dist(la.p).abs() <= 1.0
}

/// One line through the edge points of every piece of class `k`.
fn merge_pieces(
    edges: &[Edge],
    edge_pts: &[V2],
    k: usize,
    main: &Edge,
    pts: &mut Vec<V2>,
) -> Option<Line> {
    pts.clear();
    for e in edges.iter().filter(|e| e.class == Some(k)) {
        pts.extend_from_slice(&edge_pts[e.pts_lo..e.pts_hi]);
    }
    fit_line(pts, main.line.n)
}

fn intersect(a: &Line, b: &Line) -> Option<V2> {
    let cross = a.d.x * b.d.y - a.d.y * b.d.x;
    if cross.abs() < 1e-9 {
        return None;
    }
    let w = b.p - a.p;
    let t = (w.x * b.d.y - w.y * b.d.x) / cross;
    let x = a.p + a.d * t;
    (x.x.is_finite() && x.y.is_finite()).then_some(x)
}

fn corners_from_sides(
    sides: &Sides,
    edges: &[Edge],
    edge_ideal_pts: &[V2],
    contour: &[(isize, isize)],
    img: &Img,
    margin: f64,
    lens: Option<&dyn LensMap>,
) -> [Option<Point2<f64>>; 4] {
    let mut out = [None; 4];
    let ideal_lines = lens.map(|lens| (lens, ideal_side_lines(sides, edges, edge_ideal_pts)));
    // Intersections of consecutive sides, observed or not.
    let mut xs: [Option<V2>; 4] = [None; 4];
    for (j, x) in xs.iter_mut().enumerate() {
        let ka = (sides.top_class + j) % 4;
        if let (Some(la), Some(lb)) = (sides.lines[ka], sides.lines[(ka + 1) % 4]) {
            // Side j+1's normal should be side j's turned 90° counter-clockwise on screen: (n.v, −n.u).
            if lb.n.dot(&V2::new(la.n.y, -la.n.x)) >= CORNER_ANGLE_TOL_DEG.to_radians().cos() {
                *x = intersect(&la, &lb);
            }
        }
        // A refit that lands far from the image-space intersection is not trusted.
        if let (Some((lens, ideal)), Some(straight)) = (&ideal_lines, *x)
            && let (Some(la), Some(lb)) = (ideal[ka], ideal[(ka + 1) % 4])
            && let Some(corner) = intersect(&la, &lb)
            && let Some(refined) = lens.image_from_ideal(Point2::new(corner.x, corner.y))
            && (refined.coords - straight).norm() < 6.0
        {
            *x = Some(refined.coords);
        }
    }
    // A square under mild perspective has sides of similar length; otherwise some "side" is
    // probably an occluder's edge (e.g. a bar hiding a whole side), so trust no corner.
    let (mut shortest, mut longest) = (f64::INFINITY, 0.0f64);
    for j in 0..4 {
        if let (Some(a), Some(b)) = (xs[(j + 3) % 4], xs[j]) {
            let len = (b - a).norm();
            shortest = shortest.min(len);
            longest = longest.max(len);
        }
    }
    if longest > MAX_SIDE_RATIO * shortest {
        return out;
    }
    let (u_max, v_max) = (img.w as f64 - 0.5 - margin, img.h as f64 - 0.5 - margin);
    let lo = -0.5 + margin;
    for (j, slot) in out.iter_mut().enumerate() {
        let ka = (sides.top_class + j) % 4;
        let kb = (ka + 1) % 4;
        let Some(x) = xs[j] else {
            continue;
        };
        if sides.doubtful[ka] || sides.doubtful[kb] {
            continue;
        }
        let inside = x.x >= lo && x.x <= u_max && x.y >= lo && x.y <= v_max;
        if !inside {
            continue;
        }
        // Both sides must have been traced up to the corner: side j is left at the corner, side
        // j+1 is entered there.
        let near = |pick: &dyn Fn(&Edge) -> V2, k: usize| {
            edges
                .iter()
                .filter(|e| e.class == Some(k))
                .any(|e| (pick(e) - x).norm() <= CORNER_VERTEX_PX)
        };
        if !near(&|e| e.end, ka) || !near(&|e| e.start, kb) {
            continue;
        }
        // And the red region itself must reach the corner (not hidden by an occluder).
        let reached = contour.iter().any(|&(u, v)| {
            (V2::new(u as f64, v as f64) - x).norm_squared()
                <= CORNER_CONTOUR_PX * CORNER_CONTOUR_PX
        });
        if reached {
            *slot = Some(Point2::new(x.x, x.y));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    // ----- deterministic randomness -------------------------------------------------------

    fn mix64(mut z: u64) -> u64 {
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    struct Rng(u64);

    impl Rng {
        fn next_u64(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            mix64(self.0)
        }
        fn uniform(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.uniform()
        }
        fn gauss(&mut self) -> f64 {
            let u1 = self.uniform().max(1e-12);
            let u2 = self.uniform();
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        }
    }

    fn lattice(ix: i64, iy: i64, seed: u64) -> f64 {
        let h = mix64(
            (ix as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
                ^ (iy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
                ^ seed,
        );
        (h >> 11) as f64 / (1u64 << 53) as f64
    }

    fn value_noise(x: f64, y: f64, cell: f64, seed: u64) -> f64 {
        let (gx, gy) = (x / cell, y / cell);
        let (fx0, fy0) = (gx.floor(), gy.floor());
        let (ix, iy) = (fx0 as i64, fy0 as i64);
        let s = |t: f64| t * t * (3.0 - 2.0 * t);
        let (sx, sy) = (s(gx - fx0), s(gy - fy0));
        let top = lattice(ix, iy, seed) * (1.0 - sx) + lattice(ix + 1, iy, seed) * sx;
        let bot = lattice(ix, iy + 1, seed) * (1.0 - sx) + lattice(ix + 1, iy + 1, seed) * sx;
        top * (1.0 - sy) + bot * sy
    }

    // ----- scene rendering --------------------------------------------------------------------

    const RED: [f64; 3] = [200.0, 28.0, 23.0];
    const WHITE: [f64; 3] = [235.0, 235.0, 232.0];
    const BLACK: [f64; 3] = [18.0, 18.0, 20.0];
    const BAR: [f64; 3] = [25.0, 25.0, 28.0];

    /// Convex polygon as inward half-planes `n·x + c ≥ 0` (unit n).
    struct Poly {
        planes: Vec<(V2, f64)>,
        colour: [f64; 3],
        bbox: [f64; 4],
    }

    impl Poly {
        fn new(pts: &[V2], colour: [f64; 3]) -> Self {
            let centroid = pts.iter().sum::<V2>() / pts.len() as f64;
            let mut planes = Vec::new();
            for i in 0..pts.len() {
                let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
                let e = (b - a).normalize();
                let mut n = V2::new(-e.y, e.x);
                if n.dot(&(centroid - a)) < 0.0 {
                    n = -n;
                }
                planes.push((n, -n.dot(&a)));
            }
            let bbox = pts.iter().fold(
                [
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::NEG_INFINITY,
                ],
                |b, p| [b[0].min(p.x), b[1].min(p.y), b[2].max(p.x), b[3].max(p.y)],
            );
            Self {
                planes,
                colour,
                bbox,
            }
        }
        /// Exact area of the unit pixel square centred at `q` inside this polygon
        /// (Sutherland–Hodgman clipping of the square by every half-plane).
        fn pixel_coverage(&self, q: V2) -> f64 {
            let mut poly: Vec<V2> = [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)]
                .iter()
                .map(|&(x, y)| q + V2::new(x, y))
                .collect();
            for (n, c) in &self.planes {
                let mut next = Vec::with_capacity(poly.len() + 2);
                for i in 0..poly.len() {
                    let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                    let (da, db) = (n.dot(&a) + c, n.dot(&b) + c);
                    if da >= 0.0 {
                        next.push(a);
                    }
                    if (da >= 0.0) != (db >= 0.0) {
                        next.push(a + (b - a) * (da / (da - db)));
                    }
                }
                poly = next;
                if poly.is_empty() {
                    return 0.0;
                }
            }
            let twice: f64 = (0..poly.len())
                .map(|i| {
                    let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                    a.x * b.y - b.x * a.y
                })
                .sum();
            0.5 * twice.abs()
        }
        fn min_dist(&self, q: V2) -> f64 {
            self.planes
                .iter()
                .map(|(n, c)| n.dot(&q) + c)
                .fold(f64::INFINITY, f64::min)
        }
    }

    #[derive(Clone, Copy)]
    enum Ground {
        Deck,
        /// Sky rows `0..sky`, sea rows `sky..sea`, deck below.
        SkySea(usize, usize),
    }

    struct Scene {
        w: usize,
        h: usize,
        seed: u64,
        ground: Ground,
        noise_sigma: f64,
        polys: Vec<Poly>,
    }

    fn background(scene: &Scene, u: usize, v: usize) -> [f64; 3] {
        let (x, y) = (u as f64, v as f64);
        let tex = |seed: u64| {
            let mut acc = 0.0;
            let mut amp = 1.0;
            let mut cell = 96.0;
            for o in 0..5 {
                acc += amp * value_noise(x, y, cell, seed.wrapping_add(o));
                amp *= 0.5;
                cell *= 0.5;
            }
            acc / 1.9375
        };
        if let Ground::SkySea(sky, sea) = scene.ground {
            if v < sky {
                return [172.0, 196.0 + 0.02 * y, 226.0];
            }
            if v < sea {
                let t = 12.0 * tex(scene.seed ^ 0x5EA);
                return [15.0 + t, 45.0 + t, 92.0 + t];
            }
        }
        let g = (30.0 + 170.0 * (0.5 + 2.2 * (tex(scene.seed) - 0.5))).clamp(30.0, 200.0);
        [0.94 * g, g, 0.92 * g]
    }

    /// Area-sampled rendering: pixels crossing a polygon boundary get 8×8 supersampling.
    fn render(scene: &Scene) -> Vec<u8> {
        let mut rng = Rng(scene.seed ^ 0xA0A0);
        let mut out = vec![0u8; 3 * scene.w * scene.h];
        for v in 0..scene.h {
            for u in 0..scene.w {
                let q = V2::new(u as f64, v as f64);
                let bg = background(scene, u, v);
                let mut top: Option<[f64; 3]> = None;
                let mut mixed = false;
                // Exact area coverage when the red quad (layer 0) is the only layer involved.
                let mut only_quad = true;
                for (i, p) in scene.polys.iter().enumerate() {
                    let b = p.bbox;
                    if q.x < b[0] - 1.0 || q.x > b[2] + 1.0 || q.y < b[1] - 1.0 || q.y > b[3] + 1.0
                    {
                        continue;
                    }
                    let d = p.min_dist(q);
                    if d > -0.75 && i > 0 {
                        only_quad = false;
                    }
                    if d >= 0.75 {
                        top = Some(p.colour);
                        mixed = false;
                    } else if d > -0.75 {
                        mixed = true;
                    }
                }
                let colour = if !mixed {
                    top.unwrap_or(bg)
                } else if only_quad {
                    let a = scene.polys[0].pixel_coverage(q);
                    let red = scene.polys[0].colour;
                    std::array::from_fn(|k| bg[k] + (red[k] - bg[k]) * a)
                } else {
                    let mut acc = [0.0; 3];
                    for sy in 0..8 {
                        for sx in 0..8 {
                            let s = q + V2::new(
                                (sx as f64 + 0.5) / 8.0 - 0.5,
                                (sy as f64 + 0.5) / 8.0 - 0.5,
                            );
                            let mut c = bg;
                            for p in &scene.polys {
                                if p.min_dist(s) >= 0.0 {
                                    c = p.colour;
                                }
                            }
                            for k in 0..3 {
                                acc[k] += c[k] / 64.0;
                            }
                        }
                    }
                    acc
                };
                for k in 0..3 {
                    let noisy = colour[k] + scene.noise_sigma * rng.gauss();
                    out[3 * (v * scene.w + u) + k] = noisy.round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        out
    }

    /// Homography taking the unit square (0,0),(1,0),(1,1),(0,1) to `q[0..4]`.
    fn unit_square_to(q: &[V2; 4]) -> impl Fn(f64, f64) -> V2 {
        let (x0, y0, x1, y1, x2, y2, x3, y3) = (
            q[0].x, q[0].y, q[1].x, q[1].y, q[2].x, q[2].y, q[3].x, q[3].y,
        );
        let (dx1, dx2, dx3) = (x1 - x2, x3 - x2, x0 - x1 + x2 - x3);
        let (dy1, dy2, dy3) = (y1 - y2, y3 - y2, y0 - y1 + y2 - y3);
        let det = dx1 * dy2 - dx2 * dy1;
        let g = (dx3 * dy2 - dx2 * dy3) / det;
        let h = (dx1 * dy3 - dx3 * dy1) / det;
        let (a, b, c) = (x1 - x0 + g * x1, x3 - x0 + h * x3, x0);
        let (d, e, f) = (y1 - y0 + g * y1, y3 - y0 + h * y3, y0);
        move |s, t| {
            let wq = g * s + h * t + 1.0;
            V2::new((a * s + b * t + c) / wq, (d * s + e * t + f) / wq)
        }
    }

    /// The painted target: red quad with five white tags holding black squares (holes in the red).
    fn target(quad: &[V2; 4]) -> Vec<Poly> {
        let map = unit_square_to(quad);
        let mut polys = vec![Poly::new(quad, RED)];
        let centres = [
            (0.28, 0.28),
            (0.72, 0.28),
            (0.28, 0.72),
            (0.72, 0.72),
            (0.5, 0.5),
        ];
        for &(cs, ct) in &centres {
            for (half, colour) in [(0.1, WHITE), (0.065, BLACK)] {
                let pts = [
                    map(cs - half, ct - half),
                    map(cs + half, ct - half),
                    map(cs + half, ct + half),
                    map(cs - half, ct + half),
                ];
                polys.push(Poly::new(&pts, colour));
            }
        }
        polys
    }

    fn square(centre: V2, side: f64, rot_deg: f64) -> [V2; 4] {
        let (s, c) = rot_deg.to_radians().sin_cos();
        let h = side / 2.0;
        [(-h, -h), (h, -h), (h, h), (-h, h)]
            .map(|(x, y)| centre + V2::new(c * x - s * y, s * x + c * y))
    }

    fn bar(centre: V2, angle_deg: f64, half_len: f64, half_width: f64) -> Poly {
        let (s, c) = angle_deg.to_radians().sin_cos();
        let (a, b) = (V2::new(c, s) * half_len, V2::new(-s, c) * half_width);
        Poly::new(
            &[
                centre - a - b,
                centre + a - b,
                centre + a + b,
                centre - a + b,
            ],
            BAR,
        )
    }

    fn scene(quad: &[V2; 4], seed: u64, noise_sigma: f64, ground: Ground) -> Scene {
        Scene {
            w: 640,
            h: 480,
            seed,
            ground,
            noise_sigma,
            polys: target(quad),
        }
    }

    /// Re-runs the pipeline and prints its intermediate state (for diagnosing a failure).
    fn dump(scene: &Scene, pixels: &[u8]) {
        let image = RgbImageRef {
            width: scene.w,
            height: scene.h,
            pixels,
        };
        let mut s = LandmarkScratch::default();
        let _ = detect_red_square(&image, &LandmarkConfig::default(), &mut s);
        let n = s.contour.len();
        let mut sizes: Vec<(usize, usize, usize)> = s
            .area
            .iter()
            .enumerate()
            .filter(|(_, a)| **a > 0)
            .map(|(i, a)| (*a, s.runs[i].start, s.runs[i].v))
            .collect();
        sizes.sort_unstable();
        eprintln!(
            "components (size, u, v): {:?}",
            &sizes[sizes.len().saturating_sub(6)..]
        );
        eprintln!("contour {n} px, vertices:");
        for &i in &s.vertices {
            eprintln!("  {i}: {:?}", s.contour[i]);
        }
        for e in &s.edges {
            eprintln!(
                "edge {:?}->{:?} len {:.1} n ({:.4},{:.4}) class {:?} pts {}",
                e.start,
                e.end,
                e.len,
                e.line.n.x,
                e.line.n.y,
                e.class,
                e.pts_hi - e.pts_lo
            );
        }
    }

    fn detect(scene: &Scene, pixels: &[u8]) -> Option<DetectedSquare> {
        let image = RgbImageRef {
            width: scene.w,
            height: scene.h,
            pixels,
        };
        let mut scratch = LandmarkScratch::default();
        detect_red_square(&image, &LandmarkConfig::default(), &mut scratch).unwrap()
    }

    /// The documented order computed directly from the true quad: sides counter-clockwise on
    /// screen, side 0 with outward normal closest to up, slot j = corner after side j.
    /// `tie` is set when the two most upward sides are within `tie_deg` of each other.
    fn expected_slots(quad: &[V2; 4], tie_deg: f64) -> ([V2; 4], bool) {
        let mut q = *quad;
        let twice_area: f64 = (0..4)
            .map(|i| q[i].x * q[(i + 1) % 4].y - q[(i + 1) % 4].x * q[i].y)
            .sum();
        if twice_area > 0.0 {
            q.reverse();
        }
        let up_angle: Vec<f64> = (0..4)
            .map(|i| {
                let d = (q[(i + 1) % 4] - q[i]).normalize();
                let n = V2::new(-d.y, d.x);
                (-n.y).clamp(-1.0, 1.0).acos().to_degrees()
            })
            .collect();
        let mut order: Vec<usize> = (0..4).collect();
        order.sort_by(|&a, &b| up_angle[a].total_cmp(&up_angle[b]));
        let top = order[0];
        let tie = up_angle[order[1]] - up_angle[order[0]] < tie_deg;
        (std::array::from_fn(|j| q[(top + j + 1) % 4]), tie)
    }

    /// Error of each reported corner: to its expected slot, or (on an order tie) to the nearest
    /// true corner. Returns (worst error, number reported).
    fn check_corners(found: &DetectedSquare, quad: &[V2; 4], tie_deg: f64) -> (f64, usize) {
        let (expected, tie) = expected_slots(quad, tie_deg);
        let mut worst: f64 = 0.0;
        for (j, c) in found.corners_px.iter().enumerate() {
            if let Some(c) = c {
                let c = V2::new(c.x, c.y);
                let err = if tie {
                    quad.iter()
                        .map(|t| (t - c).norm())
                        .fold(f64::INFINITY, f64::min)
                } else {
                    (expected[j] - c).norm()
                };
                worst = worst.max(err);
            }
        }
        (worst, found.corners_seen())
    }

    fn inside_image(p: V2, w: usize, h: usize, margin: f64) -> bool {
        p.x >= -0.5 + margin
            && p.y >= -0.5 + margin
            && p.x <= w as f64 - 0.5 - margin
            && p.y <= h as f64 - 0.5 - margin
    }

    // ----- tests ----------------------------------------------------------------------------------

    /// All four corners within 0.1 px for many poses. `LM_CASES=n` runs n poses.
    #[test]
    fn full_square_corners_within_a_tenth_of_a_pixel() {
        let mut rng = Rng(2024);
        let fixed = [0.0, 45.0, 90.0, 30.0, 60.0, 15.0, 75.0, 1.0, 89.0, 44.0];
        let mut worst: f64 = 0.0;
        let cases: usize = std::env::var("LM_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(48);
        for case in 0..cases {
            let rot = fixed
                .get(case)
                .copied()
                .unwrap_or_else(|| rng.range(0.0, 90.0));
            let side = rng.range(60.0, 200.0);
            let perspective = case % 2 == 1;
            let noise = if case % 3 == 0 { 0.0 } else { 2.0 };
            let ground = if case % 4 == 2 {
                Ground::SkySea(50, 100)
            } else {
                Ground::Deck
            };
            let reach = side * 0.75 + 12.0;
            let v_lo = if matches!(ground, Ground::SkySea(..)) {
                100.0 + reach
            } else {
                reach
            };
            let centre = V2::new(
                rng.range(reach, 640.0 - reach),
                rng.range(v_lo, 480.0 - reach),
            );
            let mut quad = square(centre, side, rot);
            if perspective {
                for c in quad.iter_mut() {
                    *c += V2::new(rng.range(-0.06, 0.06), rng.range(-0.06, 0.06)) * side;
                }
            }
            let sc = scene(&quad, 100 + case as u64, noise, ground);
            let px = render(&sc);
            let found = detect(&sc, &px).unwrap_or_else(|| panic!("case {case}: nothing found"));
            let (err, seen) = check_corners(&found, &quad, 2.0);
            if seen != 4 || err >= 0.1 {
                eprintln!("quad {quad:?}");
                dump(&sc, &px);
            }
            assert_eq!(
                seen, 4,
                "case {case} rot {rot:.1} side {side:.1}: {found:?}"
            );
            assert!(
                err < 0.1,
                "case {case} rot {rot:.1} side {side:.1}: error {err:.4} px"
            );
            worst = worst.max(err);
        }
        eprintln!("full square: worst corner error {worst:.4} px over {cases} poses");
    }

    #[test]
    fn corner_slots_follow_the_documented_rule() {
        let mut rng = Rng(77);
        // Independent check on nearly upright squares: slot 0 top-left, 1 bottom-left,
        // 2 bottom-right, 3 top-right.
        for rot in [-20.0, -5.0, 0.0, 5.0, 20.0] {
            let quad = square(V2::new(320.3, 240.7), 120.0, rot);
            let sc = scene(&quad, 7, 2.0, Ground::Deck);
            let px = render(&sc);
            let found = detect(&sc, &px).unwrap();
            let c: Vec<V2> = found
                .corners_px
                .iter()
                .map(|c| V2::new(c.unwrap().x, c.unwrap().y))
                .collect();
            let by = |f: &dyn Fn(V2) -> f64| {
                (0..4).max_by(|&a, &b| f(c[a]).total_cmp(&f(c[b]))).unwrap()
            };
            assert_eq!(by(&|p| -p.x - p.y), 0, "rot {rot}: slot 0 must be top-left");
            assert_eq!(
                by(&|p| p.y - p.x),
                1,
                "rot {rot}: slot 1 must be bottom-left"
            );
            assert_eq!(
                by(&|p| p.x + p.y),
                2,
                "rot {rot}: slot 2 must be bottom-right"
            );
            assert_eq!(by(&|p| p.x - p.y), 3, "rot {rot}: slot 3 must be top-right");
        }
        // Every rotation (away from the 45° tie), with and without perspective.
        for (i, rot) in (0..36).map(|k| k as f64 * 10.0 + 3.0).enumerate() {
            let mut quad = square(
                V2::new(rng.range(250.0, 390.0), rng.range(180.0, 300.0)),
                110.0,
                rot,
            );
            if i % 2 == 1 {
                for c in quad.iter_mut() {
                    *c += V2::new(rng.range(-5.0, 5.0), rng.range(-5.0, 5.0));
                }
            }
            let (_, tie) = expected_slots(&quad, 4.0);
            if tie {
                continue;
            }
            let sc = scene(&quad, 300 + i as u64, 2.0, Ground::Deck);
            let px = render(&sc);
            let found = detect(&sc, &px).unwrap();
            let (err, seen) = check_corners(&found, &quad, 0.0);
            assert_eq!(seen, 4, "rot {rot}");
            assert!(
                err < 0.1,
                "rot {rot}: slot order wrong or inaccurate ({err:.3} px)"
            );
        }
    }

    /// Squares cut by the image border. Every reported corner must be a true, in-image corner
    /// (within 0.2 px, in its slot); every corner at least 6 px inside must be found.
    #[test]
    fn square_cut_by_the_border() {
        // (centre, side, rotation°, perspective jitter) — one corner out, two out, only a corner in,
        // and cuts through an image corner.
        let configs: [((f64, f64), f64, f64, f64); 8] = [
            ((70.0, 240.0), 150.0, 20.0, 0.0),
            ((590.0, 250.0), 140.0, 35.0, 0.0),
            ((320.0, 30.0), 150.0, 10.0, 0.0),
            ((300.0, 455.0), 160.0, -12.0, 6.0),
            ((20.0, 240.0), 130.0, 3.0, 0.0),
            ((-40.0, -30.0), 200.0, 30.0, 0.0),
            ((660.0, 500.0), 190.0, 52.0, 0.0),
            ((15.3, 12.8), 120.0, 25.0, 0.0),
        ];
        let mut rng = Rng(99);
        let mut worst: f64 = 0.0;
        let (mut found_total, mut expected_total) = (0, 0);
        for (i, &((cu, cv), side, rot, jitter)) in configs.iter().enumerate() {
            let mut quad = square(V2::new(cu, cv), side, rot);
            for c in quad.iter_mut() {
                *c += V2::new(rng.range(-jitter, jitter), rng.range(-jitter, jitter));
            }
            let sc = scene(&quad, 500 + i as u64, 2.0, Ground::Deck);
            let px = render(&sc);
            let found = detect(&sc, &px).unwrap();
            let (expected, tie) = expected_slots(&quad, 12.0);
            for (j, c) in found.corners_px.iter().enumerate() {
                let Some(c) = c else { continue };
                let c = V2::new(c.x, c.y);
                assert!(
                    inside_image(c, sc.w, sc.h, 1.5),
                    "config {i}: corner {c:?} outside the image"
                );
                let (k, err) = (0..4)
                    .map(|k| (k, (quad[k] - c).norm()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap();
                assert!(
                    err < 0.2,
                    "config {i}: false corner {c:?} (nearest true {err:.3} px)"
                );
                assert!(
                    inside_image(quad[k], sc.w, sc.h, 0.0),
                    "config {i}: matched an outside corner"
                );
                if !tie {
                    assert!(
                        (expected[j] - c).norm() < 0.2,
                        "config {i}: corner in wrong slot {j}"
                    );
                }
                worst = worst.max(err);
            }
            let must = quad
                .iter()
                .filter(|&&q| inside_image(q, sc.w, sc.h, 6.0))
                .count();
            if found.corners_seen() != must {
                dump(&sc, &px);
            }
            assert_eq!(found.corners_seen(), must, "config {i}: {found:?}");
            found_total += found.corners_seen();
            expected_total += must;
        }
        // Random cuts: safety only (no false corner), recall reported.
        let (mut rfound, mut rmust) = (0, 0);
        for i in 0..40 {
            let side = rng.range(60.0, 200.0);
            let centre = V2::new(
                rng.range(-side * 0.4, 640.0 + side * 0.4),
                rng.range(-side * 0.4, 480.0 + side * 0.4),
            );
            let quad = square(centre, side, rng.range(0.0, 90.0));
            let sc = scene(&quad, 900 + i, 2.0, Ground::Deck);
            let px = render(&sc);
            let Some(found) = detect(&sc, &px) else {
                continue;
            };
            for c in found.corners_px.iter().flatten() {
                let c = V2::new(c.x, c.y);
                let (k, err) = (0..4)
                    .map(|k| (k, (quad[k] - c).norm()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap();
                assert!(
                    err < 0.2 && inside_image(quad[k], sc.w, sc.h, 0.0),
                    "random cut {i}: false corner {c:?}"
                );
                worst = worst.max(err);
            }
            rfound += found.corners_seen();
            rmust += quad
                .iter()
                .filter(|&&q| inside_image(q, sc.w, sc.h, 6.0))
                .count();
        }
        eprintln!(
            "border cuts: worst corner error {worst:.4} px; fixed configs found {found_total}/{expected_total}; \
             random cuts found {rfound} (corners >= 6 px inside: {rmust})"
        );
    }

    /// A dark bar hiding one corner: that corner must not be reported, and nothing reported may
    /// be a false corner.
    #[test]
    fn occluding_bar_gives_no_false_corner() {
        let mut worst: f64 = 0.0;
        let mut seen_total = 0;
        let mut rng = Rng(5);
        for (i, tilt) in [0.0, 20.0, -20.0, 40.0, -40.0, 10.0, -30.0, 45.0]
            .iter()
            .enumerate()
        {
            let side = rng.range(80.0, 180.0);
            let rot = rng.range(0.0, 90.0);
            let quad = square(
                V2::new(rng.range(200.0, 440.0), rng.range(180.0, 300.0)),
                side,
                rot,
            );
            let hidden = i % 4;
            let centre = quad.iter().sum::<V2>() / 4.0;
            let inward = (centre - quad[hidden]).normalize();
            let half_width = 0.12 * side;
            let bar_centre = quad[hidden] + inward * (0.2 * side - half_width);
            let across = inward.y.atan2(inward.x).to_degrees() + 90.0 + tilt;
            let mut sc = scene(&quad, 700 + i as u64, 2.0, Ground::Deck);
            sc.polys
                .push(bar(bar_centre, across, 0.5 * side, half_width));
            let px = render(&sc);
            let found = detect(&sc, &px).unwrap();
            for c in found.corners_px.iter().flatten() {
                let c = V2::new(c.x, c.y);
                let (k, err) = (0..4)
                    .map(|k| (k, (quad[k] - c).norm()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap();
                assert!(
                    err < 0.3,
                    "tilt {tilt}: false corner {c:?} ({err:.2} px from a true one)"
                );
                assert_ne!(k, hidden, "tilt {tilt}: reported the hidden corner");
                worst = worst.max(err);
            }
            let need = if tilt.abs() <= 20.0 { 3 } else { 2 };
            if found.corners_seen() < need {
                dump(&sc, &px);
            }
            assert!(
                found.corners_seen() >= need,
                "tilt {tilt}: only {} corners",
                found.corners_seen()
            );
            seen_total += found.corners_seen();
        }
        // A bar across the middle of a side (a notch) must not create corners either.
        let quad = square(V2::new(320.0, 240.0), 150.0, 17.0);
        let mid = (quad[0] + quad[1]) / 2.0;
        let inward = ((quad[2] + quad[3]) / 2.0 - mid).normalize();
        let mut sc = scene(&quad, 777, 2.0, Ground::Deck);
        sc.polys
            .push(bar(mid, inward.y.atan2(inward.x).to_degrees(), 25.0, 8.0));
        let px = render(&sc);
        let found = detect(&sc, &px).unwrap();
        for c in found.corners_px.iter().flatten() {
            let err = quad
                .iter()
                .map(|q| (q - V2::new(c.x, c.y)).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(err < 0.3, "notch: false corner {c:?}");
            worst = worst.max(err);
        }
        eprintln!(
            "occlusion: worst corner error {worst:.4} px; corners seen {seen_total} over 8 bars; notch case {}",
            found.corners_seen()
        );
    }

    #[test]
    fn no_red_tiny_speck_and_disk() {
        let mut sc = scene(
            &square(V2::new(0.0, 0.0), 1.0, 0.0),
            11,
            2.0,
            Ground::SkySea(60, 140),
        );
        sc.polys.clear();
        let px = render(&sc);
        assert_eq!(detect(&sc, &px), None, "no red");

        let speck = [
            (300.0, 200.0),
            (304.0, 200.0),
            (304.0, 204.0),
            (300.0, 204.0),
        ]
        .map(|(x, y)| V2::new(x, y));
        sc.polys = vec![Poly::new(&speck, RED)];
        let px = render(&sc);
        assert_eq!(detect(&sc, &px), None, "5x5 speck is below min_area_px");

        // Documented behaviour: a disk is a red region (Some) but yields no corner.
        let disk: Vec<V2> = (0..96)
            .map(|k| {
                let a = k as f64 / 96.0 * std::f64::consts::TAU;
                V2::new(320.4 + 70.0 * a.cos(), 250.6 + 70.0 * a.sin())
            })
            .collect();
        sc.polys = vec![Poly::new(&disk, RED)];
        let px = render(&sc);
        let found = detect(&sc, &px).unwrap();
        assert!(found.area_px > 14_000, "{found:?}");
        assert_eq!(found.corners_seen(), 0, "disk: {found:?}");
    }

    #[test]
    fn bad_input_is_rejected_without_panic() {
        let cfg = LandmarkConfig::default();
        let mut scratch = LandmarkScratch::default();
        let px = vec![0u8; 3 * 10 * 10 - 1];
        let img = RgbImageRef {
            width: 10,
            height: 10,
            pixels: &px,
        };
        assert_eq!(
            detect_red_square(&img, &cfg, &mut scratch),
            Err(LandmarkError::BufferSize {
                expected: 300,
                actual: 299
            })
        );
        let huge = RgbImageRef {
            width: usize::MAX,
            height: 3,
            pixels: &px,
        };
        assert!(matches!(
            detect_red_square(&huge, &cfg, &mut scratch),
            Err(LandmarkError::BufferSize {
                expected: usize::MAX,
                ..
            })
        ));
        for (w, h) in [(0, 0), (0, 5), (5, 0)] {
            let img = RgbImageRef {
                width: w,
                height: h,
                pixels: &[],
            };
            assert_eq!(detect_red_square(&img, &cfg, &mut scratch), Ok(None));
        }
        let img = RgbImageRef {
            width: 0,
            height: 5,
            pixels: &px[..3],
        };
        assert!(detect_red_square(&img, &cfg, &mut scratch).is_err());
        // Degenerate all-red frames of odd shapes must not panic; with no sides seen they have no corners.
        let any = LandmarkConfig {
            min_area_px: 0,
            ..cfg
        };
        for (w, h) in [(1, 1), (2, 1), (1, 7), (3, 3), (64, 48)] {
            let red: Vec<u8> = (0..w * h).flat_map(|_| [200u8, 28, 23]).collect();
            let img = RgbImageRef {
                width: w,
                height: h,
                pixels: &red,
            };
            let found = detect_red_square(&img, &any, &mut scratch)
                .unwrap()
                .unwrap();
            assert_eq!((found.area_px, found.corners_seen()), (w * h, 0));
        }
        let e = LandmarkError::BufferSize {
            expected: 3,
            actual: 2,
        };
        assert!(e.to_string().contains('3') && e.to_string().contains('2'));
    }

    #[test]
    fn scratch_reuse_gives_identical_results() {
        let a = scene(
            &square(V2::new(300.2, 220.9), 140.0, 33.0),
            1,
            2.0,
            Ground::Deck,
        );
        let quad_b = square(V2::new(120.0, 60.0), 150.0, 71.0); // cut by the border
        let b = scene(&quad_b, 2, 2.0, Ground::SkySea(0, 0));
        let (pa, pb) = (render(&a), render(&b));
        let small: Vec<u8> = pb[..3 * 640 * 200].to_vec(); // a different frame size too
        let frames = [
            (640, 480, &pa[..]),
            (640, 480, &pb[..]),
            (640, 200, &small[..]),
            (640, 480, &pa[..]),
        ];
        let cfg = LandmarkConfig::default();
        let mut shared = LandmarkScratch::default();
        for (w, h, px) in frames {
            let img = RgbImageRef {
                width: w,
                height: h,
                pixels: px,
            };
            let reused = detect_red_square(&img, &cfg, &mut shared).unwrap();
            let fresh = detect_red_square(&img, &cfg, &mut LandmarkScratch::default()).unwrap();
            assert_eq!(reused, fresh);
            assert!(reused.is_some());
        }
    }

    #[test]
    fn fixed_point_red_test_matches_float_hsv() {
        let reference = |t: &RedThresholds, r: u8, g: u8, b: u8| {
            let (r, g, b) = (
                f32::from(r) / 255.0,
                f32::from(g) / 255.0,
                f32::from(b) / 255.0,
            );
            let mx = r.max(g).max(b);
            let d = mx - r.min(g).min(b);
            if d <= 0.0 {
                return Some(false);
            }
            let mut hue = if mx == r {
                60.0 * (g - b) / d
            } else if mx == g {
                60.0 * (2.0 + (b - r) / d)
            } else {
                60.0 * (4.0 + (r - g) / d)
            };
            if hue > 180.0 {
                hue -= 360.0;
            }
            let (s, v) = (d / mx, mx);
            // Within fixed-point rounding of a threshold: either answer is fine.
            let close = (s - t.min_saturation).abs() < 0.01
                || (v - t.min_value).abs() < 0.01
                || (hue.abs() - t.hue_tolerance_deg).abs() < 0.2;
            (!close).then_some(
                s >= t.min_saturation && v >= t.min_value && hue.abs() <= t.hue_tolerance_deg,
            )
        };
        let mut rng = Rng(3);
        for t in [
            RedThresholds::default(),
            RedThresholds {
                hue_tolerance_deg: 35.0,
                min_saturation: 0.3,
                min_value: 0.4,
            },
            RedThresholds {
                hue_tolerance_deg: 100.0,
                min_saturation: 0.2,
                min_value: 0.1,
            },
            RedThresholds {
                hue_tolerance_deg: 12.3,
                min_saturation: 0.7,
                min_value: 0.05,
            },
        ] {
            let test = RedTest::new(&t);
            let mut row = Vec::new();
            for _ in 0..20_000 {
                let base = (rng.next_u64() % 256) as u8;
                let mut px = [0u8; 3];
                for c in px.iter_mut() {
                    // Bias toward reddish pixels so that the thresholds are exercised.
                    *c = (rng.next_u64() % 256) as u8;
                }
                if rng.uniform() < 0.5 {
                    px[0] = px[0].max(base);
                }
                row.extend_from_slice(&px);
            }
            let mut mask = vec![0u8; row.len() / 3];
            test.fill_row(&row, &mut mask);
            for (p, &m) in row.chunks_exact(3).zip(&mask) {
                if let Some(want) = reference(&t, p[0], p[1], p[2]) {
                    assert_eq!(m != 0, want, "{t:?} pixel {p:?}");
                }
            }
        }
    }

    /// Random occluders and border cuts together: a reported corner must always be a true corner
    /// that is in the image and not under the occluder (0.3 px). `LM_STRESS=n` runs n scenes.
    #[test]
    fn random_occlusions_and_cuts_never_give_false_corners() {
        let n: u64 = std::env::var("LM_STRESS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(40);
        let mut rng = Rng(4242);
        let (mut seen, mut worst, mut ambiguous) = (0usize, 0.0f64, 0usize);
        for i in 0..n {
            let side = rng.range(60.0, 200.0);
            let cut = i % 3 == 0;
            let spread = if cut { side * 0.5 } else { -side * 0.8 };
            let centre = V2::new(
                rng.range(-spread, 640.0 + spread),
                rng.range(-spread, 480.0 + spread),
            );
            let mut quad = square(centre, side, rng.range(0.0, 90.0));
            if i % 2 == 0 {
                for c in quad.iter_mut() {
                    *c += V2::new(rng.range(-0.06, 0.06), rng.range(-0.06, 0.06)) * side;
                }
            }
            let ground = if i % 5 == 0 {
                Ground::SkySea(40, 90)
            } else {
                Ground::Deck
            };
            let mut sc = scene(&quad, 5000 + i, 2.0, ground);
            let anchor = quad[(rng.next_u64() % 4) as usize];
            let inward = (quad.iter().sum::<V2>() / 4.0 - anchor) * rng.range(0.0, 0.7);
            let occluder = bar(
                anchor + inward,
                rng.range(0.0, 180.0),
                rng.range(10.0, 120.0),
                rng.range(2.0, 18.0),
            );
            // Hidden corner: more than 2 px under the bar (one barely covered may be reported,
            // its position comes from the visible sides).
            let covers: Vec<bool> = quad.iter().map(|&q| occluder.min_dist(q) > 2.0).collect();
            // Side k (quad[k] → quad[k+1]) with less than MIN_SIDE_PX visible (inside the frame,
            // not under the bar) cannot be measured; an occluder edge roughly parallel to it then
            // bounds the red like a side, which no geometric test can tell apart. Wrong corners
            // next to such a side are counted and reported, not asserted.
            let hidden_side: Vec<bool> = (0..4)
                .map(|k| {
                    let (a, b) = (quad[k], quad[(k + 1) % 4]);
                    let steps = ((b - a).norm() * 4.0) as usize;
                    let visible = (0..steps)
                        .map(|i| a + (b - a) * ((i as f64 + 0.5) / steps as f64))
                        .filter(|&q| {
                            inside_image(q, sc.w, sc.h, 0.0) && occluder.min_dist(q) <= 0.0
                        })
                        .count();
                    (visible as f64 / 4.0) < MIN_SIDE_PX
                })
                .collect();
            sc.polys.push(occluder);
            let px = render(&sc);
            let Some(found) = detect(&sc, &px) else {
                continue;
            };
            for c in found.corners_px.iter().flatten() {
                let c = V2::new(c.x, c.y);
                let (k, err) = (0..4)
                    .map(|k| (k, (quad[k] - c).norm()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap();
                let ok = err < 0.3 && !covers[k] && inside_image(quad[k], sc.w, sc.h, 0.0);
                if !ok && (hidden_side[k] || hidden_side[(k + 3) % 4]) {
                    ambiguous += 1;
                    continue;
                }
                if !ok {
                    eprintln!("scene {i}: quad {quad:?}");
                    dump(&sc, &px);
                }
                assert!(
                    ok,
                    "scene {i}: false corner {c:?} ({err:.3} px from true corner {k})"
                );
                worst = worst.max(err);
            }
            seen += found.corners_seen();
        }
        eprintln!(
            "stress: {n} scenes, {seen} corners reported, worst error {worst:.4} px; \
             {ambiguous} wrong corner(s) next to a side hidden end to end"
        );
    }

    /// The corner check requires a traced boundary pixel within CORNER_CONTOUR_PX of a corner;
    /// visible corners (any angle, perspective, dark or bright surroundings) must satisfy it.
    #[test]
    fn visible_corners_lie_near_the_traced_boundary() {
        let mut rng = Rng(31337);
        let mut worst: f64 = 0.0;
        for i in 0..40 {
            let side = rng.range(60.0, 200.0);
            let reach = side * 0.75 + 12.0;
            let centre = V2::new(
                rng.range(reach, 640.0 - reach),
                rng.range(reach, 480.0 - reach),
            );
            let mut quad = square(centre, side, rng.range(0.0, 90.0));
            for c in quad.iter_mut() {
                *c += V2::new(rng.range(-0.06, 0.06), rng.range(-0.06, 0.06)) * side;
            }
            let ground = if i % 2 == 0 {
                Ground::Deck
            } else {
                Ground::SkySea(0, 480)
            };
            let sc = scene(&quad, 100 + i, 2.0, ground);
            let px = render(&sc);
            let image = RgbImageRef {
                width: sc.w,
                height: sc.h,
                pixels: &px,
            };
            let mut s = LandmarkScratch::default();
            detect_red_square(&image, &LandmarkConfig::default(), &mut s).unwrap();
            for q in &quad {
                let d = s
                    .contour
                    .iter()
                    .map(|&(u, v)| (V2::new(u as f64, v as f64) - q).norm())
                    .fold(f64::INFINITY, f64::min);
                worst = worst.max(d);
            }
        }
        eprintln!("visible corner to traced boundary: at most {worst:.3} px");
        assert!(worst < CORNER_CONTOUR_PX - 0.2, "{worst:.3} px");
    }

    /// Corners just outside the image or inside it by less than `border_margin_px` must not be
    /// reported; one 3 px inside must be.
    #[test]
    fn corner_at_the_image_border_obeys_the_margin() {
        for (i, &(u, v, report)) in [
            (-1.0, 200.0, false),
            (-0.3, 231.0, false),
            (0.4, 180.0, false),
            (0.9, 210.0, false),
            (3.0, 220.0, true),
            (320.0, 0.6, false),
            (639.2, 240.0, false),
            (636.3, 250.0, true),
            (330.0, 478.8, false),
        ]
        .iter()
        .enumerate()
        {
            // A 120 px square at 37° with its corner 0 placed at (u, v), the rest in the image.
            let corner = V2::new(u, v);
            let centre_dir = if u < 100.0 {
                V2::new(1.0, 0.0)
            } else if u > 540.0 {
                V2::new(-1.0, 0.0)
            } else if v < 100.0 {
                V2::new(0.0, 1.0)
            } else {
                V2::new(0.0, -1.0)
            };
            // Rotation such that the diagonal from corner 0 points along centre_dir.
            let rot = centre_dir.y.atan2(centre_dir.x).to_degrees() - 45.0 + 7.0;
            let probe = square(V2::zeros(), 120.0, rot);
            let quad = probe.map(|q| q - probe[0] + corner);
            let sc = scene(&quad, 60 + i as u64, 2.0, Ground::Deck);
            let px = render(&sc);
            let found = detect(&sc, &px).unwrap();
            let near = found
                .corners_px
                .iter()
                .flatten()
                .map(|c| (V2::new(c.x, c.y) - corner).norm())
                .fold(f64::INFINITY, f64::min);
            if report {
                assert!(near < 0.2, "corner at ({u}, {v}) not found: {found:?}");
            } else {
                assert!(near > 5.0, "corner at ({u}, {v}) reported: {found:?}");
            }
            for c in found.corners_px.iter().flatten() {
                assert!(inside_image(V2::new(c.x, c.y), sc.w, sc.h, 1.5), "{c:?}");
            }
        }
    }
}
