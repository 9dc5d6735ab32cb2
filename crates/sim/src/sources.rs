//! The measurement pipelines in the loop, beyond the ideal source: the IMU's history, GPS-like
//! fixes (`sensors`, the paper's result C) and rendered frames through the vision pipeline
//! (`camera`, results D and E).
//!
//! Both produce [`FrameFeatures`] stamped with their exposure (or fix) time, plus the configured
//! IMU–camera offset. Each becomes available to the outer loop a processing latency later; the
//! [`FeatureTracker`] then carries it from frame to frame, and (with compensation) forward to the
//! control time on the IMU samples. Frames: world NED, body FRD.

use std::collections::VecDeque;
use std::time::Instant;

use image::RgbImage;
use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use deckland_ibvs::{FeatureTracker, FrameFeatures, InertialSample, VisualMeasurement};
use deckland_vision::camera::CameraMount;
use deckland_vision::image::RgbImageRef;
use deckland_vision::perception::{ImuState, Perception, PerceptionConfig};

use crate::camera::{CameraView, Renderer};
use crate::loop_config::{CameraPipelineSpec, Compensation, GpsSpec, MeasurementTiming};
use crate::measurement::{IdealMeasurement, MeasurementSource, TruthSnapshot};
use crate::schedule::RateSchedule;

/// How much IMU history is kept (ns): more than any latency plus a frame interval.
const IMU_HISTORY_NS: u64 = 3_000_000_000;

/// The IMU samples of the last few seconds, with the attitude estimate at each.
#[derive(Debug, Default)]
pub(crate) struct ImuHistory {
    samples: VecDeque<InertialSample>,
    attitudes: VecDeque<UnitQuaternion<f64>>,
}

impl ImuHistory {
    pub(crate) fn push(&mut self, sample: InertialSample, attitude: UnitQuaternion<f64>) {
        while self
            .samples
            .front()
            .is_some_and(|s| s.time_ns + IMU_HISTORY_NS < sample.time_ns)
        {
            self.samples.pop_front();
            self.attitudes.pop_front();
        }
        self.samples.push_back(sample);
        self.attitudes.push_back(attitude);
    }

    fn samples(&mut self) -> &[InertialSample] {
        self.samples.make_contiguous()
    }

    /// The attitude estimate at the last sample at or before `time_ns` (the first if none).
    fn attitude_at(&self, time_ns: u64) -> UnitQuaternion<f64> {
        let after = self.samples.partition_point(|s| s.time_ns <= time_ns);
        self.attitudes
            .get(after.saturating_sub(1))
            .copied()
            .unwrap_or_else(UnitQuaternion::identity)
    }

    /// The mean gyro rate over `(from_ns, to_ns]`, or the newest sample's if none lies there.
    fn mean_gyro(&self, from_ns: u64, to_ns: u64) -> Vector3<f64> {
        let first = self.samples.partition_point(|s| s.time_ns <= from_ns);
        let end = self.samples.partition_point(|s| s.time_ns <= to_ns);
        let (mut sum, mut count) = (Vector3::zeros(), 0usize);
        for s in self.samples.range(first..end.max(first)) {
            sum += s.gyro_in_body_radps;
            count += 1;
        }
        if count == 0 {
            return self
                .samples
                .back()
                .map_or_else(Vector3::zeros, |s| s.gyro_in_body_radps);
        }
        sum / count as f64
    }
}

/// Features waiting out their latency, then carried by the tracker.
pub(crate) struct DelayedFeatures {
    timing: MeasurementTiming,
    latency_rng: ChaCha8Rng,
    pending: VecDeque<(u64, FrameFeatures)>,
    tracker: FeatureTracker,
    last_available_ns: u64,
}

impl DelayedFeatures {
    pub(crate) fn new(timing: MeasurementTiming, latency_rng: ChaCha8Rng) -> Self {
        Self {
            timing,
            latency_rng,
            pending: VecDeque::new(),
            tracker: FeatureTracker::new(timing.compensation == Compensation::Imu),
            last_available_ns: 0,
        }
    }

    /// Queues features taken at `exposure_ns` (true time). They arrive in order: a frame never
    /// overtakes the one before it.
    fn submit(&mut self, exposure_ns: u64, mut features: FrameFeatures) {
        let jitter = if self.timing.latency_jitter_ns > 0 {
            self.latency_rng
                .random_range(0..=self.timing.latency_jitter_ns)
        } else {
            0
        };
        let available = (exposure_ns + self.timing.latency_ns + jitter).max(self.last_available_ns);
        self.last_available_ns = available;
        features.time_ns = exposure_ns.saturating_add_signed(self.timing.imu_time_offset_ns);
        self.pending.push_back((available, features));
    }

    /// Hands the features that have arrived by `now_ns` to the tracker.
    fn deliver(&mut self, now_ns: u64, imu: &mut ImuHistory) {
        while let Some(&(available, features)) = self.pending.front() {
            if available > now_ns {
                break;
            }
            self.pending.pop_front();
            self.tracker.update(&features, imu.samples());
        }
    }

    /// The measurement for the control tick at `now_ns` from the frames that have arrived by
    /// then, once any has measured `q`.
    fn measure(&mut self, now_ns: u64, imu: &mut ImuHistory) -> Option<LoopMeasurement> {
        self.deliver(now_ns, imu);
        let state = *self.tracker.state()?;
        let carried = match self.timing.compensation {
            Compensation::None => state,
            Compensation::Gyro => state.propagated(imu.samples(), now_ns, false),
            Compensation::Imu => state.propagated(imu.samples(), now_ns, true),
        };
        Some(LoopMeasurement {
            measurement: carried.measurement(),
            centroid_measured_ns: state.centroid_measured_ns,
        })
    }
}

/// One camera frame's measurement against the truth, for the summary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameRecord {
    /// Exposure time (s).
    pub time_s: f64,
    /// Measured `q`, if any.
    pub centroid_q: Option<Vector3<f64>>,
    /// True `q` at the exposure.
    pub true_centroid_q: Vector3<f64>,
    /// Measured `W` (1/s), if any: the flow since the previous frame.
    pub flow_w_per_s: Option<Vector3<f64>>,
    /// `W` measured without derotation, when the scenario asks for the comparison.
    pub flow_w_without_derotation_per_s: Option<Vector3<f64>>,
    /// True `W` over the interval since the previous frame (mean of its ends).
    pub true_flow_w_per_s: Vector3<f64>,
    /// Height from the square's size (m), if measured.
    pub height_m: Option<f64>,
    /// True height (m).
    pub true_height_m: f64,
    /// Corners of the red square seen.
    pub corners_seen: usize,
    /// Flow points tracked.
    pub points_tracked: usize,
}

/// Wall time spent in the camera pipeline (s): reported, never used by the simulation.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PipelineTimes {
    /// Rendering frames.
    pub render_s: f64,
    /// The vision pipeline.
    pub perception_s: f64,
}

/// What a source measured at one control tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LoopMeasurement {
    pub(crate) measurement: VisualMeasurement,
    /// Exposure time of the newest frame that measured `q` (ns).
    pub(crate) centroid_measured_ns: u64,
}

/// Rendered frames → vision → features.
pub(crate) struct CameraSource {
    renderer: Renderer,
    perception: Perception,
    without_derotation: Option<Perception>,
    frame: RgbImage,
    schedule: RateSchedule,
    delayed: DelayedFeatures,
    truth_source: IdealMeasurement,
    previous: Option<(u64, Vector3<f64>)>,
    frame_index: u64,
    pub(crate) frames: Vec<FrameRecord>,
    pub(crate) times: PipelineTimes,
    /// Frames in a row that measured `q`.
    pub(crate) frames_with_target: u32,
}

impl CameraSource {
    pub(crate) fn new(
        renderer: Renderer,
        mount: CameraMount,
        pipeline: &CameraPipelineSpec,
        square_side_m: f64,
        delayed: DelayedFeatures,
        truth_source: IdealMeasurement,
    ) -> Self {
        let mut config = PerceptionConfig {
            estimator: pipeline.estimator,
            derotate: pipeline.derotation,
            square_side_m,
            ..PerceptionConfig::default()
        };
        config.selection.count = pipeline.points;
        config.lk.levels = pipeline.pyramid_levels;
        let camera = *renderer.model();
        let without_derotation = pipeline.compare_without_derotation.then(|| {
            Perception::new(
                camera,
                mount,
                PerceptionConfig {
                    derotate: false,
                    ..config
                },
            )
        });
        Self {
            perception: Perception::new(camera, mount, config),
            without_derotation,
            renderer,
            frame: RgbImage::new(1, 1),
            schedule: RateSchedule::new(pipeline.camera_hz),
            delayed,
            truth_source,
            previous: None,
            frame_index: 0,
            frames: Vec::new(),
            times: PipelineTimes::default(),
            frames_with_target: 0,
        }
    }

    /// Takes a frame if one is due at `truth.time_ns`.
    pub(crate) fn on_physics_tick(&mut self, truth: &TruthSnapshot, imu: &ImuHistory) {
        let now_ns = truth.time_ns;
        if !self.schedule.poll(now_ns) {
            return;
        }
        // A camera clock behind the IMU's starts once its timestamps reach the run's start.
        let Some(stamp_ns) = now_ns.checked_add_signed(self.delayed.timing.imu_time_offset_ns)
        else {
            return;
        };
        let view = CameraView {
            world_from_body: truth.body.world_from_body,
            body_position_in_world_m: truth.body.position_in_world_m,
            deck_position_in_world_m: truth.deck.position_in_world_m,
            world_from_deck: truth.deck.world_from_deck,
            time_s: now_ns as f64 * 1e-9,
        };
        let started = Instant::now();
        self.renderer
            .render_rgb_parallel(&view, self.frame_index, &mut self.frame);
        let rendered = Instant::now();
        self.frame_index += 1;

        // What the flight computer knows: the frame's timestamp on its own clock, the attitude
        // estimate and the gyro over the interval, both on the IMU's clock.
        let previous_stamp_ns = self.previous.map(|(t, _)| t);
        let imu_state = ImuState {
            world_from_body: imu.attitude_at(stamp_ns),
            gyro_mean_in_body_radps: imu.mean_gyro(previous_stamp_ns.unwrap_or(0), stamp_ns),
        };
        let rgb = RgbImageRef {
            width: self.frame.width() as usize,
            height: self.frame.height() as usize,
            pixels: self.frame.as_raw(),
        };
        let t_s = stamp_ns as f64 * 1e-9;
        let measured = self.perception.process(&rgb, t_s, &imu_state);
        let without = self
            .without_derotation
            .as_mut()
            .and_then(|p| p.process(&rgb, t_s, &imu_state).ok())
            .and_then(|m| m.w_in_body_per_s.ok());
        self.times.render_s += (rendered - started).as_secs_f64();
        self.times.perception_s += rendered.elapsed().as_secs_f64();
        // The renderer and the pipeline share one camera model, so the frame always fits.
        let Ok(m) = measured else {
            return;
        };

        let truth_now = self.truth_source.measure(truth);
        let true_w_mid = self.previous.map_or(truth_now.flow_w_per_s, |(_, w)| {
            0.5 * (w + truth_now.flow_w_per_s)
        });
        self.previous = Some((stamp_ns, truth_now.flow_w_per_s));
        self.frames.push(FrameRecord {
            time_s: now_ns as f64 * 1e-9,
            centroid_q: m.q_in_body.ok(),
            true_centroid_q: truth_now.centroid_q,
            flow_w_per_s: m.w_in_body_per_s.ok(),
            flow_w_without_derotation_per_s: without,
            true_flow_w_per_s: true_w_mid,
            height_m: m.height_m.ok(),
            true_height_m: truth.height_m(),
            corners_seen: m.landmarks_seen,
            points_tracked: m.points_tracked,
        });
        self.frames_with_target = if m.q_in_body.is_ok() {
            self.frames_with_target + 1
        } else {
            0
        };
        self.delayed.submit(
            now_ns,
            FrameFeatures {
                time_ns: stamp_ns,
                world_from_body: imu_state.world_from_body,
                centroid_q: m.q_in_body.ok(),
                flow_w_per_s: m.w_in_body_per_s.ok(),
                height_m: m.height_m.ok(),
            },
        );
    }

    pub(crate) fn measure(&mut self, now_ns: u64, imu: &mut ImuHistory) -> Option<LoopMeasurement> {
        self.delayed.measure(now_ns, imu)
    }
}

/// GPS-like fixes and the IMU's attitude → features (the paper's result C: `q` and `W` from the
/// position and velocity the autopilot estimates, with the target's position known).
pub(crate) struct SensorSource {
    gps: GpsSpec,
    schedule: RateSchedule,
    rng: ChaCha8Rng,
    delayed: DelayedFeatures,
    features: IdealMeasurement,
}

impl SensorSource {
    pub(crate) fn new(
        gps: GpsSpec,
        rng: ChaCha8Rng,
        delayed: DelayedFeatures,
        features: IdealMeasurement,
    ) -> Self {
        Self {
            schedule: RateSchedule::new(gps.rate_hz),
            gps,
            rng,
            delayed,
            features,
        }
    }

    pub(crate) fn on_physics_tick(&mut self, truth: &TruthSnapshot, imu: &ImuHistory) {
        if !self.schedule.poll(truth.time_ns) {
            return;
        }
        let mut noise =
            || -> Vector3<f64> { Vector3::from_fn(|_, _| StandardNormal.sample(&mut self.rng)) };
        let mut fix = *truth;
        fix.body.position_in_world_m += noise() * self.gps.position_noise_m;
        fix.body.velocity_in_world_mps += noise() * self.gps.velocity_noise_mps;
        let stamp_ns = truth
            .time_ns
            .saturating_add_signed(self.delayed.timing.imu_time_offset_ns);
        fix.body.world_from_body = imu.attitude_at(stamp_ns);
        let height = fix.height_m();
        if height <= 0.0 {
            return;
        }
        let m = self.features.measure(&fix);
        self.delayed.submit(
            truth.time_ns,
            FrameFeatures {
                time_ns: stamp_ns,
                world_from_body: fix.body.world_from_body,
                centroid_q: Some(m.centroid_q),
                flow_w_per_s: Some(m.flow_w_per_s),
                height_m: Some(height),
            },
        );
    }

    pub(crate) fn measure(&mut self, now_ns: u64, imu: &mut ImuHistory) -> Option<LoopMeasurement> {
        self.delayed.measure(now_ns, imu)
    }
}
