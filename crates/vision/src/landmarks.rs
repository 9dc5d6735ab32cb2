//! TEMPORARY STUB (replaced by the real detector before commit).
#![allow(missing_docs)]
use crate::image::RgbImageRef;
use nalgebra::Point2;
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LandmarkConfig {}
#[derive(Debug, Default)]
pub struct LandmarkScratch {}
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectedSquare {
    pub corners_px: [Option<Point2<f64>>; 4],
    pub area_px: usize,
}
#[derive(Debug, Clone, PartialEq)]
pub enum LandmarkError {
    BufferSize { expected: usize, actual: usize },
}
pub fn detect_red_square(
    _image: &RgbImageRef,
    _c: &LandmarkConfig,
    _s: &mut LandmarkScratch,
) -> Result<Option<DetectedSquare>, LandmarkError> {
    Ok(None)
}
