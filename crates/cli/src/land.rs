//! `deckland land`: resolve the scenario, validate everything, run, then write the outputs.
//! Nothing touches the output directory until the scenario and the output path are known good.

use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Args;

use deckland_recording::{RecordingMeta, RecordingWriter, write_png};
use deckland_sim::{
    FrameRecord, MeasurementSpec, RecordedFrame, RunResult, RunSummary, Scenario, ScenarioSource,
    Simulation, write_trajectory_csv,
};

use crate::output::{PendingFile, StagedDir, write_file};
use crate::{input_error, plots};

#[derive(Debug, Args)]
pub struct LandArgs {
    /// Scenario: a TOML file, or the name of a built-in scenario (`deckland scenarios` lists
    /// them). Without it, the built-in `default` scenario runs.
    scenario: Option<String>,

    /// Output directory [default: out/<scenario name>]. Existing files of the same names are
    /// replaced.
    #[arg(long, short, value_name = "DIR")]
    out: Option<PathBuf>,

    /// Override a scenario value before validation: a dotted key and a TOML value, e.g.
    /// `--set controller.k3_mps=5`, `--set vehicle.actuators=ideal`,
    /// `--set deck.sinusoid.0.period_s=6`. Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,

    /// Do not draw the plots (faster when sweeping parameters).
    #[arg(long)]
    no_plots: bool,

    /// Also write the run as a recording `deckland perceive` reads: every camera frame the loop
    /// rendered (at camera.rate_hz; runs without the camera in the loop render them for it) as
    /// PNG in DIR/frames/ with frames.csv, the IMU history the flight stack received in
    /// imu.csv, and camera.yaml and recording.toml (the mount and the perception settings).
    #[arg(long)]
    frames: bool,

    /// Also write the run as MCAP for Foxglove or rerun: the camera frames (JPEG) with the
    /// calibration, the vehicle's, camera's and deck's poses as transforms, the deck and target
    /// as a scene, and every telemetry column as a plottable signal (/deckland/telemetry).
    #[arg(long, value_name = "FILE.mcap")]
    mcap: Option<PathBuf>,
}

/// Resolves a SCENARIO argument (a file, a built-in name, or nothing for the default) and
/// applies the overrides; every failure is bad input.
pub fn load_scenario(scenario: Option<&str>, overrides: &[String]) -> anyhow::Result<Scenario> {
    ScenarioSource::resolve(scenario)
        .and_then(|source| source.load(overrides))
        .map_err(input_error)
}

/// Every entry `land` writes into its output directory, `summary.json` (the completion mark)
/// last. A run replaces all of them: what it does not write this time (plots with `--no-plots`,
/// a recording without `--frames`) is removed, so the directory never mixes two runs.
const LAND_OUTPUTS: &[&str] = &[
    "trajectory.csv",
    "estimates.csv",
    "vision.csv",
    "plots",
    deckland_recording::META_FILE,
    deckland_recording::CALIBRATION_FILE,
    deckland_recording::IMU_FILE,
    deckland_recording::FRAMES_DIR,
    "summary.json",
];

/// Physics steps between two looks for an interrupt: a millisecond of wall time or less.
const STEPS_PER_INTERRUPT_CHECK: u32 = 1000;

/// Runs `scenario` to its end, stopping early (with `Interrupted`) on SIGINT or SIGTERM.
pub fn run_interruptibly(scenario: &Scenario) -> anyhow::Result<RunResult> {
    let mut sim = Simulation::new(scenario).context("setting up the simulation")?;
    let mut steps = 0u32;
    while sim.step() {
        steps += 1;
        if steps == STEPS_PER_INTERRUPT_CHECK {
            steps = 0;
            crate::interrupt::check()?;
        }
    }
    Ok(sim.into_result())
}

/// Runs the command; `Ok(false)` when the run finished without landing within its limits.
pub fn run_land(args: &LandArgs) -> anyhow::Result<bool> {
    let scenario = load_scenario(args.scenario.as_deref(), &args.overrides)?;
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out").join(&scenario.name));
    if let Some(path) = &args.mcap {
        crate::output::check_output_file(path, "--mcap", &[])?;
    }
    land_scenario(
        &scenario,
        &out_dir,
        !args.no_plots,
        args.frames,
        args.mcap.as_deref(),
    )
}

/// Runs `scenario` and writes its outputs to `out_dir` (plots and a recording as asked), then
/// prints the summary; `Ok(false)` when it did not land within its limits.
pub fn land_scenario(
    scenario: &Scenario,
    out_dir: &Path,
    with_plots: bool,
    frames: bool,
    mcap: Option<&Path>,
) -> anyhow::Result<bool> {
    // Everything is written beside the output directory and moved in at the end.
    let staged = StagedDir::create(out_dir, LAND_OUTPUTS)?;

    let mut jpegs: Vec<(u64, Vec<u8>)> = Vec::new();
    let (result, wall_time_s) = if frames || mcap.is_some() {
        let recording_dir = frames.then(|| staged.dir());
        let jpegs = mcap.is_some().then_some(&mut jpegs);
        crate::on_worker_pool(None, || record_run(scenario, recording_dir, jpegs))??
    } else {
        let started = Instant::now();
        let result = crate::on_worker_pool(None, || run_interruptibly(scenario))??;
        (result, started.elapsed().as_secs_f64())
    };
    let summary = RunSummary::new(scenario, &result, wall_time_s);

    if !result.convergence.holds() {
        {
            errln!(
                "warning: the convergence condition k3·w_d > max|ηᵀμ| does not hold: k3·w_d = {:.3} m/s², \
                 bound = {:.3} m/s² (margin {:+.3}). The landing is not guaranteed.",
                result.convergence.k3_w_d_mps2,
                result.convergence.disturbance_bound_mps2,
                result.convergence.margin_mps2
            );
        }
    }

    write_outputs(staged.dir(), scenario, &result, &summary, with_plots)?;
    crate::interrupt::check()?;
    if let Some(path) = mcap {
        write_mcap(path, scenario, &result, jpegs)?;
    }
    staged.commit()?;
    print_summary(scenario, &summary, out_dir, with_plots, frames)?;
    // A tracking mission that flew its duration succeeded too.
    Ok((summary.landed && summary.within_limits)
        || summary.outcome == deckland_sim::LandingOutcome::Completed)
}

fn write_outputs(
    out_dir: &Path,
    scenario: &Scenario,
    result: &RunResult,
    summary: &RunSummary,
    with_plots: bool,
) -> anyhow::Result<()> {
    // The tables and the plots are separate files: written side by side on rayon's threads.
    let tables = || -> anyhow::Result<()> {
        let csv_path = out_dir.join("trajectory.csv");
        let mut file = PendingFile::create(&csv_path)?;
        write_trajectory_csv(&result.records, &mut file)
            .with_context(|| format!("cannot write {}", csv_path.display()))?;
        file.commit()?;

        if !result.estimates.is_empty() {
            let path = out_dir.join("estimates.csv");
            let mut file = PendingFile::create(&path)?;
            deckland_sim::write_estimates_csv(&result.estimates, &mut file)
                .with_context(|| format!("cannot write {}", path.display()))?;
            file.commit()?;
        }

        if !result.frames.is_empty() {
            write_file(
                &out_dir.join("vision.csv"),
                vision_csv(&result.frames).as_bytes(),
            )?;
        }
        Ok(())
    };
    let plots = || -> anyhow::Result<()> {
        if with_plots {
            let plot_dir = out_dir.join("plots");
            fs::create_dir_all(&plot_dir)
                .with_context(|| format!("cannot create {}", plot_dir.display()))?;
            plots::write_all(&plot_dir, scenario, &result.records)?;
        }
        Ok(())
    };
    let (tables, plots) = rayon::join(tables, plots);
    tables.and(plots)?;
    if with_plots {
        crate::interrupt::check()?;
    }

    // Last: a directory with a summary is complete.
    let json = serde_json::to_string_pretty(summary).context("serialising the summary")?;
    write_file(&out_dir.join("summary.json"), (json + "\n").as_bytes())
}

/// `vision.csv`: each camera frame's measurement beside the truth at its exposure, in the
/// format of `perceive`'s measurements where they overlap (the same numbers for the same frame).
fn vision_csv(frames: &[FrameRecord]) -> String {
    let mut text = String::from(
        "t_ns,t_s,q_x,q_y,q_z,w_x,w_y,w_z,height_m,points_tracked,landmarks_seen,markers_seen,\
         true_q_x,true_q_y,true_q_z,true_w_x,true_w_y,true_w_z,true_height_m,\
         w_x_without_derotation,w_y_without_derotation,w_z_without_derotation\n",
    );
    let vector = |v: Option<nalgebra::Vector3<f64>>| match v {
        Some(v) => format!("{:?},{:?},{:?}", v.x, v.y, v.z),
        None => "NaN,NaN,NaN".to_string(),
    };
    for f in frames {
        text.push_str(&format!(
            "{},{:?},{},{},{},{},{},{},{},{},{:?},{}\n",
            f.stamp_ns,
            f.stamp_ns as f64 / 1e9,
            vector(f.centroid_q),
            vector(f.flow_w_per_s),
            f.height_m
                .map_or_else(|| "NaN".to_string(), |h| format!("{h:?}")),
            f.points_tracked,
            f.corners_seen,
            f.markers_seen,
            vector(Some(f.true_centroid_q)),
            vector(Some(f.true_flow_w_per_s)),
            f.true_height_m,
            vector(f.flow_w_without_derotation_per_s),
        ));
    }
    text
}

/// Runs `scenario` while writing it as a recording into `out_dir` (if given) and encoding its
/// frames as JPEG into `jpegs` (if given, for MCAP): frames are encoded on all cores in batches
/// as the loop renders them. Returns the result and the wall time of the simulation alone.
fn record_run(
    scenario: &Scenario,
    out_dir: Option<&Path>,
    mut jpegs: Option<&mut Vec<(u64, Vec<u8>)>>,
) -> anyhow::Result<(RunResult, f64)> {
    use rayon::prelude::*;
    const BATCH: usize = 32;
    let perception = match scenario.measurement {
        MeasurementSpec::Camera { pipeline, .. } => pipeline.perception,
        _ => deckland_vision::perception::PerceptionSettings {
            square_side_m: scenario.target.square_side_m,
            ..Default::default()
        },
    };
    let meta = RecordingMeta {
        source: format!(
            "deckland land {} (seed {}, measurement {})",
            scenario.name,
            scenario.seed,
            scenario.measurement.name()
        ),
        mount: scenario.camera.mount,
        perception: Some(perception),
    };
    let calibration = deckland_vision::camera::CameraCalibration {
        intrinsics: *scenario.camera.model.intrinsics(),
        distortion: *scenario.camera.model.distortion(),
        camera_name: Some("deckland_sim".to_string()),
        readout_s: scenario.camera.readout_s,
    };
    let mut writer = out_dir
        .map(|dir| RecordingWriter::create(dir, &calibration, &meta))
        .transpose()?;
    let mut sim = Simulation::recording(scenario).context("setting up the simulation")?;
    let progress = indicatif::ProgressBar::new((scenario.duration_s * 1e3).round() as u64);
    progress.set_style(
        indicatif::ProgressStyle::with_template(
            "recording {bar:40} {pos}/{len} ms simulated, {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut simulated_s = 0.0;
    let mut pending: Vec<RecordedFrame> = Vec::new();
    let mut written = 0usize;
    let flush = |writer: &mut Option<RecordingWriter>,
                 jpegs: &mut Option<&mut Vec<(u64, Vec<u8>)>>,
                 frames: &mut Vec<RecordedFrame>| {
        if let Some(writer) = writer.as_mut() {
            frames
                .par_iter()
                .try_for_each(|f| write_png(&writer.frame_path(f.index), &f.image))?;
            for f in frames.iter() {
                writer.add_frame(f.stamp_ns, f.index)?;
            }
        }
        if let Some(jpegs) = jpegs.as_mut() {
            let encoded: Vec<(u64, Vec<u8>)> = frames
                .par_iter()
                .map(|f| deckland_mcap::foxglove::jpeg(&f.image).map(|j| (f.stamp_ns, j)))
                .collect::<Result<_, _>>()?;
            jpegs.extend(encoded);
        }
        frames.clear();
        anyhow::Ok(())
    };
    loop {
        let started = Instant::now();
        let running = sim.step();
        simulated_s += started.elapsed().as_secs_f64();
        for row in sim.take_recorded_imu() {
            if let Some(writer) = writer.as_mut() {
                writer.add_imu(row.time_ns, row.sample.as_ref(), &row.world_from_body)?;
            }
        }
        pending.extend(sim.take_recorded_frames());
        if pending.len() >= BATCH || !running {
            crate::interrupt::check()?;
            written += pending.len();
            flush(&mut writer, &mut jpegs, &mut pending)?;
            progress.set_position(sim.time_ns() / 1_000_000);
            progress.set_message(format!("{written} frames"));
        }
        if !running {
            break;
        }
    }
    progress.finish_and_clear();
    if let (Some(writer), Some(dir)) = (writer, out_dir) {
        writer.finish()?;
        errln!("recorded {written} frames into {}", dir.display());
    }
    Ok((sim.into_result(), simulated_s))
}

/// The run as MCAP with Foxglove's schemas (see `deckland_mcap::foxglove`): transforms and
/// signals at every telemetry row, the frames at their stamps, the scene once a second.
fn write_mcap(
    path: &Path,
    scenario: &Scenario,
    result: &RunResult,
    jpegs: Vec<(u64, Vec<u8>)>,
) -> anyhow::Result<()> {
    use deckland_mcap::foxglove::{
        BODY_FRAME, CAMERA_FRAME, DECK_FRAME, FramePose, NED_FRAME, RunWriter, SceneSizes,
        world_from_ned,
    };
    use nalgebra::{UnitQuaternion, Vector3};
    let describe = |e: deckland_mcap::foxglove::WriteError| {
        anyhow::anyhow!("cannot write {}: {e}", path.display())
    };
    let mut writer = RunWriter::new(std::io::Cursor::new(Vec::new())).map_err(describe)?;
    let calibration = deckland_vision::camera::CameraCalibration {
        intrinsics: *scenario.camera.model.intrinsics(),
        distortion: *scenario.camera.model.distortion(),
        camera_name: Some("deckland_sim".to_string()),
        readout_s: scenario.camera.readout_s,
    };
    let sizes = SceneSizes {
        deck_m: (scenario.target.deck_size_m.x, scenario.target.deck_size_m.y),
        square_side_m: scenario.target.square_side_m,
        vehicle_span_m: 0.5,
    };
    let mount = scenario.camera.mount;
    let camera_pose = FramePose {
        parent: BODY_FRAME,
        child: CAMERA_FRAME,
        parent_from_child: mount.camera_from_body.inverse(),
        translation_m: mount.camera_position_in_body_m,
    };
    let mut frames = jpegs.into_iter().peekable();
    let mut next_scene_ns = 0u64;
    for record in &result.records {
        let t_ns = (record.time_s * 1e9).round() as u64;
        // Frames up to this row first, so that the file is in time order.
        while let Some((stamp_ns, _)) = frames.peek() {
            if *stamp_ns > t_ns {
                break;
            }
            if let Some((stamp_ns, jpeg)) = frames.next() {
                writer.camera_image(stamp_ns, jpeg).map_err(describe)?;
                writer
                    .camera_calibration(stamp_ns, &calibration)
                    .map_err(describe)?;
            }
        }
        if t_ns >= next_scene_ns {
            writer.scene(t_ns, &sizes).map_err(describe)?;
            next_scene_ns = t_ns + 1_000_000_000;
        }
        let body = FramePose {
            parent: NED_FRAME,
            child: BODY_FRAME,
            parent_from_child: UnitQuaternion::from_euler_angles(
                record.roll_rad,
                record.pitch_rad,
                record.yaw_rad,
            ),
            translation_m: Vector3::new(record.north_m, record.east_m, record.down_m),
        };
        let deck = FramePose {
            parent: NED_FRAME,
            child: DECK_FRAME,
            parent_from_child: UnitQuaternion::from_euler_angles(
                record.deck_roll_rad,
                record.deck_pitch_rad,
                record.deck_yaw_rad,
            ),
            translation_m: Vector3::new(
                record.deck_north_m,
                record.deck_east_m,
                record.deck_down_m,
            ),
        };
        writer
            .transforms(t_ns, &[world_from_ned(), body, camera_pose.clone(), deck])
            .map_err(describe)?;
        // Every numeric telemetry column, by its trajectory.csv name.
        let row = serde_json::to_value(record).context("serialising a telemetry row")?;
        let fields: Vec<(&str, f64)> = row
            .as_object()
            .into_iter()
            .flatten()
            .filter_map(|(name, value)| match value {
                // serde writes NaN as null.
                serde_json::Value::Null => Some((name.as_str(), f64::NAN)),
                value => value.as_f64().map(|v| (name.as_str(), v)),
            })
            .collect();
        writer
            .log_signals("/deckland/telemetry", "deckland.Telemetry", t_ns, &fields)
            .map_err(describe)?;
    }
    for (stamp_ns, jpeg) in frames {
        writer.camera_image(stamp_ns, jpeg).map_err(describe)?;
        writer
            .camera_calibration(stamp_ns, &calibration)
            .map_err(describe)?;
    }
    let bytes = writer.finish().map_err(describe)?.into_inner();
    write_file(path, &bytes)?;
    errln!(
        "wrote {} ({:.1} MB)",
        path.display(),
        bytes.len() as f64 / 1e6
    );
    Ok(())
}

fn print_summary(
    scenario: &Scenario,
    summary: &RunSummary,
    out_dir: &Path,
    with_plots: bool,
    with_frames: bool,
) -> anyhow::Result<()> {
    use std::fmt::Write as _;
    let mut text = String::new();
    let limits = &summary.limits;
    let _ = writeln!(
        text,
        "deckland land: {} (seed {}, actuators {}, measurement {})",
        scenario.name, summary.seed, summary.actuators, summary.measurement
    );
    let _ = if summary.landed {
        writeln!(
            text,
            "  landed            yes, settled on the deck ({} at the cut)",
            if summary.within_limits {
                "within limits"
            } else {
                "OUTSIDE LIMITS"
            }
        )
    } else {
        writeln!(
            text,
            "  landed            no ({})",
            summary.outcome.as_str()
        )
    };
    if let Some(t) = summary.touchdown_time_s {
        let how = match summary.cut {
            "contact" => "on contact, felt by the IMU".to_string(),
            _ => format!("at d_cut = {} m", scenario.d_cut_m),
        };
        let _ = writeln!(text, "  motors cut        t = {t:.2} s, {how}");
    }
    let row = |text: &mut String, name: &str, value: Option<f64>, unit: &str, limit: f64| {
        if let Some(v) = value {
            let flag = if v.abs() <= limit {
                ""
            } else {
                "  <-- over the limit"
            };
            let _ = writeln!(text, "  {name:<17} {v:.3} {unit} (limit {limit}){flag}");
        }
    };
    row(
        &mut text,
        "vertical speed",
        summary.touchdown_vertical_speed_mps,
        "m/s",
        limits.max_vertical_speed_mps,
    );
    row(
        &mut text,
        "horizontal speed",
        summary.touchdown_horizontal_speed_mps,
        "m/s",
        limits.max_horizontal_speed_mps,
    );
    row(
        &mut text,
        "lateral error",
        summary.touchdown_lateral_error_m,
        "m",
        limits.max_lateral_error_m,
    );
    if let (Some(t), Some(v), Some(slip), Some(tilt), Some(off)) = (
        summary.contact_time_s,
        summary.contact_vertical_speed_mps,
        summary.contact_horizontal_speed_mps,
        summary.contact_tilt_deg,
        summary.contact_lateral_error_m,
    ) {
        let _ = writeln!(
            text,
            "  first contact     t = {t:.2} s: {v:.3} m/s into the deck{}, {slip:.3} m/s slip, tilt {tilt:.1}°, {off:.3} m from the pad centre",
            if v > summary.hard_contact_mps {
                format!(
                    " (over the {} m/s hard-contact limit)",
                    summary.hard_contact_mps
                )
            } else {
                String::new()
            }
        );
    }
    // A flight without a landing phase (a tracking mission) has no height to report.
    if summary.min_height_before_touchdown_m.is_finite() {
        let _ = writeln!(
            text,
            "  min height        {:.3} m",
            summary.min_height_before_touchdown_m
        );
    }
    let theorem = &summary.theorem;
    let _ = writeln!(
        text,
        "  theorem margin    {:+.3} m/s² (k3·w_d = {:.3} vs bound {:.3}){}",
        theorem.margin_over_counted_mps2,
        theorem.k3_w_d_mps2,
        theorem.counted_bound_mps2,
        if theorem.holds_for_counted_terms {
            ""
        } else {
            "  <-- condition violated"
        }
    );
    let _ = writeln!(text, "    bound counts    {}", theorem.counts);
    if !theorem.omits.is_empty() {
        let _ = writeln!(text, "    not counted     {}", theorem.omits);
    }
    if let Some(margin) = &summary.margin {
        let _ = writeln!(
            text,
            "  run margin        vertical {:+.3}, lateral {:+.3} m/s² on the residuals met ({})",
            margin.vertical_mps2,
            margin.lateral_mps2,
            if margin.predicts_landing {
                "predicts a landing"
            } else {
                "predicts no landing"
            }
        );
    }
    let mission = &summary.mission;
    if let (Some(height), Some(reason)) = (mission.commit_height_m, mission.commit_reason) {
        let waited_s = match (mission.commit_wait_started_s, mission.final_descent_s) {
            (Some(from), Some(to)) => to - from,
            _ => 0.0,
        };
        let reason = match reason {
            deckland_flight::CommitReason::Calm => "the deck predicted calm",
            deckland_flight::CommitReason::Timeout => "the wait timed out",
            deckland_flight::CommitReason::NoPrediction => {
                "the wait timed out, the deck unpredicted"
            }
            deckland_flight::CommitReason::Immediate => "no calm window asked for",
        };
        let _ = writeln!(
            text,
            "  law at sea        committed at {height:.2} m after {waited_s:.1} s waiting: {reason}"
        );
    }
    if let Some(t) = mission.landing_started_s {
        let _ = writeln!(text, "  landing started   at t = {t:.2} s, after the hover");
    }
    if mission.target_lost_count > 0 {
        let _ = writeln!(
            text,
            "  target lost       {} time(s), found again {} time(s), {:.1} s without it",
            mission.target_lost_count, mission.reacquired_count, mission.target_lost_s
        );
    }
    if let Some([north, east, _]) = mission.held_deck_velocity_mps {
        let _ = writeln!(
            text,
            "  held with deck    at an estimated [{north:.2}, {east:.2}] m/s (north, east)"
        );
    }
    if mission.flow_rejected_count > 0 {
        let _ = writeln!(
            text,
            "  flow gate         rejected W in {} frame(s): the carried flow was kept",
            mission.flow_rejected_count
        );
    }
    if let Some(errors) = &summary.feature_errors {
        let show =
            |text: &mut String, name: &str, stats: Option<deckland_sim::ErrorStats>, unit: &str| {
                if let Some(e) = stats {
                    let _ = writeln!(
                        text,
                        "  {name:<17} RMS {:.4}{unit} ({:.2} % of peak), worst {:.4}{unit}",
                        e.rms,
                        100.0 * e.rms_relative_to_peak,
                        e.max
                    );
                }
            };
        show(&mut text, "q error (law)", errors.centroid_q, "");
        show(&mut text, "W error (law)", errors.flow_w_per_s, " 1/s");
        if let Some(v) = &summary.vision {
            show(&mut text, "q error (frames)", v.centroid_q, "");
            show(&mut text, "W error (frames)", v.flow_w_per_s, " 1/s");
            show(
                &mut text,
                "W, no derotation",
                v.flow_w_without_derotation_per_s,
                " 1/s",
            );
            let _ = writeln!(
                text,
                "  frames            {} ({} with q, {} with W), q seen down to {}",
                v.frames,
                v.frames_with_q,
                v.frames_with_w,
                v.lowest_q_height_m
                    .map_or_else(|| "-".to_string(), |h| format!("{h:.2} m"))
            );
            let _ = writeln!(
                text,
                "  wall time         rendering {:.2} s, perception {:.2} s",
                v.render_wall_s, v.perception_wall_s
            );
        }
    }
    let _ = writeln!(
        text,
        "  simulated         {:.1} s in {:.1} ms ({:.0}x real time)",
        summary.simulated_time_s,
        summary.wall_time_s * 1e3,
        summary.real_time_factor
    );
    let mut written = vec!["summary.json", "trajectory.csv"];
    if summary.law == "sea" {
        written.push("estimates.csv");
    }
    if summary.vision.is_some() {
        written.push("vision.csv");
    }
    if with_plots {
        written.push("plots/");
    }
    if with_frames {
        written.extend(["recording.toml", "camera.yaml", "imu.csv", "frames/"]);
    }
    let _ = writeln!(
        text,
        "  wrote             {}/{{{}}}",
        out_dir.display(),
        written.join(", ")
    );
    outln!("{}", text.trim_end())
}
