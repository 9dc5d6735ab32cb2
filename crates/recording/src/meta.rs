//! `recording.toml`: the format version, the other files, the camera mount and the perception
//! settings the loop used.

use std::path::Path;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use deckland_vision::camera::CameraMount;
use deckland_vision::flow::FlowEstimator;
use deckland_vision::perception::{DeckNormalSource, PerceptionSettings};

use crate::error::RecordingError;

/// The format version this crate writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// What a recording says about itself.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingMeta {
    /// What made it (`deckland land paper-vision (seed 1)`, say).
    pub source: String,
    /// Where the camera sits on the body.
    pub mount: CameraMount,
    /// The perception settings of the pipeline that measured these frames in the loop, if one
    /// did: `perceive` uses them unless told otherwise, and then reproduces its measurements.
    pub perception: Option<PerceptionSettings>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMeta {
    format: u32,
    #[serde(default)]
    source: String,
    calibration: String,
    imu: String,
    frames: String,
    mount: RawMount,
    perception: Option<RawPerception>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMount {
    /// `camera_from_body` as `[w, x, y, z]`.
    camera_from_body: [f64; 4],
    position_in_body_m: [f64; 3],
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPerception {
    estimator: String,
    derotation: bool,
    points: usize,
    pyramid_levels: usize,
    predict_tracks: bool,
    square_side_m: f64,
    /// `"attitude"` (the default, left out) or `"image"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    deck_normal: Option<String>,
    /// The radius of the deck the flow's points come from (m); left out for the annulus.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    deck_flow_radius_m: Option<f64>,
    /// `q` and the height from the markers too (left out when not).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    markers: bool,
}

impl RecordingMeta {
    /// The TOML text.
    pub(crate) fn to_toml(&self) -> String {
        let q = self.mount.camera_from_body.quaternion();
        let p = &self.mount.camera_position_in_body_m;
        let raw = RawMeta {
            format: FORMAT_VERSION,
            source: self.source.clone(),
            calibration: crate::CALIBRATION_FILE.to_string(),
            imu: crate::IMU_FILE.to_string(),
            frames: format!("{}/{}", crate::FRAMES_DIR, crate::FRAME_LIST_FILE),
            mount: RawMount {
                camera_from_body: [q.w, q.i, q.j, q.k],
                position_in_body_m: [p.x, p.y, p.z],
            },
            perception: self.perception.map(|s| RawPerception {
                estimator: s.estimator.name().to_string(),
                derotation: s.derotate,
                points: s.points,
                pyramid_levels: s.pyramid_levels,
                predict_tracks: s.predict_tracks,
                square_side_m: s.square_side_m,
                deck_normal: match s.deck_normal {
                    DeckNormalSource::Attitude => None,
                    DeckNormalSource::Image { .. } => Some("image".to_string()),
                },
                deck_flow_radius_m: s.deck_flow_radius_m,
                markers: s.markers,
            }),
        };
        let header = "# A deckland recording (format 1): frames, IMU, calibration and mount.\n";
        // Serialising plain fields cannot fail.
        header.to_string() + &toml::to_string(&raw).unwrap_or_default()
    }

    /// Reads `recording.toml` at `path`; returns the metadata and the calibration, IMU and frame
    /// list paths it names (relative to its directory).
    pub(crate) fn read(path: &Path) -> Result<(Self, [String; 3]), RecordingError> {
        let text = crate::text::read_text_file(path, 64 * 1024)
            .map_err(|e| RecordingError::io(path, e))?;
        let raw: RawMeta = toml::from_str(&text)
            .map_err(|e| RecordingError::file(path, e.message().trim().to_string()))?;
        if raw.format != FORMAT_VERSION {
            return Err(RecordingError::file(
                path,
                format!(
                    "format {} is not one this deckland reads (format {FORMAT_VERSION})",
                    raw.format
                ),
            ));
        }
        let [w, x, y, z] = raw.mount.camera_from_body;
        let quaternion = Quaternion::new(w, x, y, z);
        let unit = (quaternion.norm() - 1.0).abs() < 1e-6;
        if !unit {
            return Err(RecordingError::file(
                path,
                "mount.camera_from_body is not a unit quaternion [w, x, y, z]",
            ));
        }
        let perception = raw
            .perception
            .map(|p| -> Result<PerceptionSettings, RecordingError> {
                Ok(PerceptionSettings {
                    estimator: match p.estimator.as_str() {
                        "wls" => FlowEstimator::WeightedLeastSquares,
                        "annulus" => FlowEstimator::Annulus,
                        other => {
                            return Err(RecordingError::file(
                                path,
                                format!("perception.estimator {other:?}: expected \"wls\" or \"annulus\""),
                            ));
                        }
                    },
                    derotate: p.derotation,
                    points: p.points,
                    pyramid_levels: p.pyramid_levels,
                    predict_tracks: p.predict_tracks,
                    square_side_m: p.square_side_m,
                    deck_normal: match p.deck_normal.as_deref() {
                        None | Some("attitude") => DeckNormalSource::Attitude,
                        Some("image") => DeckNormalSource::IMAGE,
                        Some(other) => {
                            return Err(RecordingError::file(
                                path,
                                format!("perception.deck_normal {other:?}: expected \"attitude\" or \"image\""),
                            ));
                        }
                    },
                    deck_flow_radius_m: match p.deck_flow_radius_m {
                        Some(r) if !(r.is_finite() && r > 0.0) => {
                            return Err(RecordingError::file(
                                path,
                                format!("perception.deck_flow_radius_m {r}: must be a positive number of metres"),
                            ));
                        }
                        radius => radius,
                    },
                    markers: p.markers,
                    // A camera's, not the pipeline's: from the calibration file.
                    readout_s: 0.0,
                })
            })
            .transpose()?;
        Ok((
            Self {
                source: raw.source,
                mount: CameraMount {
                    camera_from_body: exact_unit(quaternion),
                    camera_position_in_body_m: Vector3::from(raw.mount.position_in_body_m),
                },
                perception,
            },
            [raw.calibration, raw.imu, raw.frames],
        ))
    }
}

/// A unit quaternion as written: taken as it is when it is unit to rounding (so a recording
/// reads back bit for bit), normalised otherwise.
pub(crate) fn exact_unit(q: Quaternion<f64>) -> UnitQuaternion<f64> {
    if (q.norm() - 1.0).abs() <= 1e-12 {
        UnitQuaternion::new_unchecked(q)
    } else {
        UnitQuaternion::from_quaternion(q)
    }
}
