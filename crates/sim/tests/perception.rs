//! The perception pipeline of `deckland-vision` on rendered frames, against the renderer's
//! exact ground truth: Lucas–Kanade endpoint errors, `W` over a flight with fast rotation (with
//! and without derotation, both estimators), `q` from the red square, and no false corner where
//! the square is cut by the image border.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail loudly on purpose"
)]

use deckland_core::{LEVEL_DECK_NORMAL_IN_WORLD, deck_normal_in_body};
use deckland_sim::camera::{
    CameraView, RenderSettings, Renderer, deck_point_at_pixel, frame_truth, project_deck_point,
};
use deckland_vision::camera::CameraMount;
use deckland_vision::features::{AnnulusGrid, SelectionParams, SelectionScratch, select_points};
use deckland_vision::flow::FlowEstimator;
use deckland_vision::image::{GrayImageRef, RgbImageRef, rgb_to_gray};
use deckland_vision::lk::{LkParams, LkScratch, TrackStatus, track};
use deckland_vision::perception::{
    DECK_REGION_HOLD_S, FrameContext, FrameMeasurement, Perception, PerceptionConfig,
};
use deckland_vision::pyramid::Pyramid;
use deckland_vision::target::TargetLayout;
use image::RgbImage;
use nalgebra::{Point2, UnitQuaternion, Vector2, Vector3};

mod common;
use common::camera;

/// Sensor noise on ([`NOISE`]); the sea held still so that every textured pixel moves as the
/// deck plane does (the sea's drift is an outlier test of its own).
/// Sensor noise of the test frames: σ = 0.4 % of full scale (about one grey level, a good 8-bit
/// camera). Lucas–Kanade's accuracy is noise-bound: at σ = 1 % the median endpoint error is
/// about 0.07 px.
const NOISE: f64 = 0.004;
fn renderer(sea_drift_mps: Vector2<f64>) -> Renderer {
    Renderer::new(
        camera(),
        CameraMount::default(),
        &TargetLayout::paper_default(),
        RenderSettings {
            noise_std: NOISE,
            sea_drift_mps,
            ..RenderSettings::default()
        },
    )
}

fn gray_pyramid(frame: &RgbImage) -> Pyramid {
    let mut gray = Vec::new();
    rgb_to_gray(
        &RgbImageRef {
            width: frame.width() as usize,
            height: frame.height() as usize,
            pixels: frame.as_raw(),
        },
        &mut gray,
    );
    let mut pyramid = Pyramid::default();
    pyramid.build(
        &GrayImageRef {
            width: frame.width() as usize,
            height: frame.height() as usize,
            pixels: &gray,
        },
        3,
    );
    pyramid
}

fn level_view(position: Vector3<f64>, world_from_body: UnitQuaternion<f64>) -> CameraView {
    CameraView {
        world_from_body,
        body_position_in_world_m: position,
        deck_position_in_world_m: Vector3::zeros(),
        world_from_deck: deckland_vessel::level_deck(0.3),
        time_s: 0.0,
    }
}

/// One 640×480 frame through the pipeline, with the IMU's attitude and mean gyro.
fn process(
    perception: &mut Perception,
    frame: &RgbImage,
    t: f64,
    world_from_body: UnitQuaternion<f64>,
    gyro_mean_in_body_radps: Vector3<f64>,
) -> FrameMeasurement {
    let imu = FrameContext {
        gyro_mean_in_body_radps,
        gyro_over_readout_in_body_radps: gyro_mean_in_body_radps,
        deck_normal_in_body: deck_normal_in_body(&world_from_body, &LEVEL_DECK_NORMAL_IN_WORLD),
    };
    let rgb = RgbImageRef {
        width: 640,
        height: 480,
        pixels: frame.as_raw(),
    };
    perception.process(&rgb, t, &imu).unwrap()
}

#[test]
fn lucas_kanade_tracks_rendered_deck_points_to_hundredths_of_a_pixel() {
    let model = camera();
    let mount = CameraMount::default();
    let renderer = renderer(Vector2::zeros());
    let attitude = UnitQuaternion::from_euler_angles(0.05, -0.08, 0.4);
    let start = level_view(Vector3::new(0.3, -0.2, -3.5), attitude);
    let mut before = RgbImage::new(1, 1);
    renderer.render_rgb(&[start], 0, &mut before);
    let pyramid_before = gray_pyramid(&before);
    let grid = AnnulusGrid::new(&model, &mount, 8, 12.0);
    let eta = attitude.inverse_transform_vector(&Vector3::z());
    let (mut points, mut scratch) = (Vec::new(), SelectionScratch::default());
    select_points(
        &SelectionParams::default(),
        &grid,
        &eta,
        None,
        &pyramid_before,
        &mut points,
        &mut scratch,
    );
    assert!(points.len() >= 250, "{} points", points.len());
    // 1 px of image motion near the centre ≈ height / f of translation.
    let metres_per_px = 3.5 / model.intrinsics().fx_px;
    let mut after = RgbImage::new(1, 1);
    for shift_px in [1.0, 3.0, 5.0, 6.2] {
        // Translation plus a little rotation (up to 10 px of flow overall).
        let moved = level_view(
            start.body_position_in_world_m
                + Vector3::new(0.6, 0.8, 0.0) * (shift_px * metres_per_px),
            attitude * UnitQuaternion::from_euler_angles(0.0, 0.0, 0.002 * shift_px),
        );
        renderer.render_rgb(&[moved], 1, &mut after);
        let pyramid_after = gray_pyramid(&after);
        let (mut tracked, mut status, mut lk) = (Vec::new(), Vec::new(), LkScratch::default());
        track(
            &LkParams::default(),
            &pyramid_before,
            &pyramid_after,
            &points,
            None,
            &mut tracked,
            &mut status,
            &mut lk,
        );
        let mut errors = Vec::new();
        let mut largest_motion: f64 = 0.0;
        for ((p, t), s) in points.iter().zip(&tracked).zip(&status) {
            let pixel = Point2::new(f64::from(p.x), f64::from(p.y));
            let deck_point = deck_point_at_pixel(&model, &mount, &start, &pixel).unwrap();
            let truth = project_deck_point(&model, &mount, &moved, &deck_point).unwrap();
            largest_motion = largest_motion.max((truth - pixel).norm());
            if *s == TrackStatus::Tracked {
                errors.push((Point2::new(f64::from(t.x), f64::from(t.y)) - truth).norm());
            }
        }
        let fraction = errors.len() as f64 / points.len() as f64;
        errors.sort_by(f64::total_cmp);
        let median = errors[errors.len() / 2];
        eprintln!(
            "LK, motion up to {largest_motion:.1} px: median endpoint error {median:.4} px, {:.1} % tracked, 95th percentile {:.3} px",
            100.0 * fraction,
            errors[errors.len() * 95 / 100]
        );
        assert!(median <= 0.05, "median {median} px at {shift_px} px");
        assert!(fraction >= 0.98, "{fraction} tracked at {shift_px} px");
    }
}

/// A flight 3.2–4.8 m above a level deck, swaying ±1 m, with body rates up to about 1 rad/s.
struct Flight;

impl Flight {
    fn position(t: f64) -> Vector3<f64> {
        Vector3::new(
            1.0 * (0.8 * t).sin(),
            0.8 * (0.6 * t + 0.5).sin(),
            -(4.0 + 0.8 * (0.5 * t).sin()),
        )
    }

    fn velocity(t: f64) -> Vector3<f64> {
        Vector3::new(
            0.8 * (0.8 * t).cos(),
            0.48 * (0.6 * t + 0.5).cos(),
            -0.4 * (0.5 * t).cos(),
        )
    }

    fn attitude(t: f64) -> UnitQuaternion<f64> {
        let tau = std::f64::consts::TAU;
        UnitQuaternion::from_euler_angles(
            0.09 * (tau * 0.9 * t).sin(),
            0.09 * (tau * 1.2 * t + 1.0).sin(),
            0.4 + 0.18 * (tau * 0.6 * t).sin(),
        )
    }

    /// W = Rᵀ(V − V_T)/d with a still deck at z = 0.
    fn w(t: f64) -> Vector3<f64> {
        Self::attitude(t).inverse_transform_vector(&Self::velocity(t)) / -Self::position(t).z
    }

    /// The gyro's mean rate over [t0, t1]: the rotation between the two attitudes.
    fn mean_gyro(t0: f64, t1: f64) -> Vector3<f64> {
        (Self::attitude(t0).inverse() * Self::attitude(t1)).scaled_axis() / (t1 - t0)
    }

    fn view(t: f64) -> CameraView {
        CameraView {
            world_from_body: Self::attitude(t),
            body_position_in_world_m: Self::position(t),
            deck_position_in_world_m: Vector3::zeros(),
            world_from_deck: deckland_vessel::level_deck(0.3),
            time_s: t,
        }
    }
}

const FPS: f64 = 30.0;
const FRAMES: usize = 75;

fn flight_frames(renderer: &Renderer) -> Vec<RgbImage> {
    (0..FRAMES)
        .map(|k| {
            let mut frame = RgbImage::new(1, 1);
            renderer.render_rgb(&[Flight::view(k as f64 / FPS)], k as u64, &mut frame);
            frame
        })
        .collect()
}

/// RMS error of W against the truth at each interval's midpoint, and the peak |W|.
fn w_error(frames: &[RgbImage], estimator: FlowEstimator, derotate: bool) -> (f64, f64) {
    let mut config = PerceptionConfig {
        estimator,
        derotate,
        ..PerceptionConfig::default()
    };
    // The integral has no outlier rejection of its own: bad tracks go by the forward–backward
    // check (the CLI does the same for `--estimator annulus`).
    if estimator == FlowEstimator::Annulus {
        config.lk.forward_backward_px = Some(0.1);
    }
    let mut perception = Perception::new(camera(), CameraMount::default(), config);
    let (mut sum, mut count, mut peak) = (0.0, 0, 0.0f64);
    for (k, frame) in frames.iter().enumerate() {
        let t = k as f64 / FPS;
        let m = process(
            &mut perception,
            frame,
            t,
            Flight::attitude(t),
            Flight::mean_gyro((t - 1.0 / FPS).max(0.0), t.max(1e-9)),
        );
        if k == 0 {
            assert!(m.w_in_body_per_s.is_err());
            continue;
        }
        let truth = Flight::w(t - 0.5 / FPS);
        let w = m.w_in_body_per_s.expect("W in every frame after the first");
        sum += (w - truth).norm_squared();
        count += 1;
        peak = peak.max(truth.norm());
    }
    ((sum / count as f64).sqrt(), peak)
}

#[test]
fn w_from_rendered_flight_needs_derotation_and_both_estimators_meet_five_percent() {
    let peak_rate = (1..200)
        .map(|k| Flight::mean_gyro(k as f64 * 0.01, k as f64 * 0.01 + 0.01).norm())
        .fold(0.0, f64::max);
    eprintln!("flight: peak body rate {peak_rate:.2} rad/s");
    assert!(
        peak_rate > 0.75 && peak_rate <= 1.05,
        "peak body rate {peak_rate} rad/s"
    );
    let frames = flight_frames(&renderer(Vector2::zeros()));
    for estimator in [FlowEstimator::WeightedLeastSquares, FlowEstimator::Annulus] {
        let (rms, peak) = w_error(&frames, estimator, true);
        let (rms_raw, _) = w_error(&frames, estimator, false);
        eprintln!(
            "W, {}: RMS error {rms:.4} 1/s = {:.2} % of peak |W| {peak:.3}; without derotation {rms_raw:.4} ({:.0}×)",
            estimator.name(),
            100.0 * rms / peak,
            rms_raw / rms
        );
        assert!(rms <= 0.05 * peak, "{estimator:?}: {rms} vs peak {peak}");
        assert!(
            rms_raw >= 5.0 * rms,
            "{estimator:?}: without derotation {rms_raw} vs {rms}"
        );
    }
}

#[test]
fn robust_w_ignores_the_drifting_sea() {
    // The sea drifts at 1.5 m/s: points on it are outliers for the deck's W.
    let frames = flight_frames(&renderer(Vector2::new(1.2, -0.9)));
    let (rms, peak) = w_error(&frames, FlowEstimator::WeightedLeastSquares, true);
    eprintln!(
        "W with a drifting sea, wls: RMS error {:.2} % of peak",
        100.0 * rms / peak
    );
    assert!(rms <= 0.05 * peak, "{rms} vs peak {peak}");
}

#[test]
fn q_from_the_red_square_is_within_half_a_percent() {
    let model = camera();
    let renderer = renderer(Vector2::zeros());
    let mut perception =
        Perception::new(model, CameraMount::default(), PerceptionConfig::default());
    let mut frame = RgbImage::new(1, 1);
    let (mut worst, mut checked) = (0.0f64, 0);
    for k in 0..FRAMES {
        let t = k as f64 / FPS;
        let view = Flight::view(t);
        renderer.render_rgb(&[view], k as u64, &mut frame);
        let m = process(
            &mut perception,
            &frame,
            t,
            Flight::attitude(t),
            Vector3::zeros(),
        );
        let truth_px = frame_truth(
            &model,
            &CameraMount::default(),
            &TargetLayout::paper_default(),
            &view,
        );
        let all_in_view = truth_px
            .landmarks_px
            .iter()
            .all(|p| p.is_some_and(|p| model.contains(&p)));
        if !all_in_view {
            continue;
        }
        assert_eq!(m.landmarks_seen, 4, "frame {k}");
        let q_true = Flight::attitude(t).inverse_transform_vector(&-Flight::position(t))
            / -Flight::position(t).z;
        let q = m.q_in_body.unwrap();
        let error = (q - q_true).norm() / q_true.norm();
        worst = worst.max(error);
        checked += 1;
    }
    eprintln!(
        "q: worst error {:.3} % of |q| over {checked} frames",
        100.0 * worst
    );
    assert!(
        checked >= FRAMES / 2,
        "{checked} frames with the whole square"
    );
    assert!(worst <= 0.005, "worst q error {worst}");
}

#[test]
fn a_square_cut_by_the_border_gives_no_false_corner() {
    let model = camera();
    let mount = CameraMount::default();
    let renderer = renderer(Vector2::zeros());
    let mut perception = Perception::new(model, mount, PerceptionConfig::default());
    let mut frame = RgbImage::new(1, 1);
    let (mut reported, mut partial_frames, mut worst) = (0, 0, 0.0f64);
    // The body slides sideways at 2 m so that the square crosses the image's left and top edges.
    for k in 0..40 {
        let offset = -1.2 - 0.06 * k as f64;
        let attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3);
        let view = level_view(Vector3::new(0.5 * offset, offset, -2.0), attitude);
        renderer.render_rgb(&[view], k, &mut frame);
        let m = process(
            &mut perception,
            &frame,
            k as f64 / FPS,
            attitude,
            Vector3::zeros(),
        );
        let truth = frame_truth(&model, &mount, &TargetLayout::paper_default(), &view);
        let inside: Vec<Point2<f64>> = truth
            .landmarks_px
            .iter()
            .flatten()
            .filter(|p| model.contains(p))
            .copied()
            .collect();
        if inside.len() < 4 {
            partial_frames += 1;
        }
        for corner in m.corners_px.iter().flatten() {
            let nearest = inside
                .iter()
                .map(|t| (t - corner).norm())
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(nearest);
            // A false corner would be far from every true one: the edges near the image
            // border, where the lens bends them most, still fit to a fraction of a pixel.
            assert!(
                nearest < 1.5,
                "frame {k}: corner {corner:?} is {nearest} px from any true corner in view"
            );
            reported += 1;
        }
    }
    eprintln!(
        "border crossing: {partial_frames} frames with the square cut, {reported} corners reported, none false, worst {worst:.3} px from the truth"
    );
    assert!(
        partial_frames >= 10 && reported > 0,
        "{partial_frames} {reported}"
    );
}

/// The worst relative errors of q and of the height from the square's size, and the corners
/// seen, over level views of the square from `heights` (each view slightly turned and offset by
/// `pose(k, height)`, keeping the square in view).
#[allow(clippy::print_stderr, reason = "the test prints what it measured")]
fn square_at_heights(
    heights: &[f64],
    pose: impl Fn(usize, f64) -> (UnitQuaternion<f64>, Vector3<f64>),
) -> (f64, f64, usize) {
    let model = camera();
    let renderer = renderer(Vector2::zeros());
    let mut perception =
        Perception::new(model, CameraMount::default(), PerceptionConfig::default());
    let mut frame = RgbImage::new(1, 1);
    let (mut worst, mut worst_height, mut seen) = (0.0f64, 0.0f64, 0);
    for (k, &height) in heights.iter().enumerate() {
        let (attitude, position) = pose(k, height);
        let view = level_view(position, attitude);
        renderer.render_rgb(&[view], k as u64, &mut frame);
        let m = process(
            &mut perception,
            &frame,
            k as f64,
            attitude,
            Vector3::zeros(),
        );
        let truth = frame_truth(
            &model,
            &CameraMount::default(),
            &TargetLayout::paper_default(),
            &view,
        );
        assert!(
            truth
                .landmarks_px
                .iter()
                .all(|p| p.is_some_and(|p| model.contains(&p)))
        );
        eprintln!("at {height} m: {} corners", m.landmarks_seen);
        seen += m.landmarks_seen;
        let q_true = attitude.inverse_transform_vector(&-position) / height;
        let error = (m.q_in_body.unwrap() - q_true).norm() / q_true.norm();
        worst = worst.max(error);
        // The deck is level and the square's corners are at the target's centre height.
        let height_error = (m.height_m.unwrap() - height).abs() / height;
        worst_height = worst_height.max(height_error);
    }
    (worst, worst_height, seen)
}

#[test]
fn q_at_close_range_where_the_lens_bows_the_square() {
    // 0.85–2 m up the square spans 160–380 px, and the barrel lens bows its sides by up to
    // ~6 px: the detector judges, groups and intersects them in ideal pixels.
    let heights = [0.85, 0.95, 1.05, 1.2, 1.35, 1.5, 1.7, 2.0];
    let (worst, worst_height, seen) = square_at_heights(&heights, |k, height| {
        // Closer in, less yaw and offset, so that the whole square stays in view.
        let reach = height - 0.85;
        (
            UnitQuaternion::from_euler_angles(0.02, -0.03, 0.02 + 0.25 * reach + 0.03 * k as f64),
            Vector3::new(0.02 + 0.04 * reach, -0.02 - 0.06 * reach, -height),
        )
    });
    eprintln!(
        "q at 0.85–2 m: worst error {:.3} % of |q|, height {:.3} %, {seen} of {} corners",
        100.0 * worst,
        100.0 * worst_height,
        4 * heights.len()
    );
    assert!(worst <= 0.005, "worst q error {worst}");
    assert!(worst_height <= 0.005, "worst height error {worst_height}");
    assert!(seen >= 4 * heights.len() - 2, "{seen} corners");
}

#[test]
fn q_from_far_where_the_tags_crowd_the_square_edges() {
    // 6–10 m up the square spans 32–53 px and its red band outside the tags 3–6 px: the side
    // windows narrow to fit it.
    let heights = [6.0, 7.0, 8.0, 9.0, 10.0];
    let (worst, worst_height, seen) = square_at_heights(&heights, |k, height| {
        (
            UnitQuaternion::from_euler_angles(0.03, -0.02, 0.3 + 0.4 * k as f64),
            Vector3::new(0.8 - 0.3 * k as f64, -0.5 + 0.2 * k as f64, -height),
        )
    });
    eprintln!(
        "q at 6–10 m: worst error {:.3} % of |q|, height {:.3} %, {seen} of {} corners",
        100.0 * worst,
        100.0 * worst_height,
        4 * heights.len()
    );
    assert!(worst <= 0.005, "worst q error {worst}");
    assert!(worst_height <= 0.01, "worst height error {worst_height}");
    assert!(seen >= 4 * heights.len() - 2, "{seen} corners");
}

#[test]
fn the_pipeline_gives_the_same_measurements_on_one_thread_and_on_two() {
    // Its two stages run tasks in parallel (square ∥ pyramid, two halves of the points): the
    // measurements must not depend on how many threads there are.
    let renderer = renderer(Vector2::zeros());
    let frames: Vec<RgbImage> = flight_frames(&renderer).into_iter().take(6).collect();
    let measure = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut perception = Perception::new(
                camera(),
                CameraMount::default(),
                PerceptionConfig::default(),
            );
            frames
                .iter()
                .enumerate()
                .map(|(k, frame)| {
                    let t = k as f64 / FPS;
                    let m = process(
                        &mut perception,
                        frame,
                        t,
                        Flight::attitude(t),
                        Vector3::zeros(),
                    );
                    let tracks: Vec<_> = perception.tracks().collect();
                    (m, tracks)
                })
                .collect::<Vec<_>>()
        })
    };
    let (one, two) = (measure(1), measure(2));
    assert!(one.iter().skip(1).all(|(m, _)| m.w_in_body_per_s.is_ok()));
    assert_eq!(one, two);
}

/// A pass 4 m over the deck across it at 1.5 m/s, toward its edge 3 m from the target: the
/// target leaves the view at about 1.3 s, and then the view is mostly the sea beyond the edge,
/// drifting at 3 m/s along the deck.
struct Pass;

impl Pass {
    const VELOCITY: Vector3<f64> = Vector3::new(0.0, 1.5, 0.0);
    fn position(t: f64) -> Vector3<f64> {
        Vector3::new(0.2, 2.5, -4.0) + Self::VELOCITY * t
    }
    fn attitude(t: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_euler_angles(0.03 * (2.0 * t).sin(), 0.02, 0.05 * t)
    }
}

/// The flow from frames where the target is out of view, with the deck region carried or
/// without one (the annulus): `(frame, measured W, true W)` from 1.0 s on.
fn w_after_the_target_leaves(
    deck_flow_radius_m: Option<f64>,
) -> Vec<(usize, FrameMeasurement, Vector3<f64>)> {
    let renderer = renderer(Vector2::new(3.0, 0.0));
    let config = PerceptionConfig {
        deck_flow_radius_m,
        ..PerceptionConfig::default()
    };
    let mut perception = Perception::new(camera(), CameraMount::default(), config);
    let mut out = Vec::new();
    let mut frame = RgbImage::new(1, 1);
    for k in 0..80 {
        let t = k as f64 / FPS;
        let view = CameraView {
            world_from_body: Pass::attitude(t),
            body_position_in_world_m: Pass::position(t),
            deck_position_in_world_m: Vector3::zeros(),
            world_from_deck: deckland_vessel::level_deck(0.0),
            time_s: t,
        };
        renderer.render_rgb(&[view], k as u64, &mut frame);
        let previous_t = (t - 1.0 / FPS).max(0.0);
        let gyro = if k == 0 {
            Vector3::zeros()
        } else {
            (Pass::attitude(previous_t).inverse() * Pass::attitude(t)).scaled_axis() * FPS
        };
        let m = process(&mut perception, &frame, t, Pass::attitude(t), gyro);
        let mid = t - 0.5 / FPS;
        let truth =
            Pass::attitude(mid).inverse_transform_vector(&Pass::VELOCITY) / -Pass::position(mid).z;
        if t >= 1.0 {
            out.push((k, m, truth));
        }
    }
    out
}

#[test]
fn the_flow_stays_on_the_deck_while_the_target_is_out_of_view_then_returns_to_the_annulus() {
    let carried = w_after_the_target_leaves(Some(2.7));
    let lost: Vec<_> = carried
        .iter()
        .filter(|(_, m, _)| m.q_in_body.is_err())
        .collect();
    let first_lost = lost.first().expect("the target leaves the view").0;
    let in_hold: Vec<_> = lost
        .iter()
        .filter(|(k, _, _)| (*k as f64 - first_lost as f64) / FPS < 0.9)
        .collect();
    assert!(in_hold.len() >= 20, "{} frames in the hold", in_hold.len());
    let rms = |rows: &[&&(usize, FrameMeasurement, Vector3<f64>)]| {
        let sum: f64 = rows
            .iter()
            .map(|(_, m, truth)| (m.w_in_body_per_s.unwrap() - truth).norm_squared())
            .sum();
        (sum / rows.len() as f64).sqrt()
    };
    let carried_rms = rms(&in_hold);
    // The same frames on the annulus: the view is half sea, drifting at 0.75 1/s.
    let annulus = w_after_the_target_leaves(None);
    let same: Vec<_> = annulus
        .iter()
        .filter(|(k, m, _)| in_hold.iter().any(|(j, _, _)| j == k) && m.w_in_body_per_s.is_ok())
        .collect();
    let annulus_rms = rms(&same.iter().collect::<Vec<_>>());
    eprintln!(
        "W with the target out of view, {} frames: carried deck region RMS error {carried_rms:.4} 1/s, annulus {annulus_rms:.4} 1/s (|W| 0.3)",
        in_hold.len()
    );
    assert!(carried_rms < 0.015, "{carried_rms}");
    assert!(
        annulus_rms > 5.0 * carried_rms,
        "{annulus_rms} vs {carried_rms}"
    );
    // Past the hold the region is given up and the annulus's points come back, the sea's
    // among them: the flow is the annulus's again.
    let (last_k, last, _) = carried.last().unwrap();
    assert!(
        (*last_k - first_lost) as f64 / FPS > DECK_REGION_HOLD_S + 0.1,
        "the pass ends too soon to leave the hold"
    );
    let (_, on_annulus, _) = annulus.iter().find(|(k, _, _)| k == last_k).unwrap();
    let gap = (last.w_in_body_per_s.unwrap() - on_annulus.w_in_body_per_s.unwrap()).norm();
    assert!(gap < 0.02, "{gap}");
}
