//! Dryden turbulence at low altitude (MIL-F-8785C §3.7, MIL-HDBK-1797 appendix).
//!
//! Intensities and scale lengths from the height `h` above the sea (in feet inside the
//! formulas, held to the model's range 10–1000 ft) and the wind `W₂₀` at 20 ft:
//! `σ_w = 0.1 W₂₀`, `σ_u = σ_v = σ_w/(0.177 + 0.000823 h)^0.4`, `L_w = h`,
//! `L_u = L_v = h/(0.177 + 0.000823 h)^1.2`. Axes: `u` along the mean wind, `v` across it (to
//! the right looking downwind), `w` down.
//!
//! The gusts are frozen turbulence carried past the vehicle at the airspeed `V` (held to at
//! least 1 m/s), with one-sided power spectral densities over ω (rad/s)
//! `Φ_u = σ_u² (2L_u/πV) / (1 + (L_u ω/V)²)` and
//! `Φ_{v,w} = σ² (L/πV) (1 + 3(Lω/V)²) / (1 + (Lω/V)²)²`.
//! Each is the output of a linear filter driven by white noise: `u` first order (a Gauss–Markov
//! process), `v` and `w` second order with a double pole at `V/L` and a zero at `V/(√3 L)`.
//! The filters are discretised exactly (the transition matrix and the noise covariance of a
//! step come in closed form), so the sampled gusts have the continuous spectrum's
//! autocorrelation at every lag whatever the step; their states are kept normalised to unit
//! variance, so intensities and scales may change from step to step (as the height does)
//! without transients.

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Metres in a foot.
const FOOT_M: f64 = 0.3048;
/// The low-altitude model's range of heights (ft).
const MIN_HEIGHT_FT: f64 = 10.0;
const MAX_HEIGHT_FT: f64 = 1000.0;
/// The slowest air the gusts are carried by (m/s): calm air would freeze them.
pub const MIN_AIRSPEED_MPS: f64 = 1.0;

/// Standard deviations (m/s) and scale lengths (m) of the three components, `(u, v, w)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrydenIntensities {
    /// `(σ_u, σ_v, σ_w)` (m/s).
    pub sigma_mps: Vector3<f64>,
    /// `(L_u, L_v, L_w)` (m).
    pub scale_m: Vector3<f64>,
}

/// The intensities and scales at `height_m` above the sea for a wind of `wind_at_20_ft_mps`.
pub fn dryden_intensities(height_m: f64, wind_at_20_ft_mps: f64) -> DrydenIntensities {
    let h_ft = (height_m / FOOT_M).clamp(MIN_HEIGHT_FT, MAX_HEIGHT_FT);
    let sigma_w = 0.1 * wind_at_20_ft_mps;
    let base = 0.177 + 0.000823 * h_ft;
    let sigma_uv = sigma_w / base.powf(0.4);
    let scale_uv_m = h_ft / base.powf(1.2) * FOOT_M;
    DrydenIntensities {
        sigma_mps: Vector3::new(sigma_uv, sigma_uv, sigma_w),
        scale_m: Vector3::new(scale_uv_m, scale_uv_m, h_ft * FOOT_M),
    }
}

/// The one-sided power spectral density (m²/s² per rad/s) of component `axis` (0 = u, 1 = v,
/// 2 = w) at `omega_radps`, for the airspeed `airspeed_mps`.
pub fn dryden_psd(
    axis: usize,
    omega_radps: f64,
    intensities: &DrydenIntensities,
    airspeed_mps: f64,
) -> f64 {
    let v = airspeed_mps.max(MIN_AIRSPEED_MPS);
    let (sigma, scale) = (intensities.sigma_mps[axis], intensities.scale_m[axis]);
    let x = scale * omega_radps / v;
    if axis == 0 {
        sigma * sigma * 2.0 * scale / (std::f64::consts::PI * v) / (1.0 + x * x)
    } else {
        sigma * sigma * scale / (std::f64::consts::PI * v) * (1.0 + 3.0 * x * x)
            / ((1.0 + x * x) * (1.0 + x * x))
    }
}

/// `e^{2x} − 1 − 2x − 2x²` without cancellation: the series for small `x`.
fn exp_tail_from_cubic(x: f64) -> f64 {
    let y = 2.0 * x;
    if y > 1.0 {
        return y.exp_m1() - y - 0.5 * y * y;
    }
    // Σ_{n≥3} yⁿ/n!: terms fall by y/n, so at most 20 reach rounding for y ≤ 1 (and a few
    // for the small y of a physics step).
    let (mut term, mut sum) = (y * y * y / 6.0, 0.0);
    for n in 4..24 {
        sum += term;
        if term <= sum * 1e-17 {
            break;
        }
        term *= y / n as f64;
    }
    sum
}

/// One second-order (transverse) filter's exact step in normalised coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
struct TransverseStep {
    transition: [[f64; 2]; 2],
    /// Lower Cholesky factor of the step's noise covariance.
    noise: [[f64; 2]; 2],
}

impl TransverseStep {
    /// For `x = (V/L) h`. With `a = V/L` and the state scaled by the stationary deviations
    /// `(1/(2a^{3/2}), 1/(2a^{1/2}))` of the canonical form, the transition is
    /// `e^{−x} [[1 + x, x], [−x, 1 − x]]`, the stationary covariance is the identity, and the
    /// noise covariance is `I − ΦΦᵀ`.
    fn new(x: f64) -> Self {
        let e = (-x).exp();
        let transition = [[e * (1.0 + x), e * x], [-e * x, e * (1.0 - x)]];
        let e2 = e * e;
        // 1 − e^{−2x}(1 + 2x + 2x²) = e^{−2x}(e^{2x} − 1 − 2x − 2x²), which cancels for small x.
        let q11 = e2 * exp_tail_from_cubic(x);
        let q12 = 2.0 * x * x * e2;
        let q22 = -(-2.0 * x).exp_m1() + e2 * (2.0 * x - 2.0 * x * x);
        let l11 = q11.max(0.0).sqrt();
        let l21 = if l11 > 0.0 { q12 / l11 } else { 0.0 };
        let l22 = (q22 - l21 * l21).max(0.0).sqrt();
        Self {
            transition,
            noise: [[l11, 0.0], [l21, l22]],
        }
    }

    fn advance(&self, state: &mut [f64; 2], n1: f64, n2: f64) {
        let [[a, b], [c, d]] = self.transition;
        let [[l11, _], [l21, l22]] = self.noise;
        let (s1, s2) = (state[0], state[1]);
        state[0] = a * s1 + b * s2 + l11 * n1;
        state[1] = c * s1 + d * s2 + l21 * n1 + l22 * n2;
    }
}

/// The exact one-step coefficients of the three gust filters for a step, an airspeed and the
/// scale lengths.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrydenStep {
    u_decay: f64,
    u_noise: f64,
    v: TransverseStep,
    w: TransverseStep,
}

impl DrydenStep {
    /// The coefficients for `step_s` at `airspeed_mps` (held to at least 1 m/s) past the scales
    /// `scale_m` (`(L_u, L_v, L_w)`, m).
    pub fn new(step_s: f64, airspeed_mps: f64, scale_m: &Vector3<f64>) -> Self {
        let v = airspeed_mps.max(MIN_AIRSPEED_MPS);
        let x_u = v * step_s / scale_m.x;
        Self {
            u_decay: (-x_u).exp(),
            u_noise: (-(-2.0 * x_u).exp_m1()).sqrt(),
            v: TransverseStep::new(v * step_s / scale_m.y),
            w: TransverseStep::new(v * step_s / scale_m.z),
        }
    }
}

/// The output of a normalised transverse state: unit variance with the Dryden shape.
fn transverse_output(state: &[f64; 2]) -> f64 {
    0.5 * state[0] + 0.5 * 3f64.sqrt() * state[1]
}

/// The gust filters' states, normalised to unit variance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrydenTurbulence {
    u: f64,
    v: [f64; 2],
    w: [f64; 2],
}

impl DrydenTurbulence {
    /// Filters started in their stationary distribution (no spin-up transient).
    pub fn new<R: Rng + ?Sized>(rng: &mut R) -> Self {
        let mut n = || -> f64 { StandardNormal.sample(rng) };
        Self {
            u: n(),
            v: [n(), n()],
            w: [n(), n()],
        }
    }

    /// Advances the gusts by `step_s` carried at `airspeed_mps` past the scales `scale_m`
    /// (`(L_u, L_v, L_w)`, m).
    pub fn step<R: Rng + ?Sized>(
        &mut self,
        step_s: f64,
        airspeed_mps: f64,
        scale_m: &Vector3<f64>,
        rng: &mut R,
    ) {
        self.step_with(&DrydenStep::new(step_s, airspeed_mps, scale_m), rng);
    }

    /// Advances the gusts by one step of `step` (its coefficients worked out beforehand, for a
    /// loop whose airspeed and scales change slowly).
    pub fn step_with<R: Rng + ?Sized>(&mut self, step: &DrydenStep, rng: &mut R) {
        let mut n = || -> f64 { StandardNormal.sample(rng) };
        self.u = step.u_decay * self.u + step.u_noise * n();
        let (n1, n2) = (n(), n());
        step.v.advance(&mut self.v, n1, n2);
        let (n1, n2) = (n(), n());
        step.w.advance(&mut self.w, n1, n2);
    }

    /// The unit-variance gusts `(u, v, w)`.
    pub fn normalised(&self) -> Vector3<f64> {
        Vector3::new(
            self.u,
            transverse_output(&self.v),
            transverse_output(&self.w),
        )
    }

    /// The gusts in wind axes (m/s): the normalised gusts scaled by `sigma_mps`.
    pub fn gusts_mps(&self, sigma_mps: &Vector3<f64>) -> Vector3<f64> {
        self.normalised().component_mul(sigma_mps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;

    #[test]
    fn intensities_follow_the_mil_formulas() {
        // At 20 ft for a 30 kt wind: σ_w = 3 kt, base 0.177 + 0.01646.
        let w20 = 30.0 * 1852.0 / 3600.0;
        let i = dryden_intensities(20.0 * FOOT_M, w20);
        let base: f64 = 0.177 + 0.000823 * 20.0;
        assert_relative_eq!(i.sigma_mps.z, 0.1 * w20, epsilon = 1e-12);
        assert_relative_eq!(i.sigma_mps.x, 0.1 * w20 / base.powf(0.4), epsilon = 1e-12);
        assert_relative_eq!(i.scale_m.z, 20.0 * FOOT_M, epsilon = 1e-12);
        assert_relative_eq!(i.scale_m.x, 20.0 / base.powf(1.2) * FOOT_M, epsilon = 1e-9);
        // Held at 10 ft below it.
        assert_eq!(
            dryden_intensities(0.5, w20),
            dryden_intensities(10.0 * FOOT_M, w20)
        );
    }

    #[test]
    fn each_spectrum_integrates_to_its_variance() {
        let i = dryden_intensities(12.0, 8.0);
        for axis in 0..3 {
            // ∫₀^∞ Φ dω by the substitution ω = tan θ · V/L, θ ∈ [0, π/2).
            let (v, l) = (9.0, i.scale_m[axis]);
            let n = 200_000;
            let integral: f64 = (0..n)
                .map(|k| {
                    let theta = (k as f64 + 0.5) / n as f64 * std::f64::consts::FRAC_PI_2;
                    let omega = theta.tan() * v / l;
                    let d_omega = v / l / theta.cos().powi(2);
                    dryden_psd(axis, omega, &i, v) * d_omega
                })
                .sum::<f64>()
                * std::f64::consts::FRAC_PI_2
                / n as f64;
            assert_relative_eq!(integral, i.sigma_mps[axis].powi(2), max_relative = 1e-6);
        }
    }

    #[test]
    fn the_exact_step_keeps_unit_variance_and_is_positive_definite() {
        for x in [1e-7, 1e-4, 1e-2, 0.3, 1.0, 5.0] {
            let s = TransverseStep::new(x);
            let [[a, b], [c, d]] = s.transition;
            let [[l11, _], [l21, l22]] = s.noise;
            // ΦΦᵀ + LLᵀ = I: a stationary unit covariance stays one.
            assert_relative_eq!(a * a + b * b + l11 * l11, 1.0, epsilon = 1e-12);
            assert_relative_eq!(a * c + b * d + l11 * l21, 0.0, epsilon = 1e-12);
            assert_relative_eq!(c * c + d * d + l21 * l21 + l22 * l22, 1.0, epsilon = 1e-12);
            assert!(l11 > 0.0 && l22 > 0.0, "x = {x}");
        }
        // The small-x series and the direct form agree where both are accurate.
        for x in [0.3f64, 0.45, 0.5] {
            let direct = (2.0 * x).exp_m1() - 2.0 * x - 2.0 * x * x;
            assert_relative_eq!(exp_tail_from_cubic(x), direct, max_relative = 1e-12);
        }
    }

    #[test]
    fn same_seed_same_gusts() {
        let run = || {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let mut t = DrydenTurbulence::new(&mut rng);
            for _ in 0..100 {
                t.step(1e-3, 8.0, &Vector3::new(40.0, 40.0, 6.0), &mut rng);
            }
            t.normalised()
        };
        assert_eq!(run(), run());
    }
}
