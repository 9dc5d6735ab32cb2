//! The landing law (paper eq. for `(1/m)F`):
//!
//! `(1/m)F = −π_η k1 (k2 W − q) + k3 η (w_d − ηᵀW)`, with `π_η = I − ηηᵀ`.
//!
//! Along the deck normal it regulates the flow `ηᵀW` (descent rate over height) to `w_d`, so the
//! height decays like `e^(−w_d t)` and never reaches zero. Across it, `k1 q` pulls toward the
//! landmarks' centroid and `k1 k2 W` damps the relative velocity; both scale with `1/d`, so the
//! lateral loop stiffens as the vehicle descends: at height `d` its poles solve
//! `s² + (k1 k2/d) s + k1/d = 0`, and near the deck the slow pole tends to `−1/k2`.
//!
//! Units: `k1` in m/s² (it multiplies the dimensionless `q`), `k2` in s (it turns `W` into a
//! dimensionless term), `k3` in m/s (it multiplies a flow in 1/s), `w_d` in 1/s.
//!
//! Default gains, chosen for the paper's scenarios (the paper does not give its own):
//! - `w_d = 0.1 /s`: the descent slows with height, reaching `w_d · d_cut` = 0.04 m/s at the
//!   0.4 m cut, well inside a 0.1 m/s touchdown limit; from 5 m the landing takes ≈ 25 s.
//! - `k3 = 4 m/s`: `k3·w_d = 0.4 m/s²`, about twice the paper's oscillating deck's largest heave
//!   acceleration (0.21 m/s²), so the convergence condition holds with margin.
//! - `k2 = 2 s`: the lateral slow pole near the deck, `1/k2` = 0.5 /s, is five times the descent
//!   rate `w_d`, so the lateral error shrinks by `(d_cut/d_0)^(1/(k2 w_d))` ≈ 3·10⁻⁶ from 5 m.
//! - `k1 = 1 m/s²`: at 5 m the lateral loop is `s² + 0.4 s + 0.2` (ζ ≈ 0.45); near the cut its
//!   fastest pole is ≈ 4.4 rad/s, several times slower than the attitude loop.
//!
//! # Feedforward of what the flight stack estimates
//!
//! The image dynamics under a disturbance are `Ṽ̇ = (1/m)F + μ` with `μ = Rᵀ(μ_w/m − α_T)`: the
//! disturbance force per unit mass and the deck's acceleration (`Ṽ = V − V_T` in body axes, the
//! rotation terms as in the paper). The paper's law leaves `μ` to its gains: along η the
//! condition `k3 w_d > max|ηᵀμ|` must hold, and across η a steady `μ_⊥` is balanced by the
//! centroid term, `k1 q = −μ_⊥` at rest, a lateral offset `d·|μ_⊥|/k1` (0.13 m at 0.4 m for a
//! 0.5 N force on 1.5 kg).
//!
//! With estimates `μ̂_w` (a disturbance observer) and `α̂_T` (a deck-motion estimator) the law
//! subtracts `μ̂ = Rᵀ(μ̂_w/m − α̂_T)` ([`LandingController::command`]). The closed loop is the
//! paper's with `μ` replaced by the residual `μ̃ = μ − μ̂`, so the theorem carries over
//! unchanged with the residual in the condition:
//!
//! ```text
//! k3 w_d > max |ηᵀμ̃| + ε.
//! ```
//!
//! Assumptions: the autopilot realises `(1/m)F` (its lag is in the observer's model, not in the
//! loop), η is the deck's normal, and `μ̃` is bounded. For a first-order observer of time
//! constant `τ` whose error obeys `μ̃̇_w = −μ̃_w/τ + μ̇_w/m` independently of the control (the
//! separation property the flight stack's observer has when its lag model is exact), `|μ̃_w|`
//! decays from its initial value to at most `τ max|μ̇_w|/m` plus the accelerometer's bias: a
//! steady force leaves no residual, a wind gust a residual proportional to how fast it
//! changes. Across η, the residual sets the lateral offset `d·|μ̃_⊥|/k1`, which vanishes with a
//! steady force; the lateral convergence of the paper (exponential in `q`, `W` once the height
//! is bounded away from zero) is otherwise untouched because the feedforward does not depend on
//! `q` or `W`. Nothing requires the height: the feedforward keeps the law image-based.
//!
//! The same argument allows a time-varying desired flow: `w_d(t) ≥ w_min > 0` gives the
//! condition with `k3 w_min`, and `w_d = 0` (a hold at constant height over the deck, the
//! calm-window wait) drops the descent but keeps `ηᵀW → 0` exponentially while `|ηᵀμ̃|` is
//! small, so the height stays bounded away from zero.

use nalgebra::{Matrix3, Vector3};

use deckland_core::check_positive;

use crate::error::IbvsError;
use crate::measurement::VisualMeasurement;

/// The law's four gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandingGains {
    /// `k1` (m/s²): lateral stiffness toward the centroid.
    pub k1_mps2: f64,
    /// `k2` (s): lateral damping on the flow.
    pub k2_s: f64,
    /// `k3` (m/s): vertical gain on the flow error.
    pub k3_mps: f64,
    /// `w_d` (1/s): desired vertical flow, the descent rate relative to height.
    pub w_d_per_s: f64,
}

impl Default for LandingGains {
    fn default() -> Self {
        // Reasons in the module documentation.
        Self {
            k1_mps2: 1.0,
            k2_s: 2.0,
            k3_mps: 4.0,
            w_d_per_s: 0.1,
        }
    }
}

impl LandingGains {
    /// All four gains must be positive (the theorem's hypothesis) and no larger than any
    /// vehicle can follow: `k1` up to 100 m/s² (10 g toward the target at `q` = 1), `k2` up to
    /// 100 s, `k3` up to 1000 m/s (`k3·w_d` far beyond any thrust), `w_d` up to 10 /s (a
    /// descent that halves the height every 0.07 s).
    pub fn validate(&self) -> Result<(), IbvsError> {
        let positive_up_to = |name: &'static str, value: f64, max: f64, allowed: &'static str| {
            check_positive(name, value)?;
            deckland_core::check_range(name, value, 0.0, max, allowed)
        };
        positive_up_to("controller.k1_mps2", self.k1_mps2, 100.0, "(0, 100] m/s²")?;
        positive_up_to("controller.k2_s", self.k2_s, 100.0, "(0, 100] s")?;
        positive_up_to("controller.k3_mps", self.k3_mps, 1000.0, "(0, 1000] m/s")?;
        positive_up_to("controller.w_d_per_s", self.w_d_per_s, 10.0, "(0, 10] 1/s")?;
        Ok(())
    }
}

/// The landing law with its gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandingController {
    gains: LandingGains,
}

impl LandingController {
    /// A controller with validated gains.
    pub fn new(gains: LandingGains) -> Result<Self, IbvsError> {
        gains.validate()?;
        Ok(Self { gains })
    }

    /// The gains in use.
    pub fn gains(&self) -> &LandingGains {
        &self.gains
    }

    /// The commanded `(1/m)F` in body axes (m/s², gravity included) for a measurement: the
    /// paper's law with its gains.
    pub fn acceleration_command_in_body(&self, measurement: &VisualMeasurement) -> Vector3<f64> {
        self.command(measurement, self.gains.w_d_per_s, &Vector3::zeros())
    }

    /// The law with the desired flow `w_d_per_s` (the gains' own, or the flight stack's
    /// schedule of it) less the estimated `μ̂ = Rᵀ(μ̂_w/m − α̂_T)` in body axes (m/s²), as the
    /// module documentation derives.
    pub fn command(
        &self,
        measurement: &VisualMeasurement,
        w_d_per_s: f64,
        estimated_mu_in_body_mps2: &Vector3<f64>,
    ) -> Vector3<f64> {
        self.command_with_vertical_gain(
            measurement,
            w_d_per_s,
            self.gains.k3_mps,
            estimated_mu_in_body_mps2,
        )
    }

    /// [`LandingController::command`] with the vertical gain `k3_mps` in place of the gains'
    /// (the flight stack schedules it with the height).
    pub fn command_with_vertical_gain(
        &self,
        measurement: &VisualMeasurement,
        w_d_per_s: f64,
        k3_mps: f64,
        estimated_mu_in_body_mps2: &Vector3<f64>,
    ) -> Vector3<f64> {
        let g = &self.gains;
        let eta = measurement.deck_normal_in_body.into_inner();
        let w = &measurement.flow_w_per_s;
        let q = &measurement.centroid_q;
        let tangential = Matrix3::identity() - eta * eta.transpose();
        -(tangential * (w * g.k2_s - q)) * g.k1_mps2 + eta * (k3_mps * (w_d_per_s - eta.dot(w)))
            - estimated_mu_in_body_mps2
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{UnitVector3, Vector3};

    fn measurement(centroid_q: Vector3<f64>, flow_w_per_s: Vector3<f64>) -> VisualMeasurement {
        VisualMeasurement {
            time_ns: 0,
            centroid_q,
            flow_w_per_s,
            deck_normal_in_body: Vector3::z_axis(),
            height_m: None,
        }
    }

    #[test]
    fn directly_above_the_target_at_rest_it_only_descends() {
        let law = LandingController::new(LandingGains::default()).unwrap();
        // Target straight below: C = d η, so q = η.
        let command =
            law.acceleration_command_in_body(&measurement(Vector3::z(), Vector3::zeros()));
        assert_relative_eq!(command, Vector3::new(0.0, 0.0, 0.4), epsilon = 1e-15);
    }

    #[test]
    fn descending_at_the_desired_flow_needs_no_vertical_force() {
        let law = LandingController::new(LandingGains::default()).unwrap();
        let command = law
            .acceleration_command_in_body(&measurement(Vector3::z(), Vector3::new(0.0, 0.0, 0.1)));
        assert_relative_eq!(command.norm(), 0.0, epsilon = 1e-15);
    }

    #[test]
    fn lateral_terms_pull_toward_the_target_and_damp_motion() {
        let law = LandingController::new(LandingGains::default()).unwrap();
        // Target ahead (body x): accelerate forward.
        let toward = law.acceleration_command_in_body(&measurement(
            Vector3::new(0.5, 0.0, 1.0),
            Vector3::zeros(),
        ));
        assert!(toward.x > 0.0 && toward.y.abs() < 1e-15);
        // Moving right relative to the deck: decelerate to the left.
        let damped = law
            .acceleration_command_in_body(&measurement(Vector3::z(), Vector3::new(0.0, 0.2, 0.1)));
        assert!(damped.y < 0.0);
    }

    #[test]
    fn the_law_is_expressed_relative_to_the_deck_normal() {
        // Rotating every input rotates the output: no hidden dependence on body axes.
        let law = LandingController::new(LandingGains::default()).unwrap();
        let rotation = nalgebra::Rotation3::from_euler_angles(0.2, -0.3, 1.1);
        let base = measurement(Vector3::new(0.3, -0.2, 1.0), Vector3::new(0.05, 0.1, 0.07));
        let rotated = VisualMeasurement {
            centroid_q: rotation * base.centroid_q,
            flow_w_per_s: rotation * base.flow_w_per_s,
            deck_normal_in_body: UnitVector3::new_normalize(rotation * Vector3::z()),
            ..base
        };
        assert_relative_eq!(
            law.acceleration_command_in_body(&rotated),
            rotation * law.acceleration_command_in_body(&base),
            epsilon = 1e-14
        );
    }

    #[test]
    fn the_feedforward_cancels_a_steady_disturbance_at_the_target() {
        // Over the target at the desired flow, a disturbance μ needs −μ and nothing else: the
        // paper's law alone would need an offset q to balance it.
        let law = LandingController::new(LandingGains::default()).unwrap();
        let at_rest = measurement(Vector3::z(), Vector3::new(0.0, 0.0, 0.1));
        let mu = Vector3::new(0.3, -0.2, -0.9);
        let command = law.command(&at_rest, 0.1, &mu);
        assert_relative_eq!(command, -mu, epsilon = 1e-15);
        // The lateral offset the paper's law needs for the same push: q = −μ_⊥/k1.
        let k1 = law.gains().k1_mps2;
        let offset = measurement(
            Vector3::new(-mu.x / k1, -mu.y / k1, 1.0),
            Vector3::new(0.0, 0.0, 0.1),
        );
        let paper = law.acceleration_command_in_body(&offset);
        assert_relative_eq!(paper.x + mu.x, 0.0, epsilon = 1e-15);
        assert_relative_eq!(paper.y + mu.y, 0.0, epsilon = 1e-15);
        // A zero desired flow holds the height: no vertical command at zero flow.
        let hold = law.command(
            &measurement(Vector3::z(), Vector3::zeros()),
            0.0,
            &Vector3::zeros(),
        );
        assert_relative_eq!(hold.norm(), 0.0, epsilon = 1e-15);
    }

    #[test]
    fn gains_must_be_positive() {
        for (gains, key) in [
            (
                LandingGains {
                    k1_mps2: -1.0,
                    ..Default::default()
                },
                "controller.k1_mps2",
            ),
            (
                LandingGains {
                    k2_s: 0.0,
                    ..Default::default()
                },
                "controller.k2_s",
            ),
            (
                LandingGains {
                    k3_mps: f64::NAN,
                    ..Default::default()
                },
                "controller.k3_mps",
            ),
            (
                LandingGains {
                    w_d_per_s: 0.0,
                    ..Default::default()
                },
                "controller.w_d_per_s",
            ),
        ] {
            let err = LandingController::new(gains).unwrap_err();
            assert!(err.to_string().contains(key), "{err}");
        }
    }
}
