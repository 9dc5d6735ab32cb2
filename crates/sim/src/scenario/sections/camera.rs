//! `[camera]`: the downward camera's calibration (inline or a camera_info file), rate and mount.
//!
//! ```toml
//! [camera]
//! calibration_file = "cam.yaml"   # ROS/OpenCV camera_info YAML, relative to the scenario file;
//!                                 # if set, the intrinsics keys below must be left out
//! width_px = 640
//! height_px = 480
//! horizontal_fov_deg = 90.0       # square pixels, principal point at the centre; or give
//! # fx_px, fy_px, cx_px, cy_px      # all four instead
//! distortion = [-0.05, 0.0, 0.0, 0.0, 0.0]   # k1, k2, p1, p2, k3 (OpenCV plumb bob)
//! rate_hz = 30.0
//! mount_position_m = [0.0, 0.0, 0.0]         # optical centre in the body frame (FRD)
//! mount_rotation_deg = [0.0, 0.0, 0.0]       # roll, pitch, yaw of the camera from straight
//!                                            # down (ZYX, body axes); pitch > 0 looks ahead
//! readout_ms = 0.0                # rolling shutter: first row to last row (0: global shutter;
//!                                 # default: the calibration file's, else 0)
//! frame_drop_probability = 0.0    # each frame lost with this probability
//! auto_exposure = false           # the gain follows each frame's mean level
//! auto_exposure_target = 0.45     # the mean level it aims at (fraction of full scale)
//! auto_exposure_rate = 0.3        # the fraction of the log-gain error corrected per frame
//! ```

use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};
use serde::Deserialize;

use deckland_vehicle::EulerZyx;
use deckland_vision::VisionError;
use deckland_vision::camera::{
    BrownConrady, CameraCalibration, CameraModel, CameraMount, PinholeIntrinsics,
};

use crate::scenario::error::{
    IntoScenarioError, ScenarioError, check, check_vector, invalid, out_of_range,
};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct RawCamera {
    calibration_file: Option<String>,
    width_px: Option<i64>,
    height_px: Option<i64>,
    horizontal_fov_deg: Option<f64>,
    fx_px: Option<f64>,
    fy_px: Option<f64>,
    cx_px: Option<f64>,
    cy_px: Option<f64>,
    distortion: Option<[f64; 5]>,
    rate_hz: f64,
    mount_position_m: [f64; 3],
    mount_rotation_deg: [f64; 3],
    readout_ms: Option<f64>,
    frame_drop_probability: f64,
    auto_exposure: bool,
    auto_exposure_target: f64,
    auto_exposure_rate: f64,
}

impl Default for RawCamera {
    fn default() -> Self {
        Self {
            calibration_file: None,
            width_px: None,
            height_px: None,
            horizontal_fov_deg: None,
            fx_px: None,
            fy_px: None,
            cx_px: None,
            cy_px: None,
            distortion: None,
            // The paper's camera simulator ran at 30 frames per second.
            rate_hz: 30.0,
            mount_position_m: [0.0; 3],
            mount_rotation_deg: [0.0; 3],
            readout_ms: None,
            frame_drop_probability: 0.0,
            auto_exposure: false,
            auto_exposure_target: 0.45,
            auto_exposure_rate: 0.3,
        }
    }
}

/// The camera of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSpec {
    /// Intrinsics and distortion.
    pub model: CameraModel,
    /// Pose on the body.
    pub mount: CameraMount,
    /// Frame rate (Hz).
    pub rate_hz: f64,
    /// Rolling shutter: the first row's exposure to the last row's (s); 0: a global shutter.
    pub readout_s: f64,
    /// The probability that a frame is lost (never reaches the flight computer).
    pub frame_drop_probability: f64,
    /// The auto-exposure, if the gain follows the frames: its target level and rate.
    pub auto_exposure: Option<AutoExposureSpec>,
}

/// A camera's auto-exposure (`camera::AutoExposure`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutoExposureSpec {
    /// The mean level it aims at (fraction of full scale).
    pub target_level: f64,
    /// The fraction of the log-gain error corrected per frame.
    pub rate: f64,
}

/// The default camera: 640 × 480 with a 90° horizontal field of view and mild barrel
/// distortion, a typical wide landing camera that keeps a 1 m target in view from 1 m up.
fn default_intrinsics() -> PinholeIntrinsics {
    PinholeIntrinsics::from_horizontal_fov(640, 480, 90f64.to_radians())
}

const DEFAULT_DISTORTION: [f64; 5] = [-0.05, 0.0, 0.0, 0.0, 0.0];

/// The largest image side, the vision crate's (its reason is there).
const MAX_IMAGE_SIDE_PX: i64 = deckland_vision::camera::MAX_IMAGE_SIDE_PX as i64;

fn vision_error(origin: &str, error: VisionError) -> ScenarioError {
    match error {
        VisionError::OutOfRange(e) => out_of_range(origin, e),
        other => invalid(
            origin,
            "camera.calibration_file",
            "(file)",
            other.to_string(),
        ),
    }
}

impl<T> IntoScenarioError<T> for Result<T, VisionError> {
    fn in_scenario(self, origin: &str) -> Result<T, ScenarioError> {
        self.map_err(|e| vision_error(origin, e))
    }
}

pub(crate) fn validate(
    raw: &RawCamera,
    origin: &str,
    base_dir: Option<&Path>,
) -> Result<CameraSpec, ScenarioError> {
    // A calibration file may say its rolling shutter's readout.
    let mut calibrated_readout_s = 0.0;
    let model = match &raw.calibration_file {
        Some(file) => {
            for (key, present) in [
                ("camera.width_px", raw.width_px.is_some()),
                ("camera.height_px", raw.height_px.is_some()),
                (
                    "camera.horizontal_fov_deg",
                    raw.horizontal_fov_deg.is_some(),
                ),
                ("camera.fx_px", raw.fx_px.is_some()),
                ("camera.fy_px", raw.fy_px.is_some()),
                ("camera.cx_px", raw.cx_px.is_some()),
                ("camera.cy_px", raw.cy_px.is_some()),
                ("camera.distortion", raw.distortion.is_some()),
            ] {
                if present {
                    return Err(invalid(
                        origin,
                        key,
                        "(set)",
                        "must be left out when camera.calibration_file is given",
                    ));
                }
            }
            let path = base_dir.map_or_else(|| Path::new(file).to_path_buf(), |dir| dir.join(file));
            let text = deckland_recording::read_text_file(
                &path,
                deckland_vision::camera::MAX_CALIBRATION_BYTES,
            )
            .map_err(|e| {
                invalid(
                    origin,
                    "camera.calibration_file",
                    path.display(),
                    format!("must be a readable file ({e})"),
                )
            })?;
            let calibration = CameraCalibration::from_camera_info_yaml(&text).map_err(|e| {
                invalid(
                    origin,
                    "camera.calibration_file",
                    path.display(),
                    format!("must be a valid camera_info file: {e}"),
                )
            })?;
            calibrated_readout_s = calibration.readout_s;
            calibration.model().in_scenario(origin)?
        }
        None => {
            let size =
                |key: &str, value: Option<i64>, default: u32| -> Result<u32, ScenarioError> {
                    match value {
                        None => Ok(default),
                        Some(v) if (2..=MAX_IMAGE_SIDE_PX).contains(&v) => Ok(v as u32),
                        Some(v) => Err(invalid(
                            origin,
                            key,
                            v,
                            format!("[2, {MAX_IMAGE_SIDE_PX}] px"),
                        )),
                    }
                };
            let defaults = default_intrinsics();
            let width_px = size("camera.width_px", raw.width_px, defaults.width_px)?;
            let height_px = size("camera.height_px", raw.height_px, defaults.height_px)?;
            let explicit = [raw.fx_px, raw.fy_px, raw.cx_px, raw.cy_px];
            let intrinsics = if explicit.iter().all(Option::is_some) {
                if raw.horizontal_fov_deg.is_some() {
                    return Err(invalid(
                        origin,
                        "camera.horizontal_fov_deg",
                        "(set)",
                        "must be left out when fx_px, fy_px, cx_px and cy_px are given",
                    ));
                }
                let [fx, fy, cx, cy] = explicit.map(|v| v.unwrap_or_default());
                PinholeIntrinsics {
                    fx_px: fx,
                    fy_px: fy,
                    cx_px: cx,
                    cy_px: cy,
                    width_px,
                    height_px,
                }
            } else if explicit.iter().any(Option::is_some) {
                return Err(invalid(
                    origin,
                    "camera.fx_px",
                    "(partly set)",
                    "must come with the other three of fx_px, fy_px, cx_px and cy_px (give all four or none)",
                ));
            } else {
                let fov = check(
                    origin,
                    "camera.horizontal_fov_deg",
                    raw.horizontal_fov_deg.unwrap_or(90.0),
                    1.0,
                    170.0,
                    "[1, 170] degrees",
                )?;
                PinholeIntrinsics::from_horizontal_fov(width_px, height_px, fov.to_radians())
            };
            // The built-in camera has mild barrel distortion; a camera described by its own
            // intrinsics has none unless it says so, as a calibration file without coefficients.
            let default_distortion = if explicit.iter().all(Option::is_some) {
                [0.0; 5]
            } else {
                DEFAULT_DISTORTION
            };
            let [k1, k2, p1, p2, k3] = raw.distortion.unwrap_or(default_distortion);
            let fov_given = explicit.iter().all(Option::is_none);
            CameraModel::new(intrinsics, BrownConrady { k1, k2, p1, p2, k3 }).map_err(
                |e| match e {
                    // Name the key the user wrote: the distortion list, or the field of view that
                    // set the focal lengths.
                    VisionError::OutOfRange(e)
                        if e.name.starts_with("camera.k") || e.name.starts_with("camera.p") =>
                    {
                        invalid(
                            origin,
                            "camera.distortion",
                            deckland_core::display_number(e.value),
                            e.allowed,
                        )
                    }
                    VisionError::OutOfRange(e) if fov_given => invalid(
                        origin,
                        "camera.horizontal_fov_deg",
                        deckland_core::display_number(e.value),
                        format!(
                            "{} (for the focal length it gives with camera.width_px)",
                            e.allowed
                        ),
                    ),
                    other => vision_error(origin, other),
                },
            )?
        }
    };
    let rate_hz = check(
        origin,
        "camera.rate_hz",
        raw.rate_hz,
        0.1,
        1000.0,
        "[0.1, 1000] Hz",
    )?;
    let position = check_vector(
        origin,
        "camera.mount_position_m",
        raw.mount_position_m,
        10.0,
    )?;
    let rotation = check_vector(
        origin,
        "camera.mount_rotation_deg",
        raw.mount_rotation_deg,
        180.0,
    )?;
    let tilt: UnitQuaternion<f64> = EulerZyx {
        roll_rad: rotation.x.to_radians(),
        pitch_rad: rotation.y.to_radians(),
        yaw_rad: rotation.z.to_radians(),
    }
    .world_from_body();
    // The extra rotation acts in the body frame: body_from_camera = tilt · default body_from_camera.
    let default = CameraMount::default();
    let mount = CameraMount {
        camera_from_body: default.camera_from_body * tilt.inverse(),
        camera_position_in_body_m: Vector3::from(position),
    };
    let readout_s = check(
        origin,
        "camera.readout_ms",
        raw.readout_ms.unwrap_or(calibrated_readout_s * 1e3),
        0.0,
        1000.0 / rate_hz,
        &format!(
            "[0, {:.2}] ms (at most the frame interval)",
            1000.0 / rate_hz
        ),
    )? / 1e3;
    let frame_drop_probability = check(
        origin,
        "camera.frame_drop_probability",
        raw.frame_drop_probability,
        0.0,
        0.9,
        "[0, 0.9]",
    )?;
    let auto_exposure = raw
        .auto_exposure
        .then(|| -> Result<AutoExposureSpec, ScenarioError> {
            Ok(AutoExposureSpec {
                target_level: check(
                    origin,
                    "camera.auto_exposure_target",
                    raw.auto_exposure_target,
                    0.05,
                    0.95,
                    "[0.05, 0.95]",
                )?,
                rate: check(
                    origin,
                    "camera.auto_exposure_rate",
                    raw.auto_exposure_rate,
                    0.01,
                    1.0,
                    "[0.01, 1]",
                )?,
            })
        })
        .transpose()?;
    Ok(CameraSpec {
        model,
        mount,
        rate_hz,
        readout_s,
        frame_drop_probability,
        auto_exposure,
    })
}
