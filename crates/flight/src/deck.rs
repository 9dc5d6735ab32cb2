//! The deck's vertical motion, estimated from what the flight computer measures, and predicted
//! over the next seconds.
//!
//! Each frame that measures the height `d` above the deck gives the deck's depth in the world,
//! `z_T = z + d` (NED down), with `z` the vehicle's own depth at the frame's exposure from the
//! autopilot's estimate (interpolated between control ticks). The deck's roll and pitch tilt
//! the height by `cos` of a few degrees, under half a percent, and are left out.
//!
//! - **Now:** a Kalman filter on `[z_T, ż_T, z̈_T]` with white jerk (the constant-acceleration
//!   model), sized so that its bandwidth covers the waves' frequencies of encounter (periods of
//!   3 s and longer). It gives the deck's vertical velocity and acceleration now: the latency
//!   compensation's deck term, the law's feedforward and the holds' reference.
//! - **Ahead:** an autoregressive model `y_k = Σ a_i y_{k−i}` of the filtered depth about its
//!   slow mean, sampled every `ar_interval_s` and fitted online by recursive least squares with
//!   forgetting. A narrow-band sea is close to a sum of a few damped oscillators, which an AR
//!   model of low order represents exactly; iterating it predicts the next seconds.
//! - **How much:** the significant heave amplitude `2σ` of the depth about its slow mean (a sea
//!   of significant height `Hs` heaves a hull-following point by about `Hs/2`).
//!
//! Pure: times are the flight computer's nanoseconds; nothing here sees the true deck.

use std::collections::VecDeque;

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use deckland_core::{Nanos, OutOfRange, check_range, seconds};

/// The estimator's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeckEstimatorConfig {
    /// Power spectral density of the deck's jerk in the filter (m²/s⁵).
    pub jerk_psd_m2ps5: f64,
    /// The height measurement's noise: a floor (m) …
    pub height_noise_floor_m: f64,
    /// … and a part proportional to the height.
    pub height_noise_relative: f64,
    /// The AR model's sample interval (s).
    pub ar_interval_s: f64,
    /// The AR model's order.
    pub ar_order: usize,
    /// Forgetting factor of the AR fit per sample.
    pub ar_forgetting: f64,
    /// Time constant of the slow mean and of the heave variance (s).
    pub mean_time_constant_s: f64,
}

impl Default for DeckEstimatorConfig {
    fn default() -> Self {
        Self {
            // A heave of amplitude A at ω has jerk A ω³: 0.95 m at 0.9 rad/s (sea state 4's
            // shorter waves) gives 0.7 m/s³. Swept on two components with 2 cm noise at 30 fps,
            // 10 m²/s⁵ gives the smallest acceleration error (a third of the deck's, RMS;
            // 1 and 100 give a quarter more).
            jerk_psd_m2ps5: 10.0,
            // The camera's height from the square's size: about 1 % of the height.
            height_noise_floor_m: 0.01,
            height_noise_relative: 0.01,
            // A quarter second, twelve samples: three seconds of history, a quarter of the
            // longest wave period of encounter and plenty for two oscillators.
            ar_interval_s: 0.25,
            ar_order: 12,
            // Memory of about 1/(1−λ) = 200 samples (50 s): several wave groups.
            ar_forgetting: 0.995,
            // 20 s: two or three wave periods.
            mean_time_constant_s: 20.0,
        }
    }
}

impl DeckEstimatorConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), OutOfRange> {
        check_range(
            "deck_estimator.jerk_psd_m2ps5",
            self.jerk_psd_m2ps5,
            1e-6,
            1e4,
            "[1e-6, 1e4] m²/s⁵",
        )?;
        check_range(
            "deck_estimator.ar_interval_s",
            self.ar_interval_s,
            0.01,
            5.0,
            "[0.01, 5] s",
        )?;
        check_range(
            "deck_estimator.ar_order",
            self.ar_order as f64,
            1.0,
            64.0,
            "1 to 64",
        )?;
        check_range(
            "deck_estimator.ar_forgetting",
            self.ar_forgetting,
            0.9,
            1.0,
            "[0.9, 1]",
        )?;
        Ok(())
    }
}

/// The deck's vertical motion at one instant (world NED: down positive).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeckVertical {
    /// Depth (m).
    pub down_m: f64,
    /// Vertical velocity (m/s, down positive).
    pub velocity_down_mps: f64,
    /// Vertical acceleration (m/s², down positive).
    pub acceleration_down_mps2: f64,
}

/// A measurement older than this (ns) no longer keeps the filter's "now" alive: after it, the
/// deck now comes from the AR model's prediction.
const FILTER_STALE_NS: Nanos = 1_000_000_000;

/// The estimator.
#[derive(Debug, Clone)]
pub struct DeckMotionEstimator {
    config: DeckEstimatorConfig,
    /// `[z, ż, z̈]` and its covariance, at `filter_ns`.
    state: Vector3<f64>,
    covariance: Matrix3<f64>,
    filter_ns: Option<Nanos>,
    /// The last measurement's time (ns).
    measured_ns: Option<Nanos>,
    /// Slow mean and variance of the depth, and how long they have been averaged (s).
    mean_down_m: f64,
    variance_m2: f64,
    averaged_s: f64,
    /// The AR model: samples about the mean (newest last), coefficients, RLS covariance.
    ar_samples: VecDeque<f64>,
    ar_next_ns: Option<Nanos>,
    ar_last_ns: Option<Nanos>,
    ar_coefficients: DVector<f64>,
    ar_covariance: DMatrix<f64>,
    ar_fitted: usize,
}

impl DeckMotionEstimator {
    /// An estimator that has seen nothing.
    pub fn new(config: DeckEstimatorConfig) -> Self {
        let p = config.ar_order;
        Self {
            config,
            state: Vector3::zeros(),
            covariance: Matrix3::zeros(),
            filter_ns: None,
            measured_ns: None,
            mean_down_m: 0.0,
            variance_m2: 0.0,
            averaged_s: 0.0,
            ar_samples: VecDeque::with_capacity(p + 1),
            ar_next_ns: None,
            ar_last_ns: None,
            ar_coefficients: DVector::zeros(p),
            ar_covariance: DMatrix::identity(p, p) * 100.0,
            ar_fitted: 0,
        }
    }

    /// Takes in the deck's depth `down_m` measured at `time_ns` with the height `height_m` it
    /// came from (its noise grows with the height). Measurements must come in time order;
    /// an older one is ignored.
    pub fn on_depth(&mut self, time_ns: Nanos, down_m: f64, height_m: f64) {
        if !down_m.is_finite() || self.filter_ns.is_some_and(|t| time_ns < t) {
            return;
        }
        let sigma = self.config.height_noise_floor_m + self.config.height_noise_relative * height_m;
        let noise = sigma * sigma;
        match self.filter_ns {
            None => {
                self.state = Vector3::new(down_m, 0.0, 0.0);
                // Unknown velocity and acceleration: a metre a second and a metre a second
                // squared of spread.
                self.covariance = Matrix3::from_diagonal(&Vector3::new(noise, 1.0, 1.0));
                self.mean_down_m = down_m;
            }
            Some(t) => {
                self.predict_filter((time_ns - t) as f64 * 1e-9);
                let innovation = down_m - self.state.x;
                let s = self.covariance[(0, 0)] + noise;
                let gain = self.covariance.column(0) / s;
                self.state += gain * innovation;
                self.covariance -= gain * self.covariance.row(0);
                let dt = seconds(time_ns - self.measured_ns.unwrap_or(time_ns));
                self.average(dt);
            }
        }
        self.filter_ns = Some(time_ns);
        self.measured_ns = Some(time_ns);
        self.sample_ar(time_ns);
    }

    /// The slow mean and variance over `dt` seconds, from the filtered depth.
    fn average(&mut self, dt: f64) {
        let w = 1.0 - (-dt / self.config.mean_time_constant_s).exp();
        let deviation = self.state.x - self.mean_down_m;
        self.mean_down_m += w * deviation;
        self.variance_m2 += w * (deviation * deviation - self.variance_m2);
        self.averaged_s += dt;
    }

    fn predict_filter(&mut self, dt: f64) {
        if dt <= 0.0 {
            return;
        }
        let f = Matrix3::new(1.0, dt, 0.5 * dt * dt, 0.0, 1.0, dt, 0.0, 0.0, 1.0);
        let q = self.config.jerk_psd_m2ps5;
        let (t2, t3) = (dt * dt, dt * dt * dt);
        let (t4, t5) = (t3 * dt, t3 * t2);
        let process = Matrix3::new(
            t5 / 20.0,
            t4 / 8.0,
            t3 / 6.0,
            t4 / 8.0,
            t3 / 3.0,
            t2 / 2.0,
            t3 / 6.0,
            t2 / 2.0,
            dt,
        ) * q;
        self.state = f * self.state;
        self.covariance = f * self.covariance * f.transpose() + process;
    }

    /// Feeds the AR model the filtered depth on its sample grid.
    fn sample_ar(&mut self, time_ns: Nanos) {
        let interval_ns = (self.config.ar_interval_s * 1e9).round() as Nanos;
        let next = *self.ar_next_ns.get_or_insert(time_ns);
        if time_ns < next {
            return;
        }
        // A gap of more than one interval breaks the regular series: start it again.
        if self
            .ar_last_ns
            .is_some_and(|last| time_ns.saturating_sub(last) > 2 * interval_ns)
        {
            self.ar_samples.clear();
        }
        let y = self.state.x - self.mean_down_m;
        let p = self.config.ar_order;
        if self.ar_samples.len() == p {
            let regressors = DVector::from_iterator(p, self.ar_samples.iter().rev().copied());
            let lambda = self.config.ar_forgetting;
            let pr = &self.ar_covariance * &regressors;
            let denominator = lambda + regressors.dot(&pr);
            let gain = &pr / denominator;
            let error = y - self.ar_coefficients.dot(&regressors);
            self.ar_coefficients += &gain * error;
            self.ar_covariance = (&self.ar_covariance - &gain * pr.transpose()) / lambda;
            self.ar_fitted += 1;
            self.ar_samples.pop_front();
        }
        self.ar_samples.push_back(y);
        self.ar_last_ns = Some(time_ns);
        self.ar_next_ns = Some(next.max(time_ns.saturating_sub(interval_ns)) + interval_ns);
    }

    /// Whether the AR model has been fitted on enough samples to predict (four times its
    /// order).
    pub fn predicts(&self) -> bool {
        self.ar_fitted >= 4 * self.config.ar_order && self.ar_samples.len() == self.config.ar_order
    }

    /// The deck's vertical motion at `time_ns`: the filter carried forward while a measurement
    /// is fresh, the AR prediction after that, `None` before the first measurement or once
    /// neither can say.
    pub fn vertical_at(&self, time_ns: Nanos) -> Option<DeckVertical> {
        let measured_ns = self.measured_ns?;
        if time_ns.saturating_sub(measured_ns) <= FILTER_STALE_NS {
            let dt = seconds(time_ns.saturating_sub(self.filter_ns?));
            let s = &self.state;
            return Some(DeckVertical {
                down_m: s.x + s.y * dt + 0.5 * s.z * dt * dt,
                velocity_down_mps: s.y + s.z * dt,
                acceleration_down_mps2: s.z,
            });
        }
        self.predicted_vertical_at(time_ns)
    }

    /// The AR model's prediction of the deck's motion at `time_ns` (after its newest sample),
    /// velocity and acceleration from central differences of the predicted depths.
    pub fn predicted_vertical_at(&self, time_ns: Nanos) -> Option<DeckVertical> {
        if !self.predicts() {
            return None;
        }
        let ahead_s = seconds(time_ns.saturating_sub(self.ar_last_ns?));
        let steps = (ahead_s / self.config.ar_interval_s).floor() as usize;
        Some(self.vertical_on(&self.ar_forecast(steps + 2), ahead_s))
    }

    /// The deck's motion `ahead_s` after the AR model's newest sample, on its forecast `series`
    /// (which must reach two intervals beyond).
    fn vertical_on(&self, series: &[f64], ahead_s: f64) -> DeckVertical {
        let h = self.config.ar_interval_s;
        // series[k] is the depth k intervals after the newest sample (series[0] is that
        // sample); interpolate within the interval.
        let at = |k: f64| {
            let i = (k.floor() as usize).min(series.len() - 2);
            let f = k - i as f64;
            series[i] * (1.0 - f) + series[i + 1] * f
        };
        let k = ahead_s / h;
        let down = at(k);
        let before = at((k - 1.0).max(0.0));
        let after = at(k + 1.0);
        let span = if k >= 1.0 { 2.0 * h } else { (1.0 + k) * h };
        DeckVertical {
            down_m: down + self.mean_down_m,
            velocity_down_mps: (after - before) / span,
            acceleration_down_mps2: (after - 2.0 * down + before) / (h * h),
        }
    }

    /// The newest sample and `steps` more, iterated on the AR model (about the mean).
    fn ar_forecast(&self, steps: usize) -> Vec<f64> {
        let p = self.config.ar_order;
        let mut history: Vec<f64> = self.ar_samples.iter().copied().collect();
        let start = history.len() - 1;
        for _ in 0..steps {
            let n = history.len();
            let next = (0..p)
                .map(|i| self.ar_coefficients[i] * history[n - 1 - i])
                .sum();
            history.push(next);
        }
        history.split_off(start)
    }

    /// The largest predicted vertical deck speed (m/s) over `(from_ns, from_ns + horizon_s]`,
    /// in steps of the AR interval; `None` when the model cannot predict.
    pub fn max_predicted_speed_mps(&self, from_ns: Nanos, horizon_s: f64) -> Option<f64> {
        if !self.predicts() {
            return None;
        }
        let last = self.ar_last_ns?;
        let step_ns = (self.config.ar_interval_s * 1e9) as Nanos;
        let steps = (horizon_s / self.config.ar_interval_s).ceil() as u64;
        // One forecast for the whole horizon, from the newest sample to two intervals past it.
        let ahead_s = |k: u64| seconds((from_ns + k * step_ns).saturating_sub(last));
        let reach = (ahead_s(steps) / self.config.ar_interval_s).floor() as usize;
        let series = self.ar_forecast(reach + 2);
        let mut max = self.vertical_at(from_ns)?.velocity_down_mps.abs();
        for k in 1..=steps {
            let predicted = self.vertical_on(&series, ahead_s(k));
            max = max.max(predicted.velocity_down_mps.abs());
        }
        Some(max)
    }

    /// The significant heave amplitude `2σ` (m) of the depth about its slow mean, once it has
    /// been averaged over a time constant.
    pub fn heave_amplitude_m(&self) -> Option<f64> {
        (self.averaged_s >= self.config.mean_time_constant_s).then(|| 2.0 * self.variance_m2.sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two wave components, the deck's depth at `t` (about 5 m down).
    fn deck_down_m(t: f64) -> f64 {
        5.0 + 0.8 * (0.9 * t + 0.3).sin() + 0.3 * (1.3 * t + 1.0).sin()
    }

    fn deck_velocity(t: f64) -> f64 {
        0.8 * 0.9 * (0.9 * t + 0.3).cos() + 0.3 * 1.3 * (1.3 * t + 1.0).cos()
    }

    fn deck_acceleration(t: f64) -> f64 {
        -0.8 * 0.81 * (0.9 * t + 0.3).sin() - 0.3 * 1.69 * (1.3 * t + 1.0).sin()
    }

    /// Feeds 30 frames a second of depth with a deterministic ±2 cm pseudo-noise for `until_s`.
    fn fed(until_s: f64) -> DeckMotionEstimator {
        let mut estimator = DeckMotionEstimator::new(DeckEstimatorConfig::default());
        let mut k = 0u64;
        while (k as f64) / 30.0 < until_s {
            let t = k as f64 / 30.0;
            let noise = 0.02 * ((k * 7919 % 101) as f64 / 50.0 - 1.0);
            estimator.on_depth((t * 1e9) as Nanos, deck_down_m(t) + noise, 3.0);
            k += 1;
        }
        estimator
    }

    #[test]
    fn the_filter_follows_the_deck_and_its_derivatives() {
        // RMS errors over the last 40 s of a minute, against the RMS of each truth.
        let mut estimator = DeckMotionEstimator::new(DeckEstimatorConfig::default());
        let mut sums = [0.0; 6];
        for k in 0..1800u64 {
            let t = k as f64 / 30.0;
            let noise = 0.02 * ((k * 7919 % 101) as f64 / 50.0 - 1.0);
            estimator.on_depth((t * 1e9) as Nanos, deck_down_m(t) + noise, 3.0);
            if t > 20.0 {
                let now = estimator.vertical_at((t * 1e9) as Nanos).unwrap();
                let truth = [deck_down_m(t) - 5.0, deck_velocity(t), deck_acceleration(t)];
                let estimate = [
                    now.down_m - 5.0,
                    now.velocity_down_mps,
                    now.acceleration_down_mps2,
                ];
                for i in 0..3 {
                    sums[i] += (estimate[i] - truth[i]).powi(2);
                    sums[3 + i] += truth[i].powi(2);
                }
            }
        }
        let ratio = |i: usize| (sums[i] / sums[3 + i]).sqrt();
        assert!(ratio(0) < 0.03, "depth {}", ratio(0));
        assert!(ratio(1) < 0.12, "velocity {}", ratio(1));
        assert!(ratio(2) < 0.4, "acceleration {}", ratio(2));
    }

    #[test]
    fn the_ar_model_predicts_a_second_and_more_ahead() {
        let estimator = fed(90.0);
        assert!(estimator.predicts());
        let last = estimator.ar_last_ns.unwrap();
        for ahead_s in [1.0, 3.0] {
            let t_ns = last + (ahead_s * 1e9) as Nanos;
            let predicted = estimator.predicted_vertical_at(t_ns).unwrap();
            let truth = deck_down_m(seconds(t_ns));
            // Amplitude 1.1 m: an error of a tenth of it at a second, a fifth at three.
            let allowed = 0.04 * ahead_s + 0.06;
            assert!(
                (predicted.down_m - truth).abs() < allowed,
                "{ahead_s} s: {} vs {truth}",
                predicted.down_m
            );
        }
        // The significant amplitude of the two components: 2σ = 2·√((0.8² + 0.3²)/2).
        let expected = 2.0 * ((0.64 + 0.09) / 2.0f64).sqrt();
        let amplitude = estimator.heave_amplitude_m().unwrap();
        assert!(
            (amplitude - expected).abs() < 0.15 * expected,
            "{amplitude}"
        );
    }

    #[test]
    fn nothing_is_said_before_the_data_allow_it() {
        let estimator = DeckMotionEstimator::new(DeckEstimatorConfig::default());
        assert!(estimator.vertical_at(0).is_none());
        let early = fed(2.0);
        assert!(!early.predicts());
        assert!(early.heave_amplitude_m().is_none());
        assert!(early.max_predicted_speed_mps(2_000_000_000, 3.0).is_none());
        // Stale measurements and no model: nothing.
        assert!(early.vertical_at(10_000_000_000).is_none());
    }

    #[test]
    fn bad_depths_are_ignored() {
        let mut estimator = fed(5.0);
        let before = estimator.vertical_at(5_000_000_000).unwrap();
        estimator.on_depth(5_000_000_000, f64::NAN, 3.0);
        estimator.on_depth(1_000_000_000, 100.0, 3.0);
        assert_eq!(estimator.vertical_at(5_000_000_000).unwrap(), before);
    }
}
