//! Renderer benchmarks: one frame of the deck camera with distortion and trilinear
//! anti-aliasing, on one core. Issue 3's target: 640 × 480 RGB at ≥ 300 frames/s (≤ 3.3 ms).
//!
//! Run with `cargo bench -p deckland-sim --bench render`. The view is 3 m above the target,
//! tilted 10°, where most pixels blend two mip levels (the expensive case).

#![allow(clippy::unwrap_used, reason = "benchmark harness")]

use deckland_sim::camera::{CameraView, RenderSettings, Renderer};
use deckland_vision::camera::{BrownConrady, CameraModel, CameraMount, PinholeIntrinsics};
use deckland_vision::target::TargetLayout;
use image::{GrayImage, RgbImage};
use nalgebra::{UnitQuaternion, Vector3};

fn main() {
    divan::main();
}

fn renderer(width: u32, height: u32) -> Renderer {
    let k = PinholeIntrinsics::from_horizontal_fov(width, height, 90f64.to_radians());
    let model = CameraModel::new(
        k,
        BrownConrady {
            k1: -0.05,
            ..BrownConrady::none()
        },
    )
    .unwrap();
    Renderer::new(
        model,
        CameraMount::default(),
        &TargetLayout::paper_default(),
        RenderSettings::default(),
    )
}

fn view() -> CameraView {
    CameraView {
        world_from_body: UnitQuaternion::from_euler_angles(0.1, 0.12, 0.3),
        body_position_in_world_m: Vector3::new(-0.4, 0.3, -3.0),
        deck_position_in_world_m: Vector3::zeros(),
        world_from_deck: UnitQuaternion::identity(),
        time_s: 1.0,
    }
}

#[divan::bench(args = [(320, 240), (640, 480), (1280, 720)])]
fn rgb(bencher: divan::Bencher, (width, height): (u32, u32)) {
    let r = renderer(width, height);
    let mut frame = RgbImage::new(width, height);
    bencher.bench_local(|| r.render_rgb(&[view()], 0, divan::black_box(&mut frame)));
}

#[divan::bench(args = [(320, 240), (640, 480), (1280, 720)])]
fn gray(bencher: divan::Bencher, (width, height): (u32, u32)) {
    let r = renderer(width, height);
    let mut frame = GrayImage::new(width, height);
    bencher.bench_local(|| r.render_gray(&[view()], 0, divan::black_box(&mut frame)));
}
