//! Issue 11: what a new user or an attacker tries. Each test is one of the reproducers:
//! outputs are complete or absent and never replace what they should not, closed or full
//! standard streams do not panic, inputs cannot exhaust the machine or escape their directory,
//! nonsense is refused with an accurate message.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail loudly on purpose"
)]

mod common;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use common::{assert_bad_input, assert_no_panic, deckland, read_summary, recording, stderr};

fn perceive_parts(rec: &Path, imu: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "perceive".to_string(),
        "--frames".into(),
        rec.join("frames").to_str().unwrap().into(),
        "--calib".into(),
        rec.join("camera.yaml").to_str().unwrap().into(),
        "--imu".into(),
        imu.to_str().unwrap().into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    deckland(&refs)
}

/// A scenario file in `dir` with `body` after its name.
fn scenario_file(dir: &Path, body: &str) -> PathBuf {
    let path = dir.join("s.toml");
    fs::write(&path, format!("name = \"s\"\n{body}")).unwrap();
    path
}

// ---------------------------------------------------------------------------------------------
// Outputs

#[test]
fn outputs_never_replace_links_fifos_or_devices() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("precious.txt");
    fs::write(&target, "keep me").unwrap();
    let link = dir.path().join("link.csv");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let fifo = dir.path().join("fifo.csv");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    for (out, kind) in [
        (link.as_path(), "a symbolic link"),
        (fifo.as_path(), "a FIFO"),
        (Path::new("/dev/full"), "a device"),
    ] {
        let output = deckland(&["sweep", "--set", "seed=1,2", "--out", out.to_str().unwrap()]);
        assert_bad_input(&output, &["refusing to write", kind]);
        let output = deckland(&["render", "-o", out.to_str().unwrap()]);
        // render wants a .png name first; a link named .png is refused as a link.
        assert_no_panic(&output);
        assert_eq!(output.status.code(), Some(2));
    }
    let png_link = dir.path().join("frame.png");
    std::os::unix::fs::symlink(&target, &png_link).unwrap();
    let output = deckland(&["render", "-o", png_link.to_str().unwrap()]);
    assert_bad_input(&output, &["refusing to write", "symbolic link"]);
    assert_eq!(fs::read_to_string(&target).unwrap(), "keep me");
    assert!(
        fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    // An output directory that is a link is refused too.
    let real = dir.path().join("real");
    fs::create_dir(&real).unwrap();
    let dir_link = dir.path().join("dirlink");
    std::os::unix::fs::symlink(&real, &dir_link).unwrap();
    let output = deckland(&["land", "--no-plots", "--out", dir_link.to_str().unwrap()]);
    assert_bad_input(&output, &["refusing to write into", "symbolic link"]);
    assert!(fs::read_dir(&real).unwrap().next().is_none());
}

#[test]
fn perceive_refuses_to_write_over_its_inputs_or_twice_to_one_file() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path());
    let imu = rec.join("imu.csv");
    let before = fs::read(&imu).unwrap();
    let output = perceive_parts(&rec, &imu, &["--out", imu.to_str().unwrap()]);
    assert_bad_input(
        &output,
        &["refusing to write --out", "it is the input", "imu.csv"],
    );
    assert_eq!(fs::read(&imu).unwrap(), before);
    let both = dir.path().join("x.csv");
    let output = perceive_parts(
        &rec,
        &imu,
        &[
            "--out",
            both.to_str().unwrap(),
            "--tracks",
            both.to_str().unwrap(),
        ],
    );
    assert_bad_input(&output, &["--out and --tracks are the same file"]);
    assert!(!both.exists());
    // A frame image as the output, through --recording.
    let frame = rec.join("frames").join("frame_00003.png");
    let output = deckland(&[
        "perceive",
        "--recording",
        rec.to_str().unwrap(),
        "--out",
        frame.to_str().unwrap(),
    ]);
    assert_bad_input(&output, &["it is the input"]);
}

#[test]
fn a_new_run_replaces_every_output_of_an_old_one_and_removes_what_it_does_not_write() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path());
    assert!(rec.join("frames").is_dir() && !rec.join("plots").exists());
    // With plots, into the recording's directory: the recording is removed, plots appear.
    let output = deckland(&[
        "land",
        "--out",
        rec.to_str().unwrap(),
        "--set",
        "duration_s=0.5",
    ]);
    assert_eq!(output.status.code(), Some(3), "{}", stderr(&output));
    for stale in ["frames", "imu.csv", "camera.yaml", "recording.toml"] {
        assert!(
            !rec.join(stale).exists(),
            "{stale} of the earlier run is still there"
        );
    }
    assert!(rec.join("plots").join("position.png").exists());
    // Without plots: the old plots go.
    let output = deckland(&[
        "land",
        "--no-plots",
        "--out",
        rec.to_str().unwrap(),
        "--set",
        "duration_s=0.5",
    ]);
    assert_eq!(output.status.code(), Some(3));
    assert!(!rec.join("plots").exists());
    assert!(rec.join("summary.json").exists() && rec.join("trajectory.csv").exists());
    // No staging directory is left beside it.
    let leftovers: Vec<_> = fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    // Files of the user's own in the directory are left alone.
    fs::write(rec.join("notes.txt"), "mine").unwrap();
    let output = deckland(&["land", "--no-plots", "--out", rec.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(0));
    assert_eq!(fs::read_to_string(rec.join("notes.txt")).unwrap(), "mine");
}

/// Runs `deckland args` with files limited to `kib` KiB (as on a nearly full disk: writes past
/// it fail with EFBIG).
fn with_file_limit(kib: u64, args: &[&str]) -> Output {
    let mut command = format!(
        "ulimit -f {kib}; trap '' XFSZ; exec '{}'",
        env!("CARGO_BIN_EXE_deckland")
    );
    for a in args {
        command.push_str(&format!(" '{a}'"));
    }
    Command::new("sh").arg("-c").arg(command).output().unwrap()
}

#[test]
fn a_full_disk_leaves_the_earlier_outputs_whole_and_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let output = deckland(&["land", "--no-plots", "--out", out.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(0));
    let summary = fs::read(out.join("summary.json")).unwrap();
    let trajectory = fs::read(out.join("trajectory.csv")).unwrap();
    assert!(trajectory.len() > 300_000);
    // 64 KiB: the trajectory (≈ 1.4 MB) cannot be written.
    let output = with_file_limit(
        64,
        &[
            "land",
            "--no-plots",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "seed=2",
        ],
    );
    assert_no_panic(&output);
    assert_eq!(output.status.code(), Some(1), "{}", stderr(&output));
    assert!(
        stderr(&output).contains("trajectory.csv"),
        "{}",
        stderr(&output)
    );
    assert_eq!(fs::read(out.join("summary.json")).unwrap(), summary);
    assert_eq!(fs::read(out.join("trajectory.csv")).unwrap(), trajectory);
    // render: an earlier frame stays whole.
    let png = dir.path().join("f.png");
    assert_eq!(
        deckland(&["render", "-o", png.to_str().unwrap()])
            .status
            .code(),
        Some(0)
    );
    let frame = fs::read(&png).unwrap();
    let output = with_file_limit(
        16,
        &["render", "--time-s", "3", "-o", png.to_str().unwrap()],
    );
    assert_eq!(output.status.code(), Some(1), "{}", stderr(&output));
    assert!(stderr(&output).contains("f.png"));
    assert_eq!(fs::read(&png).unwrap(), frame);
    // perceive: the previous good output stays.
    let rec = recording(dir.path());
    let measured = dir.path().join("m.csv");
    let output = deckland(&[
        "perceive",
        "--recording",
        rec.to_str().unwrap(),
        "--out",
        measured.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    let good = fs::read(&measured).unwrap();
    let output = with_file_limit(
        1,
        &[
            "perceive",
            "--recording",
            rec.to_str().unwrap(),
            "--out",
            measured.to_str().unwrap(),
        ],
    );
    assert_eq!(output.status.code(), Some(1), "{}", stderr(&output));
    assert_eq!(fs::read(&measured).unwrap(), good);
    let leftovers = fs::read_dir(dir.path())
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .contains("partial")
        })
        .count();
    assert_eq!(leftovers, 0);
}

// ---------------------------------------------------------------------------------------------
// Closed and full standard streams

fn run_with_closed_stdout(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_deckland"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The reader goes away at once, as `| true` does.
    drop(child.stdout.take());
    child.wait_with_output().unwrap()
}

#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    let output = run_with_closed_stdout(&["scenarios"]);
    assert_no_panic(&output);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    let dir = tempfile::tempdir().unwrap();
    let output =
        run_with_closed_stdout(&["land", "--no-plots", "-o", dir.path().to_str().unwrap()]);
    assert_no_panic(&output);
    // The exit code still says how the landing went.
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    assert!(dir.path().join("summary.json").exists());
}

#[test]
fn a_full_standard_output_is_one_error_and_a_full_standard_error_is_survived() {
    let dir = tempfile::tempdir().unwrap();
    let full = || {
        fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap()
    };
    let output = Command::new(env!("CARGO_BIN_EXE_deckland"))
        .args(["land", "--no-plots", "-o", dir.path().to_str().unwrap()])
        .stdout(full())
        .output()
        .unwrap();
    assert_no_panic(&output);
    assert_eq!(output.status.code(), Some(1));
    assert!(
        stderr(&output).contains("cannot write to standard output"),
        "{}",
        stderr(&output)
    );
    // Warnings (the condition does not hold) to a full standard error.
    let output = Command::new(env!("CARGO_BIN_EXE_deckland"))
        .args([
            "land",
            "paper-oscillating",
            "--no-plots",
            "-o",
            dir.path().join("w").to_str().unwrap(),
            "--set",
            "controller.k3_mps=0.5",
        ])
        .stderr(full())
        .output()
        .unwrap();
    assert!(
        matches!(output.status.code(), Some(0 | 3)),
        "{:?}",
        output.status
    );
}

// ---------------------------------------------------------------------------------------------
// Inputs that would exhaust the machine

/// A camera_info whose `camera_name` expands a nested alias a billion times.
#[test]
fn a_calibration_with_nested_aliases_is_refused_before_it_expands() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path());
    let mut yaml = String::from("a: &a [\"x\",\"x\",\"x\",\"x\",\"x\",\"x\",\"x\",\"x\",\"x\"]\n");
    for (i, name) in ["b", "c", "d", "e", "f", "g", "h", "i"].iter().enumerate() {
        let previous = ["a", "b", "c", "d", "e", "f", "g", "h"][i];
        yaml.push_str(&format!(
            "{name}: &{name} [*{previous},*{previous},*{previous},*{previous},*{previous},*{previous},*{previous},*{previous},*{previous}]\n"
        ));
    }
    yaml.push_str(&fs::read_to_string(rec.join("camera.yaml")).unwrap());
    let calib = dir.path().join("laughs.yaml");
    fs::write(&calib, yaml).unwrap();
    let output = deckland(&[
        "perceive",
        "--frames",
        rec.join("frames").to_str().unwrap(),
        "--calib",
        calib.to_str().unwrap(),
        "--imu",
        rec.join("imu.csv").to_str().unwrap(),
        "--out",
        dir.path().join("m.csv").to_str().unwrap(),
    ]);
    assert_bad_input(&output, &["anchors and aliases"]);
    // In a scenario file's calibration too.
    let scenario = scenario_file(dir.path(), "[camera]\ncalibration_file = \"laughs.yaml\"\n");
    let output = deckland(&[
        "land",
        scenario.to_str().unwrap(),
        "-o",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert_bad_input(&output, &["camera.calibration_file", "anchors and aliases"]);
}

#[test]
fn a_calibration_larger_than_the_scenario_cap_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path());
    let text = fs::read_to_string(rec.join("camera.yaml"))
        .unwrap()
        .replace("image_width: 320", "image_width: 16384")
        .replace("image_height: 240", "image_height: 16384");
    fs::write(dir.path().join("huge.yaml"), text).unwrap();
    let scenario = scenario_file(dir.path(), "[camera]\ncalibration_file = \"huge.yaml\"\n");
    let output = deckland(&[
        "land",
        scenario.to_str().unwrap(),
        "-o",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert_bad_input(&output, &["image_width", "[2, 8192]"]);
}

#[test]
fn sweeps_threads_and_jobs_are_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.csv");
    let hundred: Vec<String> = (1..=100).map(|k| k.to_string()).collect();
    let list = hundred.join(",");
    let sets = [
        format!("seed={list}"),
        format!(
            "controller.k3_mps={}",
            hundred
                .iter()
                .map(|k| format!("{k}.5"))
                .collect::<Vec<_>>()
                .join(",")
        ),
        format!(
            "controller.k1_mps2={}",
            hundred
                .iter()
                .map(|k| format!("0.{k}"))
                .collect::<Vec<_>>()
                .join(",")
        ),
        format!(
            "initial.height_m={}",
            hundred
                .iter()
                .map(|k| format!("{k}.25"))
                .collect::<Vec<_>>()
                .join(",")
        ),
    ];
    let mut args = vec!["sweep".to_string()];
    for s in &sets {
        args.push("--set".into());
        args.push(s.clone());
    }
    args.extend(["--out".into(), out.to_str().unwrap().into()]);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let started = std::time::Instant::now();
    let output = deckland(&refs);
    assert_bad_input(&output, &["100000000 runs", "more than 10000"]);
    assert!(started.elapsed().as_secs() < 10);
    assert!(!out.exists());
    let output = deckland(&[
        "sweep",
        "--set",
        "seed=1,2",
        "--jobs",
        "100000",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_bad_input(&output, &["--jobs 100000 is more than"]);
    let rec = recording(dir.path());
    let output = deckland(&[
        "perceive",
        "--recording",
        rec.to_str().unwrap(),
        "--threads",
        "100000",
    ]);
    assert_bad_input(&output, &["--threads 100000 is more than"]);
}

#[test]
fn an_endless_or_unterminated_csv_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path());
    let out = dir.path().join("m.csv");
    let output = perceive_parts(
        &rec,
        Path::new("/dev/zero"),
        &["--out", out.to_str().unwrap()],
    );
    assert_bad_input(&output, &["/dev/zero", "not a regular file"]);
    let long = dir.path().join("long.csv");
    fs::write(&long, "t_ns,".to_string() + &"9".repeat(200_000)).unwrap();
    let output = perceive_parts(&rec, &long, &["--out", out.to_str().unwrap()]);
    assert_bad_input(&output, &["long.csv", "longer than 65536 bytes"]);
}

/// A PNG whose header claims `width × height` and that holds no pixels.
fn png_header(width: u32, height: u32) -> Vec<u8> {
    fn crc32(bytes: &[u8]) -> u32 {
        let mut crc = 0xffff_ffffu32;
        for &b in bytes {
            crc ^= u32::from(b);
            for _ in 0..8 {
                crc = if crc & 1 == 1 {
                    (crc >> 1) ^ 0xedb8_8320
                } else {
                    crc >> 1
                };
            }
        }
        !crc
    }
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend(width.to_be_bytes());
    ihdr.extend(height.to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]);
    let mut png = vec![0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
    png.extend(13u32.to_be_bytes());
    png.extend(&ihdr);
    png.extend(crc32(&ihdr).to_be_bytes());
    // An empty image-data chunk and the end: the header is complete, the pixels absent.
    for chunk in [b"IDAT", b"IEND"] {
        png.extend(0u32.to_be_bytes());
        png.extend(chunk);
        png.extend(crc32(chunk).to_be_bytes());
    }
    png
}

#[test]
fn a_frame_claiming_a_huge_size_is_a_size_mismatch_not_a_decode() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path());
    fs::write(
        rec.join("frames").join("frame_00004.png"),
        png_header(50_000, 50_000),
    )
    .unwrap();
    let output = deckland(&[
        "perceive",
        "--recording",
        rec.to_str().unwrap(),
        "--out",
        dir.path().join("m.csv").to_str().unwrap(),
    ]);
    assert_bad_input(&output, &["frame_00004.png is 50000×50000 px", "320×240"]);
}

// ---------------------------------------------------------------------------------------------
// Paths

#[test]
fn frame_paths_must_stay_inside_their_directory() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path());
    let list = rec.join("frames").join("frames.csv");
    let good = fs::read_to_string(&list).unwrap();
    let out = dir.path().join("m.csv");
    let outside = dir.path().join("outside.png");
    fs::copy(rec.join("frames").join("frame_00001.png"), &outside).unwrap();
    std::os::unix::fs::symlink(&outside, rec.join("frames").join("link.png")).unwrap();
    fs::create_dir(rec.join("frames").join("adir")).unwrap();
    for (entry, expected) in [
        (
            "../../../etc/passwd",
            "not inside the frame list's directory",
        ),
        ("/etc/passwd", "not inside the frame list's directory"),
        ("link.png", "leads outside the frame list's directory"),
        ("adir", "is a directory, not an image"),
    ] {
        fs::write(&list, good.replacen("frame_00002.png", entry, 1)).unwrap();
        let output = deckland(&[
            "perceive",
            "--recording",
            rec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_bad_input(&output, &["frames.csv: line 4", expected]);
    }
}

// ---------------------------------------------------------------------------------------------
// Nonsense refused, and messages that say what is wrong

#[test]
fn every_value_is_validated_whatever_the_mode_uses() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    for (set, key) in [
        ("mission.sinusoid_period_s=nan", "mission.sinusoid_period_s"),
        ("measurement.points=10000000000", "measurement.points"),
        ("measurement.gps_hz=0", "measurement.gps_hz"),
        (
            "measurement.pyramid_levels=99",
            "measurement.pyramid_levels",
        ),
    ] {
        let output = deckland(&["land", "--set", set, "-o", out.to_str().unwrap()]);
        assert_bad_input(&output, &[key]);
        let output = deckland(&[
            "land",
            "paper-vision",
            "--set",
            set,
            "-o",
            out.to_str().unwrap(),
        ]);
        assert_bad_input(&output, &[key]);
    }
    // A gain no vehicle can follow (and whose condition would "hold").
    let output = deckland(&[
        "land",
        "--set",
        "controller.k3_mps=1.7e308",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_bad_input(&output, &["controller.k3_mps", "1.7e308", "(0, 1000]"]);
    assert!(!out.exists());
}

#[test]
fn impossible_sensor_input_is_refused_or_reported() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path());
    let imu_text = fs::read_to_string(rec.join("imu.csv")).unwrap();
    let lines: Vec<&str> = imu_text.lines().collect();
    let out = dir.path().join("m.csv");
    let write_imu = |lines: &[String]| {
        let path = dir.path().join("imu-edit.csv");
        fs::write(&path, lines.join("\n") + "\n").unwrap();
        path
    };
    let mut edited: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let mut cells: Vec<String> = edited[10].split(',').map(String::from).collect();
    cells[2] = "1000000".into();
    edited[10] = cells.join(",");
    let output = perceive_parts(&rec, &write_imu(&edited), &["--out", out.to_str().unwrap()]);
    assert_bad_input(&output, &["line 11", "gyro", "range"]);
    let mut edited: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let mut cells: Vec<String> = edited[10].split(',').map(String::from).collect();
    cells[8] = "1.5".into();
    edited[10] = cells.join(",");
    let output = perceive_parts(&rec, &write_imu(&edited), &["--out", out.to_str().unwrap()]);
    assert_bad_input(&output, &["line 11", "norm"]);
    let mut edited: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let mut cells: Vec<String> = edited[10].split(',').map(String::from).collect();
    cells[3] = "inf".into();
    edited[10] = cells.join(",");
    let output = perceive_parts(&rec, &write_imu(&edited), &["--out", out.to_str().unwrap()]);
    assert_bad_input(&output, &["line 11", "not a finite number"]);
    // A 0.2 s gap: reported, and the frames are still measured.
    let edited: Vec<String> = lines
        .iter()
        .enumerate()
        .filter(|(i, _)| !(100..300).contains(i))
        .map(|(_, l)| l.to_string())
        .collect();
    let output = perceive_parts(&rec, &write_imu(&edited), &["--out", out.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    assert!(
        stderr(&output).contains("1 gap(s) between IMU samples longer than 50 ms"),
        "{}",
        stderr(&output)
    );
    // A lever arm of a million kilometres.
    let output = perceive_parts(
        &rec,
        &rec.join("imu.csv"),
        &["--out", out.to_str().unwrap(), "--mount", "0,0,0,1e9,0,0"],
    );
    assert_bad_input(&output, &["--mount", "±10 m"]);
}

#[test]
fn calibrations_that_describe_no_real_camera_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path());
    let text = fs::read_to_string(rec.join("camera.yaml")).unwrap();
    let out = dir.path().join("m.csv");
    let calib = dir.path().join("c.yaml");
    let try_calib = |text: String| {
        fs::write(&calib, text).unwrap();
        deckland(&[
            "perceive",
            "--frames",
            rec.join("frames").to_str().unwrap(),
            "--calib",
            calib.to_str().unwrap(),
            "--imu",
            rec.join("imu.csv").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    // A principal point far outside the image.
    let data_line = text
        .lines()
        .find(|l| l.contains("data: [") && l.contains(", 0, 1]"))
        .unwrap();
    let cells: Vec<&str> = data_line.split(", ").collect();
    let far = data_line.replacen(cells[2], "5000.0", 1);
    let output = try_calib(text.replacen(data_line, &far, 1));
    assert_bad_input(&output, &["cx", "on the image"]);
    // Distortion that folds the image back on itself.
    let distortion = text.lines().find(|l| l.contains("data: [-0.05")).unwrap();
    let output = try_calib(text.replacen(distortion, "  data: [-5.0, 0.0, 0.0, 0.0, 0.0]", 1));
    assert_bad_input(&output, &["inverted over the whole image"]);
    // A byte-order mark is fine.
    let output = try_calib(format!("\u{feff}{text}"));
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
}

#[test]
fn grey_frames_say_that_the_target_needs_colour() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path());
    for entry in fs::read_dir(rec.join("frames")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "png") {
            let grey = image::open(&path).unwrap().into_luma8();
            grey.save(&path).unwrap();
        }
    }
    let output = deckland(&[
        "perceive",
        "--recording",
        rec.to_str().unwrap(),
        "--out",
        dir.path().join("m.csv").to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    assert!(
        stderr(&output).contains("16 of the 16 frames have no colour"),
        "{}",
        stderr(&output)
    );
}

#[test]
fn messages_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = out.to_str().unwrap();
    let output = deckland(&["land", "--set", "duration_s=0.001", "-o", o]);
    assert_bad_input(&output, &["[0.01, 7200] s"]);
    let output = deckland(&["land", "--set", "seed=18446744073709551615", "-o", o]);
    assert_bad_input(
        &output,
        &["not a number TOML can hold", "9223372036854775807"],
    );
    let file = scenario_file(dir.path(), "seed = 18446744073709551615\n");
    let output = deckland(&["land", file.to_str().unwrap(), "-o", o]);
    assert_bad_input(&output, &["line 2", "9223372036854775807"]);
    let output = deckland(&["land", "--set", "initial.height_m=1e300", "-o", o]);
    assert_bad_input(&output, &["1e300"]);
    assert!(!stderr(&output).contains("000000000000"));
    let afile = dir.path().join("afile");
    fs::write(&afile, "x").unwrap();
    let output = deckland(&[
        "sweep",
        "--set",
        "seed=1,2",
        "--out",
        afile.join("x.csv").to_str().unwrap(),
    ]);
    assert_bad_input(&output, &["is not a directory"]);
    // A scenario path that is a directory or a FIFO is not read.
    let fifo = dir.path().join("scenario.fifo");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let output = deckland(&["land", fifo.to_str().unwrap(), "-o", o]);
    assert_bad_input(&output, &["not a regular file"]);
    assert!(!out.exists());
    let _ = read_summary;
}
