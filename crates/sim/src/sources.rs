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

use deckland_ibvs::{
    FeatureTracker, FlowVerdict, FrameFeatures, InertialSample, VisualMeasurement,
};
use deckland_vision::camera::CameraMount;
use deckland_vision::image::RgbImageRef;
use deckland_vision::perception::{ImuState, Perception, PerceptionConfig};

use crate::camera::{CameraView, Renderer};
use crate::loop_config::{CameraPipelineSpec, Compensation, GpsSpec, MeasurementTiming};
use crate::measurement::{IdealMeasurement, MeasurementSource, TruthSnapshot};
use crate::schedule::RateSchedule;

/// The IMU samples of the last few seconds, with the attitude estimate at each.
#[derive(Debug)]
pub(crate) struct ImuHistory {
    samples: VecDeque<InertialSample>,
    attitudes: VecDeque<UnitQuaternion<f64>>,
    keep_ns: u64,
}

impl ImuHistory {
    /// A history long enough for `timing` with frames `frame_interval_ns` apart: the tracker
    /// carries a frame from the previous one's stamp to the control time, up to the latency,
    /// its jitter, the clock offset and two frame intervals back.
    pub(crate) fn for_timing(timing: Option<&MeasurementTiming>, frame_interval_ns: u64) -> Self {
        let reach = timing.map_or(0, |t| {
            t.latency_ns + t.latency_jitter_ns + t.imu_time_offset_ns.unsigned_abs()
        });
        Self {
            samples: VecDeque::new(),
            attitudes: VecDeque::new(),
            keep_ns: reach + 2 * frame_interval_ns + 1_000_000_000,
        }
    }

    pub(crate) fn push(&mut self, sample: InertialSample, attitude: UnitQuaternion<f64>) {
        while self
            .samples
            .front()
            .is_some_and(|s| s.time_ns + self.keep_ns < sample.time_ns)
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
    /// Delivered frames in a row that measured `q`.
    frames_with_target: u32,
    /// When the newest frame that measured `q` was delivered (ns).
    centroid_delivered_ns: Option<u64>,
    /// Measured flows the tracker's gate rejected.
    flow_rejected_count: u32,
}

impl DelayedFeatures {
    pub(crate) fn new(timing: MeasurementTiming, latency_rng: ChaCha8Rng) -> Self {
        Self {
            timing,
            latency_rng,
            pending: VecDeque::new(),
            tracker: FeatureTracker::new(timing.compensation == Compensation::Imu)
                .with_flow_gate(timing.flow_gate),
            last_available_ns: 0,
            frames_with_target: 0,
            centroid_delivered_ns: None,
            flow_rejected_count: 0,
        }
    }

    /// Measured flows the tracker's gate has rejected so far.
    pub(crate) fn flow_rejected_count(&self) -> u32 {
        self.flow_rejected_count
    }

    /// Delivered frames in a row that measured `q`: what the flight computer has seen so far.
    pub(crate) fn frames_with_target(&self) -> u32 {
        self.frames_with_target
    }

    /// Queues features taken at `exposure_ns` (true time), processed at `processed_ns`. They
    /// arrive a latency after the exposure, never before they were processed, and in order: a
    /// frame never overtakes the one before it.
    fn submit(&mut self, exposure_ns: u64, processed_ns: u64, mut features: FrameFeatures) {
        let jitter = if self.timing.latency_jitter_ns > 0 {
            self.latency_rng
                .random_range(0..=self.timing.latency_jitter_ns)
        } else {
            0
        };
        let available = (exposure_ns + self.timing.latency_ns + jitter)
            .max(processed_ns)
            .max(self.last_available_ns);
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
            if self.tracker.update(&features, imu.samples()) == FlowVerdict::Rejected {
                self.flow_rejected_count += 1;
            }
            if features.centroid_q.is_some() {
                self.frames_with_target += 1;
                self.centroid_delivered_ns = Some(available);
            } else {
                self.frames_with_target = 0;
            }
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
            centroid_delivered_ns: self.centroid_delivered_ns.unwrap_or(now_ns),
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
    /// When the newest frame that measured `q` reached the outer loop (ns): how long the target
    /// has been out of sight is counted from there, not from its exposure, so that latency alone
    /// never reads as a loss.
    pub(crate) centroid_delivered_ns: u64,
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
    /// Rendered frames waiting for the IMU to reach their stamp (a camera clock ahead of the
    /// IMU's): exposure, stamp, the truth at the exposure, and the image.
    waiting: VecDeque<(u64, u64, TruthSnapshot, RgbImage)>,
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
        config.predict_tracks = pipeline.predict_tracks;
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
            waiting: VecDeque::new(),
        }
    }

    /// Delivered frames in a row that measured `q`.
    pub(crate) fn frames_with_target(&self) -> u32 {
        self.delayed.frames_with_target()
    }

    /// Measured flows the tracker's gate has rejected so far.
    pub(crate) fn flow_rejected_count(&self) -> u32 {
        self.delayed.flow_rejected_count()
    }

    /// Takes a frame if one is due at `truth.time_ns`, and measures the frames whose stamps the
    /// IMU has reached.
    pub(crate) fn on_physics_tick(&mut self, truth: &TruthSnapshot, imu: &ImuHistory) {
        let now_ns = truth.time_ns;
        // A camera clock behind the IMU's starts once its timestamps reach the run's start.
        let stamp = now_ns.checked_add_signed(self.delayed.timing.imu_time_offset_ns);
        if self.schedule.poll(now_ns)
            && let Some(stamp_ns) = stamp
        {
            let view = CameraView {
                world_from_body: truth.body.world_from_body,
                body_position_in_world_m: truth.body.position_in_world_m,
                deck_position_in_world_m: truth.deck.position_in_world_m,
                world_from_deck: truth.deck.world_from_deck,
                time_s: now_ns as f64 * 1e-9,
            };
            let started = Instant::now();
            // Reuse the image of a frame already measured (no allocation per frame).
            let mut image = std::mem::replace(&mut self.frame, RgbImage::new(0, 0));
            self.renderer
                .render_rgb_parallel(&view, self.frame_index, &mut image);
            self.times.render_s += started.elapsed().as_secs_f64();
            self.frame_index += 1;
            self.waiting.push_back((now_ns, stamp_ns, *truth, image));
        }
        while self
            .waiting
            .front()
            .is_some_and(|&(_, stamp_ns, _, _)| stamp_ns <= now_ns)
        {
            let Some((exposure_ns, stamp_ns, at_exposure, image)) = self.waiting.pop_front() else {
                break;
            };
            self.measure_frame(exposure_ns, stamp_ns, &at_exposure, &image, now_ns, imu);
            self.frame = image;
        }
    }

    /// Runs the vision pipeline on one frame, as the flight computer would once the IMU has
    /// reached the frame's stamp: the attitude estimate there and the gyro over the interval
    /// since the previous frame, both on the IMU's clock.
    fn measure_frame(
        &mut self,
        exposure_ns: u64,
        stamp_ns: u64,
        truth: &TruthSnapshot,
        image: &RgbImage,
        now_ns: u64,
        imu: &ImuHistory,
    ) {
        let previous_stamp_ns = self.previous.map(|(t, _)| t);
        let imu_state = ImuState {
            world_from_body: imu.attitude_at(stamp_ns),
            gyro_mean_in_body_radps: imu.mean_gyro(previous_stamp_ns.unwrap_or(0), stamp_ns),
        };
        let rgb = RgbImageRef {
            width: image.width() as usize,
            height: image.height() as usize,
            pixels: image.as_raw(),
        };
        let t_s = stamp_ns as f64 * 1e-9;
        let started = Instant::now();
        let measured = self.perception.process(&rgb, t_s, &imu_state);
        let without = self
            .without_derotation
            .as_mut()
            .and_then(|p| p.process(&rgb, t_s, &imu_state).ok())
            .and_then(|m| m.w_in_body_per_s.ok());
        self.times.perception_s += started.elapsed().as_secs_f64();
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
            time_s: exposure_ns as f64 * 1e-9,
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
        self.delayed.submit(
            exposure_ns,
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

    /// Delivered fixes in a row (all of them: a fix always measures `q`).
    pub(crate) fn frames_with_target(&self) -> u32 {
        self.delayed.frames_with_target()
    }

    /// Fixes whose flow the tracker's gate rejected so far.
    pub(crate) fn flow_rejected_count(&self) -> u32 {
        self.delayed.flow_rejected_count()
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
