//! `[render]`: how camera frames are drawn.
//!
//! ```toml
//! [render]
//! deck_texel_m = 0.005
//! noise_std = 0.0          # Gaussian sensor noise, fraction of full scale
//! brightness_gain = 1.0
//! exposure_ms = 0.0        # > 0: motion blur over each row's exposure
//! glint = false            # the sun's glint on the sea
//! sun_elevation_deg = 50.0 # the sun's place (for the glint)
//! sun_azimuth_deg = 210.0  # from north, clockwise
//! glint_strength = 0.8     # the glint's peak, as a fraction of the way to white
//! ```

use serde::Deserialize;

use crate::scenario::error::{ScenarioError, check};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct RawRender {
    deck_texel_m: f64,
    noise_std: f64,
    brightness_gain: f64,
    exposure_ms: f64,
    glint: bool,
    sun_elevation_deg: f64,
    sun_azimuth_deg: f64,
    glint_strength: f64,
}

impl Default for RawRender {
    fn default() -> Self {
        // The renderer's defaults: sharp frames, no glint.
        let r = crate::camera::RenderSettings::default();
        Self {
            deck_texel_m: r.deck_texel_m,
            noise_std: r.noise_std,
            brightness_gain: r.brightness_gain,
            exposure_ms: 0.0,
            glint: false,
            sun_elevation_deg: 50.0,
            sun_azimuth_deg: 210.0,
            glint_strength: 0.8,
        }
    }
}

/// How frames are drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSpec {
    /// Deck texel size (m).
    pub deck_texel_m: f64,
    /// Sensor noise standard deviation (fraction of full scale).
    pub noise_std: f64,
    /// Exposure gain.
    pub brightness_gain: f64,
    /// Exposure time of each row (s); 0 renders sharp frames.
    pub exposure_s: f64,
    /// The sun's glint on the sea, if drawn.
    pub glint: Option<GlintSpec>,
}

/// The sun and its glint (`camera::SunGlint`, with the sea's slopes from the scenario's wind).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlintSpec {
    /// The sun's elevation above the horizon (degrees).
    pub sun_elevation_deg: f64,
    /// The sun's azimuth from north, clockwise (degrees).
    pub sun_azimuth_deg: f64,
    /// The glint's peak (fraction of the way to white).
    pub strength: f64,
}

pub(crate) fn validate(raw: &RawRender, origin: &str) -> Result<RenderSpec, ScenarioError> {
    let glint = raw
        .glint
        .then(|| -> Result<GlintSpec, ScenarioError> {
            Ok(GlintSpec {
                sun_elevation_deg: check(
                    origin,
                    "render.sun_elevation_deg",
                    raw.sun_elevation_deg,
                    1.0,
                    90.0,
                    "[1, 90] degrees",
                )?,
                sun_azimuth_deg: check(
                    origin,
                    "render.sun_azimuth_deg",
                    raw.sun_azimuth_deg,
                    -360.0,
                    360.0,
                    "[-360, 360] degrees",
                )?,
                strength: check(
                    origin,
                    "render.glint_strength",
                    raw.glint_strength,
                    0.0,
                    1.0,
                    "[0, 1]",
                )?,
            })
        })
        .transpose()?;
    Ok(RenderSpec {
        deck_texel_m: check(
            origin,
            "render.deck_texel_m",
            raw.deck_texel_m,
            0.001,
            0.5,
            "[0.001, 0.5] m",
        )?,
        noise_std: check(
            origin,
            "render.noise_std",
            raw.noise_std,
            0.0,
            0.5,
            "[0, 0.5]",
        )?,
        brightness_gain: check(
            origin,
            "render.brightness_gain",
            raw.brightness_gain,
            0.05,
            20.0,
            "[0.05, 20]",
        )?,
        exposure_s: check(
            origin,
            "render.exposure_ms",
            raw.exposure_ms,
            0.0,
            500.0,
            "[0, 500] ms",
        )? / 1e3,
        glint,
    })
}
