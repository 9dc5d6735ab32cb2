//! The target's AprilTag markers in rendered frames against their ground truth: decoded, their
//! corners to a fraction of a pixel from 0.3 m to 2 m, no false detections, and `q` from the
//! markers continuous with `q` from the red square where both are seen.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail loudly on purpose"
)]

use deckland_sim::camera::{CameraView, RenderSettings, Renderer, project_deck_point};
use deckland_vision::camera::CameraMount;
use deckland_vision::centroid::{centroid_feature, centroid_from_landmarks};
use deckland_vision::image::RgbImageRef;
use deckland_vision::landmarks::{
    DetectedMarker, DetectedSquare, LandmarkConfig, LandmarkScratch, LensMap, MarkerConfig,
    MarkerScratch, detect_markers, detect_red_square_through,
};
use deckland_vision::target::{FiducialMarker, TargetLayout};
use image::RgbImage;
use nalgebra::{UnitQuaternion, Vector3};

mod common;
use common::camera;

/// A vehicle `height_m` above the deck, tilted by `tilt_deg` (roll and pitch) and yawed 17°
/// against a ship heading of 25°, its optical axis passing `offset_m` (north, east) from the
/// target centre.
fn view(height_m: f64, tilt_deg: f64, offset_m: (f64, f64)) -> CameraView {
    let tilt = tilt_deg.to_radians();
    let world_from_body =
        UnitQuaternion::from_euler_angles(0.6 * tilt, 0.8 * tilt, 17f64.to_radians());
    let axis = world_from_body * Vector3::z();
    let position =
        Vector3::new(offset_m.0, offset_m.1, -height_m) - axis.xy().push(0.0) * (height_m / axis.z);
    CameraView {
        world_from_body,
        body_position_in_world_m: position,
        deck_position_in_world_m: Vector3::zeros(),
        world_from_deck: deckland_vessel::level_deck(25f64.to_radians()),
        time_s: 0.0,
    }
}

fn render(v: &CameraView) -> RgbImage {
    let renderer = Renderer::new(
        camera(),
        CameraMount::default(),
        &TargetLayout::paper_default(),
        RenderSettings::default(),
    );
    let mut frame = RgbImage::new(0, 0);
    renderer.render_rgb(&[*v], 0, &mut frame);
    frame
}

/// The red square in `frame`, through the test camera's lens.
fn square_in(frame: &RgbImage) -> DetectedSquare {
    let model = camera();
    let image = RgbImageRef {
        width: frame.width() as usize,
        height: frame.height() as usize,
        pixels: frame.as_raw(),
    };
    detect_red_square_through(
        &image,
        &LandmarkConfig::default(),
        &mut LandmarkScratch::default(),
        Some(&model as &dyn LensMap),
    )
    .unwrap()
    .unwrap()
}

fn markers_in(frame: &RgbImage, markers: &[FiducialMarker]) -> Vec<DetectedMarker> {
    markers_searched_at(frame, markers, 1)
}

/// The markers found with the quadrilaterals searched at `1 / quad_decimation` resolution.
fn markers_searched_at(
    frame: &RgbImage,
    markers: &[FiducialMarker],
    quad_decimation: usize,
) -> Vec<DetectedMarker> {
    let model = camera();
    let image = RgbImageRef {
        width: frame.width() as usize,
        height: frame.height() as usize,
        pixels: frame.as_raw(),
    };
    let mut found = Vec::new();
    detect_markers(
        &image,
        markers,
        &MarkerConfig {
            quad_decimation,
            ..MarkerConfig::default()
        },
        Some(&model as &dyn LensMap),
        &mut MarkerScratch::default(),
        &mut found,
    );
    found
}

#[test]
fn marker_corners_are_within_a_third_of_a_pixel_from_0_3_to_2_m() {
    marker_corners_within_a_third_of_a_pixel(1, &[0.3, 0.45, 0.6, 0.8, 1.0, 1.3, 1.6, 2.0]);
}

/// The quadrilaterals found at half resolution (as the perception does for big tags, near the
/// deck) give corners as good: they are refined at full resolution.
#[test]
fn marker_corners_searched_at_half_resolution_are_within_a_third_of_a_pixel() {
    marker_corners_within_a_third_of_a_pixel(2, &[0.3, 0.45, 0.6, 0.8, 1.0, 1.3]);
}

#[allow(clippy::print_stderr, reason = "the tests report their figures")]
fn marker_corners_within_a_third_of_a_pixel(quad_decimation: usize, heights_m: &[f64]) {
    let model = camera();
    let layout = TargetLayout::paper_default();
    let mut worst_px: f64 = 0.0;
    let (mut corners, mut squared_sum) = (0usize, 0.0);
    for &height_m in heights_m {
        for (tilt_deg, offset_m) in [
            (0.0, (0.0, 0.0)),
            (8.0, (0.05, -0.04)),
            (15.0, (-0.06, 0.03)),
        ] {
            let v = view(height_m, tilt_deg, offset_m);
            let found = markers_searched_at(&render(&v), &layout.markers, quad_decimation);
            // The centre tag is in view at every height (its ring 0.3 m across).
            assert!(
                found.iter().any(|m| m.id == 4),
                "at {height_m} m, tilt {tilt_deg}°: {:?}",
                found.iter().map(|m| m.id).collect::<Vec<_>>()
            );
            if height_m >= 1.0 {
                assert_eq!(found.len(), 5, "all five tags in view at {height_m} m");
            }
            for marker in &found {
                assert_eq!(layout.markers[marker.index].id, marker.id);
                let truth = layout.markers[marker.index].corners_in_deck_m();
                for (corner, point) in marker.corners_px.iter().zip(&truth) {
                    let expected =
                        project_deck_point(&model, &CameraMount::default(), &v, point).unwrap();
                    let error = (corner - expected).norm();
                    worst_px = worst_px.max(error);
                    squared_sum += error * error;
                    corners += 1;
                    assert!(
                        error < 0.3,
                        "tag {} at {height_m} m, tilt {tilt_deg}°: corner {corner:?} is {error:.3} px from {expected:?}",
                        marker.id
                    );
                }
            }
        }
    }
    eprintln!(
        "marker corners at {}–{} m, quads at 1/{quad_decimation} resolution: {corners} corners, RMS {:.3} px, worst {worst_px:.3} px",
        heights_m[0],
        heights_m[heights_m.len() - 1],
        (squared_sum / corners as f64).sqrt()
    );
}

#[test]
fn no_marker_is_reported_that_is_not_there() {
    let layout = TargetLayout::paper_default();
    // Tags of other ids at the same places: the frame's tags must not pass for them.
    let others: Vec<FiducialMarker> = layout
        .markers
        .iter()
        .map(|m| FiducialMarker {
            id: m.id + 100,
            ..*m
        })
        .collect();
    let over_target = render(&view(1.0, 5.0, (0.0, 0.0)));
    assert!(markers_in(&over_target, &others).is_empty());
    // The deck 3 m away from the target, and the sea beyond its edge: no tags at all.
    for offset_m in [(3.0, 1.0), (0.0, 4.0)] {
        let away = render(&view(1.5, 5.0, offset_m));
        assert!(
            markers_in(&away, &layout.markers).is_empty(),
            "{offset_m:?}"
        );
    }
}

#[test]
fn q_from_the_markers_continues_q_from_the_square() {
    let model = camera();
    let mount = CameraMount::default();
    let layout = TargetLayout::paper_default();
    let mut worst: f64 = 0.0;
    for height_m in [1.3, 1.6, 2.0, 2.5] {
        let v = view(height_m, 6.0, (0.03, 0.02));
        let frame = render(&v);
        let square = square_in(&frame);
        assert_eq!(
            square.corners_seen(),
            4,
            "the square is whole at {height_m} m"
        );
        let eta = v.world_from_body.inverse_transform_vector(&Vector3::z());
        let from_square = centroid_feature(&model, &mount, &square.corners_px, &eta).unwrap();
        let landmarks: Vec<_> = markers_in(&frame, &layout.markers)
            .iter()
            .flat_map(|m| {
                let in_deck = layout.markers[m.index].corners_in_deck_m();
                m.corners_px
                    .into_iter()
                    .zip(in_deck)
                    .map(|(pixel, corner)| (pixel, corner.xy()))
                    .collect::<Vec<_>>()
            })
            .collect();
        assert!(landmarks.len() >= 4, "markers at {height_m} m");
        let (from_markers, marker_height_m) =
            centroid_from_landmarks(&model, &mount, &landmarks, &eta).unwrap();
        let relative = (from_markers - from_square).norm() / from_square.norm().max(0.05);
        worst = worst.max(relative);
        assert!(
            relative < 0.01,
            "at {height_m} m: q from the markers {from_markers:?}, from the square {from_square:?}"
        );
        let camera_height_m = -v.body_position_in_world_m.z;
        assert!(
            (marker_height_m - camera_height_m).abs() < 0.01 * camera_height_m,
            "height {marker_height_m} against {camera_height_m}"
        );
    }
    eprintln!(
        "q from the markers against q from the square at 1.3–2.5 m: worst {:.3} % of |q|",
        100.0 * worst
    );
}

/// From 4 to 7 m the square is 50 to 30 px across and the red band between its edge and its
/// tags' white borders a few pixels: all four corners are still found, within half a pixel.
/// (`vision_loop` has the patrol boat's hover, whose deck texture needed a lopsided window.)
#[test]
fn the_square_is_whole_from_far_where_its_red_band_is_a_few_pixels_wide() {
    let model = camera();
    let layout = TargetLayout::paper_default();
    let mut missed = Vec::new();
    let mut worst_px: f64 = 0.0;
    for height_m in [4.0, 4.5, 5.0, 5.5, 6.0, 6.5, 7.0] {
        for (tilt_deg, offset_m) in [(0.0, (0.0, 0.0)), (4.0, (0.1, -0.05)), (9.0, (-0.2, 0.1))] {
            let v = view(height_m, tilt_deg, offset_m);
            let frame = render(&v);
            let square = square_in(&frame);
            if square.corners_seen() < 4 {
                missed.push((height_m, tilt_deg, square.corners_seen()));
                continue;
            }
            let h = 0.5 * layout.square_side_m;
            let truths: Vec<_> = [(h, h), (h, -h), (-h, -h), (-h, h)]
                .iter()
                .map(|&(x, y)| {
                    project_deck_point(
                        &model,
                        &CameraMount::default(),
                        &v,
                        &Vector3::new(x, y, 0.0),
                    )
                    .unwrap()
                })
                .collect();
            for corner in square.corners_px.iter().flatten() {
                let nearest = truths
                    .iter()
                    .map(|t| (corner - t).norm())
                    .fold(f64::INFINITY, f64::min);
                worst_px = worst_px.max(nearest);
            }
        }
    }
    assert!(
        missed.is_empty(),
        "corners seen (height m, tilt °, corners): {missed:?}"
    );
    assert!(
        worst_px < 0.5,
        "worst corner {worst_px:.3} px from the truth"
    );
}
