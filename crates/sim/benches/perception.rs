//! Perception benchmarks on rendered 640 × 480 frames, one core: the whole per-frame pipeline
//! (grey conversion, pyramid, point selection, Lucas–Kanade on 300 points with 21 × 21 windows
//! and 3 levels, the red square, q, W) and its parts. Issue 4's target: the whole pipeline at
//! ≥ 1.5× the throughput of OpenCV's `calcOpticalFlowPyrLK` alone on the same frames, which
//! `tools/compare_lk_opencv.py` measures side by side on a landing's frames (OpenCV took about
//! 2.4–2.6 ms per frame here).
//!
//! Run with `cargo bench -p deckland-sim --bench perception`. The frames: 4 m above the deck,
//! tilted, moving 0.5 m/s and turning 0.6 rad/s, at 30 frames/s, with sensor noise.

#![allow(clippy::unwrap_used, reason = "benchmark harness")]

use deckland_core::{LEVEL_DECK_NORMAL_IN_WORLD, deck_normal_in_body};
use deckland_sim::camera::{CameraView, RenderSettings, Renderer};
use deckland_vision::camera::{BrownConrady, CameraModel, CameraMount, PinholeIntrinsics};
use deckland_vision::features::{AnnulusGrid, SelectionParams, SelectionScratch, select_points};
use deckland_vision::image::{GrayImageRef, RgbImageRef, rgb_to_gray};
use deckland_vision::landmarks::{LandmarkConfig, LandmarkScratch, detect_red_square};
use deckland_vision::lk::{LkParams, LkScratch, track};
use deckland_vision::perception::{FrameContext, Perception, PerceptionConfig};
use deckland_vision::pyramid::Pyramid;
use deckland_vision::target::TargetLayout;
use image::RgbImage;
use nalgebra::{UnitQuaternion, Vector3};

fn main() {
    divan::main();
}

fn camera() -> CameraModel {
    let k = PinholeIntrinsics::from_horizontal_fov(640, 480, 90f64.to_radians());
    CameraModel::new(
        k,
        BrownConrady {
            k1: -0.05,
            ..BrownConrady::none()
        },
    )
    .unwrap()
}

fn attitude(t: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(0.08, -0.1, 0.3 + 0.6 * t)
}

/// Two consecutive frames, 1/30 s apart.
fn frames() -> [RgbImage; 2] {
    frames_from(|t| Vector3::new(0.5 * t - 0.3, 0.2, -4.0))
}

/// Two consecutive frames, 1/30 s apart, from the vehicle's `position` at each.
fn frames_from(position: impl Fn(f64) -> Vector3<f64>) -> [RgbImage; 2] {
    let renderer = Renderer::new(
        camera(),
        CameraMount::default(),
        &TargetLayout::paper_default(),
        RenderSettings {
            noise_std: 0.005,
            ..RenderSettings::default()
        },
    );
    [0.0, 1.0 / 30.0].map(|t| {
        let view = CameraView {
            world_from_body: attitude(t),
            body_position_in_world_m: position(t),
            deck_position_in_world_m: Vector3::zeros(),
            world_from_deck: deckland_vessel::level_deck(0.3),
            time_s: t,
        };
        let mut frame = RgbImage::new(1, 1);
        renderer.render_rgb(&[view], 0, &mut frame);
        frame
    })
}

fn rgb(frame: &RgbImage) -> RgbImageRef<'_> {
    RgbImageRef {
        width: 640,
        height: 480,
        pixels: frame.as_raw(),
    }
}

/// Grey conversion and the 3-level pyramid of `frame`, into the buffers given.
fn build_pyramid(frame: &RgbImage, gray: &mut Vec<u8>, pyramid: &mut Pyramid) {
    rgb_to_gray(&rgb(frame), gray);
    pyramid.build(
        &GrayImageRef {
            width: 640,
            height: 480,
            pixels: gray,
        },
        3,
    );
}

fn pyramid(frame: &RgbImage) -> Pyramid {
    let (mut gray, mut p) = (Vec::new(), Pyramid::default());
    build_pyramid(frame, &mut gray, &mut p);
    p
}

/// What the IMU says at frame `k` of the two-frame sequences.
fn context(k: u64) -> FrameContext {
    FrameContext {
        gyro_mean_in_body_radps: Vector3::new(0.0, 0.0, 0.6),
        gyro_over_readout_in_body_radps: Vector3::new(0.0, 0.0, 0.6),
        deck_normal_in_body: deck_normal_in_body(
            &attitude((k % 2) as f64 / 30.0),
            &LEVEL_DECK_NORMAL_IN_WORLD,
        ),
    }
}

#[divan::bench]
fn whole_pipeline(bencher: divan::Bencher) {
    let frames = frames();
    let mut perception = Perception::new(
        camera(),
        CameraMount::default(),
        PerceptionConfig::default(),
    );
    let mut k = 0u64;
    bencher.bench_local(|| {
        k += 1;
        let t = k as f64 / 30.0;
        let imu = context(k);
        divan::black_box(
            perception
                .process(&rgb(&frames[(k % 2) as usize]), t, &imu)
                .unwrap(),
        );
    });
}

#[divan::bench]
fn gray_and_pyramid(bencher: divan::Bencher) {
    let frames = frames();
    let (mut gray, mut p) = (Vec::new(), Pyramid::default());
    bencher.bench_local(|| build_pyramid(&frames[0], &mut gray, &mut p));
}

#[divan::bench]
fn gray_only(bencher: divan::Bencher) {
    let frames = frames();
    let mut gray = Vec::new();
    bencher.bench_local(|| rgb_to_gray(&rgb(&frames[0]), &mut gray));
}

#[divan::bench]
fn select_300_points(bencher: divan::Bencher) {
    let frames = frames();
    let p = pyramid(&frames[0]);
    let grid = AnnulusGrid::new(&camera(), &CameraMount::default(), 8, 12.0);
    let eta = attitude(0.0).inverse_transform_vector(&Vector3::z());
    let (mut points, mut scratch) = (Vec::new(), SelectionScratch::default());
    bencher.bench_local(|| {
        select_points(
            &SelectionParams::default(),
            &grid,
            &eta,
            None,
            &p,
            &mut points,
            &mut scratch,
        );
    });
}

#[divan::bench]
fn lucas_kanade_300_points(bencher: divan::Bencher) {
    let frames = frames();
    let (before, after) = (pyramid(&frames[0]), pyramid(&frames[1]));
    let grid = AnnulusGrid::new(&camera(), &CameraMount::default(), 8, 12.0);
    let eta = attitude(0.0).inverse_transform_vector(&Vector3::z());
    let (mut points, mut scratch) = (Vec::new(), SelectionScratch::default());
    select_points(
        &SelectionParams::default(),
        &grid,
        &eta,
        None,
        &before,
        &mut points,
        &mut scratch,
    );
    let (mut tracked, mut status, mut lk) = (Vec::new(), Vec::new(), LkScratch::default());
    bencher.bench_local(|| {
        track(
            &LkParams::default(),
            &before,
            &after,
            &points,
            None,
            &mut tracked,
            &mut status,
            &mut lk,
        );
    });
}

#[divan::bench]
fn red_square(bencher: divan::Bencher) {
    let frames = frames();
    let mut scratch = LandmarkScratch::default();
    bencher.bench_local(|| {
        divan::black_box(
            detect_red_square(&rgb(&frames[0]), &LandmarkConfig::default(), &mut scratch).unwrap(),
        );
    });
}

/// Two frames 0.5 m over the deck, where the red square no longer fits the view, through the
/// whole pipeline with the markers looked for (`markers = true`, as in `patrol-ss4`) and
/// without (the square's partial corners only): the markers' cost per frame where they are
/// used. Over the flight's higher frames, where the square is whole, they are not looked for.
#[divan::bench(args = [false, true])]
fn whole_pipeline_near_the_deck(bencher: divan::Bencher, markers: bool) {
    let frames = frames_from(|t| Vector3::new(0.1 * t + 0.05, 0.02, -0.5));
    let mut perception = Perception::new(
        camera(),
        CameraMount::default(),
        PerceptionConfig {
            markers,
            ..PerceptionConfig::default()
        },
    );
    let mut k = 0u64;
    bencher.bench_local(|| {
        k += 1;
        let imu = context(k);
        let m = perception
            .process(&rgb(&frames[(k % 2) as usize]), k as f64 / 30.0, &imu)
            .unwrap();
        assert_eq!(m.markers_seen > 0, markers);
        divan::black_box(m);
    });
}
