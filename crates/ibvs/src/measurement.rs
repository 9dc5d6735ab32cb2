//! The visual measurement the landing law consumes.

use nalgebra::{UnitVector3, Vector3};

/// The paper's visual features `{q, W, η}` at one instant, in the body frame.
///
/// This is the seam between measurement and control: ideal measurements from the true state and
/// features measured from camera frames both produce it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisualMeasurement {
    /// Time the features describe (ns since the start of the run): the exposure time for a camera.
    pub time_ns: u64,
    /// Centroid feature `q = C/d` (dimensionless, body frame).
    pub centroid_q: Vector3<f64>,
    /// Translational optical flow `W = (V − V_T)/d` (1/s, body frame).
    pub flow_w_per_s: Vector3<f64>,
    /// Deck normal `η` in the body frame, pointing toward the deck (`Rᵀe3` for a level deck).
    pub deck_normal_in_body: UnitVector3<f64>,
    /// Height above the deck `d` (m) if the source can tell it (from the target's known size, or
    /// from the true state in simulation); used only for the touchdown cut.
    pub height_m: Option<f64>,
}
