//! The centroid feature `q` from the red square's corners (the paper's section IV).
//!
//! Each corner pixel becomes a unit bearing `p_i` in the body frame (undistorted ray, turned
//! through the camera mount); with η = Rᵀe3 the deck normal in the body frame,
//! `q = mean_i p_i / (ηᵀ p_i)`, the centroid of the corners scaled to unit height. The points
//! `s_i = p_i / (ηᵀ p_i)` lie on a plane parallel to the deck, where the square stays a square:
//! with one corner missing it is completed as `s_k = s_{k−1} + s_{k+1} − s_{k+2}` (corner slots
//! go round the square in order).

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
    }
}
