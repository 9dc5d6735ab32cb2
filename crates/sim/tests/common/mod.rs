//! Helpers shared by the simulator's integration tests.

#![allow(dead_code, reason = "shared between test crates that each use a part")]

use deckland_vision::camera::{BrownConrady, CameraModel, PinholeIntrinsics};

/// The test camera: 640 × 480, 90° horizontal field of view, a barrel lens with a little
/// tangential distortion.
pub fn camera() -> CameraModel {
    let k = PinholeIntrinsics::from_horizontal_fov(640, 480, 90f64.to_radians());
    CameraModel::new(
        k,
        BrownConrady {
            k1: -0.05,
            k2: 0.004,
            p1: 0.0004,
            p2: -0.0002,
            k3: 0.0,
        },
    )
    .expect("a valid test camera")
}
