//! What makes the synthetic camera behave like a real one, and what each costs.
//!
//! - **Motion blur** over the exposure: each pixel's texture filter is widened by how far its
//!   surface point moves over the exposure (start and end of the row's exposure, added in
//!   quadrature to the pixel's footprint), so blur costs a second ray pass, not a render per
//!   sample. The filter is isotropic: a blurred edge softens across the motion as well as along
//!   it (what `Renderer::render_rgb` over several views, the reference, does not).
//! - **Rolling shutter**: the rows are read out one after another over `readout_s`, each row at
//!   its own pose; the frame's time is the middle row's (and the middle of its exposure).
//! - **Sun glint**: the sun's reflection on the sea, where the wave facets' slopes (Cox and
//!   Munk's isotropic distribution, mean-square slope `0.003 + 5.12e-3 · U` for a wind of `U`
//!   m/s at 12.5 m) turn it toward the camera, sparkling on the water's bright ripples.
//! - **Sensor noise**: Gaussian, per channel, from a fixed table of normal samples read from an
//!   offset that each frame's number and the seed choose (a lookup per value, no generator).
//! - **Auto-exposure**: the camera meters each frame's mean level and moves its gain toward a
//!   target for the next frame, so the brightness changes between frames as the view goes from
//!   sea to deck.
//! - **Frame drops** are the loop's (`sensors::camera`): a frame that never arrives.
//!
//! Frames: world NED; the sun's direction points toward the sun.

use std::sync::LazyLock;

use image::RgbImage;
use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::render::CameraView;

/// The camera effects a renderer draws (all off by default: sharp, global-shutter frames).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CameraEffects {
    /// Exposure time of each row (s); 0: sharp frames.
    pub exposure_s: f64,
    /// Rolling shutter: the time from the first row's exposure to the last row's (s); 0: a
    /// global shutter.
    pub readout_s: f64,
    /// The sun's glint on the sea.
    pub glint: Option<SunGlint>,
}

impl CameraEffects {
    /// Whether any effect changes the ray pass.
    pub fn any(&self) -> bool {
        self.exposure_s > 0.0 || self.readout_s > 0.0 || self.glint.is_some()
    }

    /// How far before and after the frame's time its rows see (s): half the readout and half
    /// the exposure.
    pub fn half_span_s(&self) -> f64 {
        0.5 * (self.readout_s + self.exposure_s)
    }
}

/// The sun's glint on the sea.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SunGlint {
    /// Unit vector toward the sun (world NED; its z is negative above the horizon).
    pub toward_sun_in_world: Vector3<f64>,
    /// Mean-square slope of the sea's facets (Cox–Munk).
    pub slope_variance: f64,
    /// Peak glint, as a fraction of the way to white (0–1).
    pub strength: f64,
}

impl SunGlint {
    /// The glint of a sun at `elevation_deg` above the horizon and `azimuth_deg` (from north,
    /// clockwise) over a sea in a wind of `wind_mps`, Cox and Munk's isotropic mean-square
    /// slope.
    pub fn new(elevation_deg: f64, azimuth_deg: f64, wind_mps: f64, strength: f64) -> Self {
        let (e, a) = (elevation_deg.to_radians(), azimuth_deg.to_radians());
        Self {
            toward_sun_in_world: Vector3::new(e.cos() * a.cos(), e.cos() * a.sin(), -e.sin()),
            slope_variance: 0.003 + 5.12e-3 * wind_mps.max(0.0),
            strength,
        }
    }
}

/// Camera views along a stretch of time, for frames whose rows or exposure span it.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewTrack {
    views: Vec<CameraView>,
}

impl ViewTrack {
    /// A track through `views`, in time order. Panics if there are none.
    pub fn new(views: Vec<CameraView>) -> Self {
        assert!(!views.is_empty(), "a view track needs a view");
        Self { views }
    }

    /// A track that is one view at every time.
    pub fn still(view: CameraView) -> Self {
        Self { views: vec![view] }
    }

    /// The view at `time_s`: positions interpolated linearly and attitudes by slerp between
    /// the views around it, the first or last view outside their span (its time replaced).
    pub fn at(&self, time_s: f64) -> CameraView {
        // The first view at or after `time_s`.
        let after = self.views.partition_point(|v| v.time_s < time_s);
        let Some(b) = self.views.get(after) else {
            let last = self.views[self.views.len() - 1];
            return CameraView { time_s, ..last };
        };
        if after == 0 || b.time_s == time_s {
            return CameraView { time_s, ..*b };
        }
        let a = &self.views[after - 1];
        interpolate_views(a, b, (time_s - a.time_s) / (b.time_s - a.time_s), time_s)
    }
}

/// The view a fraction `s` of the way from `a` to `b`, at `time_s`.
pub fn interpolate_views(a: &CameraView, b: &CameraView, s: f64, time_s: f64) -> CameraView {
    let slerp = |p: &UnitQuaternion<f64>, q: &UnitQuaternion<f64>| {
        let r = p.try_slerp(q, s, 1e-12).unwrap_or(*q);
        UnitQuaternion::new_normalize(*r.quaternion())
    };
    CameraView {
        world_from_body: slerp(&a.world_from_body, &b.world_from_body),
        body_position_in_world_m: a
            .body_position_in_world_m
            .lerp(&b.body_position_in_world_m, s),
        deck_position_in_world_m: a
            .deck_position_in_world_m
            .lerp(&b.deck_position_in_world_m, s),
        world_from_deck: a
            .world_from_deck
            .try_slerp(&b.world_from_deck, s, 1e-12)
            .unwrap_or(b.world_from_deck),
        time_s,
    }
}

/// Normal samples in the noise table: 2²⁰, more values than a 640 × 480 RGB frame has, so no
/// pattern repeats within a frame.
const NOISE_TABLE_LEN: usize = 1 << 20;
/// Table values are standard normal samples times this (±7.9 σ fit an `i8`).
pub(super) const NOISE_TABLE_SCALE: f32 = 16.0;

/// The sensor noise's standard normal samples (fixed: every frame reads them from its own
/// offset).
pub(super) static NOISE_TABLE: LazyLock<Vec<i8>> = LazyLock::new(|| {
    let mut rng = ChaCha8Rng::seed_from_u64(0x6e6f_6973_6531);
    (0..NOISE_TABLE_LEN)
        .map(|_| {
            let z: f32 = StandardNormal.sample(&mut rng);
            (z * NOISE_TABLE_SCALE).round().clamp(-127.0, 127.0) as i8
        })
        .collect()
});

/// Where frame `frame_index` of a camera seeded `seed` starts reading the noise table.
pub(super) fn noise_offset(seed: u64, frame_index: u64) -> usize {
    let mut z = seed ^ frame_index.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    (z ^ (z >> 31)) as usize % NOISE_TABLE_LEN
}

/// The noise sample of value `index` (pixel × 3 + channel) of a frame reading from `offset`,
/// in table units.
#[inline(always)]
pub(super) fn noise_sample(table: &[i8], offset: usize, index: usize) -> f32 {
    f32::from(table[(offset + index) & (NOISE_TABLE_LEN - 1)])
}

/// A camera's auto-exposure: after each frame, the gain moves toward the one that would have
/// put the frame's mean level at `target_level`, a fraction `rate` of the way (in log gain).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutoExposure {
    /// The mean level it aims at (fraction of full scale).
    pub target_level: f64,
    /// The fraction of the log-gain error corrected per frame (0–1).
    pub rate: f64,
    /// The gain's range.
    pub min_gain: f64,
    /// The gain's range.
    pub max_gain: f64,
    gain: f64,
}

impl AutoExposure {
    /// An auto-exposure starting at gain 1.
    pub fn new(target_level: f64, rate: f64) -> Self {
        Self {
            target_level,
            rate,
            min_gain: 0.25,
            max_gain: 4.0,
            gain: 1.0,
        }
    }

    /// The gain for the next frame.
    pub fn gain(&self) -> f64 {
        self.gain
    }

    /// Takes the mean level (fraction of full scale) of the frame just taken at `gain()`.
    pub fn meter(&mut self, mean_level: f64) {
        if mean_level > 1e-3 {
            let wanted = self.gain * self.target_level / mean_level;
            let log_gain = self.gain.ln() + self.rate * (wanted.ln() - self.gain.ln());
            self.gain = log_gain.exp().clamp(self.min_gain, self.max_gain);
        }
    }
}

/// The mean Rec. 601 luma of `image` (fraction of full scale) over every 7th pixel (the
/// metering of an auto-exposure).
pub fn mean_level(image: &RgbImage) -> f64 {
    let (mut sum, mut count) = (0u64, 0u64);
    for pixel in image.as_raw().chunks_exact(3).step_by(7) {
        sum += 77 * u64::from(pixel[0]) + 150 * u64::from(pixel[1]) + 29 * u64::from(pixel[2]);
        count += 1;
    }
    sum as f64 / (256.0 * 255.0 * count.max(1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view(time_s: f64, north_m: f64, yaw_rad: f64) -> CameraView {
        CameraView {
            world_from_body: UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_rad),
            body_position_in_world_m: Vector3::new(north_m, 0.0, -3.0),
            deck_position_in_world_m: Vector3::zeros(),
            world_from_deck: UnitQuaternion::identity(),
            time_s,
        }
    }

    #[test]
    fn a_track_interpolates_between_its_views_and_holds_its_ends() {
        let track = ViewTrack::new(vec![view(1.0, 0.0, 0.0), view(2.0, 1.0, 0.4)]);
        let mid = track.at(1.25);
        assert!((mid.body_position_in_world_m.x - 0.25).abs() < 1e-12);
        assert!((mid.world_from_body.euler_angles().2 - 0.1).abs() < 1e-9);
        assert_eq!(mid.time_s, 1.25);
        assert_eq!(track.at(0.5).body_position_in_world_m.x, 0.0);
        assert_eq!(track.at(3.0).body_position_in_world_m.x, 1.0);
        assert_eq!(track.at(3.0).time_s, 3.0);
        // At a view's own time the view itself, bit for bit.
        assert_eq!(track.at(2.0), view(2.0, 1.0, 0.4));
        assert_eq!(track.at(1.0), view(1.0, 0.0, 0.0));
    }

    #[test]
    fn the_noise_table_is_standard_normal() {
        let table = &*NOISE_TABLE;
        let n = table.len() as f64;
        let values = table
            .iter()
            .map(|&v| f64::from(v) / f64::from(NOISE_TABLE_SCALE));
        let mean = values.clone().sum::<f64>() / n;
        let variance = values.map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        assert!(mean.abs() < 0.005, "mean {mean}");
        // Rounding to 1/16 adds 1/(12·16²) of variance.
        assert!((variance - 1.0).abs() < 0.01, "variance {variance}");
        assert_ne!(noise_offset(1, 0), noise_offset(1, 1));
        assert_ne!(noise_offset(1, 0), noise_offset(2, 0));
    }

    #[test]
    fn auto_exposure_converges_to_its_target_and_stays_in_range() {
        let mut ae = AutoExposure::new(0.45, 0.5);
        // A scene whose mean level at gain 1 is 0.3.
        for _ in 0..40 {
            ae.meter(0.3 * ae.gain());
        }
        assert!((ae.gain() - 1.5).abs() < 1e-6, "gain {}", ae.gain());
        for _ in 0..100 {
            ae.meter(0.01 * ae.gain());
        }
        assert_eq!(ae.gain(), ae.max_gain);
    }

    #[test]
    fn the_sun_glint_points_at_the_sun() {
        let glint = SunGlint::new(90.0, 0.0, 0.0, 1.0);
        assert!((glint.toward_sun_in_world - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        let glint = SunGlint::new(0.0, 90.0, 10.0, 1.0);
        assert!((glint.toward_sun_in_world - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
        assert!((glint.slope_variance - 0.0542).abs() < 1e-12);
    }
}
