//! The camera over a ship's deck: the deck rolled and pitched, the sea drawn at its own level a
//! freeboard below, and the target's features measured against the exact ground truth.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail loudly on purpose"
)]

use deckland_core::{LEVEL_DECK_NORMAL_IN_WORLD, deck_normal_in_body};
use deckland_ibvs::{RelativePose, VisualMeasurement};
use deckland_sim::camera::{CameraView, RenderSettings, Renderer, SeaSurface, frame_truth};
use deckland_vision::camera::CameraMount;
use deckland_vision::image::RgbImageRef;
use deckland_vision::perception::{DeckNormalSource, FrameContext, Perception, PerceptionConfig};
use deckland_vision::target::TargetLayout;
use image::RgbImage;
use nalgebra::{UnitQuaternion, Vector2, Vector3};

mod common;
use common::camera;

/// The pad 2 m above the sea, as on the patrol boat.
const FREEBOARD_M: f64 = 2.0;

fn renderer(sea: SeaSurface) -> Renderer {
    Renderer::new(
        camera(),
        CameraMount::default(),
        &TargetLayout::paper_default(),
        RenderSettings {
            noise_std: 0.004,
            sea_drift_mps: Vector2::zeros(),
            sea,
            ..RenderSettings::default()
        },
    )
}

fn deck_attitude(roll_deg: f64, pitch_deg: f64) -> UnitQuaternion<f64> {
    deckland_vessel::level_deck(0.3)
        * UnitQuaternion::from_euler_angles(roll_deg.to_radians(), pitch_deg.to_radians(), 0.0)
}

/// The paper's features from the true relative pose of `view` (the deck still).
fn true_features(view: &CameraView) -> VisualMeasurement {
    let pose = RelativePose {
        time_ns: 0,
        world_from_body: view.world_from_body,
        vehicle_position_in_world_m: view.body_position_in_world_m,
        vehicle_velocity_in_world_mps: Vector3::zeros(),
        deck_position_in_world_m: view.deck_position_in_world_m,
        deck_velocity_in_world_mps: Vector3::zeros(),
        world_from_deck: view.world_from_deck,
    };
    VisualMeasurement::from_relative_pose(
        &pose,
        &TargetLayout::paper_default().landmarks_in_deck_m(),
    )
    .unwrap()
}

/// Views of the square from 2–6 m over decks rolled and pitched by ±10°, each with the vehicle
/// tilted and turned a little: (view, roll, pitch).
fn tilted_views() -> Vec<(CameraView, f64, f64)> {
    let mut views = Vec::new();
    for (k, &(roll, pitch)) in [
        (10.0, 0.0),
        (0.0, 10.0),
        (10.0, 10.0),
        (-10.0, 10.0),
        (10.0, -10.0),
    ]
    .iter()
    .enumerate()
    {
        for (j, &height) in [2.0, 4.0, 6.0].iter().enumerate() {
            let i = (3 * k + j) as f64;
            views.push((
                CameraView {
                    world_from_body: UnitQuaternion::from_euler_angles(
                        0.04 * (i * 0.7).sin(),
                        -0.05 * (i * 1.3).cos(),
                        0.2 + 0.3 * i,
                    ),
                    body_position_in_world_m: Vector3::new(
                        0.1 * height * (i * 0.9).sin(),
                        0.1 * height * (i * 1.7).cos(),
                        -FREEBOARD_M - height,
                    ),
                    deck_position_in_world_m: Vector3::new(0.0, 0.0, -FREEBOARD_M),
                    world_from_deck: deck_attitude(roll, pitch),
                    time_s: i,
                },
                roll,
                pitch,
            ));
        }
    }
    views
}

/// The worst relative error of q over the tilted views, with η from `eta` (view → η in body).
#[allow(clippy::print_stderr, reason = "the test prints what it measured")]
fn worst_q_error(eta: impl Fn(&CameraView) -> Vector3<f64>, label: &str) -> f64 {
    worst_errors(eta, DeckNormalSource::Attitude, label).0
}

/// The worst relative error of q and the worst angle of the η used (rad) over the tilted
/// views, with η from `eta` and the pipeline's `source`.
#[allow(clippy::print_stderr, reason = "the test prints what it measured")]
fn worst_errors(
    eta: impl Fn(&CameraView) -> Vector3<f64>,
    source: DeckNormalSource,
    label: &str,
) -> (f64, f64) {
    let model = camera();
    let renderer = renderer(SeaSurface::Level { down_m: 0.0 });
    let config = PerceptionConfig {
        deck_normal: source,
        ..PerceptionConfig::default()
    };
    let mut perception = Perception::new(model, CameraMount::default(), config);
    let mut worst_eta = 0.0f64;
    let mut frame = RgbImage::new(1, 1);
    let mut worst = 0.0f64;
    for (k, (view, roll, pitch)) in tilted_views().iter().enumerate() {
        renderer.render_rgb(&[*view], k as u64, &mut frame);
        let truth = frame_truth(
            &model,
            &CameraMount::default(),
            &TargetLayout::paper_default(),
            view,
        );
        assert!(
            truth
                .landmarks_px
                .iter()
                .all(|p| p.is_some_and(|p| model.contains(&p))),
            "view {k}: the square leaves the frame"
        );
        perception.reset();
        let m = perception
            .process(
                &RgbImageRef {
                    width: 640,
                    height: 480,
                    pixels: frame.as_raw(),
                },
                k as f64,
                &FrameContext {
                    gyro_mean_in_body_radps: Vector3::zeros(),
                    gyro_over_readout_in_body_radps: Vector3::zeros(),
                    deck_normal_in_body: eta(view),
                },
            )
            .unwrap();
        assert_eq!(m.landmarks_seen, 4, "view {k}");
        let q_true = true_features(view).centroid_q;
        let error = (m.q_in_body.unwrap() - q_true).norm() / q_true.norm();
        let eta_error = m
            .eta_in_body
            .angle(&true_features(view).deck_normal_in_body);
        eprintln!(
            "{label}: deck roll {roll:+}°, pitch {pitch:+}°, {:.0} m up: q error {:.3} % of |q|, \
             η off by {:.2}°",
            true_features(view).height_m.unwrap(),
            100.0 * error,
            eta_error.to_degrees()
        );
        worst = worst.max(error);
        worst_eta = worst_eta.max(eta_error);
    }
    (worst, worst_eta)
}

#[test]
fn q_on_a_deck_rolled_and_pitched_ten_degrees_is_within_half_a_percent() {
    let worst = worst_q_error(
        |view| true_features(view).deck_normal_in_body.into_inner(),
        "true η",
    );
    assert!(worst <= 0.005, "worst q error {worst}");
}

#[test]
fn the_level_deck_assumption_misreads_q_on_a_tilted_deck() {
    // η = Rᵀe3 from the attitude alone: the paper's assumption of a level platform.
    let worst = worst_q_error(
        |view| deck_normal_in_body(&view.world_from_body, &LEVEL_DECK_NORMAL_IN_WORLD),
        "η = Rᵀe3",
    );
    // With the square near the middle of the frame a 10° tilt misreads q by a few per cent of
    // |q| (|q| ≥ 1: its component along η is 1), ten times the tolerance above.
    assert!(worst > 0.02, "worst q error {worst}");
}

#[test]
fn the_deck_normal_from_the_image_recovers_most_of_the_tilt() {
    let attitude_eta =
        |view: &CameraView| deck_normal_in_body(&view.world_from_body, &LEVEL_DECK_NORMAL_IN_WORLD);
    let (q_level, eta_level) = worst_errors(attitude_eta, DeckNormalSource::Attitude, "η = Rᵀe3");
    let (q_image, eta_image) = worst_errors(attitude_eta, DeckNormalSource::IMAGE, "η fused");
    // Up to 14° of tilt (10° roll and 10° pitch) with the attitude alone; fused with the
    // square's plane, η is within 0.3° at 2 m and about 2° at 6 m (the corners are good to
    // 0.04–0.06 px here, the option assumes 0.1), and q is several times better.
    assert!(eta_level > 9f64.to_radians(), "{eta_level}");
    assert!(eta_image < 3f64.to_radians(), "{eta_image} vs {eta_level}");
    assert!(q_image < 0.3 * q_level, "{q_image} vs {q_level}");
}

#[test]
fn the_sea_stays_at_sea_level_while_the_deck_heaves() {
    // The camera holds still while the deck heaves 1 m: drawn at sea level, the water far
    // from the deck looks the same; painted in the deck's plane, it would move with it.
    let view = |deck_down_m: f64| CameraView {
        world_from_body: UnitQuaternion::from_euler_angles(0.0, 0.5, 0.0),
        body_position_in_world_m: Vector3::new(0.0, 0.0, -8.0),
        deck_position_in_world_m: Vector3::new(0.0, 0.0, deck_down_m),
        world_from_deck: deckland_vessel::level_deck(0.0),
        time_s: 0.0,
    };
    let differing_rows = |sea: SeaSurface| {
        let renderer = Renderer::new(
            camera(),
            CameraMount::default(),
            &TargetLayout::paper_default(),
            RenderSettings {
                sea,
                sea_drift_mps: Vector2::zeros(),
                ..RenderSettings::default()
            },
        );
        let (mut low, mut high) = (RgbImage::new(1, 1), RgbImage::new(1, 1));
        renderer.render_rgb(&[view(-2.0)], 0, &mut low);
        renderer.render_rgb(&[view(-3.0)], 0, &mut high);
        // Pitched 0.5 rad nose up, the top rows of the frame look over the deck at the sea.
        (0..60)
            .filter(|&v| (0..640).any(|u| low.get_pixel(u, v) != high.get_pixel(u, v)))
            .count()
    };
    assert_eq!(differing_rows(SeaSurface::Level { down_m: 0.0 }), 0);
    assert!(differing_rows(SeaSurface::DeckPlane) > 30);
}

#[test]
fn the_deck_hides_the_sea_behind_it_and_the_sea_shows_past_its_edge() {
    // Straight down from 4 m over a 10°-rolled deck: the centre pixel is deck (grey), a corner
    // pixel beyond the deck's edge is sea (blue).
    let renderer = renderer(SeaSurface::Level { down_m: 0.0 });
    let view = CameraView {
        world_from_body: UnitQuaternion::identity(),
        body_position_in_world_m: Vector3::new(0.0, 0.0, -FREEBOARD_M - 12.0),
        deck_position_in_world_m: Vector3::new(0.0, 0.0, -FREEBOARD_M),
        world_from_deck: deck_attitude(10.0, 0.0),
        time_s: 0.0,
    };
    let mut frame = RgbImage::new(1, 1);
    renderer.render_rgb(&[view], 0, &mut frame);
    let [r, _, b] = frame.get_pixel(380, 130).0.map(i32::from);
    assert!((r - b).abs() < 40, "deck {r} {b}");
    let [r, _, b] = frame.get_pixel(5, 5).0.map(i32::from);
    assert!(b > r + 40, "sea {r} {b}");
}

/// How many pixels of `frame` have the colour `is`.
fn pixels_where(frame: &RgbImage, is: impl Fn([i32; 3]) -> bool) -> usize {
    frame.pixels().filter(|p| is(p.0.map(i32::from))).count()
}

#[test]
fn a_pad_that_dips_below_the_mean_sea_level_is_still_seen_and_not_the_water() {
    // The stern's heave and pitch take the pad 0.5 m below the flat sea's mean level; the
    // camera 1.1 m over it still sees the pad (grey and red), not the water.
    let renderer = renderer(SeaSurface::Level { down_m: 0.0 });
    let view = CameraView {
        world_from_body: UnitQuaternion::identity(),
        body_position_in_world_m: Vector3::new(0.0, 0.0, 0.5 - 1.1),
        deck_position_in_world_m: Vector3::new(0.0, 0.0, 0.5),
        world_from_deck: deck_attitude(3.0, -4.0),
        time_s: 0.0,
    };
    let mut frame = RgbImage::new(1, 1);
    renderer.render_rgb(&[view], 0, &mut frame);
    let blue = pixels_where(&frame, |[r, _, b]| b > r + 40);
    assert_eq!(blue, 0, "{blue} pixels of water over the pad");
    // 1.1 m up, the 1 m square fills much of the view.
    let red = pixels_where(&frame, |[r, g, _]| r > g + 80);
    assert!(red > 640 * 480 / 8, "{red} red pixels");
    // Over a pad above the sea the same view is unchanged where the pad is.
    let above = CameraView {
        body_position_in_world_m: Vector3::new(0.0, 0.0, -2.0 - 1.1),
        deck_position_in_world_m: Vector3::new(0.0, 0.0, -2.0),
        ..view
    };
    let mut reference = RgbImage::new(1, 1);
    renderer.render_rgb(&[above], 0, &mut reference);
    let centre = |f: &RgbImage| f.get_pixel(320, 240).0;
    assert_eq!(centre(&frame), centre(&reference));
}

/// Below the height where the red square fits the view, η from the image comes from the
/// markers' corners (each marker is a square too): on decks rolled and pitched by 10°, from
/// 0.4 to 0.7 m, the fused η is within a degree where the attitude's is off by the tilt.
#[test]
#[allow(clippy::print_stderr, reason = "the test prints what it measured")]
fn near_the_deck_the_markers_give_the_deck_normal() {
    let model = camera();
    let renderer = renderer(SeaSurface::Level { down_m: 0.0 });
    let mut perception = Perception::new(
        model,
        CameraMount::default(),
        PerceptionConfig {
            deck_normal: DeckNormalSource::IMAGE,
            markers: true,
            ..PerceptionConfig::default()
        },
    );
    let mut frame = RgbImage::new(1, 1);
    let (mut worst_image, mut least_attitude) = (0.0f64, f64::INFINITY);
    let mut k = 0;
    for &(roll, pitch) in &[(10.0, 0.0), (0.0, 10.0), (10.0, 10.0), (-10.0, 10.0)] {
        for height in [0.4, 0.55, 0.7] {
            k += 1;
            let i = k as f64;
            let view = CameraView {
                world_from_body: UnitQuaternion::from_euler_angles(
                    0.03 * (i * 0.7).sin(),
                    -0.04 * (i * 1.3).cos(),
                    0.3 * i,
                ),
                body_position_in_world_m: Vector3::new(0.05, -0.03, -FREEBOARD_M - height),
                deck_position_in_world_m: Vector3::new(0.0, 0.0, -FREEBOARD_M),
                world_from_deck: deck_attitude(roll, pitch),
                time_s: i,
            };
            renderer.render_rgb(&[view], k, &mut frame);
            let attitude_eta =
                deck_normal_in_body(&view.world_from_body, &LEVEL_DECK_NORMAL_IN_WORLD);
            perception.reset();
            let m = perception
                .process(
                    &RgbImageRef {
                        width: 640,
                        height: 480,
                        pixels: frame.as_raw(),
                    },
                    i,
                    &FrameContext {
                        gyro_mean_in_body_radps: Vector3::zeros(),
                        gyro_over_readout_in_body_radps: Vector3::zeros(),
                        deck_normal_in_body: attitude_eta,
                    },
                )
                .unwrap();
            assert!(m.landmarks_seen < 4, "the square is whole at {height} m");
            assert!(m.markers_seen > 0, "no marker at {height} m");
            let truth = true_features(&view).deck_normal_in_body;
            let image_error = m.eta_in_body.angle(&truth);
            let attitude_error = attitude_eta.angle(&truth);
            eprintln!(
                "deck roll {roll:+}°, pitch {pitch:+}°, {height} m up, {} markers: η from the \
                 image off by {:.2}°, the attitude's by {:.2}°",
                m.markers_seen,
                image_error.to_degrees(),
                attitude_error.to_degrees()
            );
            worst_image = worst_image.max(image_error);
            least_attitude = least_attitude.min(attitude_error);
        }
    }
    assert!(least_attitude > 9f64.to_radians(), "{least_attitude}");
    assert!(worst_image < 1f64.to_radians(), "{worst_image}");
}
