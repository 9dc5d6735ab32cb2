//! An irregular sea: the deck moves forward at a constant speed and heaves with the sum of many
//! wave components whose amplitudes follow a JONSWAP spectrum and whose phases are random.
//!
//! Heave: the wave elevation at the deck, `ζ(t) = Σ_i a_i cos(ω_i t + φ_i)` (positive up), so
//! the deck's NED z is `z_0 − ζ(t)`. Within the modelled band the vessel follows the waves
//! one-to-one (no hull response filter), as a small boat does; waves shorter than the band's
//! upper edge are left out, as a hull would filter them.
//!
//! The band matters for the landing law: the heave acceleration spectrum `ω⁴ S(ω)` falls only
//! like `1/ω`, so the deck's largest vertical acceleration, the main term of the convergence
//! condition, grows slowly with the upper edge. 3 ω_p keeps 98.5–99 % of the wave energy.
//!
//! Spectrum (JONSWAP, ω in rad/s, ω_p = 2π/T_p the peak frequency):
//! `S(ω) ∝ ω⁻⁵ exp(−1.25 (ω_p/ω)⁴) γ^r`, `r = exp(−(ω − ω_p)² / (2 σ² ω_p²))`,
//! σ = 0.07 below the peak and 0.09 above. The band 0.5 ω_p … 3 ω_p is cut into `N` equal bins;
//! each bin gives one component at a random frequency inside it (so the sum never repeats
//! exactly) with amplitude `a_i = √(2 S(ω_i) Δω)`. The amplitudes are then scaled so that the
//! realised significant wave height `4 √(Σ a_i²/2)` equals the one asked for.

use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, RngExt};

use deckland_core::check_range;

use crate::error::VesselError;
use crate::{DeckMotion, DeckState};

/// Lower edge of the discretised band, as a multiple of the peak frequency: the JONSWAP
/// spectrum there is below 3·10⁻⁷ of its peak, and the energy below it about 2·10⁻⁹ of the total.
const BAND_LOW_OVER_PEAK: f64 = 0.5;
/// Upper edge of the band: above 3 ω_p lies 1.0 % (γ = 3.3) to 1.5 % (γ = 1) of the wave energy.
const BAND_HIGH_OVER_PEAK: f64 = 3.0;

/// A sea state described by a JONSWAP spectrum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JonswapSpectrum {
    /// Significant wave height `H_s = 4 √m0` (m).
    pub significant_wave_height_m: f64,
    /// Peak period `T_p` (s).
    pub peak_period_s: f64,
    /// Peak enhancement factor γ (1 gives Pierson–Moskowitz; 3.3 is the North Sea mean).
    pub peak_enhancement: f64,
}

impl Default for JonswapSpectrum {
    /// A moderate sea (sea state 3): `H_s` 0.5 m, `T_p` 7 s, the North Sea mean γ = 3.3.
    fn default() -> Self {
        Self {
            significant_wave_height_m: 0.5,
            peak_period_s: 7.0,
            peak_enhancement: 3.3,
        }
    }
}

impl JonswapSpectrum {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), VesselError> {
        crate::waves::check_height_and_period(self.significant_wave_height_m, self.peak_period_s)?;
        check_range(
            "deck.peak_enhancement",
            self.peak_enhancement,
            1.0,
            10.0,
            "[1, 10]",
        )?;
        Ok(())
    }

    /// Peak angular frequency ω_p (rad/s).
    pub fn peak_frequency_radps(&self) -> f64 {
        std::f64::consts::TAU / self.peak_period_s
    }

    /// The spectrum's shape at `omega` (unnormalised; only ratios matter, since the amplitudes
    /// are scaled to the significant wave height).
    pub fn shape(&self, omega_radps: f64) -> f64 {
        let peak = self.peak_frequency_radps();
        let sigma = if omega_radps <= peak { 0.07 } else { 0.09 };
        let r = (-(omega_radps - peak).powi(2) / (2.0 * sigma * sigma * peak * peak)).exp();
        omega_radps.powi(-5)
            * (-1.25 * (peak / omega_radps).powi(4)).exp()
            * self.peak_enhancement.powf(r)
    }
}

/// One regular wave: elevation `a cos(ω t + φ)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaveComponent {
    /// Amplitude `a` (m).
    pub amplitude_m: f64,
    /// Angular frequency ω (rad/s).
    pub angular_frequency_radps: f64,
    /// Phase φ (rad).
    pub phase_rad: f64,
}

/// Wave components an irregular sea is drawn with unless told otherwise: 64 give a heave whose
/// statistics match the spectrum's within a few per cent over a landing, at a negligible cost
/// per step.
pub const DEFAULT_WAVE_COMPONENTS: usize = 64;

/// A deck moving at constant velocity and heaving with a sum of wave components.
#[derive(Debug, Clone, PartialEq)]
pub struct IrregularSea {
    /// The deck's attitude for the heading, worked out once (read at every outer-loop tick).
    world_from_deck: UnitQuaternion<f64>,
    mean_position_in_world_m: Vector3<f64>,
    velocity_in_world_mps: Vector3<f64>,
    components: Vec<WaveComponent>,
}

impl IrregularSea {
    /// The same deck with the ship heading `heading_rad` (rad, from north toward east).
    pub fn with_heading(mut self, heading_rad: f64) -> Self {
        self.world_from_deck = crate::level_deck(heading_rad);
        self
    }

    /// A deck whose mean position at t = 0 is `mean_position_in_world_m`, moving at the constant
    /// horizontal `velocity_in_world_mps`, heaving with `components`.
    pub fn new(
        mean_position_in_world_m: Vector3<f64>,
        velocity_in_world_mps: Vector3<f64>,
        components: Vec<WaveComponent>,
    ) -> Self {
        Self {
            world_from_deck: UnitQuaternion::identity(),
            mean_position_in_world_m,
            velocity_in_world_mps,
            components,
        }
    }

    /// Draws `component_count` components from `spectrum` with `rng` (see the module docs).
    pub fn from_jonswap<R: Rng + ?Sized>(
        spectrum: &JonswapSpectrum,
        component_count: usize,
        mean_position_in_world_m: Vector3<f64>,
        velocity_in_world_mps: Vector3<f64>,
        rng: &mut R,
    ) -> Result<Self, VesselError> {
        spectrum.validate()?;
        check_range(
            "deck.components",
            component_count as f64,
            1.0,
            4096.0,
            "[1, 4096]",
        )?;
        let peak = spectrum.peak_frequency_radps();
        let low = BAND_LOW_OVER_PEAK * peak;
        let bin = (BAND_HIGH_OVER_PEAK - BAND_LOW_OVER_PEAK) * peak / component_count as f64;
        let mut components: Vec<WaveComponent> = (0..component_count)
            .map(|i| {
                let omega = low + bin * (i as f64 + rng.random::<f64>());
                WaveComponent {
                    amplitude_m: (2.0 * spectrum.shape(omega) * bin).sqrt(),
                    angular_frequency_radps: omega,
                    phase_rad: std::f64::consts::TAU * rng.random::<f64>(),
                }
            })
            .collect();
        let realised = significant_height(&components);
        let scale = if realised > 0.0 {
            spectrum.significant_wave_height_m / realised
        } else {
            0.0
        };
        for c in &mut components {
            c.amplitude_m *= scale;
        }
        Ok(Self::new(
            mean_position_in_world_m,
            velocity_in_world_mps,
            components,
        ))
    }

    /// The wave components.
    pub fn components(&self) -> &[WaveComponent] {
        &self.components
    }

    /// Significant wave height of the components, `4 √(Σ a²/2)` (m).
    pub fn significant_wave_height_m(&self) -> f64 {
        significant_height(&self.components)
    }
}

fn significant_height(components: &[WaveComponent]) -> f64 {
    4.0 * (components
        .iter()
        .map(|c| c.amplitude_m * c.amplitude_m)
        .sum::<f64>()
        / 2.0)
        .sqrt()
}

impl DeckMotion for IrregularSea {
    fn state_at(&self, time_s: f64) -> DeckState {
        let (mut elevation, mut rate, mut acceleration) = (0.0, 0.0, 0.0);
        for c in &self.components {
            let omega = c.angular_frequency_radps;
            let (sin, cos) = (omega * time_s + c.phase_rad).sin_cos();
            elevation += c.amplitude_m * cos;
            rate -= c.amplitude_m * omega * sin;
            acceleration -= c.amplitude_m * omega * omega * cos;
        }
        let mut position = self.mean_position_in_world_m + self.velocity_in_world_mps * time_s;
        position.z -= elevation;
        let mut velocity = self.velocity_in_world_mps;
        velocity.z -= rate;
        DeckState {
            position_in_world_m: position,
            velocity_in_world_mps: velocity,
            acceleration_in_world_mps2: Vector3::new(0.0, 0.0, -acceleration),
            world_from_deck: self.world_from_deck,
            angular_velocity_in_world_radps: Vector3::zeros(),
        }
    }

    /// The largest sampled `|α_z|` plus the most it can rise between samples.
    ///
    /// With samples `h` apart and `|α_z''| ≤ M = Σ a_i ω_i⁴`, the true maximum exceeds the
    /// largest sample by at most `M h²/8` (the peak is at most `h/2` from a sample, where the
    /// slope is zero), so the result is a strict upper bound. `h` is chosen so that the
    /// correction is about 0.1 % of the sum of the component amplitudes `Σ a_i ω_i²`.
    fn max_vertical_acceleration_mps2(&self, duration_s: f64) -> f64 {
        let jerk_rate: f64 = self
            .components
            .iter()
            .map(|c| c.amplitude_m * c.angular_frequency_radps.powi(4))
            .sum();
        let ceiling: f64 = self
            .components
            .iter()
            .map(|c| c.amplitude_m * c.angular_frequency_radps.powi(2))
            .sum();
        if jerk_rate <= 0.0 {
            return 0.0;
        }
        let step_s = (8e-3 * ceiling / jerk_rate).sqrt().min(0.1);
        let samples = (duration_s.max(0.0) / step_s).ceil() as u64;
        let sampled = (0..=samples)
            .map(|k| {
                self.state_at(k as f64 * step_s)
                    .acceleration_in_world_mps2
                    .z
                    .abs()
            })
            .fold(0.0, f64::max);
        (sampled + jerk_rate * step_s * step_s / 8.0).min(ceiling)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::assert_consistent_derivatives;
    use approx::assert_relative_eq;
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;

    fn spectrum() -> JonswapSpectrum {
        JonswapSpectrum {
            significant_wave_height_m: 0.5,
            peak_period_s: 7.0,
            peak_enhancement: 3.3,
        }
    }

    fn sea(seed: u64) -> IrregularSea {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        IrregularSea::from_jonswap(
            &spectrum(),
            64,
            Vector3::zeros(),
            Vector3::new(1.0, 0.0, 0.0),
            &mut rng,
        )
        .unwrap()
    }

    #[test]
    fn realised_sea_has_the_requested_significant_height() {
        assert_relative_eq!(sea(1).significant_wave_height_m(), 0.5, epsilon = 1e-12);
    }

    #[test]
    fn long_record_has_the_spectral_variance_and_no_mean() {
        // Sample 2 hours; the variance of heave must match m0 = (Hs/4)².
        let sea = sea(7);
        let (mut sum, mut sum_sq) = (0.0, 0.0);
        let n = 72_000;
        for k in 0..n {
            let z = sea.state_at(k as f64 * 0.1).position_in_world_m.z;
            sum += z;
            sum_sq += z * z;
        }
        let mean = sum / n as f64;
        let variance = sum_sq / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean heave {mean}");
        let expected = (0.5f64 / 4.0).powi(2);
        assert!(
            (variance / expected - 1.0).abs() < 0.05,
            "variance {variance}, expected {expected}"
        );
    }

    #[test]
    fn energy_peaks_at_the_peak_period() {
        let sea = sea(3);
        let strongest = sea
            .components()
            .iter()
            .max_by(|a, b| a.amplitude_m.total_cmp(&b.amplitude_m))
            .unwrap();
        let period = std::f64::consts::TAU / strongest.angular_frequency_radps;
        assert!(
            (period - 7.0).abs() < 0.5,
            "strongest component period {period} s"
        );
    }

    #[test]
    fn same_seed_same_sea_and_different_seed_different_sea() {
        assert_eq!(sea(11), sea(11));
        assert_ne!(
            sea(11).components()[0].phase_rad,
            sea(12).components()[0].phase_rad
        );
    }

    #[test]
    fn derivatives_are_consistent_and_forward_speed_is_constant() {
        let sea = sea(5);
        assert_consistent_derivatives(&sea, 30.0);
        assert_relative_eq!(
            sea.state_at(13.0).position_in_world_m.x,
            13.0,
            epsilon = 1e-12
        );
    }

    #[test]
    fn sampled_acceleration_bound_is_attained_and_not_exceeded() {
        let sea = sea(9);
        let bound = sea.max_vertical_acceleration_mps2(60.0);
        let analytic_ceiling: f64 = sea
            .components()
            .iter()
            .map(|c| c.amplitude_m * c.angular_frequency_radps * c.angular_frequency_radps)
            .sum();
        assert!(bound > 0.0 && bound <= analytic_ceiling);
        let finer = (0..600_000)
            .map(|k| {
                sea.state_at(k as f64 * 1e-4)
                    .acceleration_in_world_mps2
                    .z
                    .abs()
            })
            .fold(0.0, f64::max);
        // A true upper bound, and a tight one.
        assert!(
            bound >= finer,
            "bound {bound} below the finely sampled maximum {finer}"
        );
        assert!(
            bound < 1.01 * finer,
            "bound {bound} far above the finely sampled maximum {finer}"
        );
    }

    #[test]
    fn bad_spectrum_names_the_key() {
        let bad = JonswapSpectrum {
            peak_period_s: 0.0,
            ..spectrum()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let err =
            IrregularSea::from_jonswap(&bad, 16, Vector3::zeros(), Vector3::zeros(), &mut rng)
                .unwrap_err();
        assert!(err.to_string().contains("deck.peak_period_s"), "{err}");
    }
}
