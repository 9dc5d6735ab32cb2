//! The vehicle crate's error type.

/// A parameter of the vehicle or autopilot is outside its physical range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VehicleError {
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
    /// The rotor layout cannot produce independent thrust, roll, pitch and yaw.
    #[error(
        "the rotor layout gives a singular allocation matrix; rotors must span roll, pitch and yaw"
    )]
    SingularAllocation,
}

/// Checks `lo <= value <= hi` (and finiteness), naming the parameter on failure.
pub(crate) fn check_range(
    name: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    allowed: &'static str,
) -> Result<(), VehicleError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(VehicleError::OutOfRange {
            name,
            value,
            allowed,
        })
    }
}
