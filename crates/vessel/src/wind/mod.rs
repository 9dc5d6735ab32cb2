//! The air over the sea: a mean wind with a profile over height, Dryden turbulence carried past
//! the vehicle, and the air wake a ship's superstructure leaves over its deck.
//!
//! Frames and units: world NED, SI. Heights are above the mean sea level (m, up). A wind's
//! direction is where it comes *from* (rad from north toward east, the meteorological
//! convention); its velocity points the other way. The air's velocity at a point is
//! mean + wake + turbulence, the wake's extra turbulence scaling the Dryden gusts there.
//!
//! Pure: time steps and random numbers come in as arguments.

mod dryden;
mod profile;
mod wake;

pub use dryden::{DrydenIntensities, DrydenStep, DrydenTurbulence, dryden_intensities, dryden_psd};
pub use profile::{MIL_REFERENCE_HEIGHT_M, MeanWind, WindProfile};
pub use wake::{AirWake, WakeEffect};

/// 1 kt in m/s.
pub const KNOT_MPS: f64 = 1852.0 / 3600.0;

/// MIL-F-8785C's turbulence severities, by the wind at 20 ft they go with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    /// 15 kt at 20 ft.
    Light,
    /// 30 kt.
    Moderate,
    /// 45 kt.
    Severe,
}

impl Severity {
    /// The mean wind at 20 ft (m/s).
    pub fn wind_at_20_ft_mps(self) -> f64 {
        KNOT_MPS
            * match self {
                Self::Light => 15.0,
                Self::Moderate => 30.0,
                Self::Severe => 45.0,
            }
    }
}
