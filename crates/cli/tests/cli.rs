//! Black-box tests of the `deckland` binary: outputs, exit codes, and bad input that must leave
//! the output directory untouched.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail loudly on purpose"
)]

use std::path::Path;
use std::process::Output;

mod common;
use common::*;

/// Runs `land SCENARIO --no-plots --out OUT --set OVERRIDE` and returns the output.
fn land_with(scenario: &str, out: &Path, assignment: &str) -> Output {
    deckland(&[
        "land",
        scenario,
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
        "--set",
        assignment,
    ])
}

const FIGURES: [&str; 8] = [
    "position",
    "centroid_q",
    "velocity",
    "flow_w",
    "vertical",
    "deck_motion",
    "wind",
    "trajectory_3d",
];

#[test]
fn land_on_the_default_scenario_writes_summary_trajectory_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let output = deckland(&["land", "--out", out.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    let text = stdout(&output);
    assert!(text.contains("landed            yes"), "{text}");

    let summary = read_summary(&out);
    for key in [
        "scenario",
        "seed",
        "landed",
        "touchdown_time_s",
        "touchdown_vertical_speed_mps",
        "touchdown_horizontal_speed_mps",
        "touchdown_lateral_error_m",
        "min_height_before_touchdown_m",
        "theorem",
        "wall_time_s",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(summary["scenario"], "default");
    assert_eq!(summary["landed"], true);
    let theorem = &summary["theorem"];
    assert!(theorem["margin_over_counted_mps2"].as_f64().unwrap() > 0.0);
    assert_eq!(theorem["holds_for_counted_terms"], true);
    // The default scenario flies real rotors: the bound leaves their lag out, so the theorem
    // certifies nothing, and the summary says so.
    assert_eq!(theorem["certified"], false);
    assert!(theorem["omits"].as_str().unwrap().contains("rotor"));

    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(csv.starts_with("time_s,north_m,east_m,down_m,"));
    assert!(csv.lines().count() > 1000);

    for stem in FIGURES {
        let png = out.join("plots").join(format!("{stem}.png"));
        let decoded = image::open(&png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
        assert!(decoded.width() >= 1000 && decoded.height() >= 300);
        let svg = std::fs::read_to_string(out.join("plots").join(format!("{stem}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
    }
}

#[test]
fn the_same_scenario_and_seed_give_a_bit_identical_trajectory_csv() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str| {
        let out = dir.path().join(name);
        let output = deckland(&[
            "land",
            "paper-stochastic",
            "--no-plots",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
        assert!(!out.join("plots").exists(), "--no-plots draws nothing");
        std::fs::read(out.join("trajectory.csv")).unwrap()
    };
    assert!(run("a") == run("b"));
}

#[test]
fn a_scenario_file_path_and_overrides_are_honoured() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = format!(
        "{}/../../scenarios/paper-oscillating.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let out = dir.path().join("o");
    let output = deckland(&[
        "land",
        &scenario,
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "vehicle.actuators=ideal",
        "--set",
        "seed=9",
    ]);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    let summary = read_summary(&out);
    assert_eq!(summary["scenario"], "paper-oscillating");
    assert_eq!(summary["seed"], 9);
    assert_eq!(summary["actuators"], "ideal");
}

#[test]
fn a_run_that_does_not_land_exits_3_and_still_writes_its_results() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let output = land_with("paper-oscillating", &out, "duration_s=3");
    assert_eq!(output.status.code(), Some(3), "{}", stderr(&output));
    let summary = read_summary(&out);
    assert_eq!(summary["landed"], false);
    assert_eq!(summary["outcome"], "timeout");
}

#[test]
fn a_violated_convergence_condition_warns_but_runs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let output = land_with("paper-oscillating", &out, "controller.k3_mps=1");
    assert!(
        stderr(&output).contains("warning: the convergence condition"),
        "{}",
        stderr(&output)
    );
    let summary = read_summary(&out);
    assert!(
        summary["theorem"]["margin_over_counted_mps2"]
            .as_f64()
            .unwrap()
            < 0.0
    );
    assert_eq!(summary["theorem"]["holds_for_counted_terms"], false);
    assert_eq!(summary["theorem"]["certified"], false);
}

fn assert_rejected(dir: &Path, args: &[&str], expected_in_error: &str) {
    let out = dir.join("must-not-exist");
    let mut all = args.to_vec();
    let out_str = out.to_str().unwrap().to_string();
    all.extend(["--out", &out_str]);
    let output = deckland(&all);
    let err = stderr(&output);
    assert_eq!(output.status.code(), Some(2), "args {args:?}: {err}");
    assert!(
        err.contains(expected_in_error),
        "args {args:?}: expected {expected_in_error:?} in {err}"
    );
    assert_eq!(
        err.lines().filter(|l| l.starts_with("error")).count(),
        1,
        "one error: {err}"
    );
    assert!(
        !out.exists(),
        "args {args:?}: the output directory was created"
    );
}

#[test]
fn bad_input_gives_one_clear_error_exit_code_2_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_string()
    };
    let unknown = write(
        "unknown.toml",
        "name = \"x\"\n[controller]\nk3_mpss = 4.0\n",
    );
    let wrong_type = write(
        "type.toml",
        "name = \"x\"\n[initial]\nheight_m = \"high\"\n",
    );
    let syntax = write("syntax.toml", "name = \"x\"\n[initial\nheight_m = 3\n");
    let negative = write(
        "negative.toml",
        "name = \"x\"\n[controller]\nk1_mps2 = -1.0\n",
    );
    let zero_flow = write("flow.toml", "name = \"x\"\n[controller]\nw_d_per_s = 0.0\n");
    let cut = write(
        "cut.toml",
        "name = \"x\"\n[touchdown]\ncut = \"height\"\nd_cut_m = 6.0\n",
    );

    assert_rejected(dir.path(), &["land", &unknown], "controller.k3_mpss");
    assert_rejected(dir.path(), &["land", &wrong_type], "initial.height_m");
    assert_rejected(dir.path(), &["land", &syntax], "line 2");
    assert_rejected(dir.path(), &["land", &negative], "controller.k1_mps2");
    assert_rejected(dir.path(), &["land", &zero_flow], "controller.w_d_per_s");
    assert_rejected(dir.path(), &["land", &cut], "touchdown.d_cut_m");
    assert_rejected(
        dir.path(),
        &["land", "--set", "controller.k2_s=-2"],
        "controller.k2_s",
    );
    assert_rejected(dir.path(), &["land", "--set", "nonsense"], "--set nonsense");
    assert_rejected(
        dir.path(),
        &["land", "no-such-scenario"],
        "no-such-scenario",
    );
}

#[test]
fn an_output_path_that_is_a_file_is_rejected_before_running() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("file");
    std::fs::write(&file, "keep me").unwrap();
    let output = deckland(&["land", "--out", file.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr(&output).contains("not a directory"));
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
    // A directory that cannot be created (its parent is a file) is bad input too.
    let below_file = file.join("sub");
    let output = deckland(&["land", "--out", below_file.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2), "{}", stderr(&output));
    assert!(stderr(&output).contains("cannot create output directory"));
}

#[test]
fn help_explains_the_commands_and_options() {
    let top = stdout(&deckland(&["--help"]));
    assert!(
        top.contains("land") && top.contains("scenarios") && top.contains("Exit codes"),
        "{top}"
    );
    let land = stdout(&deckland(&["land", "--help"]));
    for option in ["--out", "--set", "--no-plots", "SCENARIO"] {
        assert!(land.contains(option), "land --help lacks {option}: {land}");
    }
}

#[test]
fn scenarios_lists_the_built_ins_and_prints_one() {
    let list = stdout(&deckland(&["scenarios"]));
    for name in ["default", "paper-oscillating", "paper-stochastic"] {
        assert!(list.contains(name), "{list}");
    }
    let text = stdout(&deckland(&["scenarios", "paper-oscillating"]));
    assert!(text.contains("name = \"paper-oscillating\""));
    assert_eq!(deckland(&["scenarios", "nope"]).status.code(), Some(2));
}

#[test]
fn render_writes_the_cameras_view_as_png() {
    let dir = tempfile::tempdir().unwrap();
    let rgb = dir.path().join("f.png");
    let output = deckland(&[
        "render",
        "paper-oscillating",
        "--time-s",
        "2.5",
        "-o",
        rgb.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    let frame = image::open(&rgb).unwrap();
    assert_eq!((frame.width(), frame.height()), (640, 480));
    assert!(matches!(frame, image::DynamicImage::ImageRgb8(_)));

    let grey = dir.path().join("g.png");
    let output = deckland(&[
        "render",
        "--gray",
        "-o",
        grey.to_str().unwrap(),
        "--set",
        "camera.width_px=320",
        "--set",
        "camera.height_px=240",
    ]);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    let frame = image::open(&grey).unwrap();
    assert!(matches!(frame, image::DynamicImage::ImageLuma8(_)));
    assert_eq!((frame.width(), frame.height()), (320, 240));
}

#[test]
fn render_rejects_times_after_the_run_and_non_png_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let late = dir.path().join("late.png");
    let output = deckland(&["render", "--time-s", "1000", "-o", late.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr(&output).contains("after the end of the run"));
    assert!(!late.exists());
    let jpeg = dir.path().join("f.jpg");
    let output = deckland(&["render", "-o", jpeg.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2));
    assert!(!jpeg.exists());
}

#[test]
fn land_with_frames_writes_one_png_per_camera_frame() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let output = deckland(&[
        "land",
        "paper-oscillating",
        "--no-plots",
        "--frames",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "duration_s=0.3",
        "--set",
        "camera.width_px=160",
        "--set",
        "camera.height_px=120",
    ]);
    // A 0.3 s run does not land (exit 3) but still writes its frames: t = 0, 1/30, …, 0.3 s.
    assert_eq!(output.status.code(), Some(3), "{}", stderr(&output));
    let pngs = std::fs::read_dir(out.join("frames"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "png")
        })
        .count();
    assert_eq!(pngs, 10);
    assert!(out.join("frames").join("frame_00009.png").exists());
    // With the frame list, the IMU and the calibration: a recording `perceive` reads.
    let list = std::fs::read_to_string(out.join("frames").join("frames.csv")).unwrap();
    assert_eq!(list.lines().count(), 11);
    assert!(list.starts_with("t_ns,t_s,file\n0,0.0,frame_00000.png\n34000000,0.034,"));
    assert!(out.join("imu.csv").exists() && out.join("camera.yaml").exists());
    // The IMU history at 1 kHz from switch-on: the attitude at 0, then 300 samples.
    let imu = std::fs::read_to_string(out.join("imu.csv")).unwrap();
    assert_eq!(imu.lines().count(), 302);
    assert!(imu.lines().nth(1).unwrap().starts_with("0,0.0,,,,,,,"));
    let meta = std::fs::read_to_string(out.join("recording.toml")).unwrap();
    assert!(
        meta.contains("format = 1") && meta.contains("[perception]"),
        "{meta}"
    );
}

fn perceive(rec: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "perceive".to_string(),
        "--frames".into(),
        rec.join("frames").to_str().unwrap().into(),
        "--calib".into(),
        rec.join("camera.yaml").to_str().unwrap().into(),
        "--imu".into(),
        rec.join("imu.csv").to_str().unwrap().into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    deckland(&refs)
}

#[test]
fn perceive_measures_a_recording_one_row_per_frame() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path());
    let out = dir.path().join("m.csv");
    let output = perceive(&rec, &["--out", out.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t_ns,t_s,q_x,q_y,q_z,w_x,w_y,w_z,eta_x,eta_y,eta_z,height_m,points_tracked,landmarks_seen,markers_seen,estimator"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 16, "0.5 s at 30 frames/s");
    // No flow in the first frame; then W in every frame, tracked from many points.
    assert_eq!(rows[0][5], "NaN");
    for row in &rows[1..] {
        let w: f64 = row[5].parse().unwrap();
        assert!(
            w.is_finite() && row[12].parse::<usize>().unwrap() > 50,
            "{row:?}"
        );
        assert_eq!(row[15], "wls");
    }
    assert!(
        stderr(&output).contains("ms per frame"),
        "{}",
        stderr(&output)
    );
}

#[test]
fn perceive_rejects_bad_recordings_naming_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path());
    let frames = rec.join("frames").join("frames.csv");
    let imu = rec.join("imu.csv");
    let original_frames = std::fs::read_to_string(&frames).unwrap();
    let original_imu = std::fs::read_to_string(&imu).unwrap();
    let out = dir.path().join("never.csv");
    let check = |expected: &[&str]| {
        let output = perceive(&rec, &["--out", out.to_str().unwrap()]);
        assert_bad_input(&output, expected);
        assert!(!out.exists(), "nothing is written on bad input");
    };
    // A malformed frame row, a missing image, times that do not increase.
    std::fs::write(
        &frames,
        original_frames.replacen("\n0,0.0,frame_00000.png", "\nzero,0.0,frame_00000.png", 1),
    )
    .unwrap();
    check(&["frames.csv: line 2", "t_ns"]);
    std::fs::write(
        &frames,
        original_frames.replacen("frame_00003.png", "missing.png", 1),
    )
    .unwrap();
    check(&["frames.csv: line 5", "missing.png"]);
    std::fs::write(
        &frames,
        format!("{original_frames}100000000,0.1,frame_00001.png\n"),
    )
    .unwrap();
    check(&["line 18", "increase"]);
    // A frame after the IMU's last sample.
    std::fs::write(
        &frames,
        format!("{original_frames}9000000000,9.0,frame_00001.png\n"),
    )
    .unwrap();
    check(&["frames.csv: line 18", "outside the IMU"]);
    std::fs::write(&frames, &original_frames).unwrap();
    // A malformed IMU row.
    let mut lines: Vec<String> = original_imu.lines().map(String::from).collect();
    let mut cells: Vec<&str> = lines[4].split(',').collect();
    cells[2] = "x";
    lines[4] = cells.join(",");
    std::fs::write(&imu, lines.join("\n")).unwrap();
    check(&["imu.csv: line 5", "gyro_x_rps"]);
    std::fs::write(&imu, &original_imu).unwrap();
    // An image whose size differs from the calibration.
    let frame = rec.join("frames").join("frame_00002.png");
    image::RgbImage::new(100, 80).save(&frame).unwrap();
    check(&["frame_00002.png is 100×80 px", "320×240"]);
    // A bad mount.
    let output = perceive(&rec, &["--out", out.to_str().unwrap(), "--mount", "1,2"]);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr(&output).contains("--mount"));
}

#[test]
fn a_corrupt_frame_gives_a_nan_row_and_a_warning_and_the_run_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path());
    std::fs::write(rec.join("frames").join("frame_00005.png"), b"not a png").unwrap();
    let out = dir.path().join("m.csv");
    let output = perceive(&rec, &["--out", out.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    assert!(stderr(&output).contains("warning") && stderr(&output).contains("frame_00005.png"));
    let text = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 16);
    assert!(rows[5].contains("NaN,NaN,NaN,NaN,NaN,NaN"), "{}", rows[5]);
    // The frame after it starts the flow afresh; the one after that has W again.
    assert!(rows[6].split(',').nth(5) == Some("NaN"));
    assert!(
        rows[7]
            .split(',')
            .nth(5)
            .unwrap()
            .parse::<f64>()
            .unwrap()
            .is_finite()
    );
}

/// Issue 10: `perceive` on a `land --frames` recording of `paper-vision` measures every frame
/// exactly as the pipeline did in the loop: the same q, W, height, points and corners, bit for
/// bit (both files hold round-trip numbers, so equal text is equal values).
#[test]
fn perceive_on_a_land_recording_reproduces_the_loop_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("pv");
    let output = deckland(&[
        "land",
        "paper-vision",
        "--no-plots",
        "--frames",
        "--out",
        rec.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    let measured = dir.path().join("m.csv");
    let output = deckland(&[
        "perceive",
        "--recording",
        rec.to_str().unwrap(),
        "--out",
        measured.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    let read = |path: &Path| -> Vec<std::collections::HashMap<String, String>> {
        let mut reader = csv::Reader::from_path(path).unwrap();
        let headers = reader.headers().unwrap().clone();
        reader
            .records()
            .map(|r| {
                let r = r.unwrap();
                headers
                    .iter()
                    .zip(r.iter())
                    .map(|(h, v)| (h.to_string(), v.to_string()))
                    .collect()
            })
            .collect()
    };
    let in_loop = read(&rec.join("vision.csv"));
    let offline = read(&measured);
    assert_eq!(in_loop.len(), 725, "paper-vision takes 725 frames");
    assert_eq!(offline.len(), in_loop.len());
    let columns = [
        "t_ns",
        "q_x",
        "q_y",
        "q_z",
        "w_x",
        "w_y",
        "w_z",
        "height_m",
        "points_tracked",
        "landmarks_seen",
        "markers_seen",
    ];
    let mut with_q = 0;
    for (a, b) in in_loop.iter().zip(&offline) {
        for c in columns {
            assert_eq!(a[c], b[c], "{c} at t_ns = {}", a["t_ns"]);
        }
        with_q += usize::from(a["q_x"] != "NaN");
    }
    // The comparison covers frames with and without the target.
    assert!(with_q > 500 && with_q < 725, "{with_q} frames with q");
}

/// Issue 17: `perceive --bag` on bags it cannot use: exit 2, the file (and the topic and the
/// message's index where there is one) named, nothing written.
#[test]
fn perceive_bag_refuses_unusable_bags_naming_the_topic_and_message() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never.csv");
    let small = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/bag/small.mcap");
    let not_mcap = dir.path().join("not.mcap");
    std::fs::write(&not_mcap, b"this is not an MCAP file at all").unwrap();
    let empty_dir = dir.path().join("bag_dir");
    std::fs::create_dir(&empty_dir).unwrap();
    let check = |bag: &Path, extra: &[&str], expected: &[&str]| {
        let mut args = vec!["perceive", "--bag", bag.to_str().unwrap(), "--out"];
        args.push(out.to_str().unwrap());
        args.extend_from_slice(extra);
        assert_bad_input(&deckland(&args), expected);
        assert!(!out.exists(), "nothing is written on bad input");
    };
    // The small bag's 4 × 3 image against its 640 × 480 CameraInfo.
    check(
        &small,
        &[],
        &["small.mcap: topic /img, message 0", "4×3 px", "640×480"],
    );
    check(
        &small,
        &["--image-topic", "/nope"],
        &["--image-topic /nope", "no such topic", "/imu"],
    );
    check(
        &small,
        &["--imu-topic", "/img"],
        &[
            "--imu-topic /img",
            "sensor_msgs/msg/Image, not sensor_msgs/msg/Imu",
        ],
    );
    check(&not_mcap, &[], &["not.mcap: not a readable MCAP file"]);
    check(
        &empty_dir,
        &[],
        &["bag_dir: the directory holds no .mcap file"],
    );
    check(&dir.path().join("missing.mcap"), &[], &["missing.mcap"]);
    // Topic flags without a bag.
    let output = deckland(&["perceive", "--image-topic", "/img"]);
    assert_eq!(output.status.code(), Some(2), "{}", stderr(&output));
}

/// Issue 17: `land --mcap` into a directory that does not exist is refused before the run.
#[test]
fn land_mcap_refuses_an_unwritable_path_before_running() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no/such/dir/run.mcap");
    let output = deckland(&[
        "land",
        "paper-vision",
        "--no-plots",
        "-o",
        dir.path().join("out").to_str().unwrap(),
        "--mcap",
        path.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2), "{}", stderr(&output));
    assert!(stderr(&output).contains("--mcap"), "{}", stderr(&output));
    assert!(!dir.path().join("out").exists());
}
