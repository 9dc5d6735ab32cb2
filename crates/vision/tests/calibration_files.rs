//! Calibration files written by OpenCV 5 (and the same file with OpenCV 4's `%YAML:1.0` header
//! line) and by ROS load to the same camera, the camera agrees with OpenCV's own projection and
//! undistortion, and malformed files name the field. The tag patterns agree with OpenCV's
//! images of the same AprilTag 36h11 markers.
//!
//! The reference numbers come from `tests/data/generate_opencv_fixtures.py` (OpenCV 5.1 from
//! PyPI); they are committed so the tests need neither Python nor OpenCV.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail loudly on purpose"
)]

use deckland_vision::VisionError;
use deckland_vision::camera::{BrownConrady, CameraCalibration, CameraModel};
use nalgebra::{Point2, Vector3};

fn data(name: &str) -> String {
    std::fs::read_to_string(format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

fn reference_model() -> CameraModel {
    CameraCalibration::from_camera_info_yaml(&data("opencv_calibration.yaml"))
        .unwrap()
        .model()
        .unwrap()
}

#[test]
fn opencv_4_opencv_5_and_ros_files_describe_the_same_camera() {
    let opencv5 =
        CameraCalibration::from_camera_info_yaml(&data("opencv_calibration.yaml")).unwrap();
    let opencv4 =
        CameraCalibration::from_camera_info_yaml(&data("opencv4_calibration.yaml")).unwrap();
    let ros = CameraCalibration::from_camera_info_yaml(&data("ros_camera_info.yaml")).unwrap();
    assert_eq!(opencv5.intrinsics, opencv4.intrinsics);
    assert_eq!(opencv5.distortion, opencv4.distortion);
    // OpenCV writes 17 significant digits, the ROS file the short decimal: the same doubles.
    assert_eq!(opencv5.intrinsics, ros.intrinsics);
    assert_eq!(opencv5.distortion, ros.distortion);
    assert_eq!(ros.camera_name.as_deref(), Some("deck_camera"));
    assert_eq!(opencv5.intrinsics.width_px, 640);
    assert_eq!(
        opencv5.distortion,
        BrownConrady {
            k1: -0.28,
            k2: 0.093,
            p1: 0.0012,
            p2: -0.0007,
            k3: -0.014
        }
    );
}

fn reference() -> serde_json::Value {
    serde_json::from_str(&data("opencv_projections.json")).unwrap()
}

fn pairs(value: &serde_json::Value) -> Vec<Vec<f64>> {
    value
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            p.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

#[test]
fn projection_agrees_with_opencv_project_points() {
    let model = reference_model();
    let r = reference();
    let points = pairs(&r["points_in_camera_m"]);
    let expected = pairs(&r["projected_px"]);
    assert_eq!(points.len(), 60);
    let mut worst: f64 = 0.0;
    for (p, e) in points.iter().zip(&expected) {
        let pixel = model.project(&Vector3::new(p[0], p[1], p[2])).unwrap();
        worst = worst.max((pixel - Point2::new(e[0], e[1])).norm());
    }
    eprintln!("projectPoints: worst {worst:e} px");
    assert!(
        worst < 1e-9,
        "worst disagreement with cv2.projectPoints: {worst} px"
    );
}

#[test]
fn pixel_to_ray_agrees_with_opencv_undistort_points() {
    let model = reference_model();
    let r = reference();
    let pixels = pairs(&r["pixels_px"]);
    let expected = pairs(&r["undistorted_normalised"]);
    assert_eq!(pixels.len(), 63);
    let mut worst: f64 = 0.0;
    for (px, e) in pixels.iter().zip(&expected) {
        let ray = model.pixel_to_ray(&Point2::new(px[0], px[1])).unwrap();
        let normalised = ray.xy() / ray.z;
        worst = worst.max((normalised.x - e[0]).abs().max((normalised.y - e[1]).abs()));
    }
    eprintln!("undistortPoints: worst {worst:e}");
    // In normalised units; 1e-9 here is 5e-7 px.
    assert!(
        worst < 1e-9,
        "worst disagreement with cv2.undistortPoints: {worst}"
    );
}

fn error(text: &str) -> String {
    CameraCalibration::from_camera_info_yaml(text)
        .expect_err("must be rejected")
        .to_string()
}

const GOOD: &str = "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\n";

#[test]
fn a_minimal_file_without_distortion_loads() {
    let calibration = CameraCalibration::from_camera_info_yaml(GOOD).unwrap();
    assert!(calibration.distortion.is_none());
    assert_eq!(calibration.intrinsics.fx_px, 500.0);
}

#[test]
fn malformed_files_name_the_field() {
    let cases: Vec<(String, &str)> = vec![
        (GOOD.replace("image_width: 640\n", ""), "`image_width`"),
        (
            GOOD.replace("image_height: 480", "image_height: tall"),
            "`image_height`",
        ),
        (GOOD.replace("0, 0, 1]", "0, 1]"), "`camera_matrix.data`"),
        (
            GOOD.replace("500, 0, 320", "500, x, 320"),
            "`camera_matrix.data`",
        ),
        (
            GOOD.replace("500, 0, 320", "500, 2, 320"),
            "`camera_matrix.data`",
        ),
        (
            GOOD.replace("data: [500,", "data: [-500,"),
            "`camera_matrix.data`",
        ),
        (
            GOOD.replace("rows: 3", "rows: zero"),
            "`camera_matrix.rows`",
        ),
        (
            format!("{GOOD}distortion_model: equidistant\n"),
            "`distortion_model`",
        ),
        (
            format!(
                "{GOOD}distortion_coefficients:\n  rows: 1\n  cols: 8\n  data: [0.1, 0, 0, 0, 0, 0.2, 0, 0]\n"
            ),
            "`distortion_coefficients.data`",
        ),
        (
            format!("{GOOD}distortion_coefficients:\n  rows: 1\n  cols: 3\n  data: [0.1, 0, 0]\n"),
            "`distortion_coefficients.data`",
        ),
        ("- just\n- a list\n".to_string(), "`image_width`"),
        (
            format!("{GOOD}rolling_shutter_readout_ms: -3\n"),
            "`rolling_shutter_readout_ms`",
        ),
        (
            format!("{GOOD}rolling_shutter_readout_ms: fast\n"),
            "`rolling_shutter_readout_ms`",
        ),
    ];
    for (text, field) in cases {
        let e = error(&text);
        assert!(e.contains(field), "expected {field} in: {e}");
    }
}

#[test]
fn yaml_syntax_errors_give_the_line() {
    let text =
        "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1, 2\n";
    match CameraCalibration::from_camera_info_yaml(text) {
        Err(VisionError::CalibrationSyntax { line, .. }) => {
            assert!((3..=4).contains(&line), "line {line}")
        }
        other => panic!("expected a syntax error, got {other:?}"),
    }
}

#[test]
fn eight_coefficient_files_with_zero_extras_load() {
    let text = format!(
        "{GOOD}distortion_coefficients:\n  rows: 1\n  cols: 8\n  data: [0.1, -0.02, 0, 0, 0.003, 0, 0, 0]\n"
    );
    let calibration = CameraCalibration::from_camera_info_yaml(&text).unwrap();
    assert_eq!(calibration.distortion.k3, 0.003);
}

#[test]
fn tag36h11_patterns_match_opencvs_images_turned_half_a_turn() {
    use deckland_vision::target::tag36h11;
    let fixture: serde_json::Value =
        serde_json::from_str(&data("opencv_tag36h11_images.json")).unwrap();
    let tags = fixture["tags"].as_object().unwrap();
    assert_eq!(tags.len(), 5);
    for (id, rows) in tags {
        let pattern = tag36h11::pattern(id.parse().unwrap()).unwrap();
        let rows: Vec<&str> = rows
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r.as_str().unwrap())
            .collect();
        for (y, row) in pattern.iter().enumerate() {
            for (x, &white) in row.iter().enumerate() {
                // OpenCV draws the tags turned 180° from the AprilTag reference layout.
                let opencv = rows[9 - y].as_bytes()[9 - x] == b'1';
                assert_eq!(white, opencv, "tag {id}, cell ({x}, {y})");
            }
        }
    }
}

#[test]
fn written_camera_info_reads_back_to_the_same_calibration() {
    let original = CameraCalibration::from_camera_info_yaml(&data("ros_camera_info.yaml")).unwrap();
    let text = original.to_camera_info_yaml();
    let back = CameraCalibration::from_camera_info_yaml(&text).unwrap();
    assert_eq!(back, original, "{text}");
    assert_eq!(back.readout_s, 0.0, "no readout: a global shutter");
    // A rolling shutter's readout, deckland's own key, is kept (and read in milliseconds).
    let rolling = CameraCalibration {
        readout_s: 0.0183,
        ..original
    };
    let text = rolling.to_camera_info_yaml();
    assert!(text.contains("rolling_shutter_readout_ms: 18.3"), "{text}");
    let back = CameraCalibration::from_camera_info_yaml(&text).unwrap();
    assert!((back.readout_s - 0.0183).abs() < 1e-15);
    let integer = CameraCalibration::from_camera_info_yaml(&format!(
        "{GOOD}rolling_shutter_readout_ms: 20\n"
    ))
    .unwrap();
    assert_eq!(integer.readout_s, 0.02);
}
