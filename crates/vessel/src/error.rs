//! The vessel crate's error type.

/// A deck-motion parameter is outside its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VesselError {
    /// A scalar parameter is outside its allowed range.
    #[error("{name} = {value} is out of range: {allowed}")]
    OutOfRange {
        /// Parameter name, with its unit.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// Human description of the allowed range.
        allowed: &'static str,
    },
}

pub(crate) fn check_range(
    name: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    allowed: &'static str,
) -> Result<(), VesselError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(VesselError::OutOfRange {
            name,
            value,
            allowed,
        })
    }
}
