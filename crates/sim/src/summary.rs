//! `summary.json`: the run's outcome and its figures of merit.

use serde::Serialize;

use crate::run::{LandingOutcome, RunResult};
use crate::scenario::{Scenario, TouchdownLimits};

/// The fields of `summary.json` (see the README for each one's meaning).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Scenario name.
    pub scenario: String,
    /// Seed of every random stream.
    pub seed: u64,
    /// Whether the motors were cut at `d ≤ d_cut` within the duration.
    pub landed: bool,
    /// `touchdown`, `collision`, `timeout` or `diverged`.
    pub outcome: LandingOutcome,
    /// Whether the touchdown met every limit in `limits`.
    pub within_limits: bool,
    /// Time of the cut (s).
    pub touchdown_time_s: Option<f64>,
    /// Relative vertical speed at the cut, positive toward the deck (m/s).
    pub touchdown_vertical_speed_mps: Option<f64>,
    /// Relative horizontal speed at the cut (m/s).
    pub touchdown_horizontal_speed_mps: Option<f64>,
    /// Horizontal distance from the target centre at the cut (m).
    pub touchdown_lateral_error_m: Option<f64>,
    /// Smallest true height at the outer-loop ticks up to and including the cut (m).
    pub min_height_before_touchdown_m: f64,
    /// `k3·w_d` minus the disturbance bound (m/s²); positive when the theorem's condition holds.
    pub theorem_margin: f64,
    /// Whether the theorem's condition holds.
    pub theorem_condition_holds: bool,
    /// `k3·w_d` (m/s²).
    pub k3_w_d_mps2: f64,
    /// `max |ηᵀμ|`: deck heave, disturbance force and measurement error (m/s²).
    pub disturbance_bound_mps2: f64,
    /// The limits `within_limits` checks.
    pub limits: TouchdownLimits,
    /// Measurement source (`ideal`).
    pub measurement: &'static str,
    /// Actuation (`rotors` or `ideal`).
    pub actuators: &'static str,
    /// Simulated time (s).
    pub simulated_time_s: f64,
    /// Wall-clock time of the simulation alone, without file output (s).
    pub wall_time_s: f64,
    /// Simulated time over wall time.
    pub real_time_factor: f64,
}

impl RunSummary {
    /// The summary of `result`, which took `wall_time_s` to compute.
    pub fn new(scenario: &Scenario, result: &RunResult, wall_time_s: f64) -> Self {
        let t = result.touchdown;
        Self {
            scenario: scenario.name.clone(),
            seed: scenario.seed,
            landed: result.landed(),
            outcome: result.outcome,
            within_limits: result.within_limits,
            touchdown_time_s: t.map(|t| t.time_s),
            touchdown_vertical_speed_mps: t.map(|t| t.vertical_speed_mps),
            touchdown_horizontal_speed_mps: t.map(|t| t.horizontal_speed_mps),
            touchdown_lateral_error_m: t.map(|t| t.lateral_error_m),
            min_height_before_touchdown_m: result.min_height_before_touchdown_m,
            theorem_margin: result.convergence.margin_mps2,
            theorem_condition_holds: result.convergence.holds(),
            k3_w_d_mps2: result.convergence.k3_w_d_mps2,
            disturbance_bound_mps2: result.convergence.disturbance_bound_mps2,
            limits: scenario.limits,
            measurement: "ideal",
            actuators: match scenario.actuation {
                deckland_vehicle::Actuation::Rotors => "rotors",
                deckland_vehicle::Actuation::IdealForce => "ideal",
            },
            simulated_time_s: result.simulated_time_s,
            wall_time_s,
            real_time_factor: if wall_time_s > 0.0 {
                result.simulated_time_s / wall_time_s
            } else {
                f64::INFINITY
            },
        }
    }
}
