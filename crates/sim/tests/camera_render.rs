//! Rendered frames against their ground truth: the red square's corners found by an
//! independent edge-line fit agree with the projected landmarks, frames are reproducible, and
//! the picture has the structure it should (deck, target, sea, sky).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail loudly on purpose"
)]

use deckland_sim::camera::{CameraView, RenderSettings, Renderer, frame_truth, project_deck_point};
use deckland_vision::camera::{CameraModel, CameraMount};
use deckland_vision::target::TargetLayout;
use image::RgbImage;
use nalgebra::{Matrix2, Point2, UnitQuaternion, Vector2, Vector3};

mod common;
use common::camera;

fn renderer() -> Renderer {
    Renderer::new(
        camera(),
        CameraMount::default(),
        &TargetLayout::paper_default(),
        RenderSettings::default(),
    )
}

/// A vehicle `height_m` above the target, rolled and pitched by `tilt_deg` and yawed 17°,
/// placed so that its optical axis passes near the target centre.
fn view(height_m: f64, tilt_deg: f64) -> CameraView {
    let tilt = tilt_deg.to_radians();
    let world_from_body =
        UnitQuaternion::from_euler_angles(0.6 * tilt, 0.8 * tilt, 17f64.to_radians());
    let axis = world_from_body * Vector3::z();
    let position = Vector3::new(0.0, 0.0, -height_m) - axis.xy().push(0.0) * (height_m / axis.z);
    CameraView {
        world_from_body,
        body_position_in_world_m: position + Vector3::new(0.013 * height_m, -0.021 * height_m, 0.0),
        deck_position_in_world_m: Vector3::zeros(),
        // A ship heading of 25°: the deck frame is turned, and the truth must turn with it.
        world_from_deck: deckland_vessel::level_deck(25f64.to_radians()),
        time_s: 0.0,
    }
}

/// Red-ness of a pixel: red minus the mean of green and blue.
fn redness(img: &RgbImage, x: u32, y: u32) -> f64 {
    let p = img.get_pixel(x, y).0;
    f64::from(p[0]) - 0.5 * (f64::from(p[1]) + f64::from(p[2]))
}

/// Sub-pixel points on the red square's outline: along every row and column, the first and
/// last crossings of the half-contrast threshold, interpolated linearly, kept only where the
/// edge crosses the scan steeply.
fn outline(img: &RgbImage) -> Vec<Point2<f64>> {
    const THRESHOLD: f64 = 85.0;
    const STEEP: f64 = 40.0;
    let (w, h) = img.dimensions();
    let mut points = Vec::new();
    let mut scan =
        |length: u32, sample: &dyn Fn(u32) -> f64, place: &dyn Fn(f64) -> Point2<f64>| {
            let values: Vec<f64> = (0..length).map(sample).collect();
            let crossings: Vec<f64> = values
                .windows(2)
                .enumerate()
                .filter(|(_, v)| {
                    (v[0] < THRESHOLD) != (v[1] < THRESHOLD) && (v[1] - v[0]).abs() > STEEP
                })
                .map(|(i, v)| i as f64 + (THRESHOLD - v[0]) / (v[1] - v[0]))
                .collect();
            if let (Some(first), Some(last)) = (crossings.first(), crossings.last())
                && last - first > 4.0
            {
                points.push(place(*first));
                points.push(place(*last));
            }
        };
    for y in 0..h {
        scan(w, &|x| redness(img, x, y), &|x| {
            Point2::new(x, f64::from(y))
        });
    }
    for x in 0..w {
        scan(h, &|y| redness(img, x, y), &|y| {
            Point2::new(f64::from(x), y)
        });
    }
    points
}

/// Total-least-squares line through points: (a point on it, unit direction).
fn fit_line(points: &[Vector2<f64>]) -> (Vector2<f64>, Vector2<f64>) {
    let centroid = points.iter().sum::<Vector2<f64>>() / points.len() as f64;
    let mut scatter = Matrix2::zeros();
    for p in points {
        let d = p - centroid;
        scatter += d * d.transpose();
    }
    let eigen = scatter.symmetric_eigen();
    let major = if eigen.eigenvalues[0] > eigen.eigenvalues[1] {
        0
    } else {
        1
    };
    (centroid, eigen.eigenvectors.column(major).into_owned())
}

fn intersect(
    (p, d): (Vector2<f64>, Vector2<f64>),
    (q, e): (Vector2<f64>, Vector2<f64>),
) -> Vector2<f64> {
    // p + s d = q + t e.
    let m = Matrix2::from_columns(&[d, -e]);
    let st = m.lu().solve(&(q - p)).unwrap();
    p + d * st[0]
}

/// The square's corners, found without the ground truth: outline points are undistorted to the
/// normalised image plane (where the square's sides are straight), split into four sides by a
/// coarse quadrilateral, fitted with lines, and the lines intersected.
fn detect_corners(img: &RgbImage, model: &CameraModel) -> Vec<Point2<f64>> {
    let normalised: Vec<Vector2<f64>> = outline(img)
        .iter()
        .map(|p| {
            let r = model.pixel_to_ray(p).unwrap();
            Vector2::new(r.x / r.z, r.y / r.z)
        })
        .collect();
    assert!(
        normalised.len() > 40,
        "too few outline points: {}",
        normalised.len()
    );
    // Coarse corners: the farthest pair, then the farthest point on each side of their line.
    let mut best = (0, 0, 0.0);
    for (i, a) in normalised.iter().enumerate() {
        for (j, b) in normalised.iter().enumerate().skip(i + 1) {
            let d = (a - b).norm();
            if d > best.2 {
                best = (i, j, d);
            }
        }
    }
    let (a, c) = (normalised[best.0], normalised[best.1]);
    let across = |p: &Vector2<f64>| {
        let d = (c - a).normalize();
        d.x * (p.y - a.y) - d.y * (p.x - a.x)
    };
    let b = *normalised
        .iter()
        .max_by(|p, q| across(p).total_cmp(&across(q)))
        .unwrap();
    let d = *normalised
        .iter()
        .min_by(|p, q| across(p).total_cmp(&across(q)))
        .unwrap();
    // Assign points to the sides of a quadrilateral, fit the sides, and repeat once with the
    // quadrilateral of the fitted lines (tighter, now that the corners are good).
    let pixel = 1.0 / model.intrinsics().fx_px;
    let mut corners = [a, b, c, d];
    for (exclusion, band) in [(4.0 * pixel, 3.0 * pixel), (3.0 * pixel, 1.5 * pixel)] {
        let mut sides: [Vec<Vector2<f64>>; 4] = Default::default();
        for p in &normalised {
            if corners.iter().any(|k| (p - k).norm() < exclusion) {
                continue; // rounded by the image's blur near the corners
            }
            let distance = |k: usize| {
                let (s, e) = (corners[k], corners[(k + 1) % 4]);
                let dir = (e - s).normalize();
                (dir.x * (p.y - s.y) - dir.y * (p.x - s.x)).abs()
            };
            let side = (0..4)
                .min_by(|&i, &j| distance(i).total_cmp(&distance(j)))
                .unwrap();
            if distance(side) < band {
                sides[side].push(*p);
            }
        }
        let lines: Vec<_> = sides
            .iter()
            .map(|s| {
                assert!(s.len() > 10, "a side has only {} points", s.len());
                fit_line(s)
            })
            .collect();
        // Corner k joins side k−1 (from corner k−1 to k) and side k (from k to k+1).
        corners = std::array::from_fn(|k| intersect(lines[(k + 3) % 4], lines[k]));
    }
    corners
        .iter()
        .map(|c| model.project(&Vector3::new(c.x, c.y, 1.0)).unwrap())
        .collect()
}

#[test]
fn edge_fit_corners_agree_with_the_projected_landmarks() {
    let model = camera();
    let renderer = renderer();
    let layout = TargetLayout::paper_default();
    let mut frame = RgbImage::new(0, 0);
    let mut worst: f64 = 0.0;
    for height in [1.0, 2.0, 4.0, 7.0, 10.0] {
        for tilt in [0.0, 10.0, 20.0] {
            let v = view(height, tilt);
            renderer.render_rgb(&[v], 0, &mut frame);
            let truth = frame_truth(&model, &CameraMount::default(), &layout, &v);
            let detected = detect_corners(&frame, &model);
            for landmark in truth.landmarks_px {
                let landmark = landmark.unwrap();
                assert!(
                    model.contains(&landmark),
                    "landmark out of view at {height} m, {tilt}°"
                );
                let error = detected
                    .iter()
                    .map(|c| (c - landmark).norm())
                    .fold(f64::INFINITY, f64::min);
                worst = worst.max(error);
                assert!(
                    error < 0.3,
                    "height {height} m, tilt {tilt}°: corner error {error} px"
                );
            }
        }
    }
    eprintln!("edge-fit corners vs ground truth: worst {worst:.3} px");
}

#[test]
fn frames_are_reproducible_and_show_deck_target_sea_and_sky() {
    let renderer = renderer();
    let v = view(4.0, 0.0);
    let (mut a, mut b) = (RgbImage::new(0, 0), RgbImage::new(0, 0));
    renderer.render_rgb(&[v], 3, &mut a);
    renderer.render_rgb(&[v], 3, &mut b);
    assert!(a == b);
    // Between the markers the square is red; beyond it, grey deck.
    let at = |x: f64, y: f64| {
        let p = project_deck_point(
            &camera(),
            &CameraMount::default(),
            &v,
            &Vector3::new(x, y, 0.0),
        )
        .unwrap();
        redness(&a, p.x.round() as u32, p.y.round() as u32)
    };
    assert!(at(0.45, 0.0) > 100.0 && at(0.0, -0.45) > 100.0);
    assert!(at(0.8, 0.0).abs() < 40.0 && at(0.0, 1.5).abs() < 40.0);
    // Looking up at the horizon: sky above, sea below.
    let horizon = CameraView {
        world_from_body: UnitQuaternion::from_euler_angles(0.0, 90f64.to_radians(), 0.0),
        body_position_in_world_m: Vector3::new(-30.0, 0.0, -3.0),
        deck_position_in_world_m: Vector3::zeros(),
        world_from_deck: UnitQuaternion::identity(),
        time_s: 0.0,
    };
    renderer.render_rgb(&[horizon], 0, &mut a);
    let top = a.get_pixel(320, 20).0;
    let bottom = a.get_pixel(320, 470).0;
    assert!(top[2] > 150 && top[0] > 100, "sky is pale blue: {top:?}");
    assert!(
        bottom[2] > bottom[0] + 30 && bottom[0] < 80,
        "sea is dark blue: {bottom:?}"
    );
}

#[test]
fn motion_blur_averages_the_views_and_noise_is_bounded_and_seeded() {
    let sharp = renderer();
    let v = view(3.0, 0.0);
    let mut moved = v;
    moved.body_position_in_world_m.x += 0.05;
    let (mut one, mut two, mut blurred) = (
        RgbImage::new(0, 0),
        RgbImage::new(0, 0),
        RgbImage::new(0, 0),
    );
    sharp.render_rgb(&[v], 0, &mut one);
    sharp.render_rgb(&[moved], 0, &mut two);
    sharp.render_rgb(&[v, moved], 0, &mut blurred);
    for ((p, q), m) in one.pixels().zip(two.pixels()).zip(blurred.pixels()) {
        for c in 0..3 {
            let mean = (f64::from(p.0[c]) + f64::from(q.0[c])) / 2.0;
            assert!((f64::from(m.0[c]) - mean).abs() <= 1.0);
        }
    }
    let noisy = Renderer::new(
        camera(),
        CameraMount::default(),
        &TargetLayout::paper_default(),
        RenderSettings {
            noise_std: 0.02,
            ..RenderSettings::default()
        },
    );
    let (mut n1, mut n2, mut n3) = (
        RgbImage::new(0, 0),
        RgbImage::new(0, 0),
        RgbImage::new(0, 0),
    );
    noisy.render_rgb(&[v], 7, &mut n1);
    noisy.render_rgb(&[v], 7, &mut n2);
    noisy.render_rgb(&[v], 8, &mut n3);
    assert!(n1 == n2 && n1 != n3, "noise is seeded by the frame index");
    let differences: Vec<f64> = n1
        .pixels()
        .zip(one.pixels())
        .map(|(a, b)| f64::from(a.0[1]) - f64::from(b.0[1]))
        .collect();
    let mean = differences.iter().sum::<f64>() / differences.len() as f64;
    let std = (differences.iter().map(|d| (d - mean).powi(2)).sum::<f64>()
        / differences.len() as f64)
        .sqrt();
    assert!(
        mean.abs() < 0.5 && (std - 0.02 * 255.0).abs() < 0.5,
        "noise mean {mean}, std {std}"
    );
}

#[test]
fn two_renderers_bake_the_same_textures() {
    let v = view(2.5, 10.0);
    let (mut a, mut b) = (RgbImage::new(0, 0), RgbImage::new(0, 0));
    renderer().render_rgb(&[v], 0, &mut a);
    renderer().render_rgb(&[v], 0, &mut b);
    assert!(
        a == b,
        "texture baking must not depend on thread scheduling"
    );
}

#[test]
fn marker_cells_appear_where_the_ground_truth_puts_them() {
    // Straight down from 1.2 m: the centre tag (id 4, 0.24 m, 3 cm cells) spans ~80 px. Every
    // cell centre projected by the ground truth must be bright where the pattern is white and
    // dark where it is black: the tag's placement, orientation and bit layout end to end.
    use deckland_vision::target::tag36h11;
    let model = camera();
    let layout = TargetLayout::paper_default();
    let v = CameraView {
        world_from_body: UnitQuaternion::from_euler_angles(0.0, 0.0, 0.4),
        body_position_in_world_m: Vector3::new(0.0, 0.0, -1.2),
        deck_position_in_world_m: Vector3::zeros(),
        world_from_deck: deckland_vessel::level_deck(0.4),
        time_s: 0.0,
    };
    let mut frame = RgbImage::new(0, 0);
    renderer().render_rgb(&[v], 0, &mut frame);
    let marker = layout.markers.iter().find(|m| m.id == 4).unwrap();
    let pattern = tag36h11::pattern(4).unwrap();
    let cell = marker.side_m / 8.0;
    let mut checked = 0;
    for (row, cells) in pattern.iter().enumerate() {
        for (column, &white) in cells.iter().enumerate() {
            // Cell centre in tag coordinates (x right, y down), then in the deck frame.
            let tag_x = (column as f64 - 4.5) * cell;
            let tag_y = (row as f64 - 4.5) * cell;
            let point = Vector3::new(
                marker.center_in_deck_m.x - tag_y,
                marker.center_in_deck_m.y + tag_x,
                0.0,
            );
            let p = project_deck_point(&model, &CameraMount::default(), &v, &point).unwrap();
            let px = frame.get_pixel(p.x.round() as u32, p.y.round() as u32).0;
            let brightness = (u32::from(px[0]) + u32::from(px[1]) + u32::from(px[2])) / 3;
            assert_eq!(
                brightness > 128,
                white,
                "cell ({column}, {row}): brightness {brightness}"
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 100);
}
