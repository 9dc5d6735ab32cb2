//! The theorem's convergence condition, `k3 w_d > max |ηᵀμ(t)| + ε`.
//!
//! `μ = μ_m + Rᵀ(μ_w/m − α_T)` gathers what the law does not cancel: measurement error `μ_m`
//! (acceleration-level, as it enters `(1/m)F`), the disturbance force `μ_w` per unit mass, and
//! the deck's acceleration `α_T`. For a level deck `η = Rᵀe3`, so `ηᵀRᵀx = e3ᵀx`: only the
//! world-vertical parts count, and the bound is the sum of three vertical bounds.
//!
//! Flow noise of magnitude at most `n` (1/s) enters the command as `−k3 ηηᵀ n` along the normal,
//! so its share of the bound is `k3 n`; noise on `q` only enters across the normal and does not
//! count.

use crate::law::LandingGains;

/// Bounds on the vertical disturbance terms (all m/s², non-negative).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DisturbanceBound {
    /// `max |α_T,z|`: the deck's largest vertical acceleration.
    pub deck_vertical_acceleration_mps2: f64,
    /// `max |μ_w,z| / m`: the disturbance force's vertical part per unit mass.
    pub disturbance_vertical_acceleration_mps2: f64,
    /// `max |ηᵀμ_m|`: measurement error as it reaches the command.
    pub measurement_error_mps2: f64,
}

impl DisturbanceBound {
    /// `max |ηᵀμ_m|` for flow noise bounded by `flow_noise_bound_per_s` in norm.
    pub fn flow_noise_share_mps2(gains: &LandingGains, flow_noise_bound_per_s: f64) -> f64 {
        gains.k3_mps * flow_noise_bound_per_s.abs()
    }

    /// `max |ηᵀμ|`, the sum of the three bounds.
    pub fn total_mps2(&self) -> f64 {
        self.deck_vertical_acceleration_mps2.abs()
            + self.disturbance_vertical_acceleration_mps2.abs()
            + self.measurement_error_mps2.abs()
    }
}

/// The two sides of the condition and their difference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvergenceCheck {
    /// `k3 w_d` (m/s²).
    pub k3_w_d_mps2: f64,
    /// `max |ηᵀμ|` (m/s²).
    pub disturbance_bound_mps2: f64,
    /// `k3 w_d − max |ηᵀμ|` (m/s²): the condition holds when this is positive (ε is arbitrarily
    /// small).
    pub margin_mps2: f64,
}

impl ConvergenceCheck {
    /// Whether the theorem's hypothesis holds.
    pub fn holds(&self) -> bool {
        self.margin_mps2 > 0.0
    }
}

/// Evaluates the condition for `gains` against `bound`.
pub fn convergence_condition(gains: &LandingGains, bound: &DisturbanceBound) -> ConvergenceCheck {
    let k3_w_d_mps2 = gains.k3_mps * gains.w_d_per_s;
    let disturbance_bound_mps2 = bound.total_mps2();
    ConvergenceCheck {
        k3_w_d_mps2,
        disturbance_bound_mps2,
        margin_mps2: k3_w_d_mps2 - disturbance_bound_mps2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::LandingController;
    use crate::measurement::VisualMeasurement;
    use approx::assert_relative_eq;
    use nalgebra::Vector3;

    #[test]
    fn margin_is_k3_w_d_minus_the_summed_bounds() {
        let gains = LandingGains::default();
        let bound = DisturbanceBound {
            deck_vertical_acceleration_mps2: 0.2,
            disturbance_vertical_acceleration_mps2: 0.05,
            measurement_error_mps2: DisturbanceBound::flow_noise_share_mps2(&gains, 0.01),
        };
        let check = convergence_condition(&gains, &bound);
        assert_relative_eq!(check.k3_w_d_mps2, 0.4, epsilon = 1e-15);
        assert_relative_eq!(check.disturbance_bound_mps2, 0.29, epsilon = 1e-15);
        assert_relative_eq!(check.margin_mps2, 0.11, epsilon = 1e-15);
        assert!(check.holds());
        let heavy = DisturbanceBound {
            deck_vertical_acceleration_mps2: 0.5,
            ..bound
        };
        assert!(!convergence_condition(&gains, &heavy).holds());
    }

    /// Result of integrating the paper's image dynamics (`Ċ = −Ṽ`, `Ṽ̇ = (1/m)F − α_T`, level
    /// attitude) under the law, with a heaving deck.
    struct ReducedRun {
        min_height_m: f64,
        touchdown_speed_mps: Option<f64>,
        final_lateral_m: f64,
    }

    fn reduced_closed_loop(
        gains: LandingGains,
        heave_accel_mps2: f64,
        heave_period_s: f64,
    ) -> ReducedRun {
        let law = LandingController::new(gains).unwrap();
        // C: centroid relative to the vehicle (world = body, level); starts 3 m N, 3 m E, 5 m down.
        let mut centroid = Vector3::new(3.0, 3.0, 5.0);
        let mut relative_velocity = Vector3::zeros();
        let dt = 1e-3;
        let omega = std::f64::consts::TAU / heave_period_s;
        let mut run = ReducedRun {
            min_height_m: f64::INFINITY,
            touchdown_speed_mps: None,
            final_lateral_m: 0.0,
        };
        for k in 0..200_000 {
            let t = k as f64 * dt;
            let d = centroid.z;
            run.min_height_m = run.min_height_m.min(d);
            if d <= 0.4 {
                run.touchdown_speed_mps = Some(relative_velocity.z);
                break;
            }
            let m = VisualMeasurement {
                time_ns: 0,
                centroid_q: centroid / d,
                flow_w_per_s: relative_velocity / d,
                deck_normal_in_body: Vector3::z_axis(),
                height_m: Some(d),
            };
            let command = law.acceleration_command_in_body(&m);
            let deck_accel = Vector3::new(0.0, 0.0, heave_accel_mps2 * (omega * t).cos());
            // Semi-implicit Euler is enough here: the check is qualitative.
            relative_velocity += (command - deck_accel) * dt;
            centroid -= relative_velocity * dt;
            run.final_lateral_m = centroid.xy().norm();
        }
        run
    }

    #[test]
    fn when_the_condition_holds_the_height_stays_positive_and_the_landing_is_soft() {
        let gains = LandingGains::default();
        let run = reduced_closed_loop(gains, 0.2, 3.0);
        assert!(run.min_height_m > 0.39);
        let speed = run.touchdown_speed_mps.unwrap();
        assert!(speed > 0.0 && speed < 0.1, "touchdown speed {speed}");
        assert!(
            run.final_lateral_m < 0.01,
            "lateral {}",
            run.final_lateral_m
        );
    }

    #[test]
    fn when_the_condition_fails_badly_the_deck_hits_the_vehicle() {
        // k3 w_d = 0.004 m/s² against a 2 m/s² heave acceleration.
        let gains = LandingGains {
            k3_mps: 0.04,
            ..LandingGains::default()
        };
        let run = reduced_closed_loop(gains, 2.0, 3.0);
        let speed = run.touchdown_speed_mps.unwrap();
        assert!(speed > 0.3, "the deck met the vehicle at only {speed} m/s");
    }
}
