//! Perception for the landing law: camera geometry and the landing target's layout now;
//! landmark detection, pyramidal Lucas–Kanade and the features `q` and `W` measured from images
//! come next.
//!
//! Frames: the camera frame `{C}` follows OpenCV (x right, y down, z along the optical axis).
//! Pixels follow OpenCV too: pixel centres at integer coordinates, so an image `w` pixels wide
//! spans `u ∈ [−0.5, w − 0.5]`. The camera is mounted on the body (FRD) by a rotation and a
//! lever arm, [`camera::CameraMount`].
//!
//! Pure: this crate takes numbers, strings and (later) image buffers, never files; it does not
//! read the clock or print.

pub mod camera;
mod error;
pub mod target;

pub use error::VisionError;
