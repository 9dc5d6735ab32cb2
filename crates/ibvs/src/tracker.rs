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
//! with `a` the vehicle's acceleration relative to the deck. On a tilted deck whose normal `n`
//! (world axes) a frame measured, `n` takes the place of `e3` in `ċ` and `ḋ` and in the law's
//! `η = Rᵀn`; the normal is held in world axes between frames (the deck's own turning, a few
//! degrees a second, is not carried) and given up for level when no frame has measured it for
//! half a second. The deck's own acceleration is not
//! observable here; it is taken as zero (a heave of 0.1 m/s² over a 30 ms latency is 3 mm/s)
//! unless the caller estimates it ([`TrackedFeatures::propagated_over_deck`], the flight stack's
//! deck-motion estimator: sea state 4's 0.7 m/s² over 60 ms is 4 cm/s). The vehicle's comes from the accelerometer's specific force `f`: `a = R f + g e3`. The attitude is
//! carried with the gyro. Over each interval the tracker integrates these on the IMU samples:
//!
//! - from one frame to the next, so that a feature the frame does not measure is dead-reckoned
//!   (`q` while the target is out of view, `d` while fewer than two corners are seen);
//! - from the newest frame's exposure to the control time ([`TrackedFeatures::propagated`]), the
//!   latency compensation.
//!
//! A measured `W` that disagrees with the flow carried from the previous frames by more than a
//! [`FlowGate`] allows is rejected and the carried flow kept: the flow of points that are not on
//! the deck (the sea, when the deck leaves the view or the vehicle tilts hard) gives a `W` that
//! no motion of the vehicle explains.
//!
//! Pure: times are integer nanoseconds passed in; nothing reads a clock.

use nalgebra::{UnitQuaternion, UnitVector3, Vector3};

use deckland_core::{GRAVITY_MPS2, LEVEL_DECK_NORMAL_IN_WORLD, deck_normal_in_body};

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
    /// η, the deck's normal (body frame, toward the deck), if the frame measured it; the
    /// tracker otherwise takes the deck as level.
    pub deck_normal_in_body: Option<Vector3<f64>>,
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
    /// Exposure time of the last frame whose measured `W` was taken (past the gate, if any)
    /// (ns); `None` before the first.
    pub flow_measured_ns: Option<u64>,
    /// The deck's normal in world axes (NED down for a level deck): the last measured one,
    /// held in world axes, or level.
    pub deck_normal_in_world: Vector3<f64>,
    /// Exposure time of the frame that measured `deck_normal_in_world` (ns); `None`: level.
    pub deck_normal_measured_ns: Option<u64>,
}

/// A measured deck normal is held for this long (ns) and then given up for level: a deck rolling
/// ±5° in 6 s turns by up to 2.6° in half a second.
const DECK_NORMAL_HOLD_NS: u64 = 500_000_000;

/// Below this carried height the accelerometer's term `a/d` is left out: a height that dead
/// reckoning on a bad flow has run toward zero would blow the flow up.
const MIN_HEIGHT_FOR_ACCELERATION_M: f64 = 0.05;

impl TrackedFeatures {
    /// The deck's normal in world axes at this instant: the measured one while it is fresh,
    /// level otherwise.
    pub fn deck_normal(&self) -> Vector3<f64> {
        match self.deck_normal_measured_ns {
            Some(t) if self.time_ns.saturating_sub(t) <= DECK_NORMAL_HOLD_NS => {
                self.deck_normal_in_world
            }
            _ => LEVEL_DECK_NORMAL_IN_WORLD,
        }
    }

    /// The landing law's input at this instant.
    pub fn measurement(&self) -> VisualMeasurement {
        let r = self.world_from_body;
        VisualMeasurement {
            time_ns: self.time_ns,
            centroid_q: r.inverse_transform_vector(&self.centroid_in_world),
            flow_w_per_s: r.inverse_transform_vector(&self.flow_in_world_per_s),
            deck_normal_in_body: UnitVector3::new_normalize(deck_normal_in_body(
                &r,
                &self.deck_normal(),
            )),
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
        self.propagated_over_deck(samples, to_ns, integrate_acceleration, &Vector3::zeros())
    }

    /// As [`TrackedFeatures::propagated`], over a deck whose own acceleration is estimated as
    /// `deck_acceleration_in_world_mps2` (world NED): the flow takes `(a − α_T)/d`, the
    /// vehicle's acceleration relative to the deck, instead of `a/d`.
    pub fn propagated_over_deck(
        &self,
        samples: &[InertialSample],
        to_ns: u64,
        integrate_acceleration: bool,
        deck_acceleration_in_world_mps2: &Vector3<f64>,
    ) -> Self {
        let deck = deck_acceleration_in_world_mps2;
        let mut state = *self;
        let start = samples.partition_point(|s| s.time_ns <= self.time_ns);
        let mut last = None;
        for sample in &samples[start..] {
            if state.time_ns >= to_ns {
                break;
            }
            let end_ns = sample.time_ns.min(to_ns);
            state.advance(sample, end_ns, integrate_acceleration, deck);
            last = Some(sample);
        }
        if state.time_ns < to_ns
            && let Some(sample) = last.or(samples.last())
        {
            state.advance(sample, to_ns, integrate_acceleration, deck);
        }
        state.time_ns = state.time_ns.max(to_ns);
        state
    }

    /// One explicit step to `end_ns` with `sample`'s rate and specific force.
    fn advance(
        &mut self,
        sample: &InertialSample,
        end_ns: u64,
        integrate_acceleration: bool,
        deck_acceleration_in_world_mps2: &Vector3<f64>,
    ) {
        if end_ns <= self.time_ns {
            return;
        }
        let dt = (end_ns - self.time_ns) as f64 * 1e-9;
        let e3 = Vector3::z();
        let w = self.flow_in_world_per_s;
        // nᵀw (e3ᵀw on a level deck): the rate at which the height shrinks, relative.
        let closing = self.deck_normal().dot(&w);
        // The specific force is turned into the world at the step's mid-attitude: a half-step lag
        // would leak gravity (g × rate × dt/2) into the acceleration.
        let half_turn = UnitQuaternion::from_scaled_axis(sample.gyro_in_body_radps * (0.5 * dt));
        let mid_attitude = self.world_from_body * half_turn;
        if let Some(height) = self.height_m
            && height > MIN_HEIGHT_FOR_ACCELERATION_M
            && integrate_acceleration
        {
            let accel = mid_attitude.transform_vector(&sample.specific_force_in_body_mps2)
                + GRAVITY_MPS2 * e3
                - deck_acceleration_in_world_mps2;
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

/// The innovation gate on a measured flow: it is accepted when it lies within
/// `floor + relative·|w_carried| + growth·(time since the last accepted W)` of the carried flow
/// (all in 1/s), and in any case once the last accepted flow is older than `max_carried_s`. The
/// growing allowance lets a carried flow that has drifted (on an accelerometer bias, say) be
/// corrected after a run of rejections; the age limit bounds how long a carried flow that has
/// run away can shut the gate.
///
/// The first flow after a start or a reset is taken unchecked: there is nothing to check it by.
/// If it is wrong, true flows are rejected until the allowance has grown past its error (about
/// one second per 1/s of error beyond the floor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowGate {
    /// Allowed disagreement at zero flow (1/s).
    pub floor_per_s: f64,
    /// Allowed disagreement per unit of carried flow.
    pub relative: f64,
    /// Growth of the allowance with the time since the last accepted flow (1/s²).
    pub growth_per_s2: f64,
    /// Age of the last accepted flow beyond which any measured flow is accepted (s).
    pub max_carried_s: f64,
}

impl Default for FlowGate {
    /// A camera's `W` is within about 0.01 1/s of the truth over the deck (0.15 1/s at altitude
    /// over a drifting sea), and between frames the carried flow errs by `a_bias·Δt/d`
    /// (0.002 1/s at 0.5 m for a 0.03 m/s² bias over 33 ms). The garbage flow of a view mostly
    /// off the deck is off by 1–8 1/s. The floor sits between, with room for a `d` of 0.3 m.
    fn default() -> Self {
        Self {
            floor_per_s: 0.5,
            relative: 0.5,
            growth_per_s2: 1.0,
            // Longer than any stretch of garbage flow seen (about 1 s), short enough that a
            // carried flow cannot run far.
            max_carried_s: 2.0,
        }
    }
}

impl FlowGate {
    /// Whether `measured` may replace `carried` when the last accepted flow is `since_s` old.
    pub fn admits(&self, carried: &Vector3<f64>, measured: &Vector3<f64>, since_s: f64) -> bool {
        let allowance =
            self.floor_per_s + self.relative * carried.norm() + self.growth_per_s2 * since_s;
        since_s > self.max_carried_s || (measured - carried).norm() <= allowance
    }
}

/// What became of a frame's flow.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlowVerdict {
    /// The frame measured no `W`, the tracker had no state to put it in, or the frame was older
    /// than the tracker's state (and ignored).
    NotMeasured,
    /// The measured `W` replaced the carried one.
    Accepted,
    /// The gate rejected the measured `W`; the carried one was kept.
    Rejected,
}

/// Carries the features from frame to frame: each frame replaces what it measured and the rest
/// is dead-reckoned from the previous frame.
#[derive(Debug, Clone, Default)]
pub struct FeatureTracker {
    state: Option<TrackedFeatures>,
    integrate_acceleration: bool,
    flow_gate: Option<FlowGate>,
}

impl FeatureTracker {
    /// A tracker that has seen no frame; `integrate_acceleration` as in
    /// [`TrackedFeatures::propagated`], for the dead reckoning between frames.
    pub fn new(integrate_acceleration: bool) -> Self {
        Self {
            state: None,
            integrate_acceleration,
            flow_gate: None,
        }
    }

    /// The same tracker with `gate` checking each measured flow (`None`: every one accepted).
    pub fn with_flow_gate(mut self, gate: Option<FlowGate>) -> Self {
        self.flow_gate = gate;
        self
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
    /// older than the tracker's state is ignored. The first flow after a start or a reset is
    /// taken as measured; later ones pass the gate, if there is one.
    pub fn update(&mut self, frame: &FrameFeatures, samples: &[InertialSample]) -> FlowVerdict {
        // A frame older than what the tracker holds adds nothing: frames arrive in order.
        if self.state.is_some_and(|s| s.time_ns > frame.time_ns) {
            return FlowVerdict::NotMeasured;
        }
        let r = frame.world_from_body;
        let carried = self
            .state
            .map(|s| s.propagated(samples, frame.time_ns, self.integrate_acceleration));
        let centroid = frame.centroid_q.map(|q| r.transform_vector(&q));
        let mut flow = frame.flow_w_per_s.map(|w| r.transform_vector(&w));
        let normal = frame.deck_normal_in_body.map(|n| r.transform_vector(&n));
        let mut verdict = match (flow, carried.is_some() || centroid.is_some()) {
            (Some(_), true) => FlowVerdict::Accepted,
            _ => FlowVerdict::NotMeasured,
        };
        if let (Some(gate), Some(measured), Some(carried)) = (self.flow_gate, flow, carried)
            && let Some(accepted_ns) = carried.flow_measured_ns
        {
            let since_s = frame.time_ns.saturating_sub(accepted_ns) as f64 * 1e-9;
            if !gate.admits(&carried.flow_in_world_per_s, &measured, since_s) {
                flow = None;
                verdict = FlowVerdict::Rejected;
            }
        }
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
                deck_normal_in_world: normal.unwrap_or(LEVEL_DECK_NORMAL_IN_WORLD),
                deck_normal_measured_ns: normal.map(|_| frame.time_ns),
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
                deck_normal_in_world: normal.unwrap_or(carried.deck_normal_in_world),
                deck_normal_measured_ns: normal
                    .map(|_| frame.time_ns)
                    .or(carried.deck_normal_measured_ns),
            }),
        };
        verdict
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
                deck_normal_in_world: LEVEL_DECK_NORMAL_IN_WORLD,
                deck_normal_measured_ns: None,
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
    fn over_a_deck_that_accelerates_with_the_vehicle_the_flow_takes_no_acceleration() {
        // The deck accelerates as the vehicle does: relative to it the vehicle coasts, so the
        // flow carried over the deck is the one carried without the accelerometer.
        let start = Flight::features(0.0);
        let samples = Flight::samples(0.0, 0.5);
        let to_ns = 500_000_000;
        let coasting = start.propagated(&samples, to_ns, false).measurement();
        let over_deck = start
            .propagated_over_deck(&samples, to_ns, true, &Flight::A)
            .measurement();
        let still_deck = start.propagated(&samples, to_ns, true).measurement();
        let error = relative_error(over_deck.flow_w_per_s, coasting.flow_w_per_s);
        assert!(error < 1e-4, "{error}");
        assert!(relative_error(still_deck.flow_w_per_s, coasting.flow_w_per_s) > 100.0 * error);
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
                deck_normal_in_body: None,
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

    #[test]
    fn the_gate_keeps_the_carried_flow_against_a_flow_no_motion_explains() {
        let frame_at = |t: f64, flow_error: Vector3<f64>| {
            let truth = Flight::features(t).measurement();
            FrameFeatures {
                time_ns: truth.time_ns,
                world_from_body: Flight::attitude(t),
                centroid_q: Some(truth.centroid_q),
                flow_w_per_s: Some(truth.flow_w_per_s + flow_error),
                height_m: truth.height_m,
                deck_normal_in_body: None,
            }
        };
        let samples = Flight::samples(0.0, 3.0);
        let gate = FlowGate::default();
        let mut tracker = FeatureTracker::new(true).with_flow_gate(Some(gate));
        let mut ungated = FeatureTracker::new(true);
        // The first flow is taken as measured, however wrong: there is nothing to check it by.
        let garbage = Vector3::new(3.0, 0.0, -1.0);
        assert_eq!(
            FeatureTracker::new(true)
                .with_flow_gate(Some(gate))
                .update(&frame_at(0.0, garbage), &[]),
            FlowVerdict::Accepted
        );
        let zero = Vector3::zeros();
        assert_eq!(
            tracker.update(&frame_at(0.0, zero), &[]),
            FlowVerdict::Accepted
        );
        ungated.update(&frame_at(0.0, zero), &[]);
        // A small error passes; a garbage flow (off by 3.2 1/s against an allowance of about
        // 0.7 1/s) does not, and the carried flow stays on the truth.
        let small = Vector3::new(0.2, -0.1, 0.1);
        assert_eq!(
            tracker.update(&frame_at(1.0 / 30.0, small), &samples),
            FlowVerdict::Accepted
        );
        ungated.update(&frame_at(1.0 / 30.0, small), &samples);
        for k in 2..=4 {
            let t = k as f64 / 30.0;
            assert_eq!(
                tracker.update(&frame_at(t, garbage), &samples),
                FlowVerdict::Rejected
            );
            ungated.update(&frame_at(t, garbage), &samples);
        }
        let truth = Flight::features(4.0 / 30.0).measurement().flow_w_per_s;
        let gated_w = tracker.state().unwrap().measurement().flow_w_per_s;
        let ungated_w = ungated.state().unwrap().measurement().flow_w_per_s;
        // Off by no more than the small error it last accepted.
        assert!(
            (gated_w - truth).norm() < 1.1 * small.norm(),
            "{gated_w} vs {truth}"
        );
        assert!((ungated_w - truth).norm() > 3.0);
        // The rejected frames still measured q.
        assert_eq!(
            tracker.state().unwrap().centroid_measured_ns,
            Flight::features(4.0 / 30.0).time_ns
        );
        // The allowance grows with the time since the last accepted flow (at 1/30 s): the same
        // garbage passes once that is about (3.2 − 0.5 − 0.5|w|)/1 s; the age limit (2 s) lets
        // it in sooner.
        let accepted_after_s = |mut tracker: FeatureTracker| {
            let first = (5..=89)
                .find(|&k| {
                    tracker.update(&frame_at(k as f64 / 30.0, garbage), &samples)
                        == FlowVerdict::Accepted
                })
                .unwrap();
            (first - 1) as f64 / 30.0
        };
        let without_age_limit = FlowGate {
            max_carried_s: f64::INFINITY,
            ..gate
        };
        let by_growth = accepted_after_s(tracker.clone().with_flow_gate(Some(without_age_limit)));
        assert!(
            (1.5..3.0).contains(&by_growth),
            "accepted after {by_growth} s"
        );
        let by_age = accepted_after_s(tracker);
        assert!(
            (gate.max_carried_s..gate.max_carried_s + 0.04).contains(&by_age) && by_age < by_growth,
            "accepted after {by_age} s"
        );
    }

    #[test]
    fn a_measured_deck_normal_carries_the_features_over_a_tilted_deck() {
        // A deck tilted 10° (its normal n in world axes), the vehicle 3 m from its plane moving
        // at constant velocity, level and not turning: the features at t from the truth.
        let n = UnitQuaternion::from_euler_angles(0.15, -0.1, 0.0) * Vector3::z();
        let start = Vector3::new(0.4, -0.3, 0.0) - 3.0 * n;
        let velocity = Vector3::new(0.5, 0.2, 0.3);
        let truth = |t: f64| {
            let x = start + velocity * t; // the vehicle relative to the pad
            let d = -n.dot(&x);
            (-x / d, velocity / d, d)
        };
        let hover = InertialSample {
            time_ns: 0,
            gyro_in_body_radps: Vector3::zeros(),
            specific_force_in_body_mps2: -GRAVITY_MPS2 * Vector3::z(),
        };
        let samples: Vec<InertialSample> = (1..=1000)
            .map(|k| InertialSample {
                time_ns: k * 1_000_000,
                ..hover
            })
            .collect();
        let (c, w, d) = truth(0.0);
        let frame = FrameFeatures {
            time_ns: 0,
            world_from_body: UnitQuaternion::identity(),
            centroid_q: Some(c),
            flow_w_per_s: Some(w),
            height_m: Some(d),
            deck_normal_in_body: Some(n),
        };
        let carried_error = |frame: &FrameFeatures| {
            let mut tracker = FeatureTracker::new(false);
            tracker.update(frame, &[]);
            let carried = tracker
                .state()
                .unwrap()
                .propagated(&samples, 400_000_000, false);
            let (c, _, d) = truth(0.4);
            let eta_error = carried
                .measurement()
                .deck_normal_in_body
                .angle(&UnitVector3::new_normalize(n));
            (
                (carried.centroid_in_world - c).norm() / c.norm(),
                (carried.height_m.unwrap() - d).abs() / d,
                eta_error,
            )
        };
        let (q_error, d_error, eta_error) = carried_error(&frame);
        assert!(q_error < 1e-3 && d_error < 1e-3, "{q_error} {d_error}");
        assert!(eta_error < 1e-12);
        let level = FrameFeatures {
            deck_normal_in_body: None,
            ..frame
        };
        let (q_error, d_error, eta_error) = carried_error(&level);
        assert!(q_error > 5e-3 && d_error > 5e-3, "{q_error} {d_error}");
        assert!(eta_error > 0.1);
        // Held no longer than half a second: then the deck is taken as level again.
        let mut tracker = FeatureTracker::new(false);
        tracker.update(&frame, &[]);
        let later = tracker
            .state()
            .unwrap()
            .propagated(&samples, 600_000_000, false);
        assert_eq!(later.deck_normal(), LEVEL_DECK_NORMAL_IN_WORLD);
    }
}
