//! `summary.json`: the run's outcome and its figures of merit.

use serde::Serialize;

use deckland_flight::MissionEvents;

use crate::outcome::{LandingOutcome, RunResult};
use crate::records::TelemetryRecord;
use crate::scenario::{Scenario, TouchdownLimits};

/// The fields of `summary.json` (see the README for each one's meaning).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Scenario name.
    pub scenario: String,
    /// Seed of every random stream.
    pub seed: u64,
    /// Whether the vehicle settled on the deck upright, every foot on it, after a first contact
    /// within the hard-contact limit (outcome `landed`).
    pub landed: bool,
    /// `landed`, `hard-contact`, `tip-over`, `off-deck`, `sliding`, `unsettled`, `collision`,
    /// `timeout`, `diverged`, `aborted` or `completed`.
    pub outcome: LandingOutcome,
    /// How the motors were cut: `contact` (the IMU felt the deck) or `height` (at `d_cut`).
    pub cut: &'static str,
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
    /// Time of the first contact with the deck (s).
    pub contact_time_s: Option<f64>,
    /// Speed into the deck along its normal at the first contact, relative to it (m/s).
    pub contact_vertical_speed_mps: Option<f64>,
    /// Slip speed along the deck at the first contact (m/s).
    pub contact_horizontal_speed_mps: Option<f64>,
    /// Tilt of body z from the deck normal at the first contact (°).
    pub contact_tilt_deg: Option<f64>,
    /// Distance from the pad centre in the deck plane at the first contact (m).
    pub contact_lateral_error_m: Option<f64>,
    /// Whether the first contact came with the motors still running.
    pub contact_before_cut: Option<bool>,
    /// The hard-contact limit on `contact_vertical_speed_mps` (m/s).
    pub hard_contact_mps: f64,
    /// Smallest true height at the outer-loop ticks up to and including the cut (m).
    pub min_height_before_touchdown_m: f64,
    /// The theorem's convergence condition `k3·w_d > max|ηᵀμ|`, with what its bound counts.
    pub theorem: TheoremCheck,
    /// The limits `within_limits` checks.
    pub limits: TouchdownLimits,
    /// Measurement source (`ideal`, `sensors` or `camera`).
    pub measurement: &'static str,
    /// The landing law: `sea` or `paper`.
    pub law: &'static str,
    /// How well the law at sea's estimators did (runs that fly it).
    pub estimators: Option<EstimatorErrors>,
    /// The theorem's condition on the residuals the run met (`crate::RunMargin`).
    pub margin: Option<crate::RunMargin>,
    /// Phase changes and target losses.
    pub mission: MissionEvents,
    /// Errors of the measured features against the truth (sources other than `ideal`).
    pub feature_errors: Option<FeatureErrors>,
    /// Per-frame figures of the vision pipeline (camera runs).
    pub vision: Option<VisionSummary>,
    /// Actuation (`rotors` or `ideal`).
    pub actuators: &'static str,
    /// Simulated time (s).
    pub simulated_time_s: f64,
    /// Wall-clock time of the simulation alone, without file output (s).
    pub wall_time_s: f64,
    /// Simulated time over wall time.
    pub real_time_factor: f64,
}

/// The law at sea's estimators against the truth over a run, RMS.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EstimatorErrors {
    /// The disturbance observer's error over the landing (m/s², the norm; ticks in the landing
    /// phase a second after it began, so the observer has learnt).
    pub disturbance_rms_mps2: Option<f64>,
    /// The deck's estimated vertical acceleration against the truth (m/s²).
    pub deck_acceleration_rms_mps2: Option<f64>,
    /// The deck's depth predicted one second ahead against the true depth then (m).
    pub deck_prediction_1s_rms_m: Option<f64>,
    /// The true deck's vertical motion (m, RMS about its mean over the same instants), the
    /// scale the prediction error compares with.
    pub deck_heave_rms_m: Option<f64>,
}

impl EstimatorErrors {
    /// The errors of `result`'s estimates (`None` for a run without them).
    pub fn of_run(result: &RunResult) -> Option<Self> {
        if result.estimates.is_empty() {
            return None;
        }
        let rms = |sum: f64, n: usize| (n > 0).then(|| (sum / n as f64).sqrt());
        let landing_from_s = result.events.landing_started_s.unwrap_or(0.0) + 1.0;
        let (mut disturbance, mut nd) = (0.0, 0);
        let (mut accel, mut na) = (0.0, 0);
        for (e, r) in result.estimates.iter().zip(&result.records) {
            if e.time_s >= landing_from_s && r.phase == "land" && !r.motors_cut {
                let error = nalgebra::Vector3::new(
                    e.disturbance_north_mps2 - e.true_disturbance_north_mps2,
                    e.disturbance_east_mps2 - e.true_disturbance_east_mps2,
                    e.disturbance_down_mps2 - e.true_disturbance_down_mps2,
                );
                disturbance += error.norm_squared();
                nd += 1;
            }
            if e.deck_acceleration_down_mps2.is_finite() && !r.motors_cut {
                accel +=
                    (e.deck_acceleration_down_mps2 - e.true_deck_acceleration_down_mps2).powi(2);
                na += 1;
            }
        }
        // The prediction made at t against the truth at t + 1 s: records are one per tick.
        let (mut prediction, mut np) = (0.0, 0);
        let mut truths = Vec::new();
        let times: Vec<f64> = result.records.iter().map(|r| r.time_s).collect();
        for e in &result.estimates {
            if !e.deck_predicted_1s_down_m.is_finite() {
                continue;
            }
            let at = times.partition_point(|&t| t < e.time_s + 1.0 - 1e-9);
            if let Some(r) = result.records.get(at).filter(|r| !r.motors_cut) {
                prediction += (e.deck_predicted_1s_down_m - r.deck_down_m).powi(2);
                truths.push(r.deck_down_m);
                np += 1;
            }
        }
        let heave = (!truths.is_empty()).then(|| {
            let mean = truths.iter().sum::<f64>() / truths.len() as f64;
            (truths.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / truths.len() as f64).sqrt()
        });
        Some(Self {
            disturbance_rms_mps2: rms(disturbance, nd),
            deck_acceleration_rms_mps2: rms(accel, na),
            deck_prediction_1s_rms_m: rms(prediction, np),
            deck_heave_rms_m: heave,
        })
    }
}

impl RunSummary {
    /// The summary of `result`, which took `wall_time_s` to compute.
    pub fn new(scenario: &Scenario, result: &RunResult, wall_time_s: f64) -> Self {
        let t = result.touchdown;
        let c = result.contact;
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
            cut: if scenario.touchdown.contact.is_some() {
                "contact"
            } else {
                "height"
            },
            contact_time_s: c.map(|c| c.time_s),
            contact_vertical_speed_mps: c.map(|c| c.vertical_speed_mps),
            contact_horizontal_speed_mps: c.map(|c| c.horizontal_speed_mps),
            contact_tilt_deg: c.map(|c| c.tilt_deg),
            contact_lateral_error_m: c.map(|c| c.lateral_error_m),
            contact_before_cut: c.map(|c| c.before_cut),
            hard_contact_mps: scenario.touchdown.hard_contact_mps,
            min_height_before_touchdown_m: result.min_height_before_touchdown_m,
            theorem: TheoremCheck::new(scenario, &result.convergence),
            limits: scenario.limits,
            measurement: scenario.measurement.name(),
            law: scenario.law.name(),
            estimators: EstimatorErrors::of_run(result),
            margin: result.margin,
            mission: result.events,
            feature_errors: match scenario.measurement {
                crate::MeasurementSpec::Ideal { .. } => None,
                _ => Some(FeatureErrors::of_records(&result.records)),
            },
            vision: (!result.frames.is_empty()).then(|| VisionSummary::of_frames(result)),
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

/// The theorem's condition as evaluated for a run. The bound `max|ηᵀμ|` is a sum of terms the
/// simulator can bound (the deck's heave acceleration, the disturbance force, the ideal
/// source's flow noise); what it cannot bound (the error of GPS-like or camera measurements,
/// the lag of real rotors behind the commanded force) is left out and named in `omits`. Only a
/// condition that holds and omits nothing is a guarantee.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TheoremCheck {
    /// `k3·w_d` (m/s²).
    pub k3_w_d_mps2: f64,
    /// The bound on `max|ηᵀμ|` over the terms in `counts` (m/s²).
    pub counted_bound_mps2: f64,
    /// `k3·w_d − counted_bound_mps2` (m/s²).
    pub margin_over_counted_mps2: f64,
    /// The terms the bound counts.
    pub counts: String,
    /// The terms it leaves out, unbounded here (empty when it counts every one).
    pub omits: String,
    /// Whether `k3·w_d` exceeds the counted bound.
    pub holds_for_counted_terms: bool,
    /// Whether it holds and counts every term: only then does the theorem guarantee that the
    /// height stays positive and the vehicle lands.
    pub certified: bool,
}

impl TheoremCheck {
    fn new(scenario: &Scenario, check: &deckland_ibvs::ConvergenceCheck) -> Self {
        let mut counts = vec!["deck heave acceleration", "disturbance force"];
        let mut omits = Vec::new();
        match scenario.measurement {
            crate::MeasurementSpec::Ideal { .. } => counts.push("flow noise bound"),
            crate::MeasurementSpec::Sensors { .. } => {
                omits.push("GPS-like measurement error (no bound is known)")
            }
            crate::MeasurementSpec::Camera { .. } => {
                omits.push("camera measurement error (no bound is known)")
            }
        }
        if scenario.actuation == deckland_vehicle::Actuation::Rotors {
            omits.push("rotor and attitude-loop lag (the theorem assumes the commanded force)");
        }
        let holds = check.holds();
        Self {
            k3_w_d_mps2: check.k3_w_d_mps2,
            counted_bound_mps2: check.disturbance_bound_mps2,
            margin_over_counted_mps2: check.margin_mps2,
            counts: counts.join(", "),
            omits: omits.join("; "),
            holds_for_counted_terms: holds,
            certified: holds && omits.is_empty(),
        }
    }
}

/// RMS and worst errors of a vector series against its truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ErrorStats {
    /// Samples compared.
    pub samples: usize,
    /// RMS of `|measured − true|`.
    pub rms: f64,
    /// Largest `|measured − true|`.
    pub max: f64,
    /// RMS of `|measured − true|` over the largest `|true|` (a fraction).
    pub rms_relative_to_peak: f64,
}

impl ErrorStats {
    fn of(
        pairs: impl Iterator<Item = (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>)>,
    ) -> Option<Self> {
        let (mut n, mut sum2, mut max, mut peak) = (0usize, 0.0, 0.0f64, 0.0f64);
        for (measured, truth) in pairs {
            if !(measured.iter().all(|v| v.is_finite()) && truth.iter().all(|v| v.is_finite())) {
                continue;
            }
            let e = (measured - truth).norm();
            n += 1;
            sum2 += e * e;
            max = max.max(e);
            peak = peak.max(truth.norm());
        }
        (n > 0).then(|| {
            let rms = (sum2 / n as f64).sqrt();
            Self {
                samples: n,
                rms,
                max,
                rms_relative_to_peak: if peak > 0.0 { rms / peak } else { f64::NAN },
            }
        })
    }
}

/// The features the law received at each outer-loop tick against the truth at that tick: the
/// measurement error plus what latency left uncompensated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FeatureErrors {
    /// `q` (dimensionless).
    pub centroid_q: Option<ErrorStats>,
    /// `W` (1/s).
    pub flow_w_per_s: Option<ErrorStats>,
}

impl FeatureErrors {
    fn of_records(records: &[TelemetryRecord]) -> Self {
        use nalgebra::Vector3;
        let in_flight = || records.iter().filter(|r| !r.motors_cut);
        Self {
            centroid_q: ErrorStats::of(in_flight().map(|r| {
                (
                    Vector3::new(r.q_x, r.q_y, r.q_z),
                    Vector3::new(r.true_q_x, r.true_q_y, r.true_q_z),
                )
            })),
            flow_w_per_s: ErrorStats::of(in_flight().map(|r| {
                (
                    Vector3::new(r.w_x_per_s, r.w_y_per_s, r.w_z_per_s),
                    Vector3::new(r.true_w_x_per_s, r.true_w_y_per_s, r.true_w_z_per_s),
                )
            })),
        }
    }
}

/// Each camera frame's measurement against the truth at its exposure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VisionSummary {
    /// Frames taken.
    pub frames: usize,
    /// Frames that measured `q`.
    pub frames_with_q: usize,
    /// Frames that measured `W`.
    pub frames_with_w: usize,
    /// Frames that measured the height.
    pub frames_with_height: usize,
    /// `q` per frame.
    pub centroid_q: Option<ErrorStats>,
    /// `W` per frame, against the mean true flow over the frame interval (1/s).
    pub flow_w_per_s: Option<ErrorStats>,
    /// `W` without derotation, when the scenario asks for the comparison (1/s).
    pub flow_w_without_derotation_per_s: Option<ErrorStats>,
    /// Height from the square's size (m), as vectors along z.
    pub height_m: Option<ErrorStats>,
    /// Lowest true height at which `q` was measured (m).
    pub lowest_q_height_m: Option<f64>,
    /// Wall time rendering (s).
    pub render_wall_s: f64,
    /// Wall time in the vision pipeline (s).
    pub perception_wall_s: f64,
}

impl VisionSummary {
    fn of_frames(result: &RunResult) -> Self {
        use nalgebra::Vector3;
        let frames = &result.frames;
        let z = |v: f64| Vector3::new(0.0, 0.0, v);
        Self {
            frames: frames.len(),
            frames_with_q: frames.iter().filter(|f| f.centroid_q.is_some()).count(),
            frames_with_w: frames.iter().filter(|f| f.flow_w_per_s.is_some()).count(),
            frames_with_height: frames.iter().filter(|f| f.height_m.is_some()).count(),
            centroid_q: ErrorStats::of(
                frames
                    .iter()
                    .filter_map(|f| f.centroid_q.map(|q| (q, f.true_centroid_q))),
            ),
            flow_w_per_s: ErrorStats::of(
                frames
                    .iter()
                    .filter_map(|f| f.flow_w_per_s.map(|w| (w, f.true_flow_w_per_s))),
            ),
            flow_w_without_derotation_per_s: ErrorStats::of(frames.iter().filter_map(|f| {
                f.flow_w_without_derotation_per_s
                    .map(|w| (w, f.true_flow_w_per_s))
            })),
            height_m: ErrorStats::of(
                frames
                    .iter()
                    .filter_map(|f| f.height_m.map(|h| (z(h), z(f.true_height_m)))),
            ),
            lowest_q_height_m: frames
                .iter()
                .filter(|f| f.centroid_q.is_some())
                .map(|f| f.true_height_m)
                .reduce(f64::min),
            render_wall_s: result.pipeline_times.render_s,
            perception_wall_s: result.pipeline_times.perception_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{built_in_scenario, scenario_convergence};

    fn theorem(name: &str, overrides: &[&str]) -> TheoremCheck {
        let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        let scenario =
            Scenario::from_toml(built_in_scenario(name).unwrap(), name, &overrides).unwrap();
        let deck = crate::build_deck(&scenario).unwrap();
        TheoremCheck::new(&scenario, &scenario_convergence(&scenario, deck.as_ref()))
    }

    #[test]
    fn only_a_bound_that_counts_every_term_certifies_the_landing() {
        // Ideal features and ideal actuators: everything in μ is bounded.
        let ideal = theorem("paper-oscillating", &["vehicle.actuators=ideal"]);
        assert!(
            ideal.holds_for_counted_terms && ideal.certified,
            "{ideal:?}"
        );
        assert!(ideal.omits.is_empty());
        assert!(ideal.counts.contains("flow noise bound"));
        // The same with rotors: the lag is not bounded.
        let rotors = theorem("paper-oscillating", &[]);
        assert!(rotors.holds_for_counted_terms && !rotors.certified);
        assert!(rotors.omits.contains("rotor"));
        // The camera's error has no bound: holding for what it counts certifies nothing.
        let camera = theorem("paper-vision", &[]);
        assert!(camera.holds_for_counted_terms && !camera.certified);
        assert!(camera.omits.contains("camera measurement error"));
        assert!(!camera.counts.contains("flow noise"));
        assert_eq!(
            camera.margin_over_counted_mps2,
            camera.k3_w_d_mps2 - camera.counted_bound_mps2
        );
        let gps = theorem("paper-sensor", &[]);
        assert!(gps.omits.contains("GPS-like"));
        // A bound it cannot meet fails whatever it omits.
        let weak = theorem(
            "paper-oscillating",
            &["vehicle.actuators=ideal", "controller.k3_mps=1"],
        );
        assert!(!weak.holds_for_counted_terms && !weak.certified);
    }
}

/// A summary's fields as `(dotted name, cell)` in the order they are serialised (nested ones as
/// `limits.max_vertical_speed_mps`, array elements by index); a null is an empty cell, the
/// numbers are their JSON text (exact: they read back to the same value).
pub fn summary_cells(summary: &RunSummary) -> Result<Vec<(String, String)>, serde_json::Error> {
    let value = serde_json::to_value(summary)?;
    let mut cells = Vec::new();
    flatten_value(&value, "", &mut cells);
    Ok(cells)
}

/// `prefix.key` (or `key` at the top).
fn join_name(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

/// Every scalar under `value` as `(dotted name, CSV cell)`.
fn flatten_value(value: &serde_json::Value, prefix: &str, out: &mut Vec<(String, String)>) {
    use serde_json::Value;
    let cell = match value {
        Value::Null => String::new(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => n.to_string(),
        Value::String(s) => s.clone(),
        Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                flatten_value(item, &join_name(prefix, &i.to_string()), out);
            }
            return;
        }
        Value::Object(fields) => {
            for (name, field) in fields {
                flatten_value(field, &join_name(prefix, name), out);
            }
            return;
        }
    };
    out.push((prefix.to_string(), cell));
}

#[cfg(test)]
mod flatten_tests {
    #![allow(clippy::unwrap_used, reason = "tests fail loudly on purpose")]

    use super::*;

    #[test]
    fn nested_json_flattens_in_written_order_with_dotted_names() {
        let text = r#"{"z": 1, "a": {"y": null, "b": [true, 2.5]}, "m": "x"}"#;
        let mut cells = Vec::new();
        flatten_value(&serde_json::from_str(text).unwrap(), "", &mut cells);
        let names: Vec<&str> = cells.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["z", "a.y", "a.b.0", "a.b.1", "m"]);
        let values: Vec<&str> = cells.iter().map(|(_, c)| c.as_str()).collect();
        assert_eq!(values, ["1", "", "true", "2.5", "x"]);
    }
}
