//! The centroid feature `q` from the red square's corners (the paper's section IV).
//!
//! Each corner pixel becomes a unit bearing `p_i` in the body frame (undistorted ray, turned
//! through the camera mount); with η = Rᵀe3 the deck normal in the body frame,
//! `q = mean_i p_i / (ηᵀ p_i)`, the centroid of the corners scaled to unit height. The points
//! `s_i = p_i / (ηᵀ p_i)` lie on a plane parallel to the deck, where the square stays a square:
//! with one corner missing it is completed as `s_k = s_{k−1} + s_{k+1} − s_{k+2}` (corner slots
//! go round the square in order).
//!
//! The same points give the height: two corners a side `s` apart on the deck are `s/d` apart on
//! that plane (`s√2/d` across a diagonal), so `d` follows from the square's known size.

use nalgebra::{Point2, Vector3};

use crate::camera::{CameraModel, CameraMount};

/// `q` in the body frame from corner pixels in cyclic order (`None` for a corner not seen);
/// `None` when fewer than three corners are seen or a corner's ray does not meet the deck.
pub fn centroid_feature(
    camera: &CameraModel,
    mount: &CameraMount,
    corners_px: &[Option<Point2<f64>>; 4],
    eta_in_body: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let mut scaled = scaled_corners(camera, mount, corners_px, eta_in_body)?;
    let seen = scaled.iter().filter(|s| s.is_some()).count();
    match seen {
        4 => {}
        3 => {
            let k = scaled.iter().position(Option::is_none)?;
            let at = |offset: usize| scaled[(k + offset) % 4];
            scaled[k] = Some(at(3)? + at(1)? - at(2)?);
        }
        _ => return None,
    }
    let sum = scaled.iter().flatten().fold(Vector3::zeros(), |a, s| a + s);
    Some(sum / 4.0)
}

/// Height above the deck (m) from the seen corners of a square of side `side_m`: the mean of
/// `s/|s_i − s_j|` over seen sides and `s√2/|s_i − s_j|` over seen diagonals. `None` with fewer
/// than two corners, or when a corner's ray does not meet the deck.
pub fn height_from_square(
    camera: &CameraModel,
    mount: &CameraMount,
    corners_px: &[Option<Point2<f64>>; 4],
    eta_in_body: &Vector3<f64>,
    side_m: f64,
) -> Option<f64> {
    let scaled = scaled_corners(camera, mount, corners_px, eta_in_body)?;
    let (mut sum, mut count) = (0.0, 0usize);
    for i in 0..4 {
        for j in i + 1..4 {
            let (Some(a), Some(b)) = (scaled[i], scaled[j]) else {
                continue;
            };
            let apart_m = if j - i == 2 {
                side_m * std::f64::consts::SQRT_2
            } else {
                side_m
            };
            let separation = (a - b).norm();
            if separation > 0.0 {
                sum += apart_m / separation;
                count += 1;
            }
        }
    }
    (count > 0).then(|| sum / count as f64)
}

/// `s_i = p_i / (ηᵀ p_i)` for each seen corner; `None` if a seen corner's ray misses the deck.
fn scaled_corners(
    camera: &CameraModel,
    mount: &CameraMount,
    corners_px: &[Option<Point2<f64>>; 4],
    eta_in_body: &Vector3<f64>,
) -> Option<[Option<Vector3<f64>>; 4]> {
    let mut scaled: [Option<Vector3<f64>>; 4] = [None; 4];
    for (slot, corner) in scaled.iter_mut().zip(corners_px) {
        let Some(pixel) = corner else { continue };
        let ray = camera.pixel_to_ray(pixel)?;
        let bearing = mount.direction_in_body(&ray);
        let height = eta_in_body.dot(&bearing);
        if height <= 1e-9 {
            return None;
        }
        *slot = Some(bearing / height);
    }
    Some(scaled)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{BrownConrady, PinholeIntrinsics};
    use nalgebra::UnitQuaternion;

    #[test]
    fn q_is_the_relative_centroid_over_height_with_four_or_three_corners() {
        let k = PinholeIntrinsics::from_horizontal_fov(640, 480, 90f64.to_radians());
        let lens = BrownConrady {
            k1: -0.05,
            ..BrownConrady::none()
        };
        let camera = CameraModel::new(k, lens).unwrap();
        let mount = CameraMount::default();
        // Body 3 m above the deck, tilted; the square (0.8 m) centred 0.4 m ahead, 0.2 m right.
        let world_from_body = UnitQuaternion::from_euler_angles(0.1, -0.15, 0.6);
        let body = Vector3::new(-0.4, 0.1, -3.0);
        let centre = Vector3::new(0.0, 0.3, 0.0);
        let corners_world = [(-0.4, -0.4), (0.4, -0.4), (0.4, 0.4), (-0.4, 0.4)]
            .map(|(x, y)| centre + Vector3::new(x, y, 0.0));
        let eta = world_from_body.inverse_transform_vector(&Vector3::z());
        let pixels = corners_world.map(|c| {
            let in_body = world_from_body.inverse_transform_vector(&(c - body));
            camera.project(&mount.point_in_camera(&in_body))
        });
        let truth = world_from_body.inverse_transform_vector(&(centre - body)) / (centre - body).z;
        let q = centroid_feature(&camera, &mount, &pixels, &eta).unwrap();
        assert!(
            (q - truth).norm() < 1e-9 * truth.norm(),
            "{q:?} vs {truth:?}"
        );
        for missing in 0..4 {
            let mut three = pixels;
            three[missing] = None;
            let q = centroid_feature(&camera, &mount, &three, &eta).unwrap();
            assert!(
                (q - truth).norm() < 1e-9 * truth.norm(),
                "missing {missing}"
            );
        }
        let mut two = pixels;
        two[0] = None;
        two[2] = None;
        assert!(centroid_feature(&camera, &mount, &two, &eta).is_none());

        // The height from the square's size: with all corners, a side pair or a diagonal pair.
        let d = (centre - body).z;
        let from_all = height_from_square(&camera, &mount, &pixels, &eta, 0.8).unwrap();
        assert!((from_all - d).abs() < 1e-9, "{from_all} vs {d}");
        let from_diagonal = height_from_square(&camera, &mount, &two, &eta, 0.8).unwrap();
        assert!((from_diagonal - d).abs() < 1e-9, "{from_diagonal} vs {d}");
        let mut side = [None; 4];
        side[1] = pixels[1];
        side[2] = pixels[2];
        let from_side = height_from_square(&camera, &mount, &side, &eta, 0.8).unwrap();
        assert!((from_side - d).abs() < 1e-9, "{from_side} vs {d}");
        side[1] = None;
        assert!(height_from_square(&camera, &mount, &side, &eta, 0.8).is_none());
    }
}
