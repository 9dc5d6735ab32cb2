//! The ray-cast renderer.

use std::sync::{Arc, Mutex};

use image::{GrayImage, RgbImage};
use nalgebra::{Matrix3, Point2, UnitQuaternion, Vector2, Vector3};
use rayon::prelude::*;

use deckland_vision::camera::{CameraModel, CameraMount};
use deckland_vision::target::{Paint, TargetLayout};

use super::effects::{
    CameraEffects, NOISE_TABLE, NOISE_TABLE_SCALE, ViewTrack, noise_offset, noise_sample,
};
use super::noise::NoiseGrid;
use super::texture::{Addressing, MipTexture, blend_packed, fast_log2, pack_rgb, unpack_rgb};
use deckland_vision::simd::with_wide_vectors;

/// The share of the squared motion over the exposure added to a pixel's squared footprint:
/// a mip level's filter is wider than a box of its texel's size, so a box of the motion's
/// length adds less than its square (the share matches the blur of views averaged over the
/// exposure, a test says how closely).
const BLUR_WEIGHT: f32 = 0.25;

/// The most a pixel's point moves over an exposure, for its blur (m).
const MAX_BLUR_M: f32 = 0.5;

/// Rays longer than this (m) see the horizon haze, not the sea.
const FAR_M: f32 = 5_000.0;

/// Appearance and sensor settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    /// Size of a deck texel (m). 5 mm keeps texture under every pixel down to the 0.4 m cut
    /// height of a 90° camera, and puts the default target's edges on texel boundaries.
    pub deck_texel_m: f64,
    /// Size of a sea texel (m).
    pub sea_texel_m: f64,
    /// Drift of the sea texture, the waves' apparent motion (world NED, m/s).
    pub sea_drift_mps: Vector2<f64>,
    /// Where the sea is drawn.
    pub sea: SeaSurface,
    /// Seed of the textures and the sensor noise.
    pub seed: u64,
    /// Multiplies every pixel value (1 = nominal exposure).
    pub brightness_gain: f64,
    /// Standard deviation of additive Gaussian sensor noise, as a fraction of full scale.
    pub noise_std: f64,
    /// Added to every pixel's texture level of detail (levels): 0 filters texture exactly to
    /// the pixel footprint; 0.25 (the default) blurs it a little, like a lens,
    /// removing the detail near the pixel's Nyquist limit that no real camera resolves (and
    /// that would otherwise make sub-pixel tracking depend on the texture's resampling).
    pub lod_bias: f64,
    /// Motion blur, rolling shutter and sun glint (`camera::effects`).
    pub effects: CameraEffects,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            deck_texel_m: 0.005,
            sea_texel_m: 0.02,
            // A light swell running toward the south-east.
            sea_drift_mps: Vector2::new(0.6, 0.35),
            sea: SeaSurface::DeckPlane,
            seed: 1,
            brightness_gain: 1.0,
            noise_std: 0.0,
            lod_bias: 0.25,
            effects: CameraEffects::default(),
        }
    }
}

/// Where the sea's surface is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SeaSurface {
    /// In the deck's plane, around the deck (the paper's scene: a deck at sea level that
    /// heaves with the water).
    DeckPlane,
    /// A level plane at a fixed depth (world NED z, m): the mean sea level, with a ship's deck a
    /// freeboard above it. The texture stays with the water (drifting at `sea_drift_mps`), so a
    /// ship moves over it.
    Level {
        /// The sea surface's world z (m, NED: negative above the origin).
        down_m: f64,
    },
}

/// Where the camera is, and where the deck is, at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraView {
    /// Vehicle attitude.
    pub world_from_body: UnitQuaternion<f64>,
    /// Vehicle position (NED, m).
    pub body_position_in_world_m: Vector3<f64>,
    /// Target centre (NED, m); the deck plane is level through it.
    pub deck_position_in_world_m: Vector3<f64>,
    /// Deck frame attitude (the ship's heading; x toward the bow).
    pub world_from_deck: UnitQuaternion<f64>,
    /// Time (s), for the sea's drift.
    pub time_s: f64,
}

/// Pixels per chunk of the two-pass shading loop.
const CHUNK: usize = 64;

/// Texture lookups of up to one chunk of pixels, structure-of-arrays.
struct Lanes {
    u: [f32; CHUNK],
    v: [f32; CHUNK],
    lod: [f32; CHUNK],
    colour: [u32; CHUNK],
}

impl Default for Lanes {
    fn default() -> Self {
        Self {
            u: [0.0; CHUNK],
            v: [0.0; CHUNK],
            lod: [0.0; CHUNK],
            colour: [0; CHUNK],
        }
    }
}

impl Lanes {
    /// Copies lane `from` to lane `to`.
    #[inline(always)]
    fn move_lane(&mut self, from: usize, to: usize) {
        self.u[to] = self.u[from];
        self.v[to] = self.v[from];
        self.lod[to] = self.lod[from];
    }

    /// Samples `texture` for the first `count` lanes.
    fn sample(&mut self, texture: &MipTexture, count: usize) {
        texture.sample_batch(
            &self.u[..count],
            &self.v[..count],
            &self.lod[..count],
            &mut self.colour[..count],
        );
    }
}

/// The constants of the ray pass for one view, in f32: the geometry is worked in the deck
/// frame (origin at the target centre, x toward the bow), metres within a few km of the target.
#[derive(Debug, Clone, Copy)]
struct ViewGeometry {
    deck_from_camera: Matrix3<f32>,
    camera_in_deck: Vector3<f32>,
    /// The camera's height over the deck plane.
    height: f32,
    world_from_camera: Matrix3<f32>,
    camera_from_target_in_world: Vector3<f32>,
    /// The camera's height over the level sea.
    sea_height: f32,
    /// The deck's x axis in world axes.
    bow: Vector2<f32>,
    /// Sea texture coordinates of the target centre, reduced to one tile.
    sea_origin: Vector2<f32>,
    /// Toward the sun, in the axes the sea's rays are worked in (world for a level sea, the
    /// deck's for a sea in the deck's plane).
    toward_sun: Vector3<f32>,
}

/// The views of one row: at its time, and at the start and end of its exposure (the same
/// three for sharp frames), with the water's own motion over the exposure.
#[derive(Debug, Clone, Copy)]
struct RowGeometry {
    centre: ViewGeometry,
    start: ViewGeometry,
    end: ViewGeometry,
    /// Where a point fixed in the sea at the start is at the end, relative to the target
    /// centre at the end, less where it was relative to the target at the start (world m):
    /// the target's motion less the sea's drift over the exposure.
    sea_shift_m: Vector2<f32>,
}

impl RowGeometry {
    /// A row seen at one instant (no blur).
    fn still(centre: ViewGeometry) -> Self {
        Self {
            centre,
            start: centre,
            end: centre,
            sea_shift_m: Vector2::zeros(),
        }
    }
}

/// The views of a frame's rows: one for a global shutter, one per band of
/// [`ROLLING_BAND_ROWS`] rows for a rolling one.
enum FrameGeometry {
    Global(Box<RowGeometry>),
    Rolling {
        bands: Vec<RowGeometry>,
        width: usize,
    },
}

/// Rows that share their views in a rolling-shutter frame.
const ROLLING_BAND_ROWS: u32 = 8;

impl FrameGeometry {
    #[inline(always)]
    fn for_chunk(&self, chunk: usize) -> &RowGeometry {
        match self {
            Self::Global(row) => row,
            Self::Rolling { bands, width } => {
                let row = (chunk * CHUNK + CHUNK / 2) / width;
                &bands[(row / ROLLING_BAND_ROWS as usize).min(bands.len() - 1)]
            }
        }
    }
}

/// What a pixel's ray meets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Surface {
    /// The pixel has no ray (beyond the lens model's fold).
    Invalid,
    /// Above the horizon.
    Sky,
    /// The sea too far away to texture.
    Horizon,
    /// The deck, target included.
    Deck,
    /// Within a pixel footprint of the deck's edge: deck and sea blended.
    DeckEdge,
    /// The sea.
    Sea,
}

/// A camera, a target and the textures to draw them with.
#[derive(Debug, Clone)]
pub struct Renderer {
    model: CameraModel,
    mount: CameraMount,
    /// Per pixel, row-major: the pixel's ray in the camera frame.
    rays: RayTable,
    deck: Arc<MipTexture>,
    deck_half_size_m: Vector2<f32>,
    deck_texel_m: f32,
    sea: Arc<MipTexture>,
    sea_texel_m: f32,
    sky: [u32; 65],
    settings: RenderSettings,
}

/// Sky colour by elevation: 64 steps from pale haze at the horizon to deeper blue overhead.
fn sky_palette() -> [u32; 65] {
    std::array::from_fn(|i| {
        let t = (i as f32 / 64.0).sqrt();
        pack_rgb([0.78 - 0.42 * t, 0.82 - 0.30 * t, 0.86 - 0.06 * t])
    })
}

impl Renderer {
    /// Prepares the ray table and bakes the textures (a fraction of a second for the default deck).
    pub fn new(
        model: CameraModel,
        mount: CameraMount,
        layout: &TargetLayout,
        settings: RenderSettings,
    ) -> Self {
        // Three independent starts, side by side on rayon's threads (each is parallel inside,
        // but not throughout).
        let (rays, (deck, sea)) = rayon::join(
            || RayTable::new(&model),
            || {
                rayon::join(
                    || cached_deck(layout, settings.deck_texel_m, settings.seed),
                    || cached_sea(settings.sea_texel_m, settings.seed),
                )
            },
        );
        Self {
            model,
            mount,
            rays,
            deck,
            deck_half_size_m: (layout.deck_size_m * 0.5).cast::<f32>(),
            deck_texel_m: settings.deck_texel_m as f32,
            sea,
            sea_texel_m: settings.sea_texel_m as f32,
            sky: sky_palette(),
            settings,
        }
    }

    /// The camera model.
    pub fn model(&self) -> &CameraModel {
        &self.model
    }

    /// The camera mount.
    pub fn mount(&self) -> &CameraMount {
        &self.mount
    }

    /// Image size (px).
    pub fn size(&self) -> (u32, u32) {
        (
            self.model.intrinsics().width_px,
            self.model.intrinsics().height_px,
        )
    }

    /// The ray pass's constants for `view`.
    fn view_geometry(&self, view: &CameraView) -> ViewGeometry {
        let deck_from_world = view.world_from_deck.inverse();
        let deck_from_camera =
            (deck_from_world * view.world_from_body * self.mount.camera_from_body.inverse())
                .to_rotation_matrix();
        let camera_in_world = view.body_position_in_world_m
            + view
                .world_from_body
                .transform_vector(&self.mount.camera_position_in_body_m);
        let camera = deck_from_world
            .transform_vector(&(camera_in_world - view.deck_position_in_world_m))
            .cast::<f32>();
        // The level sea, worked in world axes about the target centre: the camera's height
        // above it, and the camera ray's rotation into world axes.
        let world_from_camera = (view.world_from_body * self.mount.camera_from_body.inverse())
            .to_rotation_matrix()
            .matrix()
            .cast::<f32>();
        let sea_down_m = match self.settings.sea {
            SeaSurface::DeckPlane => 0.0,
            SeaSurface::Level { down_m } => down_m,
        };
        // Sea texture coordinates of the target centre, reduced to one tile (wrapping handles
        // the negative coordinates around it, and f32 keeps its precision near the target).
        let tile_m = self.sea_texel_m as f64 * self.sea.width() as f64;
        let sea_origin = (view.deck_position_in_world_m.xy()
            - self.settings.sea_drift_mps * view.time_s)
            .map(|c| c.rem_euclid(tile_m))
            / self.sea_texel_m as f64;
        let toward_sun =
            self.settings
                .effects
                .glint
                .map_or(Vector3::zeros(), |g| match self.settings.sea {
                    SeaSurface::DeckPlane => {
                        deck_from_world.transform_vector(&g.toward_sun_in_world)
                    }
                    SeaSurface::Level { .. } => g.toward_sun_in_world,
                });
        ViewGeometry {
            deck_from_camera: deck_from_camera.matrix().cast::<f32>(),
            camera_in_deck: camera,
            height: -camera.z,
            world_from_camera,
            camera_from_target_in_world: (camera_in_world - view.deck_position_in_world_m)
                .cast::<f32>(),
            sea_height: (sea_down_m - camera_in_world.z) as f32,
            bow: (view.world_from_deck * Vector3::x()).xy().cast::<f32>(),
            sea_origin: sea_origin.cast::<f32>(),
            toward_sun: toward_sun.cast::<f32>(),
        }
    }

    /// The views of a row seen at `time_s`: its exposure spans `exposure_s` around it.
    fn row_geometry(&self, track: &ViewTrack, time_s: f64, exposure_s: f64) -> RowGeometry {
        let centre_view = track.at(time_s);
        let centre = self.view_geometry(&centre_view);
        if exposure_s <= 0.0 {
            return RowGeometry::still(centre);
        }
        let (start, end) = (
            track.at(time_s - 0.5 * exposure_s),
            track.at(time_s + 0.5 * exposure_s),
        );
        let shift = (end.deck_position_in_world_m - start.deck_position_in_world_m).xy()
            - self.settings.sea_drift_mps * (end.time_s - start.time_s);
        RowGeometry {
            centre,
            start: self.view_geometry(&start),
            end: self.view_geometry(&end),
            sea_shift_m: shift.cast::<f32>(),
        }
    }

    /// The geometry of a frame at `time_s` along `track`, with the effects of the settings.
    fn frame_geometry(&self, track: &ViewTrack, time_s: f64) -> FrameGeometry {
        let effects = self.settings.effects;
        let (w, h) = self.size();
        if effects.readout_s <= 0.0 || h <= 1 {
            return FrameGeometry::Global(Box::new(self.row_geometry(
                track,
                time_s,
                effects.exposure_s,
            )));
        }
        // Row r is read `readout · r/(h − 1)` after the first; the frame's time is the middle's.
        // Each band of rows takes the views at its middle row's time (a 20 ms readout over 480
        // rows moves a band's time by 0.2 ms at most: a tenth of a pixel at 1 rad/s).
        let bands = h.div_ceil(ROLLING_BAND_ROWS);
        let rows = (0..bands)
            .map(|band| {
                let first = band * ROLLING_BAND_ROWS;
                let middle = 0.5 * f64::from(first + (first + ROLLING_BAND_ROWS - 1).min(h - 1));
                let offset_s = effects.readout_s * (middle / f64::from(h - 1) - 0.5);
                self.row_geometry(track, time_s + offset_s, effects.exposure_s)
            })
            .collect();
        FrameGeometry::Rolling {
            bands: rows,
            width: w as usize,
        }
    }

    /// The packed colours of every pixel for one view, handed to `put` a run at a time with the
    /// index of the run's first pixel.
    #[inline(always)]
    fn shade(&self, view: &CameraView, put: impl FnMut(usize, &[u32])) {
        let centre = self.view_geometry(view);
        let frame = FrameGeometry::Global(Box::new(RowGeometry::still(centre)));
        let chunks = self.rays.x.len().div_ceil(CHUNK);
        self.shade_chunks::<false>(&frame, 0..chunks, put);
    }

    /// [`shade`](Self::shade) for the pixels of chunks `chunks` only, with the rows' views of
    /// `frame`; `EFFECTS` draws the motion blur and the glint.
    fn shade_chunks<const EFFECTS: bool>(
        &self,
        frame: &FrameGeometry,
        chunks: std::ops::Range<usize>,
        put: impl FnMut(usize, &[u32]),
    ) {
        match self.settings.sea {
            SeaSurface::DeckPlane => with_wide_vectors(
                #[inline(always)]
                || self.shade_scalar_code::<false, EFFECTS>(frame, chunks, put),
            ),
            SeaSurface::Level { .. } => with_wide_vectors(
                #[inline(always)]
                || self.shade_scalar_code::<true, EFFECTS>(frame, chunks, put),
            ),
        }
    }

    /// [`shade`](Self::shade)'s body, written as plain loops for the compiler to vectorise.
    /// `SEA_LEVEL`: the sea is the level plane of the settings, not the deck's plane.
    #[inline(always)]
    fn shade_scalar_code<const SEA_LEVEL: bool, const EFFECTS: bool>(
        &self,
        frame: &FrameGeometry,
        chunks: std::ops::Range<usize>,
        mut put: impl FnMut(usize, &[u32]),
    ) {
        let inverse_deck_texel = 1.0 / self.deck_texel_m;
        let inverse_sea_texel = 1.0 / self.sea_texel_m;
        let half = self.deck_half_size_m;
        let horizon = self.sky[0];
        let glint = self.settings.effects.glint;
        let glint_strength = glint.map_or(0.0, |g| g.strength as f32);
        let inverse_slope_variance = glint.map_or(0.0, |g| 1.0 / g.slope_variance as f32);
        // Per chunk of pixels: the ray geometry first, in straight-line float code the compiler
        // vectorises, then each texture sampled in one batch, then the colours combined.
        let mut kind = [Surface::Invalid; CHUNK];
        let mut coverage = [0.0f32; CHUNK];
        // Each ray's hit point on the deck's plane (deck axes, m) and its footprint there
        // before any blur; the z of the ray that gives the sky's shade (deck or world axes).
        let (mut hit_x, mut hit_y) = ([0.0f32; CHUNK], [0.0f32; CHUNK]);
        let (mut sharp_footprint, mut sky_z) = ([0.0f32; CHUNK], [0.0f32; CHUNK]);
        let mut glint_level = [0.0f32; CHUNK];
        let exposure = self.settings.effects.exposure_s > 0.0;
        let width = self.size().0 as usize;
        // Squared motion over the exposure of each pixel's deck and sea points (m²).
        let (mut deck_blur, mut sea_blur) = ([0.0f32; CHUNK], [0.0f32; CHUNK]);
        let (mut deck_lanes, mut sea_lanes) = (Lanes::default(), Lanes::default());
        let (mut deck_slot, mut sea_slot) = ([0u8; CHUNK], [0u8; CHUNK]);
        let mut colours = [0u32; CHUNK];
        // The sea's level of detail is the deck's, shifted by the ratio of their texel sizes.
        let sea_lod_offset = fast_log2(self.deck_texel_m * inverse_sea_texel);
        let lod_bias = self.settings.lod_bias as f32;
        let table = &self.rays;
        let rows = table.x.chunks(CHUNK).zip(table.y.chunks(CHUNK));
        let (first, count) = (chunks.start, chunks.len());
        for (chunk, ((ray_x, ray_y), footprint_scale)) in rows
            .zip(table.footprint.chunks(CHUNK))
            .enumerate()
            .skip(first)
            .take(count)
        {
            let row = frame.for_chunk(chunk);
            let g = &row.centre;
            let (m, camera, height) = (g.deck_from_camera, g.camera_in_deck, g.height);
            let (mw, sea_height) = (g.world_from_camera, g.sea_height);
            let (camera_from_target_in_world, bow, sea_origin) =
                (g.camera_from_target_in_world, g.bow, g.sea_origin);
            let n = ray_x.len();
            // Whether the chunk's pixels are one stretch of one row (640 columns are ten
            // chunks a row; other widths wrap some chunks onto the next row).
            let in_one_row = (chunk * CHUNK) % width + n <= width;
            if EFFECTS && exposure {
                // Motion blur: how far each pixel's deck point and sea point move over the
                // exposure (squared), from the row's views at its start and end. Both motions
                // are smooth across a chunk (each plane's, whichever the pixel shows), so they
                // are worked out at its two ends and interpolated.
                let (start, end, sea_shift) = (&row.start, &row.end, row.sea_shift_m);
                let motion = |k: usize| {
                    let (rx, ry) = (ray_x[k], ray_y[k]);
                    let hit = |m: &Matrix3<f32>, camera: &Vector3<f32>, height: f32| {
                        let dx = m[(0, 0)] * rx + m[(0, 1)] * ry + m[(0, 2)];
                        let dy = m[(1, 0)] * rx + m[(1, 1)] * ry + m[(1, 2)];
                        let dz = m[(2, 0)] * rx + m[(2, 1)] * ry + m[(2, 2)];
                        let t = height / dz.max(1e-4);
                        Vector2::new(camera.x + t * dx, camera.y + t * dy)
                    };
                    let deck = hit(&end.deck_from_camera, &end.camera_in_deck, end.height)
                        - hit(&start.deck_from_camera, &start.camera_in_deck, start.height);
                    let sea = if SEA_LEVEL {
                        let at = |v: &ViewGeometry| {
                            hit(
                                &v.world_from_camera,
                                &v.camera_from_target_in_world,
                                v.sea_height,
                            )
                        };
                        at(end) - at(start)
                    } else {
                        // The sea in the deck's plane: the deck point's motion in world axes.
                        Vector2::new(
                            bow.x * deck.x - bow.y * deck.y,
                            bow.y * deck.x + bow.x * deck.y,
                        )
                    } + sea_shift;
                    (deck, sea)
                };
                let last = n.min(ray_y.len()).max(1) - 1;
                let cap = MAX_BLUR_M * MAX_BLUR_M;
                // Capped at half a metre: a ray grazing the plane at one end would smear the
                // whole horizon.
                let mut put_blur = |k: usize, (deck, sea): (Vector2<f32>, Vector2<f32>)| {
                    deck_blur[k] = BLUR_WEIGHT * deck.norm_squared().min(cap);
                    sea_blur[k] = BLUR_WEIGHT * sea.norm_squared().min(cap);
                };
                if in_one_row {
                    let ((deck0, sea0), (deck1, sea1)) = (motion(0), motion(last));
                    let step = 1.0 / last.max(1) as f32;
                    for k in 0..n {
                        let s = k as f32 * step;
                        put_blur(k, (deck0 + (deck1 - deck0) * s, sea0 + (sea1 - sea0) * s));
                    }
                } else {
                    // A chunk that wraps to the next row is not smooth along its pixels.
                    for k in 0..=last {
                        put_blur(k, motion(k));
                    }
                }
            }
            let len = n.min(ray_y.len()).min(footprint_scale.len());
            // A full chunk's rays as arrays: loops of a known length vectorise with no scalar
            // tail (and no bounds checks).
            let full_chunk: ChunkRays<'_> = (|| {
                Some((
                    ray_x.try_into().ok()?,
                    ray_y.try_into().ok()?,
                    footprint_scale.try_into().ok()?,
                ))
            })();
            // The deck's plane, every pixel: the hit point, how much of the footprint lies on
            // the deck, the deck texture's coordinates; the kind of surface where the deck's
            // plane decides it.
            let mut deck_plane = |k: usize, rx: f32, ry: f32, scale: f32| {
                // The ray (x, y, 1): the plane's hit point does not depend on its length.
                let dx = m[(0, 0)] * rx + m[(0, 1)] * ry + m[(0, 2)];
                let dy = m[(1, 0)] * rx + m[(1, 1)] * ry + m[(1, 2)];
                let dz = m[(2, 0)] * rx + m[(2, 1)] * ry + m[(2, 2)];
                let t = height / dz;
                let (x, y) = (camera.x + t * dx, camera.y + t * dy);
                // Footprint along the ray's stretched direction: α · distance / cos(incidence)
                // = α |r|² t / d_z for the ray r = (x, y, 1) of angular size α.
                let sharp = scale * t / dz;
                let mut footprint = sharp;
                if EFFECTS {
                    // The blur widens the footprint by the motion over the exposure (in
                    // quadrature: the variances of two boxes add).
                    footprint = (footprint * footprint + deck_blur[k]).sqrt();
                }
                // How much of the footprint lies on the deck: the deck's edge is antialiased by
                // blending deck and sea over one footprint around it.
                let inside = (half.x - x.abs()).min(half.y - y.abs());
                let covered = (0.5 + inside / footprint).clamp(0.0, 1.0);
                coverage[k] = covered;
                deck_lanes.u[k] = (y + half.y) * inverse_deck_texel;
                deck_lanes.v[k] = (half.x - x) * inverse_deck_texel;
                deck_lanes.lod[k] = fast_log2(footprint * inverse_deck_texel) + lod_bias;
                (hit_x[k], hit_y[k], sharp_footprint[k], sky_z[k]) = (x, y, sharp, dz);
                kind[k] = if SEA_LEVEL {
                    // Only the deck is decided here; the sea's pass decides the rest.
                    let valid = !(scale <= 0.0 || sea_height <= 0.0);
                    if valid && height > 0.0 && dz > 1e-4 && covered >= 1.0 {
                        Surface::Deck
                    } else {
                        Surface::Invalid
                    }
                } else if scale <= 0.0 || height <= 0.0 {
                    // No ray, or a camera at or below the deck: nothing meaningful to see.
                    Surface::Invalid
                } else if dz <= 1e-4 {
                    Surface::Sky
                } else if t > FAR_M {
                    Surface::Horizon
                } else if covered >= 1.0 {
                    Surface::Deck
                } else if covered <= 0.0 {
                    Surface::Sea
                } else {
                    Surface::DeckEdge
                };
            };
            let rays = (ray_x, ray_y, footprint_scale);
            for_each_ray(full_chunk, rays, len, &mut deck_plane);
            // The sea, only in chunks that show more than the deck.
            let all_deck = all_are(&kind[..len], Surface::Deck);
            let mut sea_pixel = |k: usize, rx: f32, ry: f32, scale: f32| {
                if SEA_LEVEL {
                    // The ray in world axes meets the level sea; the deck, a freeboard above
                    // it, hides the sea wherever the ray meets it. Even when the deck's heave
                    // and pitch take it below the mean level: the sea is drawn flat, but the
                    // water at a ship's stern rises and falls with the hull, and its freeboard
                    // keeps it off the pad (a flat sea drawn over a dipping pad would blind the
                    // camera a metre over the deck).
                    let dz = sky_z[k];
                    let wx = mw[(0, 0)] * rx + mw[(0, 1)] * ry + mw[(0, 2)];
                    let wy = mw[(1, 0)] * rx + mw[(1, 1)] * ry + mw[(1, 2)];
                    let wz = mw[(2, 0)] * rx + mw[(2, 1)] * ry + mw[(2, 2)];
                    let ts = sea_height / wz;
                    let north = camera_from_target_in_world.x + ts * wx;
                    let east = camera_from_target_in_world.y + ts * wy;
                    let deck_hit = height > 0.0 && dz > 1e-4 && coverage[k] > 0.0;
                    kind[k] = if scale <= 0.0 || sea_height <= 0.0 {
                        Surface::Invalid
                    } else if deck_hit && coverage[k] >= 1.0 {
                        Surface::Deck
                    } else if deck_hit {
                        Surface::DeckEdge
                    } else if wz <= 1e-4 {
                        Surface::Sky
                    } else if ts > FAR_M {
                        Surface::Horizon
                    } else {
                        Surface::Sea
                    };
                    sea_lanes.u[k] = sea_origin.y + east * inverse_sea_texel;
                    sea_lanes.v[k] = sea_origin.x + north * inverse_sea_texel;
                    let mut sea_footprint = scale * ts / wz;
                    if EFFECTS {
                        sea_footprint = (sea_footprint * sea_footprint + sea_blur[k]).sqrt();
                    }
                    sea_lanes.lod[k] =
                        fast_log2(sea_footprint * inverse_deck_texel) + lod_bias + sea_lod_offset;
                    sky_z[k] = wz;
                } else {
                    // The hit point in world axes (relative to the target centre), for the sea.
                    let (x, y) = (hit_x[k], hit_y[k]);
                    let (north, east) = (bow.x * x - bow.y * y, bow.y * x + bow.x * y);
                    sea_lanes.u[k] = sea_origin.y + east * inverse_sea_texel;
                    sea_lanes.v[k] = sea_origin.x + north * inverse_sea_texel;
                    sea_lanes.lod[k] = deck_lanes.lod[k] + sea_lod_offset;
                    if EFFECTS {
                        let sharp = sharp_footprint[k];
                        let sea_footprint = (sharp * sharp + sea_blur[k]).sqrt();
                        sea_lanes.lod[k] = fast_log2(sea_footprint * inverse_deck_texel)
                            + lod_bias
                            + sea_lod_offset;
                    }
                }
            };
            if !all_deck {
                for_each_ray(full_chunk, rays, len, &mut sea_pixel);
            }
            let any_sea = kind[..n]
                .iter()
                .any(|k| matches!(k, Surface::Sea | Surface::DeckEdge));
            if EFFECTS && glint.is_some() && any_sea {
                // The glint: the facet that mirrors the sun into the camera has its normal
                // along the half vector h = sun + (toward the camera); its tilt θ from the
                // vertical has tan²θ = (h_x² + h_y²)/h_z², and Cox–Munk's slope density falls
                // as exp(−tan²θ/σ²) (here (1 + x/8)⁻⁸, within 5 % of it where it shows). Up
                // is −z, in world axes for a level sea, the deck's for a sea in its plane.
                // x = tan²θ/σ² is worked out at a chunk's ends and middle and interpolated
                // (quadratic, as it is in the angle near the glint's centre).
                let r = if SEA_LEVEL { mw } else { m };
                let sun = g.toward_sun;
                let tilt = |k: usize| {
                    let (rx, ry) = (ray_x[k], ray_y[k]);
                    let wx = r[(0, 0)] * rx + r[(0, 1)] * ry + r[(0, 2)];
                    let wy = r[(1, 0)] * rx + r[(1, 1)] * ry + r[(1, 2)];
                    let wz = r[(2, 0)] * rx + r[(2, 1)] * ry + r[(2, 2)];
                    let inverse_length = 1.0 / (wx * wx + wy * wy + wz * wz).sqrt();
                    let hx = sun.x - wx * inverse_length;
                    let hy = sun.y - wy * inverse_length;
                    let hz = sun.z - wz * inverse_length;
                    // A half vector pointing down is no facet of a sea seen from above.
                    if hz < 0.0 {
                        (hx * hx + hy * hy) / (hz * hz) * inverse_slope_variance
                    } else {
                        f32::INFINITY
                    }
                };
                let last = n.min(ray_y.len()).max(1) - 1;
                let falloff = |x: f32| {
                    let y2 = (1.0 + 0.125 * x) * (1.0 + 0.125 * x);
                    let y4 = y2 * y2;
                    glint_strength / (y4 * y4)
                };
                let (x0, x1, x2) = (tilt(0), tilt(last / 2), tilt(last));
                if in_one_row && last >= 2 && x0.is_finite() && x1.is_finite() && x2.is_finite() {
                    let middle = (last / 2) as f32;
                    let end = last as f32;
                    for (k, level) in glint_level[..n].iter_mut().enumerate() {
                        // Lagrange through the ends and the middle.
                        let p = k as f32;
                        let x = ((p - middle) * (p - end) / (middle * end) * x0
                            - p * (p - end) / (middle * (end - middle)) * x1
                            + p * (p - middle) / (end * (end - middle)) * x2)
                            .max(0.0);
                        *level = falloff(x);
                    }
                } else {
                    for (k, level) in glint_level[..=last].iter_mut().enumerate() {
                        *level = falloff(tilt(k));
                    }
                }
            }
            let kinds = &kind[..n];
            // Known when the kinds just tested are all of them (the sea's pass was skipped);
            // else tested again, as the sea's pass may decide pixels the deck's plane left open.
            if (all_deck && kinds.len() == len) || all_are(kinds, Surface::Deck) {
                // The common case, all deck (or all sea): sample in place.
                deck_lanes.sample(&self.deck, n);
                put(chunk * CHUNK, &deck_lanes.colour[..n]);
                continue;
            }
            if all_are(kinds, Surface::Sea) {
                sea_lanes.sample(&self.sea, n);
                if EFFECTS && glint.is_some() {
                    for (colour, &level) in sea_lanes.colour[..n].iter_mut().zip(&glint_level) {
                        *colour = with_glint(*colour, level);
                    }
                }
                put(chunk * CHUNK, &sea_lanes.colour[..n]);
                continue;
            }
            // A mixed chunk: gather the lanes that show each texture to the front (in place and
            // branch-free: every pixel writes a slot, only those that need it advance the count).
            let (mut deck_count, mut sea_count) = (0, 0);
            for k in 0..n {
                let needs_deck = matches!(kind[k], Surface::Deck | Surface::DeckEdge);
                let needs_sea = matches!(kind[k], Surface::Sea | Surface::DeckEdge);
                deck_lanes.move_lane(k, deck_count);
                deck_slot[k] = deck_count as u8;
                deck_count += usize::from(needs_deck);
                sea_lanes.move_lane(k, sea_count);
                sea_slot[k] = sea_count as u8;
                sea_count += usize::from(needs_sea);
            }
            deck_lanes.sample(&self.deck, deck_count);
            sea_lanes.sample(&self.sea, sea_count);
            for k in 0..n {
                let deck = || deck_lanes.colour[usize::from(deck_slot[k])];
                let sea = || {
                    let colour = sea_lanes.colour[usize::from(sea_slot[k])];
                    if EFFECTS && glint.is_some() {
                        with_glint(colour, glint_level[k])
                    } else {
                        colour
                    }
                };
                colours[k] = match kind[k] {
                    Surface::Invalid => 0,
                    Surface::Sky => {
                        self.sky[usize::from(((-sky_z[k]).clamp(0.0, 1.0) * 64.0) as u8)]
                    }
                    Surface::Horizon => horizon,
                    Surface::Deck => deck(),
                    Surface::Sea => sea(),
                    Surface::DeckEdge => blend_packed(sea(), deck(), (coverage[k] * 256.0) as u32),
                };
            }
            put(chunk * CHUNK, &colours[..n]);
        }
    }

    /// Per-pixel RGB sums over `views` (several views along the exposure give motion blur).
    fn accumulate(&self, views: &[CameraView]) -> Vec<[u32; 3]> {
        let mut sums = vec![[0u32; 3]; self.rays.footprint.len()];
        for view in views {
            self.shade(view, |start, colours| {
                for (s, &colour) in sums[start..start + colours.len()].iter_mut().zip(colours) {
                    let [r, g, b] = unpack_rgb(colour);
                    s[0] += u32::from(r);
                    s[1] += u32::from(g);
                    s[2] += u32::from(b);
                }
            });
        }
        sums
    }

    /// Applies the gain and the sensor noise (value `index` of the frame reading the noise
    /// table from `offset`) to one 8-bit value in its own scale.
    #[inline(always)]
    fn expose(&self, value: f32, gain: f32, offset: usize, index: usize) -> u8 {
        let noise_scale = (255.0 * self.settings.noise_std) as f32 / NOISE_TABLE_SCALE;
        let noise = noise_sample(&NOISE_TABLE, offset, index) * noise_scale;
        ((value * gain + noise).clamp(0.0, 255.0) + 0.5) as u8
    }

    fn plain_sensor(&self, gain: f64) -> bool {
        self.settings.noise_std <= 0.0 && self.settings.brightness_gain * gain == 1.0
    }

    /// Renders an RGB frame averaged over `views` (one view: sharp; several spread over the
    /// exposure: motion blur, the reference for the one-pass blur of
    /// [`render_frame`](Self::render_frame)) into `out`, resized if needed. `frame_index` seeds
    /// the sensor noise, so a frame is reproducible. The glint and the rolling shutter are
    /// [`render_frame`](Self::render_frame)'s only.
    pub fn render_rgb(&self, views: &[CameraView], frame_index: u64, out: &mut RgbImage) {
        let (w, h) = self.size();
        if out.dimensions() != (w, h) {
            *out = RgbImage::new(w, h);
        }
        let buffer: &mut [u8] = out;
        if views.len() == 1 && self.plain_sensor(1.0) {
            self.shade(&views[0], |start, colours| {
                let pixels = buffer[3 * start..3 * (start + colours.len())].chunks_exact_mut(3);
                for (pixel, &colour) in pixels.zip(colours) {
                    pixel.copy_from_slice(&unpack_rgb(colour));
                }
            });
            return;
        }
        let sums = self.accumulate(views);
        let scale = 1.0 / views.len().max(1) as f32;
        let gain = self.settings.brightness_gain as f32;
        let offset = noise_offset(self.settings.seed, frame_index);
        for (i, (sum, pixel)) in sums.iter().zip(buffer.chunks_exact_mut(3)).enumerate() {
            for c in 0..3 {
                pixel[c] = self.expose(sum[c] as f32 * scale, gain, offset, 3 * i + c);
            }
        }
    }

    /// Renders a sharp RGB frame of one view like [`render_rgb`](Self::render_rgb), with the
    /// image split into bands shaded on rayon's threads. The pixels are the same whatever the
    /// number of threads.
    pub fn render_rgb_parallel(&self, view: &CameraView, frame_index: u64, out: &mut RgbImage) {
        if !self.plain_sensor(1.0) {
            self.render_rgb(std::slice::from_ref(view), frame_index, out);
            return;
        }
        let (w, h) = self.size();
        if out.dimensions() != (w, h) {
            *out = RgbImage::new(w, h);
        }
        let buffer: &mut [u8] = out;
        let centre = self.view_geometry(view);
        let frame = FrameGeometry::Global(Box::new(RowGeometry::still(centre)));
        self.shade_bands::<false>(&frame, buffer, |bytes, _, colours| {
            for (pixel, &colour) in bytes.chunks_exact_mut(3).zip(colours) {
                pixel.copy_from_slice(&unpack_rgb(colour));
            }
        });
    }

    /// Renders the frame a camera with the settings' effects takes at `time_s` on the views of
    /// `track` (which must span the rows' exposures: [`CameraEffects::half_span_s`] either
    /// side), at an exposure gain `gain` (an auto-exposure's) times the settings' brightness
    /// gain, on rayon's threads. Without effects, noise or gain it is
    /// [`render_rgb_parallel`](Self::render_rgb_parallel) of the view at `time_s`, bit for bit.
    pub fn render_frame(
        &self,
        track: &ViewTrack,
        time_s: f64,
        frame_index: u64,
        gain: f64,
        out: &mut RgbImage,
    ) {
        let effects = self.settings.effects.any();
        // The rolling shutter needs no more than each row's view; blur and glint a pass each.
        let effects_in_pass =
            self.settings.effects.exposure_s > 0.0 || self.settings.effects.glint.is_some();
        if !effects && self.plain_sensor(gain) {
            self.render_rgb_parallel(&track.at(time_s), frame_index, out);
            return;
        }
        let (w, h) = self.size();
        if out.dimensions() != (w, h) {
            *out = RgbImage::new(w, h);
        }
        let buffer: &mut [u8] = out;
        let frame = self.frame_geometry(track, time_s);
        let plain = self.plain_sensor(gain);
        let gain = (self.settings.brightness_gain * gain) as f32;
        let offset = noise_offset(self.settings.seed, frame_index);
        // In integer arithmetic, 8 fraction bits: the gain, and the levels per noise table unit.
        let gain_q8 = (gain * 256.0).round().clamp(0.0, 65_535.0) as i32;
        let noise_q8 =
            ((255.0 * self.settings.noise_std) as f32 / NOISE_TABLE_SCALE * 256.0).round() as i32;
        let table: &[i8] = &NOISE_TABLE;
        // A run of pixels: unpacked, then (unless the sensor is plain) gain and noise on every
        // value, in straight integer loops the compiler vectorises (for the widest vectors: the
        // closure is not inlined into the shading loop, which is).
        let sensor = |bytes: &mut [u8], first_value: usize, colours: &[u32]| {
            with_wide_vectors(
                #[inline(always)]
                || {
                    for (pixel, &colour) in bytes.chunks_exact_mut(3).zip(colours) {
                        pixel.copy_from_slice(&unpack_rgb(colour));
                    }
                    if plain {
                        return;
                    }
                    let start = (offset + first_value) & (table.len() - 1);
                    let expose = |value: &mut u8, noise: i8| {
                        let v = i32::from(*value) * gain_q8 + i32::from(noise) * noise_q8 + 128;
                        *value = (v >> 8).clamp(0, 255) as u8;
                    };
                    match table.get(start..start + bytes.len()) {
                        Some(noise) => {
                            for (value, &noise) in bytes.iter_mut().zip(noise) {
                                expose(value, noise);
                            }
                        }
                        None => {
                            for (k, value) in bytes.iter_mut().enumerate() {
                                expose(value, table[(start + k) & (table.len() - 1)]);
                            }
                        }
                    }
                },
            )
        };
        if effects_in_pass {
            self.shade_bands::<true>(&frame, buffer, sensor);
        } else {
            self.shade_bands::<false>(&frame, buffer, sensor);
        }
    }

    /// Shades `frame` into the RGB `buffer` in bands on rayon's threads, each run of pixels
    /// written by `write(bytes, index of its first value, colours)`.
    fn shade_bands<const EFFECTS: bool>(
        &self,
        frame: &FrameGeometry,
        buffer: &mut [u8],
        write: impl Fn(&mut [u8], usize, &[u32]) + Sync,
    ) {
        let chunks = self.rays.x.len().div_ceil(CHUNK);
        // A few bands per thread balance the sky/sea/deck mix between them.
        let bands = (4 * rayon::current_num_threads()).clamp(1, chunks.max(1));
        let chunks_per_band = chunks.div_ceil(bands);
        let band_bytes = 3 * CHUNK * chunks_per_band;
        buffer
            .par_chunks_mut(band_bytes)
            .enumerate()
            .for_each(|(band, pixels)| {
                let first = band * chunks_per_band;
                let base = first * CHUNK;
                self.shade_chunks::<EFFECTS>(
                    frame,
                    first..(first + chunks_per_band).min(chunks),
                    |start, colours| {
                        let offset = 3 * (start - base);
                        write(
                            &mut pixels[offset..offset + 3 * colours.len()],
                            3 * start,
                            colours,
                        );
                    },
                );
            });
    }

    /// Renders a grey frame (Rec. 601 luma) averaged over `views` into `out`.
    pub fn render_gray(&self, views: &[CameraView], frame_index: u64, out: &mut GrayImage) {
        let (w, h) = self.size();
        if out.dimensions() != (w, h) {
            *out = GrayImage::new(w, h);
        }
        let buffer: &mut [u8] = out;
        // Rec. 601 weights in 1/256: 77 R + 150 G + 29 B.
        let luma = |[r, g, b]: [u32; 3]| 77 * r + 150 * g + 29 * b;
        if views.len() == 1 && self.plain_sensor(1.0) {
            self.shade(&views[0], |start, colours| {
                for (pixel, &colour) in buffer[start..start + colours.len()].iter_mut().zip(colours)
                {
                    let [r, g, b] = unpack_rgb(colour).map(u32::from);
                    *pixel = ((luma([r, g, b]) + 128) >> 8) as u8;
                }
            });
            return;
        }
        let sums = self.accumulate(views);
        let scale = 1.0 / (256.0 * views.len().max(1) as f32);
        let gain = self.settings.brightness_gain as f32;
        let offset = noise_offset(self.settings.seed, frame_index);
        for (i, (sum, pixel)) in sums.iter().zip(buffer.iter_mut()).enumerate() {
            *pixel = self.expose(luma(*sum) as f32 * scale, gain, offset, i);
        }
    }
}

/// A chunk's rays: x, y and footprint scale, each as a whole chunk's array when it is one.
type ChunkRays<'a> = Option<(&'a [f32; CHUNK], &'a [f32; CHUNK], &'a [f32; CHUNK])>;

/// Calls `pixel(k, ray x, ray y, footprint scale)` for the first `len` rays of a chunk; over
/// arrays of a known length for a whole chunk, so that the loop vectorises with no scalar tail.
#[inline(always)]
fn for_each_ray(
    full_chunk: ChunkRays<'_>,
    (ray_x, ray_y, footprint_scale): (&[f32], &[f32], &[f32]),
    len: usize,
    pixel: &mut impl FnMut(usize, f32, f32, f32),
) {
    match full_chunk {
        Some((x, y, scale)) => {
            for k in 0..CHUNK {
                pixel(k, x[k], y[k], scale[k]);
            }
        }
        None => {
            for k in 0..len {
                pixel(k, ray_x[k], ray_y[k], footprint_scale[k]);
            }
        }
    }
}

/// Whether every one of `kinds` is `surface`. A fold with no early exit: the compiler compares
/// a chunk's kinds a vector at a time, where `all` tests them one by one, a branch each.
#[inline(always)]
fn all_are(kinds: &[Surface], surface: Surface) -> bool {
    kinds.iter().fold(true, |all, &k| all & (k == surface))
}

/// The sun's glint over a sea colour: toward white by `level`, most on the water's bright
/// ripples (the facets that catch it).
#[inline(always)]
fn with_glint(colour: u32, level: f32) -> u32 {
    let blue = ((colour >> 16) & 0xff) as f32;
    // The sea's blue runs from 61 to 133: its brightest fifth sparkles.
    let sparkle = ((blue - 105.0) * (1.0 / 20.0)).clamp(0.0, 1.0);
    let weight = (level * (0.2 + 0.8 * sparkle)).clamp(0.0, 1.0);
    blend_packed(colour, 0x00ff_ffff, (weight * 256.0) as u32)
}

/// The ray of every pixel centre, structure-of-arrays so that the shading loop loads whole
/// vectors: the ray is `(x, y, 1)` in the camera frame (the lens is a pinhole with distortion:
/// every ray looks forward), and `footprint` is α |r|², with α the pixel's angular size (rad),
/// the factor that turns the ray parameter of a hit into the pixel's footprint there. A
/// footprint of 0 marks a pixel whose distortion cannot be inverted.
#[derive(Debug, Clone)]
struct RayTable {
    x: Vec<f32>,
    y: Vec<f32>,
    footprint: Vec<f32>,
}

impl RayTable {
    fn new(model: &CameraModel) -> Self {
        let (w, h) = (
            model.intrinsics().width_px as usize,
            model.intrinsics().height_px as usize,
        );
        // The rays of a (w + 1) × (h + 1) grid of pixel centres, rows in parallel: each pixel's
        // size comes from its neighbours to the right and below, so every ray is inverted once.
        let grid: Vec<Option<Vector3<f64>>> = (0..=h)
            .into_par_iter()
            .flat_map_iter(|v| {
                (0..=w).map(move |u| {
                    model
                        .pixel_to_ray(&Point2::new(u as f64, v as f64))
                        .map(|r| r.into_inner())
                })
            })
            .collect();
        let at = |u: usize, v: usize| grid[v * (w + 1) + u];
        let count = w * h;
        let mut table = Self {
            x: vec![0.0; count],
            y: vec![0.0; count],
            footprint: vec![0.0; count],
        };
        let angle = |a: &Vector3<f64>, b: &Vector3<f64>| a.dot(b).clamp(-1.0, 1.0).acos();
        // Each pixel from its own rays alone: rows in parallel.
        let rows = table.x.par_chunks_mut(w.max(1));
        let rows = rows.zip(table.y.par_chunks_mut(w.max(1)));
        let rows = rows.zip(table.footprint.par_chunks_mut(w.max(1)));
        rows.enumerate().for_each(|(v, ((xs, ys), footprints))| {
            for (u, ((x, y), footprint)) in xs.iter_mut().zip(ys).zip(footprints).enumerate() {
                let (ray, size) = match (at(u, v), at(u + 1, v), at(u, v + 1)) {
                    (Some(r), Some(a), Some(d)) if r.z > 0.0 => {
                        (r, angle(&r, &a).max(angle(&r, &d)))
                    }
                    (Some(r), _, _) if r.z > 0.0 => {
                        let k = model.intrinsics();
                        (r, 1.0 / k.fx_px.min(k.fy_px))
                    }
                    _ => (Vector3::z(), 0.0),
                };
                let forward = ray / ray.z;
                *x = forward.x as f32;
                *y = forward.y as f32;
                *footprint = (size * forward.norm_squared()) as f32;
            }
        });
        table
    }
}

/// Textures baked in this process, newest last: runs of one scenario (a sweep, a benchmark, a
/// Gymnasium environment's resets) share them instead of baking them again (a tenth of a second
/// for the default deck and sea). Baking is deterministic, so sharing changes no pixel.
#[derive(Debug, Clone, PartialEq)]
enum TextureKey {
    /// The layout, the texel size's bits and the seed.
    Deck(TargetLayout, u64, u64),
    /// The texel size's bits and the seed.
    Sea(u64, u64),
}
static TEXTURE_CACHE: Mutex<Vec<(TextureKey, Arc<MipTexture>)>> = Mutex::new(Vec::new());
/// Textures kept: a 10 m × 6 m deck at 5 mm is about 13 MB with its mip levels, a sea tile
/// about 6 MB.
const TEXTURE_CACHE_ENTRIES: usize = 8;

/// The texture of `key`, from the cache or baked by `bake` (and cached).
fn cached_texture(key: TextureKey, bake: impl FnOnce() -> MipTexture) -> Arc<MipTexture> {
    // A poisoned lock only means another thread panicked while holding it; the list is intact.
    let cache = || TEXTURE_CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, texture)) = cache().iter().find(|(k, _)| *k == key) {
        return Arc::clone(texture);
    }
    let texture = Arc::new(bake());
    let mut cache = cache();
    if cache.len() >= TEXTURE_CACHE_ENTRIES {
        cache.remove(0);
    }
    cache.push((key, Arc::clone(&texture)));
    texture
}

fn cached_deck(layout: &TargetLayout, texel_m: f64, seed: u64) -> Arc<MipTexture> {
    let key = TextureKey::Deck(layout.clone(), texel_m.to_bits(), seed);
    cached_texture(key, || bake_deck(layout, texel_m, seed))
}

fn cached_sea(texel_m: f64, seed: u64) -> Arc<MipTexture> {
    cached_texture(TextureKey::Sea(texel_m.to_bits(), seed), || {
        bake_sea(texel_m, seed)
    })
}

/// The texels of a `width` × `height` image, row-major: bands of rows computed in parallel, each
/// band's rows in order by `row(state, index, texels)` with a `state` of its own from `start`
/// (a cache carried from row to row). Each texel depends only on its own position, so the
/// result does not depend on the thread count. The bands run compiled for the wide vector unit:
/// callers mark `row` `#[inline(always)]`, or it stays out of line, compiled for the baseline.
fn bake<S>(
    width: usize,
    height: usize,
    start: impl Fn() -> S + Sync,
    row: impl Fn(&mut S, usize, &mut [u32]) + Sync,
) -> Vec<u32> {
    // Bands long enough to carry the noise's coarse lattice columns, several per thread.
    const BAND_ROWS: usize = 64;
    let width = width.max(1);
    let mut texels = vec![0u32; width * height];
    texels
        .par_chunks_mut(width * BAND_ROWS)
        .enumerate()
        .for_each(|(band, rows)| {
            let mut state = start();
            // The noise's hashes and blends vectorise: on the wide unit (same values).
            with_wide_vectors(
                #[inline(always)]
                || {
                    for (k, texels) in rows.chunks_mut(width).enumerate() {
                        row(&mut state, band * BAND_ROWS + k, texels);
                    }
                },
            );
        });
    texels
}

/// Texel colours of the deck: the target's paint, over a painted steel deck textured with
/// fractal noise from 5 mm to 0.6 m (rich, non-repeating texture for optical flow).
fn bake_deck(layout: &TargetLayout, texel_m: f64, seed: u64) -> MipTexture {
    let width = (layout.deck_size_m.y / texel_m).round().max(1.0) as usize;
    let height = (layout.deck_size_m.x / texel_m).round().max(1.0) as usize;
    let (half_x, half_y) = (0.5 * layout.deck_size_m.x, 0.5 * layout.deck_size_m.y);
    // Texel centres, deck frame: columns run to starboard, rows run aft.
    let ys: Vec<f64> = (0..width)
        .map(|column| -half_y + (column as f64 + 0.5) * texel_m)
        .collect();
    // Grain down to the texel (0.64 m / 2⁷ = 5 mm) with strong fine octaves, so that optical
    // flow has texture at every height; broad stains on top.
    let grain_noise = NoiseGrid::new(&ys, 0.64, 8, 0.8, seed, None);
    let stain_noise = NoiseGrid::new(&ys, 3.0, 3, 0.5, seed.wrapping_add(101), None);
    let start = || {
        (
            grain_noise.clone(),
            stain_noise.clone(),
            vec![0.0; width],
            vec![0.0; width],
        )
    };
    let painted = layout.painted_half_extent_m();
    let texels = bake(
        width,
        height,
        start,
        #[inline(always)]
        |state, row, texels| {
            let (grain_noise, stain_noise, grains, stains) = state;
            let x = half_x - (row as f64 + 0.5) * texel_m;
            grain_noise.fill_row(x, grains);
            stain_noise.fill_row(x, stains);
            for (((texel, &y), &grain), &stain) in
                texels.iter_mut().zip(&ys).zip(&*grains).zip(&*stains)
            {
                // 2 × 2 samples of the paint per texel: edges not on the texel grid are antialiased.
                let samples = [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)]
                    .map(|(dx, dy)| Vector2::new(x + dx * texel_m, y + dy * texel_m));
                // Away from the target (nearly all of the deck) every sample is plain deck.
                let plain = samples
                    .iter()
                    .all(|p| p.x.abs() >= painted.x || p.y.abs() >= painted.y);
                let mut colour = [0.0f64; 3];
                for p in &samples {
                    let paint = if plain {
                        Paint::Deck
                    } else {
                        layout.paint_at(p)
                    };
                    let c = match paint {
                        Paint::Red => [0.78, 0.11, 0.09].map(|v| v * (0.92 + 0.16 * grain)),
                        Paint::Black => [0.05, 0.05, 0.05],
                        Paint::White => [0.93, 0.93, 0.91],
                        Paint::Deck | Paint::OffDeck => {
                            let shade = 0.25 + 1.1 * grain;
                            [
                                0.40 * shade + 0.05 * stain,
                                0.43 * shade + 0.03 * stain,
                                0.41 * shade,
                            ]
                        }
                    };
                    for (sum, value) in colour.iter_mut().zip(c) {
                        *sum += 0.25 * value;
                    }
                }
                *texel = pack_rgb(colour.map(|v| v as f32));
            }
        },
    );
    MipTexture::new(width, height, texels, Addressing::Clamp)
}

/// A 1024 × 1024 seamless tile of sea.
fn bake_sea(texel_m: f64, seed: u64) -> MipTexture {
    let size = 1024;
    let period = size as f64 * texel_m;
    let ys: Vec<f64> = (0..size).map(|column| column as f64 * texel_m).collect();
    let swell_noise = NoiseGrid::new(
        &ys,
        period / 8.0,
        6,
        0.5,
        seed.wrapping_add(7),
        Some(period),
    );
    let ripple_noise = NoiseGrid::new(
        &ys,
        period / 64.0,
        3,
        0.7,
        seed.wrapping_add(8),
        Some(period),
    );
    let start = || {
        (
            swell_noise.clone(),
            ripple_noise.clone(),
            vec![0.0; size],
            vec![0.0; size],
        )
    };
    let texels = bake(
        size,
        size,
        start,
        #[inline(always)]
        |state, row, texels| {
            let (swell_noise, ripple_noise, swells, ripples) = state;
            let x = row as f64 * texel_m;
            swell_noise.fill_row(x, swells);
            ripple_noise.fill_row(x, ripples);
            for ((texel, &swell), &ripple) in texels.iter_mut().zip(&*swells).zip(&*ripples) {
                let v = 0.45 * swell + 0.55 * ripple;
                *texel = pack_rgb([
                    (0.03 + 0.10 * v) as f32,
                    (0.14 + 0.22 * v) as f32,
                    (0.24 + 0.28 * v) as f32,
                ]);
            }
        },
    );
    MipTexture::new(size, size, texels, Addressing::Wrap)
}

#[cfg(test)]
mod tests {
    use super::super::effects::SunGlint;
    use super::*;
    use deckland_vision::camera::{BrownConrady, PinholeIntrinsics};
    use deckland_vision::simd::{Vectors, with_vectors_up_to};

    /// A 160 × 120 camera looking straight down from 6 m over a level sea 2 m below the deck.
    fn sea_renderer(effects: CameraEffects, noise_std: f64) -> Renderer {
        let intrinsics = PinholeIntrinsics::from_horizontal_fov(160, 120, 90f64.to_radians());
        let model = CameraModel::new(intrinsics, BrownConrady::none()).unwrap();
        Renderer::new(
            model,
            CameraMount::default(),
            &TargetLayout::paper_default(),
            RenderSettings {
                sea: SeaSurface::Level { down_m: 2.0 },
                effects,
                noise_std,
                ..RenderSettings::default()
            },
        )
    }

    #[test]
    fn renderers_of_one_scene_share_their_textures_and_a_new_seed_bakes_its_own() {
        let renderer = |seed| {
            let intrinsics = PinholeIntrinsics::from_horizontal_fov(32, 24, 90f64.to_radians());
            let model = CameraModel::new(intrinsics, BrownConrady::none()).unwrap();
            let settings = RenderSettings {
                seed,
                sea_texel_m: 0.03,
                ..RenderSettings::default()
            };
            let layout = TargetLayout::paper_with_square_side(0.9).unwrap();
            Renderer::new(model, CameraMount::default(), &layout, settings)
        };
        let (first, again, other) = (renderer(77), renderer(77), renderer(78));
        assert!(Arc::ptr_eq(&first.deck, &again.deck));
        assert!(Arc::ptr_eq(&first.sea, &again.sea));
        assert!(*first.deck != *other.deck);
        assert!(*first.sea != *other.sea);
    }

    /// Over the sea beside the deck at `time_s`, flying north at `speed_mps`, pitching at
    /// `pitch_rate_radps` through level at 1 s.
    fn passing_view(time_s: f64, speed_mps: f64, pitch_rate_radps: f64) -> CameraView {
        let pitch_rad = pitch_rate_radps * (time_s - 1.0);
        CameraView {
            world_from_body: UnitQuaternion::from_euler_angles(0.0, pitch_rad, 0.0),
            body_position_in_world_m: Vector3::new(speed_mps * time_s, 30.0, -6.0),
            deck_position_in_world_m: Vector3::zeros(),
            world_from_deck: UnitQuaternion::identity(),
            time_s,
        }
    }

    /// A renderer with only `effects` (and no noise), and views at every millisecond over
    /// ±`half_span_ms` around 1 s of a pass at `speed_mps` pitching at `pitch_rate_radps`.
    fn effect_and_track(
        effects: CameraEffects,
        half_span_ms: i32,
        speed_mps: f64,
        pitch_rate_radps: f64,
    ) -> (Renderer, ViewTrack) {
        let track = ViewTrack::new(
            (-half_span_ms..=half_span_ms)
                .map(|ms| passing_view(1.0 + f64::from(ms) * 1e-3, speed_mps, pitch_rate_radps))
                .collect(),
        );
        (sea_renderer(effects, 0.0), track)
    }

    fn luma(image: &RgbImage) -> Vec<f64> {
        image
            .pixels()
            .map(|p| 0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2]))
            .collect()
    }

    #[test]
    fn the_glint_is_brightest_where_the_sea_mirrors_the_sun() {
        // The sun 60° up in the north: its mirror image on a level sea is 30° north of the
        // nadir, where the image's up (toward the nose, north) is.
        let glint = SunGlint::new(60.0, 0.0, 8.0, 0.8);
        let effects = CameraEffects {
            glint: Some(glint),
            ..CameraEffects::default()
        };
        let view = passing_view(1.0, 0.0, 0.0);
        let track = ViewTrack::still(view);
        let (mut with, mut without) = (RgbImage::new(1, 1), RgbImage::new(1, 1));
        sea_renderer(effects, 0.0).render_frame(&track, 1.0, 0, 1.0, &mut with);
        sea_renderer(CameraEffects::default(), 0.0).render_frame(&track, 1.0, 0, 1.0, &mut without);
        let (a, b) = (luma(&with), luma(&without));
        // Mean brightening per row: the most where the ray is 30° north of the nadir (row
        // 60 − 80 tan 30° ≈ 14), falling away from it; nothing is darkened.
        let row_gain: Vec<f64> = (0..120)
            .map(|v| {
                (0..160)
                    .map(|u| a[v * 160 + u] - b[v * 160 + u])
                    .sum::<f64>()
                    / 160.0
            })
            .collect();
        assert!(a.iter().zip(&b).all(|(a, b)| a >= b));
        // The sparkles make single rows noisy: bands of 20 rows.
        let band = |rows: std::ops::Range<usize>| {
            let count = rows.len() as f64;
            rows.map(|v| row_gain[v]).sum::<f64>() / count
        };
        let (top, upper, middle, bottom) =
            (band(0..20), band(20..40), band(40..60), band(100..120));
        assert!(top > 10.0, "top band {top}");
        assert!(
            top > upper && upper > middle && middle > bottom,
            "{top} {upper} {middle} {bottom}"
        );
        assert!(bottom < 0.1 * top);
    }

    #[test]
    fn the_one_pass_motion_blur_matches_views_averaged_over_the_exposure() {
        // Pitching at 2 rad/s over the sea: 8 ms blur 16 mrad, 1.3 px at the centre.
        let exposure_s = 0.008;
        let effects = CameraEffects {
            exposure_s,
            ..CameraEffects::default()
        };
        let (blurred, track) = effect_and_track(effects, 10, 3.0, 2.0);
        let sharp = sea_renderer(CameraEffects::default(), 0.0);
        let mut one_pass = RgbImage::new(1, 1);
        blurred.render_frame(&track, 1.0, 0, 1.0, &mut one_pass);
        let views: Vec<CameraView> = (0..16)
            .map(|k| track.at(1.0 + exposure_s * ((f64::from(k) + 0.5) / 16.0 - 0.5)))
            .collect();
        let (mut averaged, mut still) = (RgbImage::new(1, 1), RgbImage::new(1, 1));
        sharp.render_rgb(&views, 0, &mut averaged);
        sharp.render_frame(&track, 1.0, 0, 1.0, &mut still);
        // Blur removes fine texture along the motion (here vertical): the gradient energy
        // along it falls as much in one pass as over the averaged views. The one-pass filter is
        // isotropic, so it softens across the motion too, which averaged views do not.
        let energy = |image: &RgbImage, (du, dv): (usize, usize)| {
            let l = luma(image);
            (1..120)
                .flat_map(|v| (1..160).map(move |u| (v, u)))
                .map(|(v, u)| (l[v * 160 + u] - l[(v - dv) * 160 + u - du]).powi(2))
                .sum::<f64>()
        };
        let along = |image: &RgbImage| energy(image, (0, 1));
        let across = |image: &RgbImage| energy(image, (1, 0));
        let (one, averaged_along, sharp) = (along(&one_pass), along(&averaged), along(&still));
        assert!(
            averaged_along < 0.85 * sharp,
            "averaging blurs: {averaged_along} vs {sharp}"
        );
        assert!(
            (one / averaged_along - 1.0).abs() < 0.1,
            "along the motion: one pass {one}, averaged {averaged_along}"
        );
        let (one, averaged_across, sharp) = (across(&one_pass), across(&averaged), across(&still));
        eprintln!("across: one {one} averaged {averaged_across} sharp {sharp}");
        assert!(
            one > 0.6 * averaged_across,
            "across the motion: {one} vs {averaged_across}"
        );
    }

    #[test]
    fn a_rolling_shutter_shows_each_row_at_its_own_time() {
        // Flying north at 30 m/s (a fast pass) with a 30 ms readout: the last row is 30 ms after
        // the first, so it sees the sea 0.9 m further north. Each row matches the global-shutter
        // frame rendered at that row's time.
        let readout_s = 0.03;
        let effects = CameraEffects {
            readout_s,
            ..CameraEffects::default()
        };
        let (rolling, track) = effect_and_track(effects, 20, 30.0, 0.0);
        let global = sea_renderer(CameraEffects::default(), 0.0);
        let mut frame = RgbImage::new(1, 1);
        rolling.render_frame(&track, 1.0, 0, 1.0, &mut frame);
        for band in [0u32, 7, 14] {
            // The band's rows were read at its middle row's time.
            let middle = f64::from(band * ROLLING_BAND_ROWS) + 3.5;
            let t = 1.0 + readout_s * (middle / 119.0 - 0.5);
            let mut reference = RgbImage::new(1, 1);
            global.render_frame(&ViewTrack::still(track.at(t)), t, 0, 1.0, &mut reference);
            let rows = band * ROLLING_BAND_ROWS..(band + 1) * ROLLING_BAND_ROWS;
            for v in rows {
                for u in 0..160 {
                    assert_eq!(
                        frame.get_pixel(u, v),
                        reference.get_pixel(u, v),
                        "({u}, {v})"
                    );
                }
            }
        }
        let mut centre = RgbImage::new(1, 1);
        global.render_frame(&track, 1.0, 0, 1.0, &mut centre);
        assert_ne!(frame.get_pixel(80, 0), centre.get_pixel(80, 0));
    }

    #[test]
    fn sensor_noise_has_its_standard_deviation_and_gain_scales() {
        let view = passing_view(1.0, 0.0, 0.0);
        let track = ViewTrack::still(view);
        let (mut clean, mut noisy, mut again, mut next, mut brighter) = (
            RgbImage::new(1, 1),
            RgbImage::new(1, 1),
            RgbImage::new(1, 1),
            RgbImage::new(1, 1),
            RgbImage::new(1, 1),
        );
        sea_renderer(CameraEffects::default(), 0.0).render_frame(&track, 1.0, 3, 1.0, &mut clean);
        let noise = sea_renderer(CameraEffects::default(), 0.02);
        noise.render_frame(&track, 1.0, 3, 1.0, &mut noisy);
        noise.render_frame(&track, 1.0, 3, 1.0, &mut again);
        noise.render_frame(&track, 1.0, 4, 1.0, &mut next);
        let differences: Vec<f64> = clean
            .as_raw()
            .iter()
            .zip(noisy.as_raw())
            .map(|(&a, &b)| f64::from(b) - f64::from(a))
            .collect();
        let n = differences.len() as f64;
        let mean = differences.iter().sum::<f64>() / n;
        let std = (differences.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n).sqrt();
        // 2 % of 255 is 5.1 levels (rounding to whole levels adds 1/12 of a level²).
        assert!(mean.abs() < 0.1, "mean {mean}");
        assert!((std - 5.1).abs() < 0.2, "std {std}");
        assert_eq!(noisy, again, "a frame's noise is reproducible");
        assert_ne!(noisy, next, "each frame has its own noise");
        sea_renderer(CameraEffects::default(), 0.0).render_frame(
            &track,
            1.0,
            3,
            1.25,
            &mut brighter,
        );
        for (&a, &b) in clean.as_raw().iter().zip(brighter.as_raw()) {
            let expected = (f64::from(a) * 1.25).min(255.0);
            assert!((f64::from(b) - expected).abs() <= 1.0, "{a} → {b}");
        }
    }

    #[test]
    fn texture_bakes_are_the_same_at_every_vector_width() {
        // One thread, so that the cap holds for the bake's bands too; coarse texels, so that
        // the deck bake stays small while its noise, paint and mip chain run in full.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let layout = TargetLayout::paper_default();
        let bakes = |cap| {
            pool.install(|| {
                with_vectors_up_to(cap, || (bake_deck(&layout, 0.02, 3), bake_sea(0.02, 3)))
            })
        };
        let (deck, sea) = bakes(Vectors::Avx512);
        for cap in [Vectors::Avx2, Vectors::Portable] {
            let (capped_deck, capped_sea) = bakes(cap);
            assert!(deck == capped_deck, "{cap:?}: the deck differs");
            assert!(sea == capped_sea, "{cap:?}: the sea differs");
        }
    }

    #[test]
    fn vector_and_portable_paths_render_the_same_frame() {
        let intrinsics = PinholeIntrinsics::from_horizontal_fov(160, 120, 100f64.to_radians());
        let lens = BrownConrady {
            k1: -0.05,
            ..BrownConrady::none()
        };
        let model = CameraModel::new(intrinsics, lens).unwrap();
        let renderer = Renderer::new(
            model,
            CameraMount::default(),
            &TargetLayout::paper_default(),
            RenderSettings::default(),
        );
        // Pitched 60° nose up at 3 m, off to one side of the deck: deck, its edge, sea, and sky
        // over the horizon are all in the frame.
        let view = CameraView {
            world_from_body: UnitQuaternion::from_euler_angles(0.2, 1.05, 0.4),
            body_position_in_world_m: Vector3::new(-1.0, 1.5, -3.0),
            deck_position_in_world_m: Vector3::zeros(),
            world_from_deck: UnitQuaternion::from_euler_angles(0.0, 0.0, 0.7),
            time_s: 2.0,
        };
        let mut vector = RgbImage::new(1, 1);
        renderer.render_rgb(&[view], 0, &mut vector);
        for cap in [Vectors::Avx2, Vectors::Portable] {
            let mut capped = RgbImage::new(1, 1);
            with_vectors_up_to(cap, || renderer.render_rgb(&[view], 0, &mut capped));
            assert!(
                vector.as_raw() == capped.as_raw(),
                "the {cap:?} path differs"
            );
        }
        // Bands on rayon's threads give the same frame, on two threads and on one.
        for threads in [2, 1] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut banded = RgbImage::new(1, 1);
            pool.install(|| renderer.render_rgb_parallel(&view, 0, &mut banded));
            assert!(
                banded.as_raw() == vector.as_raw(),
                "bands on {threads} threads differ"
            );
        }
        // The view was chosen to show everything: sky (pale) in the top row, the sea (dark
        // blue) above the deck, the deck (grey) at the bottom.
        let pixel = |u: u32, v: u32| vector.get_pixel(u, v).0.map(i32::from);
        let [r, g, b] = pixel(20, 0);
        assert!(r > 120 && b > r, "sky {r} {g} {b}");
        let [r, g, b] = pixel(20, 40);
        assert!(r < 60 && b > r + 40, "sea {r} {g} {b}");
        let [r, g, b] = pixel(80, 100);
        assert!((r - b).abs() < 30 && r > 40, "deck {r} {g} {b}");
    }
}
