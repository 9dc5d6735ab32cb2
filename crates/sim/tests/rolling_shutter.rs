//! A rolling shutter on rendered frames: the perception's row times against a pipeline that
//! takes every row at the frame's time, in a flight that pitches and rolls fast and changes its
//! rate (the start of a landing in a gusty wind), against the exact truth.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail loudly on purpose"
)]

use deckland_core::{LEVEL_DECK_NORMAL_IN_WORLD, deck_normal_in_body};
use deckland_sim::camera::{CameraEffects, CameraView, RenderSettings, Renderer, ViewTrack};
use deckland_vision::camera::CameraMount;
use deckland_vision::image::RgbImageRef;
use deckland_vision::perception::{FrameContext, Perception, PerceptionConfig};
use deckland_vision::target::TargetLayout;
use image::RgbImage;
use nalgebra::{UnitQuaternion, Vector3};

mod common;
use common::camera;

const FPS: f64 = 30.0;
const FRAMES: usize = 45;
/// First row to last row.
const READOUT_S: f64 = 0.025;

/// 3.5 m over a still, level deck, drifting at 0.5 m/s, pitching and rolling at 1.5 and 2 Hz
/// (body rates up to about 1.5 rad/s, angular accelerations up to about 20 rad/s²).
fn attitude(t: f64) -> UnitQuaternion<f64> {
    let tau = std::f64::consts::TAU;
    UnitQuaternion::from_euler_angles(
        0.10 * (tau * 2.0 * t).sin(),
        0.12 * (tau * 1.5 * t + 0.7).sin(),
        0.3,
    )
}

fn position(t: f64) -> Vector3<f64> {
    Vector3::new(0.5 * t - 0.3, 0.2, -3.5)
}

fn view(t: f64) -> CameraView {
    CameraView {
        world_from_body: attitude(t),
        body_position_in_world_m: position(t),
        deck_position_in_world_m: Vector3::zeros(),
        world_from_deck: UnitQuaternion::identity(),
        time_s: t,
    }
}

/// The gyro's mean rate over `[t0, t1]`.
fn mean_gyro(t0: f64, t1: f64) -> Vector3<f64> {
    (attitude(t0).inverse() * attitude(t1)).scaled_axis() / (t1 - t0)
}

/// `W = Rᵀ V / d` over a still deck.
fn true_w(t: f64) -> Vector3<f64> {
    attitude(t).inverse_transform_vector(&Vector3::new(0.5, 0.0, 0.0)) / -position(t).z
}

/// `q`: the target centre over the height, in body axes.
fn true_q(t: f64) -> Vector3<f64> {
    attitude(t).inverse_transform_vector(&(-position(t))) / -position(t).z
}

fn frames(readout_s: f64) -> Vec<RgbImage> {
    let renderer = Renderer::new(
        camera(),
        CameraMount::default(),
        &TargetLayout::paper_default(),
        RenderSettings {
            noise_std: 0.004,
            effects: CameraEffects {
                readout_s,
                ..CameraEffects::default()
            },
            ..RenderSettings::default()
        },
    );
    (0..FRAMES)
        .map(|k| {
            let t = k as f64 / FPS;
            let track = ViewTrack::new(
                (-15..=15)
                    .map(|ms| view(t + f64::from(ms) * 1e-3))
                    .collect(),
            );
            let mut frame = RgbImage::new(1, 1);
            renderer.render_frame(&track, t, k as u64, 1.0, &mut frame);
            frame
        })
        .collect()
}

/// RMS errors of `q` and of `W` (1/s) over the frames, the pipeline told `readout_s`.
fn errors(frames: &[RgbImage], readout_s: f64) -> (f64, f64) {
    let config = PerceptionConfig {
        readout_s,
        ..PerceptionConfig::default()
    };
    let mut perception = Perception::new(camera(), CameraMount::default(), config);
    let (mut q_sum, mut w_sum, mut q_count, mut w_count) = (0.0, 0.0, 0, 0);
    for (k, frame) in frames.iter().enumerate() {
        let t = k as f64 / FPS;
        let context = FrameContext {
            gyro_mean_in_body_radps: mean_gyro((t - 1.0 / FPS).max(0.0), t.max(1e-9)),
            gyro_over_readout_in_body_radps: mean_gyro(t - 0.5 * READOUT_S, t + 0.5 * READOUT_S),
            deck_normal_in_body: deck_normal_in_body(&attitude(t), &LEVEL_DECK_NORMAL_IN_WORLD),
        };
        let rgb = RgbImageRef {
            width: 640,
            height: 480,
            pixels: frame.as_raw(),
        };
        let m = perception.process(&rgb, t, &context).unwrap();
        let q = m.q_in_body.expect("q in every frame");
        q_sum += (q - true_q(t)).norm_squared();
        q_count += 1;
        if k > 0 {
            let w = m.w_in_body_per_s.expect("W after the first frame");
            w_sum += (w - true_w(t - 0.5 / FPS)).norm_squared();
            w_count += 1;
        }
    }
    (
        (q_sum / f64::from(q_count)).sqrt(),
        (w_sum / f64::from(w_count)).sqrt(),
    )
}

#[test]
fn the_rows_times_undo_a_rolling_shutter_in_a_fast_turning_flight() {
    let peak_rate = (0..150)
        .map(|k| mean_gyro(k as f64 * 0.01, k as f64 * 0.01 + 0.01).norm())
        .fold(0.0, f64::max);
    assert!(peak_rate > 1.2, "peak body rate {peak_rate} rad/s");
    let (q_global, w_global) = errors(&frames(0.0), 0.0);
    let rolling = frames(READOUT_S);
    let (q_ignored, w_ignored) = errors(&rolling, 0.0);
    let (q_rows, w_rows) = errors(&rolling, READOUT_S);
    eprintln!(
        "global shutter: q RMS {q_global:.4}, W RMS {w_global:.4} 1/s; rolling ({} ms), rows at the \
         frame's time: q {q_ignored:.4}, W {w_ignored:.4}; each row at its time: q {q_rows:.4}, W {w_rows:.4}",
        READOUT_S * 1e3
    );
    // The rolling shutter matters: ignored, it costs W several times the global shutter's error.
    assert!(w_ignored > 3.0 * w_global, "{w_ignored} vs {w_global}");
    // The rows' times take nearly all of it out, in W and in q. What remains is second order:
    // the rate changes over the readout, which one mean rate does not follow.
    assert!(w_rows < 0.1 * w_ignored, "{w_rows} vs {w_ignored}");
    assert!(w_rows < 5.0 * w_global, "{w_rows} vs {w_global}");
    assert!(q_rows < 0.2 * q_ignored, "{q_rows} vs {q_ignored}");
}
