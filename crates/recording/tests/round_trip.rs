//! A recording written by the writer reads back to exactly what was written, and bad recordings
//! are refused with the file and line named.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail loudly on purpose"
)]

use std::fs;
use std::path::Path;

use image::{Rgb, RgbImage};
use nalgebra::{UnitQuaternion, Vector3};

use deckland_ibvs::InertialSample;
use deckland_recording::{Recording, RecordingMeta, RecordingWriter, write_png};
use deckland_vision::camera::{BrownConrady, CameraCalibration, CameraMount, PinholeIntrinsics};
use deckland_vision::flow::FlowEstimator;
use deckland_vision::perception::{DeckNormalSource, PerceptionSettings};

fn calibration() -> CameraCalibration {
    CameraCalibration {
        intrinsics: PinholeIntrinsics::from_horizontal_fov(64, 48, 1.3),
        distortion: BrownConrady {
            k1: -0.051234567,
            k2: 0.0041,
            p1: 0.00037,
            p2: -0.00021,
            k3: 1e-5,
        },
        camera_name: Some("test_cam".to_string()),
        readout_s: 0.0125,
    }
}

fn meta() -> RecordingMeta {
    let default = CameraMount::default();
    RecordingMeta {
        source: "round-trip test".to_string(),
        mount: CameraMount {
            camera_from_body: default.camera_from_body
                * UnitQuaternion::from_euler_angles(0.01, 0.2, -0.03),
            camera_position_in_body_m: Vector3::new(0.05, -0.01, 0.1 / 3.0),
        },
        perception: Some(PerceptionSettings {
            estimator: FlowEstimator::Annulus,
            derotate: false,
            points: 123,
            pyramid_levels: 2,
            predict_tracks: false,
            square_side_m: 0.7,
            deck_normal: DeckNormalSource::IMAGE,
            deck_flow_radius_m: Some(2.7),
            // Not the default: the round trip must keep it.
            markers: true,
            // The readout is the calibration's (round-tripped there), not the settings'.
            readout_s: 0.0,
        }),
    }
}

/// An image with every pixel different.
fn frame(seed: u32) -> RgbImage {
    RgbImage::from_fn(64, 48, |x, y| {
        let v = x
            .wrapping_mul(2_654_435_761)
            .wrapping_add(y * 40_503 + seed * 977);
        Rgb([(v >> 3) as u8, (v >> 11) as u8, (v >> 19) as u8])
    })
}

fn imu_rows() -> Vec<(u64, Option<InertialSample>, UnitQuaternion<f64>)> {
    let mut rows = vec![(0, None, UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7))];
    for k in 1..=50u64 {
        let t = k * 1_000_000 + 17;
        let x = k as f64 / 7.0;
        rows.push((
            t,
            Some(InertialSample {
                time_ns: t,
                gyro_in_body_radps: Vector3::new(x.sin() / 3.0, 1e-7 * x, -x.cos()),
                specific_force_in_body_mps2: Vector3::new(0.1 / x, -0.2, -9.80665 + x * 1e-3),
            }),
            UnitQuaternion::from_euler_angles(0.1 + 0.01 * x, -0.2, 0.7 + x * 0.003),
        ));
    }
    rows
}

fn write(dir: &Path) {
    let mut writer = RecordingWriter::create(dir, &calibration(), &meta()).unwrap();
    for (t, sample, q) in imu_rows() {
        writer.add_imu(t, sample.as_ref(), &q).unwrap();
    }
    for (index, stamp) in [(0u64, 0u64), (1, 33_333_334), (2, 49_999_999)] {
        write_png(&writer.frame_path(index), &frame(index as u32)).unwrap();
        writer.add_frame(stamp, index).unwrap();
    }
    writer.finish().unwrap();
}

#[test]
fn everything_written_reads_back_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path());
    let recording = Recording::open(dir.path()).unwrap();

    assert_eq!(recording.meta.as_ref(), Some(&meta()));
    assert_eq!(recording.calibration, calibration());
    assert_eq!(recording.mount(), meta().mount);
    let stamps: Vec<u64> = recording.frames.iter().map(|f| f.stamp_ns).collect();
    assert_eq!(stamps, [0, 33_333_334, 49_999_999]);
    for (k, entry) in recording.frames.iter().enumerate() {
        assert_eq!(entry.load().unwrap().image, frame(k as u32));
    }
    assert_eq!(recording.imu.len(), 51);
    for (row, (t, sample, q)) in recording.imu.iter().zip(imu_rows()) {
        assert_eq!(row.time_ns, t);
        assert_eq!(row.sample, sample);
        assert_eq!(row.world_from_body, q);
    }
    // The buffer answers as one fed in the loop would.
    let buffer = recording.imu_buffer();
    assert_eq!(buffer.attitude_at(0), Some(imu_rows()[0].2));
    assert_eq!(buffer.attitude_at(5_000_017), Some(imu_rows()[5].2));
}

#[test]
fn frame_lists_and_imu_logs_with_seconds_only_are_read_too() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_png(&d.join("a.png"), &frame(1)).unwrap();
    write_png(&d.join("b.png"), &frame(2)).unwrap();
    fs::write(
        d.join("frames.csv"),
        "t_s,file\n0.5,a.png\n0.5333333,b.png\n",
    )
    .unwrap();
    fs::write(
        d.join("imu.csv"),
        "t_s,gyro_x_rps,gyro_y_rps,gyro_z_rps,qw,qx,qy,qz\n0.4,0.1,0,0,1,0,0,0\n0.6,0.2,0,0,1,0,0,0\n",
    )
    .unwrap();
    fs::write(d.join("camera.yaml"), calibration().to_camera_info_yaml()).unwrap();
    let r = Recording::from_parts(
        &d.join("frames.csv"),
        &d.join("camera.yaml"),
        &d.join("imu.csv"),
    )
    .unwrap();
    assert_eq!(r.frames[1].stamp_ns, 533_333_300);
    assert_eq!(r.imu[1].time_ns, 600_000_000);
    assert_eq!(
        r.imu[1].sample.unwrap().specific_force_in_body_mps2,
        Vector3::zeros()
    );
    assert!(r.meta.is_none());
    assert_eq!(r.mount(), CameraMount::default());
}

#[test]
fn bad_recordings_are_refused_naming_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path());
    let d = dir.path();
    let imu = d.join("imu.csv");
    let frames = d.join("frames/frames.csv");
    let good_imu = fs::read_to_string(&imu).unwrap();
    let good_frames = fs::read_to_string(&frames).unwrap();
    let error = |path: &Path, text: &str| {
        fs::write(path, text).unwrap();
        let message = Recording::open(d).unwrap_err().to_string();
        fs::write(&imu, &good_imu).unwrap();
        fs::write(&frames, &good_frames).unwrap();
        message
    };
    let lines: Vec<&str> = good_imu.lines().collect();
    // Times that go back.
    let swapped = [lines[0], lines[3], lines[2]].join("\n");
    let e = error(&imu, &swapped);
    assert!(e.contains("imu.csv: line 3: times must increase"), "{e}");
    // A quaternion that is not one.
    let bad_q = format!("{}\n{}\n", lines[0], lines[2].replace(",0.", ",7."));
    let e = error(&imu, &bad_q);
    assert!(e.contains("imu.csv: line 2"), "{e}");
    // A missing column.
    let e = error(&imu, "t_ns,gyro_x_rps\n1,2\n");
    assert!(e.contains("imu.csv: line 1: no `gyro_y_rps` column"), "{e}");
    // Half an accelerometer reading.
    let half = format!(
        "{}\n{}\n",
        lines[0], "1000017,0.001000017,0.1,0.2,0.3,0.5,,,1,0,0,0"
    );
    let e = error(&imu, &half);
    assert!(
        e.contains("line 2") && e.contains("all given or all empty"),
        "{e}"
    );
    // A frame whose image is missing, and one with no time.
    let e = error(&frames, "t_ns,t_s,file\n0,0.0,frame_00009.png\n");
    assert!(
        e.contains("frames.csv: line 2: image") && e.contains("does not exist"),
        "{e}"
    );
    let e = error(&frames, "file\nframe_00000.png\n");
    assert!(
        e.contains("frames.csv: line 1: no `t_ns` or `t_s` column"),
        "{e}"
    );
    let e = error(&frames, "t_ns,t_s,file\n");
    assert!(e.contains("no frames listed"), "{e}");
    // A recording of another format.
    let meta = d.join("recording.toml");
    let text = fs::read_to_string(&meta).unwrap();
    fs::write(&meta, text.replace("format = 1", "format = 7")).unwrap();
    let e = Recording::open(d).unwrap_err().to_string();
    assert!(
        e.contains("recording.toml") && e.contains("format 7"),
        "{e}"
    );
    // No recording at all.
    let empty = tempfile::tempdir().unwrap();
    let e = Recording::open(empty.path()).unwrap_err().to_string();
    assert!(e.contains("recording.toml"), "{e}");
}
