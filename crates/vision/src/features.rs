//! Choosing the points to track: strong corners (Shi–Tomasi) spread over the image of the
//! annulus `θ0 ≤ θ ≤ θ1` around the deck normal η.
//!
//! The annulus is the region of the paper's flow integral (section VI); on a camera that sees
//! only part of it, it is clipped to the field of view. A grid of nodes every
//! [`AnnulusGrid::step_px`] pixels carries each node's ray in the body frame (worked out once per
//! camera), so the annulus test per frame is one dot product per node. Nodes are grouped into
//! square cells sized so that the annulus holds about the requested number of cells; each cell
//! offers its strongest node (the smallest eigenvalue of the gradient structure tensor over a
//! 3 × 3 window of pyramid level 1), and the strongest `count` offers are kept. One point per cell spreads the points over the annulus.
//!
//! At sea the annulus is mostly water, and the sea does not move with the deck: its flow is
//! not the deck's. Given a [`DeckRegion`] (the deck plane around the detected target, from the
//! previous frame's `q`, height and η), the nodes are those whose rays meet the deck plane
//! within the region's radius of the target instead: points on the deck only. While no frame
//! measures the target the perception carries the region on the gyro and the flow
//! ([`DeckRegion::carried`]) for a second.

use nalgebra::{Point2, Vector3};

use crate::camera::{CameraModel, CameraMount};
use crate::image::Plane;
use crate::pyramid::{Pyramid, scharr_at};

/// Point selection settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelectionParams {
    /// Points wanted.
    pub count: usize,
    /// Inner half-angle of the annulus around η (rad).
    pub inner_rad: f64,
    /// Outer half-angle (rad).
    pub outer_rad: f64,
    /// Candidates weaker than this fraction of the strongest are dropped (as OpenCV's
    /// `qualityLevel`). Small by default: the target's black-and-white tags are hundreds of
    /// times stronger than deck texture that tracks perfectly well.
    pub quality: f32,
    /// Candidates weaker than this are dropped: the smallest eigenvalue per window pixel, in
    /// (grey levels / px)² of level 1.
    pub min_strength: f32,
    /// Points stay this far from the image border (px), so tracking windows start inside.
    pub border_px: f64,
}

impl Default for SelectionParams {
    /// 300 points over 15°–75°, as in the paper's Gazebo run.
    fn default() -> Self {
        Self {
            count: 300,
            inner_rad: 15f64.to_radians(),
            outer_rad: 75f64.to_radians(),
            quality: 1e-4,
            min_strength: 0.5,
            border_px: 12.0,
        }
    }
}

/// The part of the deck plane to take flow points from: a disc of `radius_m` around the
/// target's centre (body frame, as a frame measured them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeckRegion {
    /// The target's centre relative to the vehicle, `d·q` (m, body).
    pub centre_in_body_m: Vector3<f64>,
    /// The deck plane's normal η (body, toward the deck, unit).
    pub normal_in_body: Vector3<f64>,
    /// The height above the deck plane (m).
    pub height_m: f64,
    /// The disc's radius in the plane (m).
    pub radius_m: f64,
}

impl DeckRegion {
    /// Whether the unit ray `ray` (body) meets the deck plane inside the disc.
    pub fn contains(&self, ray: &Vector3<f64>) -> bool {
        let along = ray.dot(&self.normal_in_body);
        // Rays nearly parallel to the deck meet it far away, if at all.
        if along < 0.05 {
            return false;
        }
        let on_plane = ray * (self.height_m / along);
        (on_plane - self.centre_in_body_m).norm_squared() <= self.radius_m * self.radius_m
    }

    /// The region `interval_s` later, when no frame has measured the target: the body turned
    /// at `gyro_in_body_radps` and moved relative to the deck with the flow `W` (1/s, body
    /// axes, so the velocity is `W d`). A deck point's position `p` in body axes becomes
    /// `exp(−[ω]× Δt)(p − W d Δt)`, the height `d (1 − η·W Δt)`, and the normal is the one
    /// given for the new time. First order in `Δt`, as the frames are close.
    pub fn carried(
        &self,
        gyro_in_body_radps: &Vector3<f64>,
        flow_w_in_body_per_s: Option<&Vector3<f64>>,
        normal_in_body: &Vector3<f64>,
        interval_s: f64,
    ) -> Self {
        let moved_m =
            flow_w_in_body_per_s.map_or_else(Vector3::zeros, |w| w * (self.height_m * interval_s));
        let turn = nalgebra::UnitQuaternion::from_scaled_axis(-gyro_in_body_radps * interval_s);
        let descended_m = flow_w_in_body_per_s.map_or(0.0, |w| {
            self.height_m * self.normal_in_body.dot(w) * interval_s
        });
        Self {
            centre_in_body_m: turn * (self.centre_in_body_m - moved_m),
            normal_in_body: *normal_in_body,
            // The region stays usable however close the deck came.
            height_m: (self.height_m - descended_m).max(0.05),
            radius_m: self.radius_m,
        }
    }
}

/// The candidate grid of one camera.
#[derive(Debug, Clone)]
pub struct AnnulusGrid {
    step_px: usize,
    columns: usize,
    rows: usize,
    /// Unit ray of each node in the body frame; `None` outside the lens model or near the border.
    rays_in_body: Vec<Option<Vector3<f64>>>,
}

impl AnnulusGrid {
    /// The grid of nodes every `step_px` pixels (centred in each step) of `camera`.
    pub fn new(camera: &CameraModel, mount: &CameraMount, step_px: usize, border_px: f64) -> Self {
        let step_px = step_px.max(2);
        let k = camera.intrinsics();
        let (width, height) = (k.width_px as usize, k.height_px as usize);
        let (columns, rows) = (width / step_px, height / step_px);
        let mut rays_in_body = Vec::with_capacity(columns * rows);
        for r in 0..rows {
            for c in 0..columns {
                let (u, v) = (
                    (c * step_px + step_px / 2) as f64,
                    (r * step_px + step_px / 2) as f64,
                );
                let inside = u >= border_px
                    && v >= border_px
                    && u <= width as f64 - 1.0 - border_px
                    && v <= height as f64 - 1.0 - border_px;
                let ray = camera
                    .pixel_to_ray(&Point2::new(u, v))
                    .filter(|_| inside)
                    .map(|ray| mount.direction_in_body(&ray));
                rays_in_body.push(ray);
            }
        }
        Self {
            step_px,
            columns,
            rows,
            rays_in_body,
        }
    }

    /// Node spacing (px).
    pub fn step_px(&self) -> usize {
        self.step_px
    }

    /// The body-frame ray of the node at `pixel`, when `pixel` is a node's centre (as the
    /// points [`select_points`] chooses are): no undistortion needed.
    pub fn node_ray(&self, pixel: &Point2<f32>) -> Option<Vector3<f64>> {
        let half = (self.step_px / 2) as f32;
        let (c, r) = (
            (pixel.x - half) / self.step_px as f32,
            (pixel.y - half) / self.step_px as f32,
        );
        if c < 0.0 || r < 0.0 || c.fract() != 0.0 || r.fract() != 0.0 {
            return None;
        }
        let (c, r) = (c as usize, r as usize);
        if c >= self.columns || r >= self.rows {
            return None;
        }
        self.rays_in_body[r * self.columns + c]
    }
}

/// Reusable buffers of the selection.
#[derive(Debug, Clone, Default)]
pub struct SelectionScratch {
    in_annulus: Vec<bool>,
    strengths: Vec<f32>,
    tensor: [TensorRow; 3],
    gx: Vec<f32>,
    gy: Vec<f32>,
    offers: Vec<(f32, Point2<f32>)>,
}

/// One level-1 row of the structure tensor: the products of Scharr's gradients, each summed
/// with its two neighbours in the row (valid at columns `1..w − 1`).
#[derive(Debug, Clone, Default)]
struct TensorRow {
    xx: Vec<f32>,
    xy: Vec<f32>,
    yy: Vec<f32>,
}

/// Fills `out` for row `v` of `level` (border replicated); `gx` and `gy` are scratch.
#[inline(always)]
fn tensor_row(level: &Plane, v: usize, gx: &mut Vec<f32>, gy: &mut Vec<f32>, out: &mut TensorRow) {
    let (w, h) = (level.width(), level.height());
    let (up, mid, down) = (
        level.row(v.saturating_sub(1)),
        level.row(v),
        level.row((v + 1).min(h - 1)),
    );
    let scale = 1.0 / 32.0;
    gx.resize(w, 0.0);
    gy.resize(w, 0.0);
    for values in [&mut out.xx, &mut out.xy, &mut out.yy] {
        values.resize(w, 0.0);
    }
    // The end columns, their outer neighbour replicated.
    for x in [0, w - 1] {
        (gx[x], gy[x]) = scharr_at(level, x, v);
    }
    if w < 3 {
        return;
    }
    // The interior on slices of one length, so the loops have no bounds checks and vectorise.
    let n = w - 2;
    let (ul, uc, ur) = (&up[..n], &up[1..=n], &up[2..n + 2]);
    let (ml, mr) = (&mid[..n], &mid[2..n + 2]);
    let (dl, dc, dr) = (&down[..n], &down[1..=n], &down[2..n + 2]);
    {
        let (gxi, gyi) = (&mut gx[1..=n], &mut gy[1..=n]);
        for x in 0..n {
            gxi[x] =
                scale * (3.0 * (ur[x] - ul[x]) + 10.0 * (mr[x] - ml[x]) + 3.0 * (dr[x] - dl[x]));
            gyi[x] =
                scale * (3.0 * (dl[x] - ul[x]) + 10.0 * (dc[x] - uc[x]) + 3.0 * (dr[x] - ur[x]));
        }
    }
    let (a0, a1, a2) = (&gx[..n], &gx[1..=n], &gx[2..n + 2]);
    let (b0, b1, b2) = (&gy[..n], &gy[1..=n], &gy[2..n + 2]);
    let (xx, xy, yy) = (&mut out.xx[1..=n], &mut out.xy[1..=n], &mut out.yy[1..=n]);
    for x in 0..n {
        xx[x] = a0[x] * a0[x] + a1[x] * a1[x] + a2[x] * a2[x];
        xy[x] = a0[x] * b0[x] + a1[x] * b1[x] + a2[x] * b2[x];
        yy[x] = b0[x] * b0[x] + b1[x] * b1[x] + b2[x] * b2[x];
    }
}

/// Smallest eigenvalue of the structure tensor summed over the 3 × 3 window at column `u` of
/// three consecutive rows, per window pixel (so the threshold does not depend on the window).
fn corner_strength(rows: &[TensorRow; 3], u: usize) -> f32 {
    let a = rows[0].xx[u] + rows[1].xx[u] + rows[2].xx[u];
    let b = rows[0].xy[u] + rows[1].xy[u] + rows[2].xy[u];
    let c = rows[0].yy[u] + rows[1].yy[u] + rows[2].yy[u];
    0.5 * (a + c - ((a - c) * (a - c) + 4.0 * b * b).sqrt()) / 9.0
}

/// Selects up to `params.count` points (level-0 pixels) of the frame whose pyramid is
/// `pyramid` (at least two levels), inside the annulus around `eta_in_body`, into `out`; or,
/// given a `deck` region, inside it.
pub fn select_points(
    params: &SelectionParams,
    grid: &AnnulusGrid,
    eta_in_body: &Vector3<f64>,
    deck: Option<&DeckRegion>,
    pyramid: &Pyramid,
    out: &mut Vec<Point2<f32>>,
    scratch: &mut SelectionScratch,
) {
    out.clear();
    if pyramid.level_count() < 2 || params.count == 0 {
        return;
    }
    let eta = eta_in_body.normalize();
    let (cos_inner, cos_outer) = (params.inner_rad.cos(), params.outer_rad.cos());
    scratch.in_annulus.clear();
    scratch
        .in_annulus
        .extend(grid.rays_in_body.iter().map(|ray| {
            ray.is_some_and(|r| match deck {
                Some(region) => region.contains(&r),
                None => {
                    let c = r.dot(&eta);
                    c >= cos_outer && c <= cos_inner
                }
            })
        }));
    let inside = scratch.in_annulus.iter().filter(|&&a| a).count();
    if inside == 0 {
        return;
    }
    // Cells of `cell × cell` nodes: about `count` of them cover the annulus.
    let cell = ((inside as f64 / params.count as f64).sqrt().floor() as usize).max(1);
    let level1 = pyramid.level(1);
    let (w1, h1) = (level1.width(), level1.height());
    let half_step = grid.step_px / 2;
    // Each node's strength at its level-1 pixel (NaN: not a candidate), row by row of nodes:
    // the tensor rows around a node row are computed once, whole.
    scratch.strengths.clear();
    scratch.strengths.resize(grid.rows * grid.columns, f32::NAN);
    for r in 0..grid.rows {
        let nodes = r * grid.columns..(r + 1) * grid.columns;
        let v = (r * grid.step_px + half_step) / 2;
        if v < 1 || v + 1 >= h1 || !scratch.in_annulus[nodes.clone()].contains(&true) {
            continue;
        }
        let SelectionScratch { tensor, gx, gy, .. } = &mut *scratch;
        crate::simd::with_wide_vectors(
            #[inline(always)]
            || {
                for (k, row) in tensor.iter_mut().enumerate() {
                    tensor_row(level1, v + k - 1, gx, gy, row);
                }
            },
        );
        for (c, node) in nodes.enumerate() {
            let u = (c * grid.step_px + half_step) / 2;
            if scratch.in_annulus[node] && u >= 1 && u + 1 < w1 {
                scratch.strengths[node] = corner_strength(&scratch.tensor, u);
            }
        }
    }
    scratch.offers.clear();
    for cell_row in (0..grid.rows).step_by(cell) {
        for cell_column in (0..grid.columns).step_by(cell) {
            // The strongest node of the cell (cells hold several nodes, so each cell still
            // chooses among several candidates).
            let mut best: Option<(f32, Point2<f32>)> = None;
            for r in cell_row..(cell_row + cell).min(grid.rows) {
                for c in cell_column..(cell_column + cell).min(grid.columns) {
                    let strength = scratch.strengths[r * grid.columns + c];
                    if strength.is_nan() {
                        continue;
                    }
                    let (u, v) = (
                        (c * grid.step_px + half_step) / 2,
                        (r * grid.step_px + half_step) / 2,
                    );
                    if best.is_none_or(|(s, _)| strength > s) {
                        best = Some((strength, Point2::new(2.0 * u as f32, 2.0 * v as f32)));
                    }
                }
            }
            scratch.offers.extend(best);
        }
    }
    let strongest = scratch
        .offers
        .iter()
        .map(|(s, _)| *s)
        .fold(0.0f32, f32::max);
    if strongest <= 0.0 {
        return;
    }
    let floor = (params.quality * strongest).max(params.min_strength);
    scratch.offers.retain(|(s, _)| *s >= floor);
    // Strongest first; ties broken by position so the choice is deterministic.
    scratch.offers.sort_unstable_by(|a, b| {
        b.0.total_cmp(&a.0)
            .then(a.1.y.total_cmp(&b.1.y))
            .then(a.1.x.total_cmp(&b.1.x))
    });
    let border = params.border_px as f32;
    let (w0, h0) = (
        pyramid.level(0).width() as f32,
        pyramid.level(0).height() as f32,
    );
    out.extend(
        scratch
            .offers
            .iter()
            .map(|(_, p)| *p)
            .filter(|p| {
                p.x >= border
                    && p.y >= border
                    && p.x <= w0 - 1.0 - border
                    && p.y <= h0 - 1.0 - border
            })
            .take(params.count),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_deck_region_holds_the_rays_that_meet_the_deck_near_the_target() {
        // 4 m over a level deck (η = body z), the target 1 m ahead; a 2.7 m disc around it.
        let region = DeckRegion {
            centre_in_body_m: Vector3::new(1.0, 0.0, 4.0),
            normal_in_body: Vector3::z(),
            height_m: 4.0,
            radius_m: 2.7,
        };
        let toward = |x: f64, y: f64| Vector3::new(x, y, 4.0).normalize();
        assert!(region.contains(&toward(1.0, 0.0)));
        // 2.6 m from the target along the deck: inside; 2.8 m: outside (the sea beyond).
        assert!(region.contains(&toward(1.0, 2.6)));
        assert!(!region.contains(&toward(1.0, 2.8)));
        assert!(!region.contains(&toward(-1.8, 0.0)));
        // Rays up, or grazing the deck, never meet it near the target.
        assert!(!region.contains(&Vector3::new(0.0, 0.0, -1.0)));
        assert!(!region.contains(&Vector3::new(1.0, 0.0, 0.01).normalize()));
    }

    #[test]
    fn a_carried_region_follows_a_deck_point_through_a_turning_descending_flight() {
        // The vehicle moves at v (body axes) and turns at ω about body z over a level deck: a
        // deck point's body position obeys ṗ = −v − ω × p and the height falls at v_z. The
        // reference integrates that finely; the region is carried frame by frame.
        let (height_m, v, omega) = (
            5.0,
            Vector3::new(0.8, -0.3, 0.4),
            Vector3::new(0.0, 0.0, 0.6),
        );
        let start = DeckRegion {
            centre_in_body_m: Vector3::new(1.5, 0.5, height_m),
            normal_in_body: Vector3::z(),
            height_m,
            radius_m: 2.7,
        };
        let (frames, frame_s) = (30, 1.0 / 30.0);
        let mut region = start;
        for k in 0..frames {
            let d = height_m - v.z * frame_s * k as f64;
            region = region.carried(&omega, Some(&(v / d)), &Vector3::z(), frame_s);
        }
        let steps = 100_000;
        let dt = frame_s * frames as f64 / steps as f64;
        let mut p = start.centre_in_body_m;
        for _ in 0..steps {
            p += (-v - omega.cross(&p)) * dt;
        }
        assert!(
            (region.height_m - (height_m - v.z)).abs() < 1e-9,
            "{}",
            region.height_m
        );
        let error_m = (region.centre_in_body_m - p).norm();
        assert!(error_m < 0.03, "{error_m}");
        // Held instead, the region would be off by the whole second's move and turn (0.66 m).
        assert!((start.centre_in_body_m - p).norm() > 0.5);
        // No flow known: only the turn, which keeps the distance.
        let turned = start.carried(&omega, None, &Vector3::z(), 1.0);
        assert!((turned.centre_in_body_m.norm() - start.centre_in_body_m.norm()).abs() < 1e-9);
        assert_eq!(turned.height_m, height_m);
    }
}
