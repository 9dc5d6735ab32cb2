//! The visual features carried between camera frames and forward to the control time with the
//! IMU.
//!
//! A camera measures `q`, `W` (and the height `d`, from the target's known size) at each frame's
//! exposure time, late by the processing latency, and `q` not at all when the target leaves the
//! view (below about 0.65 m a 1 m target no longer fits a 90° camera). The tracker holds the
//! features in world-aligned form, `c = R q` and `w = R W` (`R` = world from body, NED), which for
//! a level deck obey
//!
//! ```text
//! ċ = −w + c (e3ᵀw),    ẇ = a/d + w (e3ᵀw),    ḋ = −d (e3ᵀw),
//! ```
//!
//! with `a` the vehicle's acceleration relative to the deck. The deck's own acceleration is not
//! observable here and is taken as zero (a heave of 0.1 m/s² over a 30 ms latency is 3 mm/s); the
//! vehicle's comes from the accelerometer's specific force `f`: `a = R f + g e3`. The attitude is
//! carried with the gyro. Over each interval the tracker integrates these on the IMU samples:
//!
//! - from one frame to the next, so that a feature the frame does not measure is dead-reckoned
//!   (`q` while the target is out of view, `d` while fewer than two corners are seen);
//! - from the newest frame's exposure to the control time ([`TrackedFeatures::propagated`]), the
//!   latency compensation.
//!
//! Pure: times are integer nanoseconds passed in; nothing reads a clock.

use nalgebra::{UnitQuaternion, UnitVector3, Vector3};

use crate::measurement::VisualMeasurement;

/// One IMU sample: the mean rate and specific force over the interval ending at `time_ns`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InertialSample {
    /// End of the interval the sample covers (ns).
    pub time_ns: u64,
    /// Angular rate (body FRD, rad/s).
    pub gyro_in_body_radps: Vector3<f64>,
    /// Specific force `Rᵀ(a − g e3)` (body FRD, m/s²): about `−g e3` in hover.
    pub specific_force_in_body_mps2: Vector3<f64>,
}

/// What one camera frame measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameFeatures {
    /// Exposure time (ns).
    pub time_ns: u64,
    /// Attitude estimate at the exposure (world NED from body FRD).
    pub world_from_body: UnitQuaternion<f64>,
    /// `q` (body frame), if the target was seen.
    pub centroid_q: Option<Vector3<f64>>,
    /// `W` (body frame, 1/s), if the flow was measured.
    pub flow_w_per_s: Option<Vector3<f64>>,
    /// Height (m), if the target's size was measured.
    pub height_m: Option<f64>,
}

/// The features at one instant, measured or carried.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackedFeatures {
    /// The instant (ns).
    pub time_ns: u64,
    /// Attitude (world NED from body FRD).
    pub world_from_body: UnitQuaternion<f64>,
    /// `c = R q`, the centroid over the height in world axes.
    pub centroid_in_world: Vector3<f64>,
    /// `w = R W`, the flow in world axes (1/s).
    pub flow_in_world_per_s: Vector3<f64>,
    /// Height above the deck (m), when known.
    pub height_m: Option<f64>,
    /// Exposure time of the last frame that measured `q` (ns).
    pub centroid_measured_ns: u64,
    /// Exposure time of the last frame that measured `W` (ns); `None` before the first.
    pub flow_measured_ns: Option<u64>,
}

/// Below this carried height the accelerometer's term `a/d` is left out: a height that dead
/// reckoning on a bad flow has run toward zero would blow the flow up.
const MIN_HEIGHT_FOR_ACCELERATION_M: f64 = 0.05;

/// Standard gravity (m/s²), the value the accelerometer's specific force is relative to.
pub const GRAVITY_MPS2: f64 = 9.80665;

impl TrackedFeatures {
    /// The landing law's input at this instant.
    pub fn measurement(&self) -> VisualMeasurement {
        let r = self.world_from_body;
        VisualMeasurement {
            time_ns: self.time_ns,
            centroid_q: r.inverse_transform_vector(&self.centroid_in_world),
            flow_w_per_s: r.inverse_transform_vector(&self.flow_in_world_per_s),
            deck_normal_in_body: UnitVector3::new_normalize(
                r.inverse_transform_vector(&Vector3::z()),
            ),
            height_m: self.height_m,
        }
    }

    /// The features carried to `to_ns` (≥ `time_ns`) on the IMU samples that cover
    /// `(time_ns, to_ns]` (sorted by time; earlier ones are skipped, and the last is held to
    /// `to_ns` if none reaches it).
    ///
    /// With `integrate_acceleration` the flow takes the accelerometer's term `a/d` (it needs the
    /// height; without one it is left out). That term is the vehicle's acceleration only: over a
    /// heaving deck, which the landing law makes the vehicle follow, it is most of the deck's
    /// acceleration too, and leaving both out (`w` held in world axes) is the better estimate.
    pub fn propagated(
        &self,
        samples: &[InertialSample],
        to_ns: u64,
        integrate_acceleration: bool,
    ) -> Self {
        let mut state = *self;
        let start = samples.partition_point(|s| s.time_ns <= self.time_ns);
        let mut last = None;
        for sample in &samples[start..] {
            if state.time_ns >= to_ns {
                break;
            }
            let end_ns = sample.time_ns.min(to_ns);
            state.advance(sample, end_ns, integrate_acceleration);
            last = Some(sample);
        }
        if state.time_ns < to_ns
            && let Some(sample) = last.or(samples.last())
        {
            state.advance(sample, to_ns, integrate_acceleration);
        }
        state.time_ns = state.time_ns.max(to_ns);
        state
    }

    /// One explicit step to `end_ns` with `sample`'s rate and specific force.
    fn advance(&mut self, sample: &InertialSample, end_ns: u64, integrate_acceleration: bool) {
        if end_ns <= self.time_ns {
            return;
        }
        let dt = (end_ns - self.time_ns) as f64 * 1e-9;
        let e3 = Vector3::z();
        let w = self.flow_in_world_per_s;
        let closing = w.z; // e3ᵀw: the rate at which the height shrinks, relative.
        // The specific force is turned into the world at the step's mid-attitude: a half-step lag
        // would leak gravity (g × rate × dt/2) into the acceleration.
        let half_turn = UnitQuaternion::from_scaled_axis(sample.gyro_in_body_radps * (0.5 * dt));
        let mid_attitude = self.world_from_body * half_turn;
        if let Some(height) = self.height_m
            && height > MIN_HEIGHT_FOR_ACCELERATION_M
            && integrate_acceleration
        {
            let accel = mid_attitude.transform_vector(&sample.specific_force_in_body_mps2)
                + GRAVITY_MPS2 * e3;
            self.flow_in_world_per_s += (accel / height + w * closing) * dt;
            self.height_m = Some(height * (-closing * dt).exp());
        } else {
            self.flow_in_world_per_s += w * closing * dt;
            if let Some(height) = self.height_m {
                self.height_m = Some(height * (-closing * dt).exp());
            }
        }
        self.centroid_in_world += (-w + self.centroid_in_world * closing) * dt;
        self.world_from_body = mid_attitude * half_turn;
        self.time_ns = end_ns;
    }
}

/// Carries the features from frame to frame: each frame replaces what it measured and the rest
/// is dead-reckoned from the previous frame.
#[derive(Debug, Clone, Default)]
pub struct FeatureTracker {
    state: Option<TrackedFeatures>,
    integrate_acceleration: bool,
}

impl FeatureTracker {
    /// A tracker that has seen no frame; `integrate_acceleration` as in
    /// [`TrackedFeatures::propagated`], for the dead reckoning between frames.
    pub fn new(integrate_acceleration: bool) -> Self {
        Self {
            state: None,
            integrate_acceleration,
        }
    }

    /// The features at the newest frame's exposure; `None` until a frame has measured `q`.
    pub fn state(&self) -> Option<&TrackedFeatures> {
        self.state.as_ref()
    }

    /// Forgets everything: the next frame that measures `q` starts afresh.
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// Takes in a frame; `samples` must cover the interval since the previous frame's exposure.
    /// Before the first `W` the flow is taken as zero (the vehicle starts from a hover). A frame
    /// older than the tracker's state is ignored.
    pub fn update(&mut self, frame: &FrameFeatures, samples: &[InertialSample]) {
        // A frame older than what the tracker holds adds nothing: frames arrive in order.
        if self.state.is_some_and(|s| s.time_ns > frame.time_ns) {
            return;
        }
        let r = frame.world_from_body;
        let carried = self
            .state
            .map(|s| s.propagated(samples, frame.time_ns, self.integrate_acceleration));
        let centroid = frame.centroid_q.map(|q| r.transform_vector(&q));
        let flow = frame.flow_w_per_s.map(|w| r.transform_vector(&w));
        self.state = match (carried, centroid) {
            (None, None) => None,
            (None, Some(c)) => Some(TrackedFeatures {
                time_ns: frame.time_ns,
                world_from_body: r,
                centroid_in_world: c,
                flow_in_world_per_s: flow.unwrap_or_else(Vector3::zeros),
                height_m: frame.height_m,
                centroid_measured_ns: frame.time_ns,
                flow_measured_ns: flow.map(|_| frame.time_ns),
            }),
            (Some(carried), centroid) => Some(TrackedFeatures {
                time_ns: frame.time_ns,
                world_from_body: r,
                centroid_in_world: centroid.unwrap_or(carried.centroid_in_world),
                flow_in_world_per_s: flow.unwrap_or(carried.flow_in_world_per_s),
                height_m: frame.height_m.or(carried.height_m),
                centroid_measured_ns: if centroid.is_some() {
                    frame.time_ns
                } else {
                    carried.centroid_measured_ns
                },
                flow_measured_ns: if flow.is_some() {
                    Some(frame.time_ns)
                } else {
                    carried.flow_measured_ns
                },
            }),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A vehicle accelerating and turning above a static level deck at the origin; the exact
    /// features at any time.
    struct Flight;

    impl Flight {
        const A: Vector3<f64> = Vector3::new(0.3, -0.2, 0.15);
        const V0: Vector3<f64> = Vector3::new(0.5, 0.4, 0.2);
        const X0: Vector3<f64> = Vector3::new(-1.0, 0.5, -4.0);
        const RATE: Vector3<f64> = Vector3::new(0.3, -0.2, 0.5);

        fn position(t: f64) -> Vector3<f64> {
            Self::X0 + Self::V0 * t + Self::A * (0.5 * t * t)
        }
        fn velocity(t: f64) -> Vector3<f64> {
            Self::V0 + Self::A * t
        }
        fn attitude(t: f64) -> UnitQuaternion<f64> {
            UnitQuaternion::from_euler_angles(0.1, -0.05, 0.3)
                * UnitQuaternion::from_scaled_axis(Self::RATE * t)
        }
        fn features(t: f64) -> TrackedFeatures {
            let x = Self::position(t);
            let d = -x.z;
            TrackedFeatures {
                time_ns: (t * 1e9).round() as u64,
                world_from_body: Self::attitude(t),
                centroid_in_world: -x / d,
                flow_in_world_per_s: Self::velocity(t) / d,
                height_m: Some(d),
                centroid_measured_ns: 0,
                flow_measured_ns: Some(0),
            }
        }
        fn samples(t0: f64, t1: f64) -> Vec<InertialSample> {
            let n = ((t1 - t0) * 1000.0).round() as u64;
            (1..=n)
                .map(|k| {
                    let t = t0 + k as f64 * 1e-3;
                    let mid = t - 0.5e-3;
                    let r = Self::attitude(mid);
                    InertialSample {
                        time_ns: (t * 1e9).round() as u64,
                        gyro_in_body_radps: Self::RATE,
                        specific_force_in_body_mps2: r
                            .inverse_transform_vector(&(Self::A - GRAVITY_MPS2 * Vector3::z())),
                    }
                })
                .collect()
        }
    }

    fn relative_error(a: Vector3<f64>, b: Vector3<f64>) -> f64 {
        (a - b).norm() / b.norm()
    }

    #[test]
    fn propagation_follows_the_exact_features_of_an_accelerating_turning_flight() {
        let start = Flight::features(0.0);
        let samples = Flight::samples(0.0, 2.0);
        for t in [0.05f64, 0.5, 2.0] {
            let to_ns = (t * 1e9).round() as u64;
            let carried = start.propagated(&samples, to_ns, true).measurement();
            let truth = Flight::features(t).measurement();
            assert_eq!(carried.time_ns, to_ns);
            assert!(
                relative_error(carried.centroid_q, truth.centroid_q) < 5e-4,
                "q at {t}"
            );
            assert!(
                relative_error(carried.flow_w_per_s, truth.flow_w_per_s) < 5e-4,
                "W at {t}"
            );
            let (hc, ht) = (carried.height_m.unwrap(), truth.height_m.unwrap());
            assert!((hc - ht).abs() < 5e-4 * ht, "d at {t}: {hc} vs {ht}");
            let attitude_error = carried
                .deck_normal_in_body
                .angle(&truth.deck_normal_in_body);
            assert!(attitude_error < 1e-6, "η at {t}");
        }
        // Holding the features instead (no compensation) is far off after 0.5 s, and carrying
        // them without the accelerometer leaves W's error at about a t / |W d|.
        let held = start.measurement();
        let truth = Flight::features(0.5).measurement();
        assert!(relative_error(held.centroid_q, truth.centroid_q) > 0.05);
        let without = start.propagated(&samples, 500_000_000, false).measurement();
        let w_error = relative_error(without.flow_w_per_s, truth.flow_w_per_s);
        let expected =
            Flight::A.norm() * 0.5 / (truth.flow_w_per_s.norm() * truth.height_m.unwrap());
        assert!(
            w_error > 0.3 * expected && w_error < 2.0 * expected,
            "{w_error} vs {expected}"
        );
        assert!(relative_error(without.centroid_q, truth.centroid_q) < 0.02);
    }

    #[test]
    fn frames_replace_what_they_measure_and_the_rest_is_dead_reckoned() {
        let mut tracker = FeatureTracker::new(true);
        let frame_at = |t: f64, q: bool, w: bool, d: bool| {
            let truth = Flight::features(t).measurement();
            FrameFeatures {
                time_ns: truth.time_ns,
                world_from_body: Flight::attitude(t),
                centroid_q: q.then_some(truth.centroid_q),
                flow_w_per_s: w.then_some(truth.flow_w_per_s),
                height_m: if d { truth.height_m } else { None },
            }
        };
        // No q yet: nothing to track.
        tracker.update(&frame_at(0.0, false, true, true), &[]);
        assert!(tracker.state().is_none());
        tracker.update(&frame_at(0.0, true, true, true), &[]);
        let samples = Flight::samples(0.0, 3.0);
        // Frames every 1/30 s that measure only W: q and d are carried on W and the IMU.
        let mut t: f64 = 0.0;
        for k in 1..=60 {
            t = k as f64 / 30.0;
            tracker.update(&frame_at(t, false, true, false), &samples);
        }
        let state = tracker.state().unwrap();
        assert_eq!(state.centroid_measured_ns, 0);
        assert_eq!(state.flow_measured_ns, Some(Flight::features(t).time_ns));
        let carried = state.measurement();
        let truth = Flight::features(t).measurement();
        assert!(relative_error(carried.centroid_q, truth.centroid_q) < 5e-3);
        assert!((carried.height_m.unwrap() - truth.height_m.unwrap()).abs() < 0.02);
        // A frame that sees the target again replaces q exactly.
        tracker.update(&frame_at(t + 0.1, true, false, true), &samples);
        let state = tracker.state().unwrap();
        let truth = Flight::features(t + 0.1).measurement();
        assert!(relative_error(state.measurement().centroid_q, truth.centroid_q) < 1e-12);
        assert_eq!(state.centroid_measured_ns, truth.time_ns);
    }
}
