//! Detection of the landing target's red square and of its four corners (the landmarks), and
//! of its AprilTag markers ([`detect_markers`], their own method in its module).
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

mod components;
mod contour;
mod corners;
mod edges;
mod markers;
mod mask;
mod sides;
#[cfg(test)]
pub(crate) mod test_scene;
#[cfg(test)]
mod tests;

use nalgebra::{Point2, Vector2};
use std::fmt;

use components::{Component, label_runs, largest_component};
use contour::{orient_ccw_on_screen, simplify_closed, trace_outer};
use corners::{corners_from_sides, flag_red_beyond_sides};
use edges::{Edge, Img, SideScratch, measure_sides};
use mask::{RedTest, Run};
use sides::group_sides;

pub use markers::{DetectedMarker, MarkerConfig, MarkerScratch, detect_markers};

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
    sides: Vec<SideScratch>,
    pts: Vec<V2>,
    edge_pts: Vec<V2>,
    edge_ideal_pts: Vec<V2>,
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
/// straightness and fitted where they are straight. `Sync`: the sides are fitted on rayon's
/// threads, each through the same lens.
pub trait LensMap: Sync {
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
        sides,
        pts,
        edge_pts,
        edge_ideal_pts,
    } = scratch;

    let test = RedTest::new(&config.red);
    let row_bytes = 3 * image.width;
    label_runs(
        (image.width, image.height),
        #[inline(always)]
        |v, mask| test.fill_row(&image.pixels[v * row_bytes..][..row_bytes], mask),
        mask_row,
        runs,
        row_first,
        parent,
    );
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
    measure_sides(
        &img,
        contour,
        vertices,
        sides,
        edges,
        (edge_pts, edge_ideal_pts),
        lens,
    );
    if edges.is_empty() {
        return Ok(Some(square));
    }
    let Some(mut sides) = group_sides(edges, edge_pts, contour, pts) else {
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
