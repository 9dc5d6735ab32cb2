//! kornia-apriltag against deckland's marker detector on a recording's frames: tags of the
//! target (ids 0–4) found per frame and the time per frame, by the true height, and how far
//! the two detectors' corners lie apart (kornia's corners are in a pixel-corner convention, half
//! a pixel off deckland's pixel-centre one; the mean offset is printed).

use std::time::Instant;

use deckland_vision::camera::CameraCalibration;
use deckland_vision::image::RgbImageRef;
use deckland_vision::landmarks::{LensMap, MarkerConfig, MarkerScratch, detect_markers};
use deckland_vision::target::TargetLayout;
use kornia_apriltag::family::TagFamilyKind;
use kornia_apriltag::{AprilTagDecoder, DecodeTagsConfig};
use kornia_image::{Image, ImageSize};

#[derive(Default)]
struct Band {
    frames: f64,
    ours_tags: f64,
    kornia_tags: [f64; 2],
    ours_s: f64,
    kornia_s: [f64; 2],
    corner_distance_sum_px: f64,
    offset_sum_px: (f64, f64),
    corners: f64,
}

fn main() {
    let dir = std::env::args()
        .nth(1)
        .expect("usage: marker-eval RECORDING_DIR (from deckland land --frames)");
    let read = |name: &str| {
        std::fs::read_to_string(format!("{dir}/{name}")).unwrap_or_else(|e| panic!("{name}: {e}"))
    };
    let model = CameraCalibration::from_camera_info_yaml(&read("camera.yaml"))
        .and_then(|c| c.model())
        .expect("camera.yaml");
    let layout = TargetLayout::paper_default();
    let vision = read("vision.csv");
    let header: Vec<&str> = vision.lines().next().unwrap_or_default().split(',').collect();
    let height_column = header
        .iter()
        .position(|h| *h == "true_height_m")
        .expect("vision.csv has true_height_m");
    let heights: Vec<f64> = vision
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(height_column).unwrap().parse().unwrap())
        .collect();
    let frame_list = read("frames/frames.csv");
    let files: Vec<&str> = frame_list
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap())
        .collect();
    let limits = [(0.0, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, f64::INFINITY)];
    let mut bands: Vec<Band> = limits.iter().map(|_| Band::default()).collect();
    let size = ImageSize {
        width: 640,
        height: 480,
    };
    let full = {
        let mut c = DecodeTagsConfig::new(vec![TagFamilyKind::Tag36H11]).unwrap();
        c.downscale_factor = 1;
        c
    };
    let decimated = DecodeTagsConfig::new(vec![TagFamilyKind::Tag36H11]).unwrap();
    let mut decoders = [
        AprilTagDecoder::new(full, size).unwrap(),
        AprilTagDecoder::new(decimated, size).unwrap(),
    ];
    let (mut scratch, mut found) = (MarkerScratch::default(), Vec::new());
    for (file, height_m) in files.iter().zip(&heights) {
        let Some(band) = limits
            .iter()
            .position(|(lo, hi)| height_m >= lo && height_m < hi)
        else {
            continue;
        };
        let band = &mut bands[band];
        let frame = image::open(format!("{dir}/frames/{file}"))
            .unwrap()
            .to_rgb8();
        assert_eq!(frame.dimensions(), (640, 480), "640 × 480 frames");
        band.frames += 1.0;
        let rgb = RgbImageRef {
            width: 640,
            height: 480,
            pixels: frame.as_raw(),
        };
        let start = Instant::now();
        detect_markers(
            &rgb,
            &layout.markers,
            &MarkerConfig::default(),
            Some(&model as &dyn LensMap),
            &mut scratch,
            &mut found,
        );
        band.ours_s += start.elapsed().as_secs_f64();
        band.ours_tags += found.len() as f64;
        // kornia decodes grey frames (Rec. 601 luma).
        let grey: Vec<u8> = frame
            .pixels()
            .map(|p| {
                ((299 * u32::from(p[0]) + 587 * u32::from(p[1]) + 114 * u32::from(p[2])) / 1000)
                    as u8
            })
            .collect();
        let grey = Image::<u8, 1>::new(size, grey).unwrap();
        for (k, decoder) in decoders.iter_mut().enumerate() {
            decoder.clear();
            let start = Instant::now();
            let detections = decoder.decode(&grey).unwrap();
            band.kornia_s[k] += start.elapsed().as_secs_f64();
            let ours: Vec<_> = detections.iter().filter(|d| d.id < 5).collect();
            band.kornia_tags[k] += ours.len() as f64;
            if k > 0 {
                continue;
            }
            for detection in ours {
                let Some(mine) = found.iter().find(|m| m.id == usize::from(detection.id)) else {
                    continue;
                };
                // The corner orders differ by a rotation: the one that fits.
                let offsets = |r: usize| -> Vec<(f64, f64)> {
                    (0..4)
                        .map(|j| {
                            let c = detection.quad.corners[(j + r) % 4];
                            let o = mine.corners_px[j];
                            (f64::from(c.x) - o.x, f64::from(c.y) - o.y)
                        })
                        .collect()
                };
                let distance = |o: &[(f64, f64)]| o.iter().map(|d| d.0.hypot(d.1)).sum::<f64>();
                let best = (0..4)
                    .map(offsets)
                    .min_by(|a, b| distance(a).total_cmp(&distance(b)))
                    .unwrap();
                band.corner_distance_sum_px += distance(&best);
                for (dx, dy) in best {
                    band.offset_sum_px.0 += dx;
                    band.offset_sum_px.1 += dy;
                    band.corners += 1.0;
                }
            }
        }
    }
    println!(
        "| height | frames | tags per frame: deckland / kornia / kornia decimated | ms per frame: deckland / kornia / kornia decimated | corners apart (px) | kornia − deckland, mean (px) |"
    );
    println!("|---|---|---|---|---|---|");
    for ((lo, hi), b) in limits.iter().zip(&bands) {
        if b.frames == 0.0 {
            continue;
        }
        let n = b.corners.max(1.0);
        println!(
            "| {lo}–{hi} m | {} | {:.2} / {:.2} / {:.2} | {:.2} / {:.2} / {:.2} | {:.3} | ({:.3}, {:.3}) |",
            b.frames,
            b.ours_tags / b.frames,
            b.kornia_tags[0] / b.frames,
            b.kornia_tags[1] / b.frames,
            1e3 * b.ours_s / b.frames,
            1e3 * b.kornia_s[0] / b.frames,
            1e3 * b.kornia_s[1] / b.frames,
            b.corner_distance_sum_px / n,
            b.offset_sum_px.0 / n,
            b.offset_sum_px.1 / n,
        );
    }
}
