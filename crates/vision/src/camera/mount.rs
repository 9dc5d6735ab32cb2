//! Where the camera sits on the body: a rotation and a lever arm.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// The camera's pose in the body frame (FRD).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraMount {
    /// Rotates body vectors into the camera frame.
    pub camera_from_body: UnitQuaternion<f64>,
    /// The camera's optical centre in the body frame (m).
    pub camera_position_in_body_m: Vector3<f64>,
}

impl Default for CameraMount {
    /// Looking straight down with image-up toward the nose (`x_c = y_b`, `y_c = −x_b`,
    /// `z_c = z_b`), at the centre of mass: the paper's model, whose features are taken at the
    /// body origin.
    fn default() -> Self {
        let rows = Matrix3::new(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        Self {
            camera_from_body: UnitQuaternion::from_rotation_matrix(
                &Rotation3::from_matrix_unchecked(rows),
            ),
            camera_position_in_body_m: Vector3::zeros(),
        }
    }
}

impl CameraMount {
    /// A point given in the body frame, in the camera frame.
    pub fn point_in_camera(&self, point_in_body_m: &Vector3<f64>) -> Vector3<f64> {
        self.camera_from_body * (point_in_body_m - self.camera_position_in_body_m)
    }

    /// A direction given in the camera frame, in the body frame.
    pub fn direction_in_body(&self, direction_in_camera: &Vector3<f64>) -> Vector3<f64> {
        self.camera_from_body
            .inverse_transform_vector(direction_in_camera)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn default_mount_looks_down_with_image_up_toward_the_nose() {
        let mount = CameraMount::default();
        // The optical axis is body down.
        assert_relative_eq!(
            mount.direction_in_body(&Vector3::z()),
            Vector3::z(),
            epsilon = 1e-15
        );
        // Image up (−y_c) is the nose (+x_b); image right (+x_c) is the right wing (+y_b).
        assert_relative_eq!(
            mount.direction_in_body(&-Vector3::y()),
            Vector3::x(),
            epsilon = 1e-15
        );
        assert_relative_eq!(
            mount.direction_in_body(&Vector3::x()),
            Vector3::y(),
            epsilon = 1e-15
        );
    }

    #[test]
    fn lever_arm_shifts_points() {
        let mount = CameraMount {
            camera_position_in_body_m: Vector3::new(0.1, 0.0, 0.05),
            ..CameraMount::default()
        };
        // A point 1 m below the centre of mass is 0.95 m along the axis and 0.1 m "below" in the image.
        let p = mount.point_in_camera(&Vector3::new(0.0, 0.0, 1.0));
        assert_relative_eq!(p, Vector3::new(0.0, 0.1, 0.95), epsilon = 1e-15);
    }
}
