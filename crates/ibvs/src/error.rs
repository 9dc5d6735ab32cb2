//! The IBVS crate's error type.

/// A gain or threshold is outside its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IbvsError {
    /// A scalar parameter is outside its allowed range.
    #[error("{name} = {value} is out of range: {allowed}")]
    OutOfRange {
        /// Parameter name as it appears in scenario files.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// Human description of the allowed range.
        allowed: &'static str,
    },
}

pub(crate) fn check_positive(name: &'static str, value: f64) -> Result<(), IbvsError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(IbvsError::OutOfRange {
            name,
            value,
            allowed: "must be positive and finite",
        })
    }
}
