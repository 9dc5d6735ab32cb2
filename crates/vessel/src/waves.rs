//! The sea: wave spectra, directional spreading, the WMO sea states, and a directional wave field
//! drawn from them.
//!
//! Spectra (one-sided, `S(ω)` in m²·s/rad, ω the absolute wave frequency in rad/s, `ω_p` the
//! peak frequency):
//! - Pierson–Moskowitz (the two-parameter, `H_s`–`T_p` form of ITTC/DNV):
//!   `S_PM(ω) = (5/16) H_s² ω_p⁴ ω⁻⁵ exp(−(5/4)(ω_p/ω)⁴)`, whose zeroth moment is `(H_s/4)²`;
//! - JONSWAP: `S_J(ω) = A_γ S_PM(ω) γ^r`, `r = exp(−(ω − ω_p)²/(2σ²ω_p²))`, σ = 0.07 below the
//!   peak and 0.09 above, and the normalising factor `A_γ = 1 − 0.287 ln γ` (DNV-RP-C205), which
//!   keeps the zeroth moment within about 1 % of `(H_s/4)²` for γ from 1 to 7.
//!
//! Spreading (cos-2s): `D(θ) = C(s) cos^{2s}((θ − θ̄)/2)` over `θ − θ̄ ∈ (−π, π]`, with
//! `C(s) = Γ(s + 1)² 2^{2s−1} / (π Γ(2s + 1))` so that it integrates to 1; `θ̄` is the mean
//! direction the waves travel toward.
//!
//! The field: the band `0.5 ω_p … 3.5 ω_p` in `N_ω` equal bins and the directions within ±π of
//! the mean in `N_θ` equal bins; each pair of bins gives one component at its own random
//! frequency inside the frequency bin (so that no two components share a frequency and the
//! record's variance converges to the spectrum's) and at the direction bin's centre, with
//! amplitude `a = √(2 S(ω) D(θ) Δω Δθ)` and a random phase.
//!
//! Frames: world NED; directions from north toward east. Waves "from" `θ` travel toward
//! `θ + π`.

use rand::{Rng, RngExt};

use deckland_core::{GRAVITY_MPS2, check_range};

use crate::error::VesselError;

/// The spectrum's shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpectrumShape {
    /// Pierson–Moskowitz: a fully developed sea.
    PiersonMoskowitz,
    /// JONSWAP with peak enhancement γ (3.3 is the North Sea mean).
    Jonswap {
        /// γ.
        peak_enhancement: f64,
    },
}

/// A sea state's wave spectrum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaveSpectrum {
    /// Significant wave height `H_s = 4 √m0` (m).
    pub significant_wave_height_m: f64,
    /// Peak period `T_p` (s).
    pub peak_period_s: f64,
    /// Pierson–Moskowitz or JONSWAP.
    pub shape: SpectrumShape,
}

/// The WMO sea-state codes 0 to 6 as `(H_s, T_p)`: the significant wave height in the middle of
/// the code's range (0; 0–0.1; 0.1–0.5; 0.5–1.25; 1.25–2.5; 2.5–4; 4–6 m) and the most probable
/// modal period of the open North Atlantic for that height (NATO STANAG 4194; for codes 0 and 1,
/// with no swell to speak of, a short wind sea).
pub const SEA_STATES: [(f64, f64); 7] = [
    (0.0, 2.0),
    (0.05, 2.0),
    (0.3, 7.5),
    (0.875, 7.5),
    (1.875, 8.8),
    (3.25, 9.7),
    (5.0, 12.4),
];

/// `(H_s, T_p)` of WMO sea state `code` (0 to 6).
pub fn sea_state(code: u8) -> Option<(f64, f64)> {
    SEA_STATES.get(usize::from(code)).copied()
}

/// The ranges of a sea's significant height and peak period (keys as in scenario files), the
/// same for every spectrum.
pub(crate) fn check_height_and_period(
    significant_wave_height_m: f64,
    peak_period_s: f64,
) -> Result<(), VesselError> {
    check_range(
        "deck.significant_wave_height_m",
        significant_wave_height_m,
        0.0,
        20.0,
        "[0, 20] m",
    )?;
    check_range("deck.peak_period_s", peak_period_s, 1.0, 30.0, "[1, 30] s")?;
    Ok(())
}

impl WaveSpectrum {
    /// Checks ranges (keys as in scenario files).
    pub fn validate(&self) -> Result<(), VesselError> {
        check_height_and_period(self.significant_wave_height_m, self.peak_period_s)?;
        if let SpectrumShape::Jonswap { peak_enhancement } = self.shape {
            check_range(
                "deck.peak_enhancement",
                peak_enhancement,
                1.0,
                10.0,
                "[1, 10]",
            )?;
        }
        Ok(())
    }

    /// Peak angular frequency ω_p (rad/s).
    pub fn peak_frequency_radps(&self) -> f64 {
        std::f64::consts::TAU / self.peak_period_s
    }

    /// `S(ω)` (m²·s/rad).
    pub fn density(&self, omega_radps: f64) -> f64 {
        if omega_radps <= 0.0 {
            return 0.0;
        }
        let hs = self.significant_wave_height_m;
        let peak = self.peak_frequency_radps();
        let pm = 5.0 / 16.0
            * hs
            * hs
            * peak.powi(4)
            * omega_radps.powi(-5)
            * (-1.25 * (peak / omega_radps).powi(4)).exp();
        match self.shape {
            SpectrumShape::PiersonMoskowitz => pm,
            SpectrumShape::Jonswap { peak_enhancement } => {
                let sigma = if omega_radps <= peak { 0.07 } else { 0.09 };
                let r = (-(omega_radps - peak).powi(2) / (2.0 * sigma * sigma * peak * peak)).exp();
                (1.0 - 0.287 * peak_enhancement.ln()) * pm * peak_enhancement.powf(r)
            }
        }
    }
}

/// cos-2s directional spreading around the mean direction of travel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spreading {
    /// The spreading exponent `s` (≥ 1; 1 is a wind sea's broad spreading, 10 and more a swell's
    /// narrow one).
    pub s: f64,
}

impl Spreading {
    /// `D(Δθ)` for a direction `Δθ` (rad) from the mean.
    pub fn density(&self, delta_rad: f64) -> f64 {
        let s = self.s;
        let norm = (ln_gamma(s + 1.0) * 2.0 + (2.0 * s - 1.0) * std::f64::consts::LN_2
            - ln_gamma(2.0 * s + 1.0))
        .exp()
            / std::f64::consts::PI;
        let half = 0.5 * wrap_pi(delta_rad);
        norm * half.cos().abs().powf(2.0 * s)
    }
}

/// `ln Γ(x)` for x > 0 (Lanczos, g = 7, nine terms: relative error below 10⁻¹⁴).
fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection.
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut sum = C[0];
    for (i, c) in C.iter().enumerate().skip(1) {
        sum += c / (x + i as f64);
    }
    let t = x + G + 0.5;
    0.5 * (std::f64::consts::TAU).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// `angle` wrapped into (−π, π].
pub fn wrap_pi(angle: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let wrapped = (angle + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI;
    if wrapped <= -std::f64::consts::PI {
        wrapped + tau
    } else {
        wrapped
    }
}

/// One regular wave of the field: elevation `a cos(ω t − k (d · r) + φ)` at world position `r`,
/// `d` the direction it travels toward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectionalWave {
    /// Amplitude `a` (m).
    pub amplitude_m: f64,
    /// Absolute angular frequency ω (rad/s).
    pub frequency_radps: f64,
    /// Deep-water wavenumber `k = ω²/g` (rad/m).
    pub wavenumber_per_m: f64,
    /// Direction of travel (rad, from north toward east).
    pub toward_rad: f64,
    /// Phase φ at t = 0 at the world origin (rad).
    pub phase_rad: f64,
}

/// The discretised band, as multiples of the peak frequency: below 0.5 ω_p the spectrum is
/// negligible; above 3.5 ω_p lies under 1 % of the energy (and the hull filters it).
const BAND_OVER_PEAK: (f64, f64) = (0.5, 3.5);

/// A directional wave field.
#[derive(Debug, Clone, PartialEq)]
pub struct WaveField {
    /// The components.
    pub waves: Vec<DirectionalWave>,
    /// The spectrum they were drawn from.
    pub spectrum: WaveSpectrum,
    /// The mean direction the waves come from (rad).
    pub from_rad: f64,
}

impl WaveField {
    /// Draws a field from `spectrum` spread by `spreading` around waves coming from `from_rad`,
    /// with `frequencies × directions` components (see the module docs).
    pub fn draw<R: Rng + ?Sized>(
        spectrum: &WaveSpectrum,
        spreading: &Spreading,
        from_rad: f64,
        frequencies: usize,
        directions: usize,
        rng: &mut R,
    ) -> Result<Self, VesselError> {
        spectrum.validate()?;
        check_range("deck.spreading_s", spreading.s, 1.0, 100.0, "[1, 100]")?;
        check_range(
            "deck.wave_frequencies",
            frequencies as f64,
            1.0,
            4096.0,
            "[1, 4096]",
        )?;
        check_range(
            "deck.wave_directions",
            directions as f64,
            1.0,
            256.0,
            "[1, 256]",
        )?;
        let peak = spectrum.peak_frequency_radps();
        let (low, high) = (BAND_OVER_PEAK.0 * peak, BAND_OVER_PEAK.1 * peak);
        let d_omega = (high - low) / frequencies as f64;
        let d_theta = std::f64::consts::TAU / directions as f64;
        let mean_toward = from_rad + std::f64::consts::PI;
        let mut waves = Vec::with_capacity(frequencies * directions);
        for i in 0..frequencies {
            for j in 0..directions {
                let omega = low + d_omega * (i as f64 + rng.random::<f64>());
                let delta = -std::f64::consts::PI + d_theta * (j as f64 + 0.5);
                // One direction: long-crested waves, all the energy in it.
                let spread = if directions == 1 {
                    1.0
                } else {
                    spreading.density(delta) * d_theta
                };
                let amplitude = (2.0 * spectrum.density(omega) * d_omega * spread).sqrt();
                let phase = std::f64::consts::TAU * rng.random::<f64>();
                if amplitude > 0.0 {
                    waves.push(DirectionalWave {
                        amplitude_m: amplitude,
                        frequency_radps: omega,
                        wavenumber_per_m: omega * omega / GRAVITY_MPS2,
                        toward_rad: mean_toward + delta,
                        phase_rad: phase,
                    });
                }
            }
        }
        Ok(Self {
            waves,
            spectrum: *spectrum,
            from_rad,
        })
    }

    /// The sea surface's elevation (m, up) at the world point (`north_m`, `east_m`) at `time_s`.
    pub fn elevation_m(&self, north_m: f64, east_m: f64, time_s: f64) -> f64 {
        self.waves
            .iter()
            .map(|w| {
                let (s, c) = w.toward_rad.sin_cos();
                w.amplitude_m
                    * (w.frequency_radps * time_s - w.wavenumber_per_m * (c * north_m + s * east_m)
                        + w.phase_rad)
                        .cos()
            })
            .sum()
    }

    /// The phase speed of the peak wave, `g/ω_p` (m/s), along the mean direction of travel.
    pub fn peak_phase_speed_mps(&self) -> f64 {
        GRAVITY_MPS2 / self.spectrum.peak_frequency_radps()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;

    fn integral(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
        // Simpson's rule.
        let h = (b - a) / n as f64;
        let mut sum = f(a) + f(b);
        for i in 1..n {
            sum += f(a + h * i as f64) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        sum * h / 3.0
    }

    #[test]
    fn spectra_have_the_significant_height_they_are_given() {
        for shape in [
            SpectrumShape::PiersonMoskowitz,
            SpectrumShape::Jonswap {
                peak_enhancement: 3.3,
            },
            SpectrumShape::Jonswap {
                peak_enhancement: 1.0,
            },
        ] {
            let spectrum = WaveSpectrum {
                significant_wave_height_m: 1.875,
                peak_period_s: 8.8,
                shape,
            };
            let m0 = integral(|w| spectrum.density(w), 0.05, 20.0, 40_000);
            let hs = 4.0 * m0.sqrt();
            assert!((hs / 1.875 - 1.0).abs() < 0.01, "{shape:?}: Hs {hs}");
        }
        // γ = 1 is Pierson–Moskowitz.
        let pm = WaveSpectrum {
            significant_wave_height_m: 2.0,
            peak_period_s: 9.0,
            shape: SpectrumShape::PiersonMoskowitz,
        };
        let j1 = WaveSpectrum {
            shape: SpectrumShape::Jonswap {
                peak_enhancement: 1.0,
            },
            ..pm
        };
        assert_eq!(pm.density(0.8), j1.density(0.8));
    }

    #[test]
    fn spreading_integrates_to_one_and_peaks_at_the_mean() {
        for s in [1.0, 2.0, 5.5, 15.0] {
            let spreading = Spreading { s };
            let total = integral(
                |d| spreading.density(d),
                -std::f64::consts::PI,
                std::f64::consts::PI,
                20_000,
            );
            assert!((total - 1.0).abs() < 1e-6, "s = {s}: {total}");
            assert!(spreading.density(0.0) > spreading.density(0.3));
        }
        // The Lanczos ln Γ against known values.
        assert!((ln_gamma(1.0)).abs() < 1e-14);
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-13);
    }

    #[test]
    fn a_drawn_field_carries_the_spectrum_s_energy_at_the_peak() {
        let spectrum = WaveSpectrum {
            significant_wave_height_m: 1.875,
            peak_period_s: 8.8,
            shape: SpectrumShape::Jonswap {
                peak_enhancement: 3.3,
            },
        };
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let field =
            WaveField::draw(&spectrum, &Spreading { s: 2.0 }, 0.3, 200, 16, &mut rng).unwrap();
        let m0: f64 = field
            .waves
            .iter()
            .map(|w| w.amplitude_m.powi(2) / 2.0)
            .sum();
        // The band holds all but about 1 % of the energy.
        assert!(
            (4.0 * m0.sqrt() / 1.875 - 1.0).abs() < 0.02,
            "{}",
            4.0 * m0.sqrt()
        );
        // A long record at a point has that variance.
        let n = 20_000;
        let variance: f64 = (0..n)
            .map(|k| field.elevation_m(3.0, -2.0, k as f64 * 0.37).powi(2))
            .sum::<f64>()
            / n as f64;
        assert!((variance / m0 - 1.0).abs() < 0.05, "{variance} vs {m0}");
        // Waves come from 0.3 rad: the energy-weighted mean direction of travel is 0.3 + π.
        let (mut sx, mut sy) = (0.0, 0.0);
        for w in &field.waves {
            sx += w.amplitude_m.powi(2) * w.toward_rad.cos();
            sy += w.amplitude_m.powi(2) * w.toward_rad.sin();
        }
        let mean = sy.atan2(sx);
        assert!(
            wrap_pi(mean - (0.3 + std::f64::consts::PI)).abs() < 0.02,
            "{mean}"
        );
    }

    #[test]
    fn sea_states_follow_the_wmo_ranges() {
        assert_eq!(sea_state(4), Some((1.875, 8.8)));
        assert!(sea_state(7).is_none());
        for pair in SEA_STATES.windows(2) {
            assert!(pair[1].0 > pair[0].0 || pair[0].0 == 0.0);
        }
    }
}
