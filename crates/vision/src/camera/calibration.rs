//! Calibration files in the ROS `camera_info` YAML format, as ROS `camera_calibration` and
//! OpenCV's `FileStorage` write them:
//!
//! ```yaml
//! image_width: 640
//! image_height: 480
//! camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]}
//! distortion_model: plumb_bob        # ROS only; OpenCV files omit it
//! distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}
//! ```
//!
//! OpenCV's files start with a `%YAML:1.0` (OpenCV 4) or `%YAML 1.2` (OpenCV 5) line and tag the
//! matrices `!!opencv-matrix`; both are accepted. Other keys (`camera_name`,
//! `rectification_matrix`, `projection_matrix`, …) are ignored. A file without
//! `distortion_coefficients` describes a camera without distortion. One key is deckland's own:
//! `rolling_shutter_readout_ms`, the time from the first row's exposure to the last row's of a
//! rolling-shutter camera (absent or 0: a global shutter; ROS's readers ignore it). The input is
//! text: reading the file is the caller's business.

use yaml_rust2::{Yaml, YamlLoader};

use super::distortion::BrownConrady;
use super::model::{CameraModel, PinholeIntrinsics};
use crate::error::VisionError;

/// What a calibration file gives.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraCalibration {
    /// Intrinsics and image size.
    pub intrinsics: PinholeIntrinsics,
    /// Lens distortion.
    pub distortion: BrownConrady,
    /// `camera_name`, when the file has one.
    pub camera_name: Option<String>,
    /// `rolling_shutter_readout_ms`, in seconds (0: a global shutter).
    pub readout_s: f64,
}

fn field_error(field: &str, message: impl Into<String>) -> VisionError {
    VisionError::CalibrationField {
        field: field.to_string(),
        message: message.into(),
    }
}

fn number(value: &Yaml) -> Option<f64> {
    match value {
        Yaml::Real(_) => value.as_f64(),
        Yaml::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// The `data` of a `{rows, cols, data}` matrix, checked against its declared shape.
fn matrix_data(document: &Yaml, field: &str) -> Result<Option<Vec<f64>>, VisionError> {
    let node = &document[field];
    if node.is_badvalue() || node.is_null() {
        return Ok(None);
    }
    if node.as_hash().is_none() {
        return Err(field_error(
            field,
            "expected a matrix with rows, cols and data",
        ));
    }
    let dimension = |key: &str| -> Result<usize, VisionError> {
        let full = format!("{field}.{key}");
        node[key]
            .as_i64()
            .filter(|n| (1..=1000).contains(n))
            .map(|n| n as usize)
            .ok_or_else(|| field_error(&full, "expected a positive integer"))
    };
    let (rows, cols) = (dimension("rows")?, dimension("cols")?);
    let data_field = format!("{field}.data");
    let values = node["data"]
        .as_vec()
        .ok_or_else(|| field_error(&data_field, "expected a list of numbers"))?;
    let numbers: Vec<f64> = values
        .iter()
        .enumerate()
        .map(|(i, v)| {
            number(v).ok_or_else(|| field_error(&data_field, format!("entry {i} is not a number")))
        })
        .collect::<Result<_, _>>()?;
    if numbers.len() != rows * cols {
        return Err(field_error(
            &data_field,
            format!(
                "has {} numbers, but rows × cols = {rows} × {cols} = {}",
                numbers.len(),
                rows * cols
            ),
        ));
    }
    if let Some(bad) = numbers.iter().find(|v| !v.is_finite()) {
        return Err(field_error(&data_field, format!("contains {bad}")));
    }
    Ok(Some(numbers))
}

fn image_size(document: &Yaml, field: &str) -> Result<u32, VisionError> {
    match &document[field] {
        Yaml::BadValue => Err(field_error(field, "is missing")),
        value => value
            .as_i64()
            .filter(|n| (2..=i64::from(crate::camera::MAX_IMAGE_SIDE_PX)).contains(n))
            .map(|n| n as u32)
            .ok_or_else(|| {
                field_error(
                    field,
                    format!(
                        "expected an integer number of pixels in [2, {}]",
                        crate::camera::MAX_IMAGE_SIDE_PX
                    ),
                )
            }),
    }
}

/// The largest calibration text read (bytes): a camera_info is under 1 kB.
pub const MAX_CALIBRATION_BYTES: usize = 64 * 1024;

/// Fails on the first YAML anchor or alias (or a syntax error), walking the parser's events
/// without building the document.
fn reject_aliases(text: &str) -> Result<(), VisionError> {
    use yaml_rust2::parser::{Event, Parser};
    let mut parser = Parser::new_from_str(text);
    loop {
        let (event, marker) = parser
            .next_token()
            .map_err(|e| VisionError::CalibrationSyntax {
                line: e.marker().line(),
                column: e.marker().col() + 1,
                message: e.info().to_string(),
            })?;
        let anchored = match &event {
            Event::Alias(_) => true,
            Event::Scalar(_, _, anchor, _)
            | Event::SequenceStart(anchor, _)
            | Event::MappingStart(anchor, _) => *anchor != 0,
            _ => false,
        };
        if anchored {
            return Err(VisionError::CalibrationSyntax {
                line: marker.line(),
                column: marker.col() + 1,
                message: "YAML anchors and aliases are not accepted in a calibration".to_string(),
            });
        }
        if event == Event::StreamEnd {
            return Ok(());
        }
    }
}

impl CameraCalibration {
    /// Parses a calibration in the ROS/OpenCV `camera_info` YAML format.
    ///
    /// Refused before parsing: a text over [`MAX_CALIBRATION_BYTES`], and YAML anchors and
    /// aliases (a camera_info file has none, and nested aliases expand exponentially). A leading
    /// byte-order mark is ignored.
    pub fn from_camera_info_yaml(text: &str) -> Result<Self, VisionError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        if text.len() > MAX_CALIBRATION_BYTES {
            return Err(VisionError::CalibrationSyntax {
                line: 1,
                column: 1,
                message: format!(
                    "the file is {} bytes, more than a camera_info ever needs ({MAX_CALIBRATION_BYTES})",
                    text.len()
                ),
            });
        }
        // OpenCV 4 writes `%YAML:1.0`, which is not a valid directive; blank out that line (and
        // keep the line numbering) so the YAML parser sees a plain document.
        let cleaned: String = text
            .lines()
            .enumerate()
            .map(|(i, line)| {
                if i == 0 && line.starts_with("%YAML") {
                    ""
                } else {
                    line
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        reject_aliases(&cleaned)?;
        let documents =
            YamlLoader::load_from_str(&cleaned).map_err(|e| VisionError::CalibrationSyntax {
                line: e.marker().line(),
                column: e.marker().col() + 1,
                message: e.info().to_string(),
            })?;
        let document = documents
            .first()
            .ok_or_else(|| field_error("image_width", "the file is empty"))?;
        if document.as_hash().is_none() {
            return Err(field_error(
                "image_width",
                "the file is not a YAML mapping of calibration fields",
            ));
        }

        let width_px = image_size(document, "image_width")?;
        let height_px = image_size(document, "image_height")?;
        let k = matrix_data(document, "camera_matrix")?
            .ok_or_else(|| field_error("camera_matrix", "is missing"))?;
        if k.len() != 9 {
            return Err(field_error("camera_matrix", "must be 3 × 3"));
        }
        if k[1] != 0.0 || k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0 {
            return Err(field_error(
                "camera_matrix.data",
                "must be [fx, 0, cx, 0, fy, cy, 0, 0, 1] (skew is not supported)",
            ));
        }
        let intrinsics = PinholeIntrinsics {
            fx_px: k[0],
            fy_px: k[4],
            cx_px: k[2],
            cy_px: k[5],
            width_px,
            height_px,
        };

        match &document["distortion_model"] {
            Yaml::BadValue | Yaml::Null => {}
            Yaml::String(model) if model == "plumb_bob" || model == "rational_polynomial" => {}
            other => {
                return Err(field_error(
                    "distortion_model",
                    format!("{other:?} is not supported; expected \"plumb_bob\""),
                ));
            }
        }
        let distortion = match matrix_data(document, "distortion_coefficients")? {
            None => BrownConrady::none(),
            Some(d) => {
                // 4 (k3 = 0) or 5 plumb-bob terms; longer rational/thin-prism lists are accepted
                // only if their extra terms are zero.
                if d.len() < 4 {
                    return Err(field_error(
                        "distortion_coefficients.data",
                        "expected 4 or 5 coefficients",
                    ));
                }
                if d.iter().skip(5).any(|&c| c != 0.0) {
                    return Err(field_error(
                        "distortion_coefficients.data",
                        "only the plumb-bob model (k1, k2, p1, p2, k3) is supported; terms beyond the fifth must be 0",
                    ));
                }
                BrownConrady {
                    k1: d[0],
                    k2: d[1],
                    p1: d[2],
                    p2: d[3],
                    k3: d.get(4).copied().unwrap_or(0.0),
                }
            }
        };
        let readout = &document["rolling_shutter_readout_ms"];
        let readout_ms = if readout.is_badvalue() {
            0.0
        } else {
            match number(readout) {
                Some(ms) if ms.is_finite() && (0.0..=1000.0).contains(&ms) => ms,
                Some(ms) => {
                    return Err(field_error(
                        "rolling_shutter_readout_ms",
                        format!("{ms} is out of range: [0, 1000] ms"),
                    ));
                }
                None => {
                    return Err(field_error(
                        "rolling_shutter_readout_ms",
                        "expected a number of milliseconds",
                    ));
                }
            }
        };
        let calibration = Self {
            intrinsics,
            distortion,
            camera_name: document["camera_name"].as_str().map(str::to_string),
            readout_s: readout_ms / 1e3,
        };
        // Range checks on the numbers, reported with the file's field names.
        calibration.model().map_err(|e| match e {
            VisionError::OutOfRange(deckland_core::OutOfRange {
                name,
                value,
                allowed,
            }) => field_error(
                match name.as_ref() {
                    "camera.fx_px" | "camera.fy_px" | "camera.cx_px" | "camera.cy_px" => {
                        "camera_matrix.data"
                    }
                    _ => "distortion_coefficients.data",
                },
                format!(
                    "{} = {value} is out of range: {allowed}",
                    name.trim_start_matches("camera.")
                ),
            ),
            other => other,
        })?;
        Ok(calibration)
    }

    /// The camera model of this calibration.
    pub fn model(&self) -> Result<CameraModel, VisionError> {
        CameraModel::new(self.intrinsics, self.distortion)
    }

    /// This calibration as ROS `camera_info` YAML (plumb_bob), the format
    /// [`from_camera_info_yaml`](Self::from_camera_info_yaml) reads. Numbers are written in
    /// full precision, so the text reads back to the same values.
    pub fn to_camera_info_yaml(&self) -> String {
        let k = &self.intrinsics;
        let d = &self.distortion;
        let name = self.camera_name.as_deref().unwrap_or("camera");
        let name: String = name
            .chars()
            .filter(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == '-')
            .collect();
        let readout = if self.readout_s > 0.0 {
            format!("rolling_shutter_readout_ms: {:?}\n", self.readout_s * 1e3)
        } else {
            String::new()
        };
        readout
            + &format!(
                "image_width: {w}\nimage_height: {h}\ncamera_name: {name}\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [{fx:?}, 0, {cx:?}, 0, {fy:?}, {cy:?}, 0, 0, 1]\ndistortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [{k1:?}, {k2:?}, {p1:?}, {p2:?}, {k3:?}]\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\nprojection_matrix:\n  rows: 3\n  cols: 4\n  data: [{fx:?}, 0, {cx:?}, 0, 0, {fy:?}, {cy:?}, 0, 0, 0, 1, 0]\n",
                w = k.width_px,
                h = k.height_px,
                fx = k.fx_px,
                fy = k.fy_px,
                cx = k.cx_px,
                cy = k.cy_px,
                k1 = d.k1,
                k2 = d.k2,
                p1 = d.p1,
                p2 = d.p2,
                k3 = d.k3,
            )
    }
}
