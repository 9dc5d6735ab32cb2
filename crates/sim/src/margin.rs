//! A margin that predicts the outcome: the theorem's condition evaluated on what the law was
//! actually left to fight in a run, not on a priori bounds.
//!
//! At every landing tick above `MARGIN_MIN_HEIGHT_M` the simulator takes the residual
//! `μ̃ = (a_ext − α_T) − (μ̂_w/m − α̂_T)`: the true external acceleration (the vehicle's
//! acceleration less the rotors' thrust and gravity: drag, wind, any disturbance force) and the
//! deck's true acceleration, less the law at sea's estimates of them (none for the paper's
//! law). Along the deck normal it adds the flow's measurement error times `k3` (camera error
//! and the latency compensation's error alike). The residuals are low-pass filtered with the
//! time constant `RESIDUAL_TIME_CONSTANT_S` first: the loop is slower than a gust (its lateral
//! poles are below 1 rad/s at altitude), and an unfiltered p95 counts turbulence the loop never
//! follows. Over the run, with the 95th percentiles:
//!
//! - vertical: `k3 w_d − (p95|ηᵀμ̃| + k3 p95|ηᵀ(W − W_true)|)`, the theorem's condition on the
//!   residual (the law's module docs derive it);
//! - lateral: `k1 q_view − p95|π_η μ̃|`: at rest the residual across the normal is balanced by
//!   `k1 q`, and the target stays in the camera's view while `|q_⊥|` stays below
//!   `Q_VIEW` (0.5, 27° off the nadir, a 1 m target well inside a 90° view).
//!
//! The run is predicted to land when both are positive. What neither counts: the autopilot's
//! lag, contact dynamics, losing the target for reasons other than the push.

use serde::Serialize;

use crate::scenario::Scenario;

/// Landing ticks below this true height (m) are left out: the gear is about to meet the deck.
pub(crate) const MARGIN_MIN_HEIGHT_M: f64 = 0.3;

/// The largest lateral `|q|` that keeps the target well inside the view.
const Q_VIEW: f64 = 0.5;

/// The residuals' low-pass time constant (s): the loop's own, about one second.
const RESIDUAL_TIME_CONSTANT_S: f64 = 1.0;

/// One tick's residuals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MarginSample {
    pub(crate) time_s: f64,
    /// Along the deck normal (m/s²).
    pub(crate) vertical_residual_mps2: f64,
    /// Across it (world, m/s²).
    pub(crate) lateral_residual_in_world_mps2: nalgebra::Vector3<f64>,
    pub(crate) flow_error_per_s: f64,
}

/// The run's margin (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunMargin {
    /// p95 of `|ηᵀμ̃|` (m/s²).
    pub vertical_residual_p95_mps2: f64,
    /// p95 of `|π_η μ̃|` (m/s²).
    pub lateral_residual_p95_mps2: f64,
    /// p95 of the flow's error along the normal (1/s).
    pub flow_error_p95_per_s: f64,
    /// `k3 w_d − p95|ηᵀμ̃| − k3 p95|flow error|` (m/s²).
    pub vertical_mps2: f64,
    /// `k1 q_view − p95|π_η μ̃|` (m/s²).
    pub lateral_mps2: f64,
    /// Both positive: predicted to land.
    pub predicts_landing: bool,
}

impl RunMargin {
    /// The margin over `samples` (`None` if the landing never ran).
    pub(crate) fn of_samples(scenario: &Scenario, samples: &[MarginSample]) -> Option<Self> {
        if samples.is_empty() {
            return None;
        }
        let p95 = |mut values: Vec<f64>| {
            values.sort_by(f64::total_cmp);
            crate::campaign::percentile(&values, 0.95).unwrap_or(0.0)
        };
        // First-order low-pass of each residual over the run's landing ticks.
        let (mut vertical_lp, mut lateral_lp) = (0.0, nalgebra::Vector3::zeros());
        let mut previous_s: Option<f64> = None;
        let (mut verticals, mut laterals) = (Vec::new(), Vec::new());
        for s in samples {
            let w = previous_s.map_or(1.0, |t| {
                1.0 - (-(s.time_s - t).max(0.0) / RESIDUAL_TIME_CONSTANT_S).exp()
            });
            previous_s = Some(s.time_s);
            vertical_lp += w * (s.vertical_residual_mps2 - vertical_lp);
            lateral_lp += (s.lateral_residual_in_world_mps2 - lateral_lp) * w;
            verticals.push(f64::abs(vertical_lp));
            laterals.push(lateral_lp.norm());
        }
        let vertical = p95(verticals);
        let lateral = p95(laterals);
        let flow = p95(samples.iter().map(|s| s.flow_error_per_s).collect());
        let g = &scenario.gains;
        let vertical_mps2 = g.k3_mps * g.w_d_per_s - vertical - g.k3_mps * flow;
        let lateral_mps2 = g.k1_mps2 * Q_VIEW - lateral;
        Some(Self {
            vertical_residual_p95_mps2: vertical,
            lateral_residual_p95_mps2: lateral,
            flow_error_p95_per_s: flow,
            vertical_mps2,
            lateral_mps2,
            predicts_landing: vertical_mps2 > 0.0 && lateral_mps2 > 0.0,
        })
    }
}
