//! `deckland perceive`: the measurement pipeline on a recording (frames + IMU + calibration).
//!
//! The recording is read with `deckland-recording` and its frames are measured by the flight
//! stack's camera front end with the recording's IMU history, the same code the simulator runs
//! in the loop: on a `land --frames` recording it gives the loop's per-frame measurements.
//!
//! Everything is checked before anything is written: the frame list, the IMU file, the
//! calibration, that every frame file exists and that the IMU covers every frame's time. A frame
//! that cannot be decoded later gives a NaN row and a warning, and the next frame starts the flow
//! afresh.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, anyhow};
use clap::{Args, ValueEnum};
use nalgebra::{UnitQuaternion, Vector3};

use deckland_flight::CameraFrontEnd;
use deckland_mcap::{Bag, BagOptions, StampSource, ros};
use deckland_recording::{FrameEntry, ImuRow, LoadedFrame, Recording};
use deckland_vision::camera::{CameraCalibration, CameraModel, CameraMount};
use deckland_vision::flow::FlowEstimator;
use deckland_vision::image::RgbImageRef;
use deckland_vision::perception::{FrameMeasurement, Missing, PerceptionSettings};

use crate::input_error;
use crate::output::{check_distinct, check_output_file, write_file};

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum EstimatorArg {
    /// Robust weighted least squares over the tracked points.
    Wls,
    /// The paper's annulus integral (with the forward–backward track check, 0.1 px).
    Annulus,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum TimeArg {
    /// The header stamps.
    Header,
    /// The bag's log times.
    Log,
}

#[derive(Debug, Args)]
pub struct PerceiveArgs {
    /// A recording directory as `deckland land --frames` writes it (recording.toml, camera.yaml,
    /// imu.csv, frames/): its mount and perception settings are used unless overridden below.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["frames", "calib", "imu", "bag"])]
    recording: Option<PathBuf>,
    /// Or a ROS 2 bag in MCAP storage: images (sensor_msgs/Image rgb8, bgr8 or mono8, or
    /// CompressedImage JPEG or PNG), sensor_msgs/Imu (with its orientation), CameraInfo
    /// (plumb_bob; or give --calib) and the camera's mount from /tf_static. Topics are found by
    /// type; REP-103 frames (FLU body, ENU world, optical camera) are converted to ours.
    #[arg(long, value_name = "FILE.mcap", conflicts_with_all = ["frames", "imu"])]
    bag: Option<PathBuf>,
    /// The bag's image topic, when it has more than one.
    #[arg(long, value_name = "TOPIC", requires = "bag")]
    image_topic: Option<String>,
    /// The bag's IMU topic, when it has more than one.
    #[arg(long, value_name = "TOPIC", requires = "bag")]
    imu_topic: Option<String>,
    /// The bag's CameraInfo topic, when it has more than one.
    #[arg(long, value_name = "TOPIC", requires = "bag")]
    camera_info_topic: Option<String>,
    /// The bag's times: the messages' header stamps (capture times), or the recorder's log times.
    #[arg(long, value_enum, default_value = "header", requires = "bag")]
    time: TimeArg,
    /// Or the parts: a directory with the images (PNG or JPEG) and frames.csv (columns t_ns or
    /// t_s, and file).
    #[arg(long, value_name = "DIR", requires_all = ["calib", "imu"])]
    frames: Option<PathBuf>,
    /// Camera calibration, ROS/OpenCV camera_info YAML (plumb_bob); with --bag, it replaces
    /// the bag's CameraInfo.
    #[arg(long, value_name = "CAMERA.yaml")]
    calib: Option<PathBuf>,
    /// IMU samples: t_ns (or t_s), gyro_x_rps, gyro_y_rps, gyro_z_rps (each the mean over the
    /// interval since the previous row, body FRD), optionally accel_x_mps2, accel_y_mps2,
    /// accel_z_mps2, and qw, qx, qy, qz (world NED from body FRD); times increasing.
    #[arg(long, value_name = "IMU.csv", requires = "frames")]
    imu: Option<PathBuf>,
    /// The perception settings (estimator, points, square size, markers, …) from a scenario
    /// file's or a built-in scenario's camera measurement [default: the recording's; for a bag,
    /// paper-vision's]. The flags below override them.
    #[arg(long, value_name = "SCENARIO")]
    config: Option<String>,
    /// Output: one row per frame.
    #[arg(long, value_name = "FILE", default_value = "measurements.csv")]
    out: PathBuf,
    /// Camera mount as "roll,pitch,yaw" (deg) or "roll,pitch,yaw,x,y,z" (deg, m): a rotation
    /// from the default (looking down, image-up toward the nose) and the lever arm in the body
    /// frame, as camera.mount_rotation_deg / mount_position_m in scenario files [default: the
    /// recording's, or a bag's /tf_static, else looking straight down].
    #[arg(long, value_name = "R,P,Y[,X,Y,Z]")]
    mount: Option<String>,
    /// Estimator of W [default: the recording's, else wls].
    #[arg(long, value_enum)]
    estimator: Option<EstimatorArg>,
    /// Leave the rotation in the flow (for comparison): no gyro derotation.
    #[arg(long)]
    no_derotation: bool,
    /// Start each point's track where it was, not where the gyro and the last W carry it (for
    /// comparison with trackers that have no IMU; the results agree, in more iterations).
    #[arg(long)]
    no_track_prediction: bool,
    /// Measure q and the height from the target's AprilTag markers when the red square is not
    /// whole in the view (down to contact) [default: the recording's, else off].
    #[arg(long)]
    markers: bool,
    /// Also write the frames and their measurements as MCAP for Foxglove or rerun: the images
    /// (JPEG) with the calibration, the IMU's attitude and the camera's mount as transforms, and
    /// q, W, η and the height as plottable signals (/deckland/measurements).
    #[arg(long, value_name = "FILE.mcap")]
    mcap_out: Option<PathBuf>,
    /// Also write every frame's tracks (t_s, previous and current pixel, status) to this CSV.
    #[arg(long, value_name = "FILE")]
    tracks: Option<PathBuf>,
    /// Threads for the pipeline's parallel stages [default: one per core]. The measurements are
    /// the same whatever the number.
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
}

fn parse_mount(text: &str) -> anyhow::Result<CameraMount> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            input_error(anyhow!(
                "--mount {text:?}: expected numbers R,P,Y or R,P,Y,X,Y,Z"
            ))
        })?;
    if values.len() != 3 && values.len() != 6 || values.iter().any(|v| !v.is_finite()) {
        return Err(input_error(anyhow!(
            "--mount {text:?}: expected 3 or 6 numbers"
        )));
    }
    // The same bounds as camera.mount_rotation_deg and mount_position_m in scenario files.
    if values[..3].iter().any(|v| v.abs() > 180.0) {
        return Err(input_error(anyhow!(
            "--mount {text:?}: the angles must be within ±180°"
        )));
    }
    if values[3..].iter().any(|v| v.abs() > 10.0) {
        return Err(input_error(anyhow!(
            "--mount {text:?}: the lever arm must be within ±10 m on each axis"
        )));
    }
    // ZYX Euler angles, as in scenario files: nalgebra's (roll, pitch, yaw) is Rz·Ry·Rx.
    let tilt = UnitQuaternion::from_euler_angles(
        values[0].to_radians(),
        values[1].to_radians(),
        values[2].to_radians(),
    );
    let default = CameraMount::default();
    Ok(CameraMount {
        camera_from_body: default.camera_from_body * tilt.inverse(),
        camera_position_in_body_m: if values.len() == 6 {
            Vector3::new(values[3], values[4], values[5])
        } else {
            Vector3::zeros()
        },
    })
}

/// `deckland perceive`, on a worker of a pool of `--threads`.
/// The header of a measurements CSV (`perceive --out`, `fly --log`'s measurements.csv).
pub const MEASUREMENTS_HEADER: &str = "t_ns,t_s,q_x,q_y,q_z,w_x,w_y,w_z,eta_x,eta_y,eta_z,height_m,points_tracked,landmarks_seen,markers_seen,estimator\n";

/// One frame's row of a measurements CSV, numbers in shortest round-trip form.
pub fn measurement_row(stamp_ns: u64, m: &FrameMeasurement) -> String {
    let vector = |v: &Result<Vector3<f64>, Missing>| match v {
        Ok(v) => format!("{:?},{:?},{:?}", v.x, v.y, v.z),
        Err(_) => "NaN,NaN,NaN".to_string(),
    };
    format!(
        "{},{:?},{},{},{:?},{:?},{:?},{},{},{},{},{}\n",
        stamp_ns,
        stamp_ns as f64 / 1e9,
        vector(&m.q_in_body),
        vector(&m.w_in_body_per_s),
        m.eta_in_body.x,
        m.eta_in_body.y,
        m.eta_in_body.z,
        m.height_m
            .map_or_else(|_| "NaN".to_string(), |h| format!("{h:?}")),
        m.points_tracked,
        m.landmarks_seen,
        m.markers_seen,
        m.estimator.name()
    )
}

pub fn run_perceive(args: &PerceiveArgs) -> anyhow::Result<bool> {
    let threads = crate::check_thread_count(args.threads, "--threads")?;
    crate::on_worker_pool(threads, || perceive_recording(args))?
}

/// Where the frames come from.
enum FrameSource {
    /// Image files listed in a frame list.
    Files(Vec<FrameEntry>),
    /// A bag's image topic.
    Bag(Box<Bag>),
}

/// What perceive measures: frames, an IMU log, the camera and its mount.
struct Input {
    frames: FrameSource,
    /// The frame list or the bag (for messages).
    frames_name: String,
    /// The IMU log or the bag's IMU topic (for messages).
    imu_name: String,
    imu: Vec<ImuRow>,
    /// The calibrations, each with the time from which it holds.
    calibrations: Vec<(u64, CameraCalibration)>,
    mount: CameraMount,
    settings: PerceptionSettings,
    /// Every file read (none may be an output).
    files: Vec<PathBuf>,
}

impl Input {
    fn frame_times(&self) -> Vec<(u64, String)> {
        match &self.frames {
            FrameSource::Files(entries) => entries
                .iter()
                .map(|f| (f.stamp_ns, format!("{}: line {}", self.frames_name, f.line)))
                .collect(),
            FrameSource::Bag(bag) => bag
                .frames
                .iter()
                .map(|f| {
                    (
                        f.stamp_ns,
                        format!(
                            "{}: topic {}, message {}",
                            self.frames_name, bag.image_topic, f.index
                        ),
                    )
                })
                .collect(),
        }
    }

    fn frame_count(&self) -> usize {
        match &self.frames {
            FrameSource::Files(entries) => entries.len(),
            FrameSource::Bag(bag) => bag.frames.len(),
        }
    }
}

/// `--out` and `--tracks` must be writable files, distinct, and none of the inputs.
fn check_outputs(args: &PerceiveArgs, input: &Input) -> anyhow::Result<()> {
    let inputs: Vec<&std::path::Path> = input.files.iter().map(PathBuf::as_path).collect();
    check_output_file(&args.out, "--out", &inputs)?;
    if let Some(tracks) = &args.tracks {
        check_output_file(tracks, "--tracks", &inputs)?;
        check_distinct(&args.out, "--out", tracks, "--tracks")?;
    }
    if let Some(mcap) = &args.mcap_out {
        check_output_file(mcap, "--mcap-out", &inputs)?;
        check_distinct(&args.out, "--out", mcap, "--mcap-out")?;
        if let Some(tracks) = &args.tracks {
            check_distinct(tracks, "--tracks", mcap, "--mcap-out")?;
        }
    }
    Ok(())
}

fn read_calibration(path: &std::path::Path) -> anyhow::Result<CameraCalibration> {
    let text =
        deckland_recording::read_text_file(path, deckland_vision::camera::MAX_CALIBRATION_BYTES)
            .map_err(|e| input_error(anyhow!("{}: {e}", path.display())))?;
    CameraCalibration::from_camera_info_yaml(&text)
        .map_err(|e| input_error(anyhow!("{}: {e}", path.display())))
}

/// The perception settings of a scenario's camera measurement.
fn settings_of(config: &str) -> anyhow::Result<PerceptionSettings> {
    let scenario = crate::land::load_scenario(Some(config), &[])?;
    match scenario.measurement {
        deckland_sim::MeasurementSpec::Camera { pipeline, .. } => Ok(pipeline.perception),
        other => Err(input_error(anyhow!(
            "--config {config}: its measurement is `{}`, not a camera ([measurement] kind = \"camera\")",
            other.name()
        ))),
    }
}

fn open_input(args: &PerceiveArgs) -> anyhow::Result<Input> {
    let mut input = open_frames(args)?;
    if let Some(config) = &args.config {
        input.settings = settings_of(config)?;
    }
    Ok(input)
}

fn open_frames(args: &PerceiveArgs) -> anyhow::Result<Input> {
    if let Some(path) = &args.bag {
        let options = BagOptions {
            image_topic: args.image_topic.clone(),
            imu_topic: args.imu_topic.clone(),
            camera_info_topic: args.camera_info_topic.clone(),
            stamps: match args.time {
                TimeArg::Header => StampSource::Header,
                TimeArg::Log => StampSource::Log,
            },
        };
        let bag = Bag::open(path, &options).map_err(input_error)?;
        for warning in &bag.warnings {
            errln!("warning: {warning}");
        }
        // The MCAP file itself (a bag directory's file), so that no output replaces it.
        let mut files = vec![bag.path.clone()];
        let calibrations = match &args.calib {
            Some(calib) => {
                files.push(calib.clone());
                vec![(0, read_calibration(calib)?)]
            }
            None if bag.calibrations.is_empty() => {
                return Err(input_error(anyhow!(
                    "{}: no CameraInfo ({}): give the camera's calibration with --calib CAMERA.yaml",
                    path.display(),
                    ros::CAMERA_INFO
                )));
            }
            None => bag.calibrations.clone(),
        };
        return Ok(Input {
            frames_name: path.display().to_string(),
            imu_name: format!("{} topic {}", path.display(), bag.imu_topic),
            imu: bag.imu.clone(),
            calibrations,
            mount: bag.mount.unwrap_or_default(),
            settings: settings_of("paper-vision")?,
            files,
            frames: FrameSource::Bag(Box::new(bag)),
        });
    }
    let recording = match (&args.recording, &args.frames, &args.calib, &args.imu) {
        (Some(dir), ..) => Recording::open(dir),
        (None, Some(frames), Some(calib), Some(imu)) => Recording::from_parts(
            &frames.join(deckland_recording::FRAME_LIST_FILE),
            calib,
            imu,
        ),
        _ => {
            return Err(input_error(anyhow!(
                "give a recording: --recording DIR (as `deckland land --frames` writes it), \
                 --frames DIR with --calib CAMERA.yaml and --imu IMU.csv, or --bag FILE.mcap"
            )));
        }
    }
    .map_err(input_error)?;
    let mut files = vec![
        recording.frame_list_path.clone(),
        recording.imu_path.clone(),
    ];
    if let Some(dir) = &args.recording {
        files.push(dir.join(deckland_recording::META_FILE));
        files.push(dir.join(deckland_recording::CALIBRATION_FILE));
    }
    if let Some(calibration) = &args.calib {
        files.push(calibration.clone());
    }
    files.extend(recording.frames.iter().map(|f| f.path.clone()));
    Ok(Input {
        frames_name: recording.frame_list_path.display().to_string(),
        imu_name: recording.imu_path.display().to_string(),
        mount: recording.mount(),
        settings: recording
            .meta
            .as_ref()
            .and_then(|m| m.perception)
            .unwrap_or_default(),
        calibrations: vec![(0, recording.calibration.clone())],
        files,
        imu: recording.imu,
        frames: FrameSource::Files(recording.frames),
    })
}

/// One frame, read: its time, where it is (for messages), and its image or why it has none.
type ReadFrame = (u64, String, Result<LoadedFrame, String>);

fn perceive_recording(args: &PerceiveArgs) -> anyhow::Result<bool> {
    let input = open_input(args)?;
    check_outputs(args, &input)?;
    let mount = match args.mount.as_deref() {
        Some(text) => parse_mount(text)?,
        None => input.mount,
    };
    let mut settings = input.settings;
    if let Some(estimator) = args.estimator {
        settings.estimator = match estimator {
            EstimatorArg::Wls => FlowEstimator::WeightedLeastSquares,
            EstimatorArg::Annulus => FlowEstimator::Annulus,
        };
    }
    settings.derotate &= !args.no_derotation;
    settings.predict_tracks &= !args.no_track_prediction;
    settings.markers |= args.markers;
    let (first, last) = deckland_recording::imu_span_ns(&input.imu);
    let calibration_at = |stamp_ns: u64| {
        let after = input.calibrations.partition_point(|(t, _)| *t <= stamp_ns);
        &input.calibrations[after.saturating_sub(1)].1
    };
    let frame_times = input.frame_times();
    for &(stamp_ns, ref place) in &frame_times {
        if stamp_ns < first || stamp_ns > last {
            return Err(input_error(anyhow!(
                "{place}: frame time {} s is outside the IMU's {} .. {} s ({})",
                stamp_ns as f64 / 1e9,
                first as f64 / 1e9,
                last as f64 / 1e9,
                input.imu_name
            )));
        }
    }
    if let FrameSource::Bag(bag) = &input.frames {
        // Sizes from the first pass, before anything is decoded.
        for f in &bag.frames {
            let k = &calibration_at(f.stamp_ns).intrinsics;
            if f.size != (0, 0) && f.size != (k.width_px, k.height_px) {
                return Err(input_error(anyhow!(
                    "{}: topic {}, message {}: the image is {}×{} px, the calibration is {}×{} px",
                    input.frames_name,
                    bag.image_topic,
                    f.index,
                    f.size.0,
                    f.size.1,
                    k.width_px,
                    k.height_px
                )));
            }
        }
    }
    let imu = deckland_recording::imu_buffer(&input.imu);
    if let (gaps, Some((longest_ns, at_ns))) = deckland_recording::imu_gaps(&input.imu) {
        errln!(
            "warning: {}: {gaps} gap(s) between IMU samples longer than {} ms (the longest {:.3} s, \
             after t = {:.3} s): the attitude and gyro across them are interpolated",
            input.imu_name,
            deckland_recording::MAX_IMU_GAP_NS / 1_000_000,
            longest_ns as f64 / 1e9,
            at_ns as f64 / 1e9
        );
    }
    let estimator = settings.estimator;
    // A front end for a calibration (rebuilt when the calibration changes).
    let front_end_for = |calibration: &CameraCalibration| -> anyhow::Result<CameraFrontEnd> {
        let camera: CameraModel = calibration
            .model()
            .map_err(|e| input_error(anyhow!("camera calibration: {e}")))?;
        let mut settings = settings;
        // A rolling shutter's readout is the camera's: its calibration says it.
        settings.readout_s = calibration.readout_s;
        Ok(CameraFrontEnd::new(
            camera,
            mount,
            settings.config(),
            deckland_core::LEVEL_DECK_NORMAL_IN_WORLD,
        ))
    };
    let first_stamp_ns = frame_times.first().map_or(0, |(t, _)| *t);
    let mut calibration = calibration_at(first_stamp_ns).clone();
    let mut front_end = front_end_for(&calibration)?;
    let frame_count = input.frame_count();
    let progress = indicatif::ProgressBar::new(frame_count as u64);
    progress.set_style(
        indicatif::ProgressStyle::with_template("perceive {bar:40} {pos}/{len} frames, {eta} left")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let frames: Box<dyn Iterator<Item = anyhow::Result<ReadFrame>> + '_> = match &input.frames {
        FrameSource::Files(entries) => {
            let (width, height) = (
                calibration.intrinsics.width_px,
                calibration.intrinsics.height_px,
            );
            let list = input.frames_name.clone();
            Box::new(entries.iter().map(move |f| {
                let place = format!("{list}: line {}", f.line);
                // The size from the header first: a frame of the wrong size (however large it
                // claims to be) is bad input, not something to decode.
                let loaded = match f.dimensions() {
                    Ok(size) if size != (width, height) => {
                        return Err(input_error(anyhow!(
                            "{place}: {} is {}×{} px, the calibration is {width}×{height} px",
                            f.path.display(),
                            size.0,
                            size.1,
                        )));
                    }
                    Ok(_) => f.load(),
                    Err(error) => Err(error),
                };
                Ok((f.stamp_ns, place, loaded.map_err(|e| e.to_string())))
            }))
        }
        FrameSource::Bag(bag) => {
            let name = input.frames_name.clone();
            Box::new(bag.frames().map_err(input_error)?.map(move |(f, loaded)| {
                let place = format!("{name}: topic {}, message {}", bag.image_topic, f.index);
                Ok((f.stamp_ns, place, loaded))
            }))
        }
    };
    let mut mcap = args
        .mcap_out
        .as_ref()
        .map(|_| McapOut::new(mount))
        .transpose()?;
    let mut rows = String::from(MEASUREMENTS_HEADER);
    let mut tracks = args
        .tracks
        .as_ref()
        .map(|_| String::from("t_s,index,previous_u,previous_v,u,v,status\n"));
    let mut missing_q: std::collections::BTreeMap<&'static str, usize> = Default::default();
    let mut missing_w: std::collections::BTreeMap<&'static str, usize> = Default::default();
    let (mut corrupt, mut processing_s, mut grey) = (0usize, 0.0f64, 0usize);
    for frame in frames {
        crate::interrupt::check()?;
        progress.inc(1);
        let (stamp_ns, place, loaded) = match frame {
            Ok(frame) => frame,
            Err(error) => {
                progress.finish_and_clear();
                return Err(error);
            }
        };
        let t_s = stamp_ns as f64 / 1e9;
        let wanted = calibration_at(stamp_ns);
        if *wanted != calibration {
            progress.suspend(|| {
                errln!("note: {place}: the calibration changes here; the flow starts afresh");
            });
            calibration = wanted.clone();
            front_end = front_end_for(&calibration)?;
        }
        let (width, height) = (
            calibration.intrinsics.width_px as usize,
            calibration.intrinsics.height_px as usize,
        );
        let loaded = loaded.and_then(|l| {
            if (l.image.width() as usize, l.image.height() as usize) == (width, height) {
                Ok(l)
            } else {
                Err(format!(
                    "the image is {}×{} px, the calibration is {width}×{height} px",
                    l.image.width(),
                    l.image.height()
                ))
            }
        });
        let image = match loaded {
            Ok(loaded) => {
                grey += usize::from(loaded.grey);
                loaded.image
            }
            Err(error) => {
                progress.suspend(|| {
                    errln!("warning: {place}: cannot decode {error}; its row is NaN");
                });
                corrupt += 1;
                front_end.reset();
                rows.push_str(&format!(
                    "{stamp_ns},{t_s:?},NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,0,0,0,{}\n",
                    estimator.name()
                ));
                *missing_q.entry("corrupt frame").or_default() += 1;
                *missing_w.entry("corrupt frame").or_default() += 1;
                continue;
            }
        };
        let rgb = RgbImageRef {
            width,
            height,
            pixels: image.as_raw(),
        };
        let started = Instant::now();
        let measured = front_end
            .measure(&rgb, stamp_ns, &imu)
            .with_context(|| place.clone())?;
        processing_s += started.elapsed().as_secs_f64();
        let m = &measured.measurement;
        rows.push_str(&measurement_row(stamp_ns, m));
        if let Some(mcap) = mcap.as_mut() {
            mcap.frame(stamp_ns, &image, &calibration, imu.attitude_at(stamp_ns), m)?;
        }
        if let Err(reason) = m.q_in_body {
            *missing_q.entry(reason.name()).or_default() += 1;
        }
        if let Err(reason) = m.w_in_body_per_s {
            *missing_w.entry(reason.name()).or_default() += 1;
        }
        if let Some(tracks) = tracks.as_mut() {
            for (i, (a, b, s)) in front_end.perception().tracks().enumerate() {
                tracks.push_str(&format!(
                    "{t_s:?},{i},{:?},{:?},{:?},{:?},{s:?}\n",
                    a.x, a.y, b.x, b.y
                ));
            }
        }
    }
    progress.finish_and_clear();
    if corrupt == frame_count {
        return Err(anyhow!(
            "no frame of {} could be decoded",
            input.frames_name
        ));
    }
    if let (Some(path), Some(tracks)) = (&args.tracks, tracks) {
        write_file(path, tracks.as_bytes())?;
    }
    write_file(&args.out, rows.as_bytes())?;
    if let (Some(path), Some(mcap)) = (&args.mcap_out, mcap) {
        mcap.finish(path)?;
    }
    let processed = frame_count - corrupt;
    if grey > 0 {
        errln!(
            "warning: {grey} of the {} frames have no colour: the red square is found by its colour, \
             so q cannot be measured in a grey frame",
            frame_count
        );
    }
    let summary = |missing: &std::collections::BTreeMap<&str, usize>| {
        if missing.is_empty() {
            "every frame".to_string()
        } else {
            let reasons: Vec<String> = missing.iter().map(|(r, n)| format!("{n} {r}")).collect();
            format!(
                "missing in {} frames: {}",
                missing.values().sum::<usize>(),
                reasons.join(", ")
            )
        }
    };
    errln!(
        "deckland perceive: {} frames ({corrupt} corrupt), wrote {}\n  q: {}\n  W: {} (estimator {})\n  perception: {:.2} ms per frame ({} thread(s), image decoding excluded)",
        frame_count,
        args.out.display(),
        summary(&missing_q),
        summary(&missing_w),
        estimator.name(),
        1e3 * processing_s / processed.max(1) as f64,
        rayon::current_num_threads()
    );
    Ok(true)
}

/// `--mcap-out`: the frames, the attitude, the mount and the measurements as MCAP.
struct McapOut {
    writer: deckland_mcap::foxglove::RunWriter<std::io::Cursor<Vec<u8>>>,
    camera_pose: deckland_mcap::foxglove::FramePose,
}

fn mcap_error(e: deckland_mcap::foxglove::WriteError) -> anyhow::Error {
    anyhow!("--mcap-out: {e}")
}

impl McapOut {
    fn new(mount: CameraMount) -> anyhow::Result<Self> {
        use deckland_mcap::foxglove::{BODY_FRAME, CAMERA_FRAME, FramePose, RunWriter};
        Ok(Self {
            writer: RunWriter::new(std::io::Cursor::new(Vec::new())).map_err(mcap_error)?,
            camera_pose: FramePose {
                parent: BODY_FRAME,
                child: CAMERA_FRAME,
                parent_from_child: mount.camera_from_body.inverse(),
                translation_m: mount.camera_position_in_body_m,
            },
        })
    }

    fn frame(
        &mut self,
        stamp_ns: u64,
        image: &image::RgbImage,
        calibration: &CameraCalibration,
        world_from_body: Option<UnitQuaternion<f64>>,
        m: &FrameMeasurement,
    ) -> anyhow::Result<()> {
        use deckland_mcap::foxglove::{BODY_FRAME, FramePose, NED_FRAME, jpeg, world_from_ned};
        let w = &mut self.writer;
        w.camera_image(stamp_ns, jpeg(image).map_err(mcap_error)?)
            .map_err(mcap_error)?;
        w.camera_calibration(stamp_ns, calibration)
            .map_err(mcap_error)?;
        // The attitude only: a recording has no position.
        let body = FramePose {
            parent: NED_FRAME,
            child: BODY_FRAME,
            parent_from_child: world_from_body.unwrap_or_else(UnitQuaternion::identity),
            translation_m: Vector3::zeros(),
        };
        w.transforms(
            stamp_ns,
            &[world_from_ned(), body, self.camera_pose.clone()],
        )
        .map_err(mcap_error)?;
        let nan3 = Vector3::repeat(f64::NAN);
        let q = m.q_in_body.unwrap_or(nan3);
        let flow = m.w_in_body_per_s.unwrap_or(nan3);
        let eta = m.eta_in_body;
        w.log_signals(
            "/deckland/measurements",
            "deckland.Measurement",
            stamp_ns,
            &[
                ("q_x", q.x),
                ("q_y", q.y),
                ("q_z", q.z),
                ("w_x", flow.x),
                ("w_y", flow.y),
                ("w_z", flow.z),
                ("eta_x", eta.x),
                ("eta_y", eta.y),
                ("eta_z", eta.z),
                ("height_m", m.height_m.unwrap_or(f64::NAN)),
                ("points_tracked", m.points_tracked as f64),
                ("landmarks_seen", m.landmarks_seen as f64),
                ("markers_seen", m.markers_seen as f64),
            ],
        )
        .map_err(mcap_error)
    }

    fn finish(self, path: &std::path::Path) -> anyhow::Result<()> {
        let bytes = self.writer.finish().map_err(mcap_error)?.into_inner();
        write_file(path, &bytes)
    }
}
