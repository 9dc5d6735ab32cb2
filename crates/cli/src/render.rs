//! `deckland render`: the camera's view at one instant of a scenario.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use image::RgbImage;

use deckland_sim::camera::{record_track, scenario_effects, scenario_renderer};
use deckland_sim::{Scenario, TelemetryRecord};

use crate::input_error;
use crate::land::load_scenario;
use crate::output::{PendingFile, check_output_file};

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
    // The frame as the loop renders it: the rows' poses over the readout and the exposure
    // (rolling shutter, motion blur), at the nominal gain (an auto-exposure's gain depends on
    // the frames before).
    let half_span_s = scenario_effects(scenario).half_span_s();
    let track = record_track(records, time_s - half_span_s, time_s + half_span_s)
        .with_context(|| format!("no pose at t = {time_s} s"))?;
    use image::ImageEncoder;
    let mut frame = RgbImage::new(0, 0);
    renderer.render_frame(&track, time_s, frame_index, 1.0, &mut frame);
    let mut file = PendingFile::create(path)?;
    let encoder = image::codecs::png::PngEncoder::new(&mut file);
    if gray {
        // Rec. 601 luma, as the renderer's grey frames.
        let luma: Vec<u8> = frame
            .as_raw()
            .chunks_exact(3)
            .map(|p| {
                let [r, g, b] = [p[0], p[1], p[2]].map(u32::from);
                ((77 * r + 150 * g + 29 * b + 128) >> 8) as u8
            })
            .collect();
        encoder.write_image(
            &luma,
            frame.width(),
            frame.height(),
            image::ExtendedColorType::L8,
        )
    } else {
        encoder.write_image(
            frame.as_raw(),
            frame.width(),
            frame.height(),
            image::ExtendedColorType::Rgb8,
        )
    }
    .with_context(|| format!("cannot write {}", path.display()))?;
    file.commit()
}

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
    let inputs: Vec<&Path> = args
        .scenario
        .as_deref()
        .map(Path::new)
        .into_iter()
        .collect();
    check_output_file(&args.output, "--output", &inputs)?;
    let result = crate::land::run_interruptibly(&scenario)?;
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
    outln!(
        "deckland render: {} at t = {:.3} s, {w}×{h} {}, wrote {}",
        scenario.name,
        args.time_s,
        if args.gray { "grey" } else { "RGB" },
        args.output.display()
    )?;
    Ok(true)
}
