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

/// 640 × 480 RGB over the deck with the camera's rows along the deck's axes (yaw 0, level), as
/// in the paper's runs: neighbouring pixels read neighbouring texels of one texture row.
#[divan::bench]
fn rgb_aligned(bencher: divan::Bencher) {
    let r = renderer(640, 480);
    let mut frame = RgbImage::new(640, 480);
    let view = CameraView {
        world_from_body: UnitQuaternion::from_euler_angles(0.02, -0.03, 0.0),
        body_position_in_world_m: Vector3::new(0.3, -0.2, -3.0),
        ..view()
    };
    bencher.bench_local(|| r.render_rgb(&[view], 0, divan::black_box(&mut frame)));
}

#[divan::bench(args = [(320, 240), (640, 480), (1280, 720)])]
fn gray(bencher: divan::Bencher, (width, height): (u32, u32)) {
    let r = renderer(width, height);
    let mut frame = GrayImage::new(width, height);
    bencher.bench_local(|| r.render_gray(&[view()], 0, divan::black_box(&mut frame)));
}

/// The camera effects of `patrol-ss4` one at a time and together, a 640 × 480 frame of a
/// vehicle turning at 1 rad/s and flying at 5 m/s over a level sea 2 m below the deck, on one
/// thread (`render_frame`'s bands on a one-thread pool).
#[divan::bench(args = ["none", "blur", "rolling", "glint", "noise", "all"])]
fn effects(bencher: divan::Bencher, effect: &str) {
    use deckland_sim::camera::{CameraEffects, SeaSurface, SunGlint, ViewTrack};
    let k = PinholeIntrinsics::from_horizontal_fov(640, 480, 90f64.to_radians());
    let model = CameraModel::new(k, BrownConrady::none()).unwrap();
    let glint = Some(SunGlint::new(50.0, 210.0, 8.0, 0.8));
    let mut settings = RenderSettings {
        sea: SeaSurface::Level { down_m: 2.0 },
        ..RenderSettings::default()
    };
    match effect {
        "blur" => settings.effects.exposure_s = 0.008,
        "rolling" => settings.effects.readout_s = 0.025,
        "glint" => settings.effects.glint = glint,
        "noise" => settings.noise_std = 0.01,
        "all" => {
            settings.effects = CameraEffects {
                exposure_s: 0.008,
                readout_s: 0.025,
                glint,
            };
            settings.noise_std = 0.01;
        }
        _ => {}
    }
    let r = Renderer::new(
        model,
        CameraMount::default(),
        &TargetLayout::paper_default(),
        settings,
    );
    let at = |t: f64| CameraView {
        world_from_body: UnitQuaternion::from_euler_angles(0.1, 0.12 + t, 0.3),
        body_position_in_world_m: Vector3::new(-0.4 + 5.0 * t, 0.3, -4.0),
        deck_position_in_world_m: Vector3::new(5.0 * t, 0.0, 0.0),
        world_from_deck: UnitQuaternion::identity(),
        time_s: 1.0 + t,
    };
    let track = ViewTrack::new((-20..=20).map(|ms| at(f64::from(ms) * 1e-3)).collect());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut frame = RgbImage::new(640, 480);
    let gain = if effect == "all" { 1.1 } else { 1.0 };
    bencher.bench_local(|| {
        pool.install(|| r.render_frame(&track, 1.0, 0, gain, divan::black_box(&mut frame)))
    });
}

/// A renderer's start: the deck texture of the default 10 m × 6 m layout at 5 mm, the 1024²
/// sea tile (both baked with their mip chains) and the 640 × 480 ray table, on one thread. Each
/// run of a campaign pays it (a seed of its own: no texture cache).
#[divan::bench(sample_count = 10)]
fn bake(bencher: divan::Bencher) {
    let k = PinholeIntrinsics::from_horizontal_fov(640, 480, 90f64.to_radians());
    let model = CameraModel::new(k, BrownConrady::none()).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let layout = TargetLayout::paper_default();
    let mut seed = 1000;
    bencher.bench_local(|| {
        seed += 1;
        let settings = RenderSettings {
            seed,
            ..RenderSettings::default()
        };
        pool.install(|| Renderer::new(model, CameraMount::default(), &layout, settings))
    });
}
