//! Perception for the landing law: camera geometry, the landing target's layout, and the
//! measurement of the features `q` and `W` from images and the IMU.
//!
//! - [`camera`]: pinhole + Brown–Conrady models, pixel ↔ ray, the mount, calibration files.
//! - [`target`]: the red square and its AprilTag markers.
//! - [`image`], [`pyramid`], [`lk`], [`features`]: frames, pyramids, pyramidal Lucas–Kanade,
//!   Shi–Tomasi point selection over the annulus around η.
//! - [`landmarks`], [`centroid`]: the red square's corners and `q`.
//! - [`flow`]: `W` from tracked bearings, by the paper's annulus integral or robust least squares.
//! - [`perception`]: the per-frame pipeline.
//!
//! Frames: the camera frame `{C}` follows OpenCV (x right, y down, z along the optical axis).
//! Pixels follow OpenCV too: pixel centres at integer coordinates, so an image `w` pixels wide
//! spans `u ∈ [−0.5, w − 0.5]`. The camera is mounted on the body (FRD) by a rotation and a
//! lever arm, [`camera::CameraMount`]. World frame NED; η = Rᵀe3 is the deck normal (down) in
//! the body frame.
//!
//! Pure: this crate takes numbers, strings and image buffers, never files; it does not read the
//! clock or print.

pub mod camera;
pub mod centroid;
mod error;
pub mod features;
pub mod flow;
pub mod image;
pub mod landmarks;
pub mod lk;
#[cfg(target_arch = "x86_64")]
mod lk_avx2;
pub mod perception;
pub mod pyramid;
pub mod simd;
pub mod target;

pub use error::VisionError;
