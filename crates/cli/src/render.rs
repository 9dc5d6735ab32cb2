//! `deckland render`: the camera's view at one instant of a scenario, and the frames of a run.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use image::{GrayImage, RgbImage};

use deckland_sim::camera::{exposure_views, scenario_renderer};
use deckland_sim::{Scenario, TelemetryRecord, run};

use crate::input_error;
use crate::land::load_scenario;

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Scenario: a TOML file, or the name of a built-in scenario. Without it, the built-in
    /// `default` scenario.
    scenario: Option<String>,

    /// Time of the frame (s) within the scenario's landing, which is simulated first (it takes
    /// milliseconds); 0 is the initial pose.
    #[arg(long, value_name = "SECONDS", default_value_t = 0.0)]
    time_s: f64,

    /// Output PNG file.
    #[arg(long, short, value_name = "FILE", default_value = "frame.png")]
    output: PathBuf,

    /// Write a grey (8-bit luma) frame instead of RGB.
    #[arg(long)]
    gray: bool,

    /// Override a scenario value, as for `land` (e.g. `--set camera.horizontal_fov_deg=100`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

/// Renders one frame (RGB or grey) at `time_s` of the run's records.
fn render_frame(
    renderer: &deckland_sim::camera::Renderer,
    scenario: &Scenario,
    records: &[TelemetryRecord],
    time_s: f64,
    frame_index: u64,
    gray: bool,
    path: &Path,
) -> anyhow::Result<()> {
    let views = exposure_views(
        records,
        time_s,
        scenario.render.exposure_s,
        scenario.render.blur_samples,
    );
    anyhow::ensure!(!views.is_empty(), "no pose at t = {time_s} s");
    if gray {
        let mut frame = GrayImage::new(0, 0);
        renderer.render_gray(&views, frame_index, &mut frame);
        frame.save(path)
    } else {
        let mut frame = RgbImage::new(0, 0);
        renderer.render_rgb(&views, frame_index, &mut frame);
        frame.save(path)
    }
    .with_context(|| format!("cannot write {}", path.display()))
}

#[allow(
    clippy::print_stdout,
    reason = "reporting what was written is the command's output"
)]
pub fn run_render(args: &RenderArgs) -> anyhow::Result<bool> {
    let scenario = load_scenario(args.scenario.as_deref(), &args.overrides)?;
    if !(args.time_s.is_finite() && args.time_s >= 0.0) {
        return Err(input_error(anyhow::anyhow!(
            "--time-s must be a time ≥ 0 s, not {}",
            args.time_s
        )));
    }
    if args
        .output
        .extension()
        .is_none_or(|e| !e.eq_ignore_ascii_case("png"))
    {
        return Err(input_error(anyhow::anyhow!(
            "--output must name a .png file, not {}",
            args.output.display()
        )));
    }
    let result = run(&scenario).context("setting up the simulation")?;
    let end = result.simulated_time_s;
    if args.time_s > end + 1e-9 {
        return Err(input_error(anyhow::anyhow!(
            "--time-s {} is after the end of the run ({end:.3} s, {})",
            args.time_s,
            result.outcome.as_str()
        )));
    }
    let renderer = scenario_renderer(&scenario);
    // The sensor noise is seeded by the frame number, as in `land --frames`.
    let frame_index = (args.time_s * scenario.camera.rate_hz).round() as u64;
    render_frame(
        &renderer,
        &scenario,
        &result.records,
        args.time_s,
        frame_index,
        args.gray,
        &args.output,
    )?;
    let (w, h) = renderer.size();
    println!(
        "deckland render: {} at t = {:.3} s, {w}×{h} {}, wrote {}",
        scenario.name,
        args.time_s,
        if args.gray { "grey" } else { "RGB" },
        args.output.display()
    );
    Ok(true)
}

/// Renders every camera frame of a run into `dir` (frame_00000.png, …), several frames at a time
/// on all cores, reporting progress.
#[allow(clippy::print_stderr, reason = "progress of a long job goes to stderr")]
pub fn write_run_frames(
    dir: &Path,
    scenario: &Scenario,
    records: &[TelemetryRecord],
) -> anyhow::Result<()> {
    use rayon::prelude::*;
    fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let end = records.last().map_or(0.0, |r| r.time_s);
    let count = (end * scenario.camera.rate_hz).floor() as u64 + 1;
    let renderer = scenario_renderer(scenario);
    let batch = 32;
    for start in (0..count).step_by(batch) {
        (start..(start + batch as u64).min(count))
            .into_par_iter()
            .try_for_each(|k| {
                let time_s = k as f64 / scenario.camera.rate_hz;
                let path = dir.join(format!("frame_{k:05}.png"));
                render_frame(&renderer, scenario, records, time_s, k, false, &path)
            })?;
        eprint!(
            "\rrendering frames: {}/{count}",
            (start + batch as u64).min(count)
        );
    }
    eprintln!();
    // The frame list in the format `deckland perceive --frames` reads.
    let mut list = String::from("t_s,file\n");
    for k in 0..count {
        list.push_str(&format!(
            "{:?},frame_{k:05}.png\n",
            k as f64 / scenario.camera.rate_hz
        ));
    }
    let path = dir.join("frames.csv");
    fs::write(&path, list).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// Writes the run as a recording `deckland perceive` can read: `imu.csv` (a perfect IMU at
/// the telemetry rate: body rates and attitude) and `camera.yaml` (the scenario's camera as
/// ROS camera_info), next to `frames/`.
pub fn write_recording(
    out_dir: &Path,
    scenario: &Scenario,
    records: &[TelemetryRecord],
) -> anyhow::Result<()> {
    let mut imu = String::from("t_s,gyro_x_rps,gyro_y_rps,gyro_z_rps,qw,qx,qy,qz\n");
    for r in records {
        // ZYX Euler angles: nalgebra's (roll, pitch, yaw) builds Rz(ψ) Ry(θ) Rx(φ).
        let q = nalgebra::UnitQuaternion::from_euler_angles(r.roll_rad, r.pitch_rad, r.yaw_rad);
        imu.push_str(&format!(
            "{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?}\n",
            r.time_s, r.rate_p_radps, r.rate_q_radps, r.rate_r_radps, q.w, q.i, q.j, q.k
        ));
    }
    let path = out_dir.join("imu.csv");
    fs::write(&path, imu).with_context(|| format!("cannot write {}", path.display()))?;
    let calibration = deckland_vision::camera::CameraCalibration {
        intrinsics: *scenario.camera.model.intrinsics(),
        distortion: *scenario.camera.model.distortion(),
        camera_name: Some("deckland_sim".to_string()),
    };
    let path = out_dir.join("camera.yaml");
    fs::write(&path, calibration.to_camera_info_yaml())
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}
