//! The camera in the loop: frames rendered from the true pose at the camera's rate, measured by
//! the flight computer's camera front end once the IMU has reached their stamps, and delivered a
//! processing latency after their exposure. Each frame's measurement is kept beside the truth at
//! its exposure, for the summary; with recording on, the frames themselves are kept for
//! `land --frames`.
//!
//! Frames: world NED, body FRD; stamps on the IMU's clock (the exposure plus the configured
//! IMU–camera offset).

use std::collections::VecDeque;
use std::time::Instant;

use image::RgbImage;
use nalgebra::Vector3;
use rand::RngExt;
use rand::rngs::ChaCha8Rng;

use deckland_flight::{CameraFrontEnd, FlightStack, ImuBuffer};
use deckland_ibvs::FrameFeatures;
use deckland_vision::image::RgbImageRef;

use crate::camera::{AutoExposure, CameraView, Renderer, ViewTrack, mean_level};
use crate::schedule::RateSchedule;
use crate::sensors::MeasurementSource;
use crate::sensors::latency::LatencyQueue;
use crate::truth::TruthSnapshot;

/// One camera frame's measurement against the truth, for the summary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameRecord {
    /// Exposure time (s).
    pub time_s: f64,
    /// The frame's stamp on the IMU's clock (ns): its time for the pipeline.
    pub stamp_ns: u64,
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
    /// AprilTag markers decoded (looked for only when the square is not whole in the view).
    pub markers_seen: usize,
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

/// A frame as the loop rendered it, kept for a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedFrame {
    /// Frame number (from 0).
    pub index: u64,
    /// Exposure time (true time, ns).
    pub exposure_ns: u64,
    /// Its stamp on the IMU's clock (ns).
    pub stamp_ns: u64,
    /// The image.
    pub image: RgbImage,
}

/// A frame exposed but not yet read out: its last rows are still being exposed.
struct ExposingFrame {
    index: u64,
    exposure_ns: u64,
    stamp_ns: u64,
    truth: TruthSnapshot,
}

/// How the camera takes its frames beyond the renderer: the span of a frame's rows and
/// exposures, lost frames and the auto-exposure.
pub(crate) struct CameraBehaviour {
    /// How long before and after a frame's time its rows see (ns): half the readout and half
    /// the exposure.
    pub(crate) half_span_ns: u64,
    /// Each frame is lost with this probability, drawn from `drop_rng`.
    pub(crate) drop_probability: f64,
    pub(crate) drop_rng: ChaCha8Rng,
    pub(crate) auto_exposure: Option<AutoExposure>,
}

/// A rendered frame waiting for the IMU to reach its stamp (a camera clock ahead of the
/// IMU's).
struct WaitingFrame {
    index: u64,
    exposure_ns: u64,
    stamp_ns: u64,
    truth: TruthSnapshot,
    image: RgbImage,
}

/// The vision pipeline in the loop, and what it measured.
pub(crate) struct CameraPipeline {
    pub(crate) front_end: CameraFrontEnd,
    /// A second pipeline without derotation, for the comparison in the summary.
    pub(crate) without_derotation: Option<CameraFrontEnd>,
    pub(crate) queue: LatencyQueue<FrameFeatures>,
    /// The true flow at the previous measured frame.
    previous_true_flow: Option<Vector3<f64>>,
    landmarks_in_deck_m: Vec<Vector3<f64>>,
}

impl CameraPipeline {
    pub(crate) fn new(
        front_end: CameraFrontEnd,
        without_derotation: Option<CameraFrontEnd>,
        queue: LatencyQueue<FrameFeatures>,
        landmarks_in_deck_m: Vec<Vector3<f64>>,
    ) -> Self {
        Self {
            front_end,
            without_derotation,
            queue,
            previous_true_flow: None,
            landmarks_in_deck_m,
        }
    }
}

/// Rendered frames, measured (with a pipeline) and/or recorded.
pub(crate) struct CameraSource {
    renderer: Renderer,
    schedule: RateSchedule,
    imu_time_offset_ns: i64,
    behaviour: CameraBehaviour,
    /// The views of the last ticks, for frames whose rows or exposure span them.
    history: VecDeque<CameraView>,
    exposing: VecDeque<ExposingFrame>,
    pipeline: Option<CameraPipeline>,
    /// The image buffer of a frame already measured (no allocation per frame).
    spare: RgbImage,
    frame_index: u64,
    waiting: VecDeque<WaitingFrame>,
    frames: Vec<FrameRecord>,
    times: PipelineTimes,
    recording: Option<Vec<RecordedFrame>>,
}

impl CameraSource {
    /// A camera at `rate_hz` whose stamps run `imu_time_offset_ns` ahead of the IMU's clock;
    /// `pipeline` measures its frames (none: a camera that only records).
    pub(crate) fn new(
        renderer: Renderer,
        rate_hz: u64,
        imu_time_offset_ns: i64,
        behaviour: CameraBehaviour,
        pipeline: Option<CameraPipeline>,
        record: bool,
    ) -> Self {
        Self {
            renderer,
            schedule: RateSchedule::new(rate_hz),
            imu_time_offset_ns,
            behaviour,
            history: VecDeque::new(),
            exposing: VecDeque::new(),
            pipeline,
            spare: RgbImage::new(1, 1),
            frame_index: 0,
            waiting: VecDeque::new(),
            frames: Vec::new(),
            times: PipelineTimes::default(),
            recording: record.then(Vec::new),
        }
    }

    /// Measures a frame the IMU has reached, as the flight computer would: the attitude
    /// estimate at its stamp and the gyro over the interval since the previous frame.
    fn measure(&mut self, frame: &WaitingFrame, now_ns: u64, imu: &ImuBuffer) {
        let Some(pipeline) = self.pipeline.as_mut() else {
            return;
        };
        let rgb = RgbImageRef {
            width: frame.image.width() as usize,
            height: frame.image.height() as usize,
            pixels: frame.image.as_raw(),
        };
        let started = Instant::now();
        let measured = pipeline.front_end.measure(&rgb, frame.stamp_ns, imu);
        let without = pipeline
            .without_derotation
            .as_mut()
            .and_then(|p| p.measure(&rgb, frame.stamp_ns, imu).ok())
            .and_then(|m| m.measurement.w_in_body_per_s.ok());
        self.times.perception_s += started.elapsed().as_secs_f64();
        // The renderer and the pipeline share one camera model, so the frame always fits, and
        // the attitude estimate starts at the run's start.
        let Ok(measured) = measured else {
            return;
        };
        let Some(truth_now) = frame.truth.exact_features(&pipeline.landmarks_in_deck_m) else {
            return;
        };
        let true_w_mid = pipeline
            .previous_true_flow
            .map_or(truth_now.flow_w_per_s, |w| {
                0.5 * (w + truth_now.flow_w_per_s)
            });
        pipeline.previous_true_flow = Some(truth_now.flow_w_per_s);
        let m = &measured.measurement;
        self.frames.push(FrameRecord {
            time_s: frame.exposure_ns as f64 * 1e-9,
            stamp_ns: frame.stamp_ns,
            centroid_q: m.q_in_body.ok(),
            true_centroid_q: truth_now.centroid_q,
            flow_w_per_s: m.w_in_body_per_s.ok(),
            flow_w_without_derotation_per_s: without,
            true_flow_w_per_s: true_w_mid,
            height_m: m.height_m.ok(),
            true_height_m: frame.truth.height_m(),
            corners_seen: m.landmarks_seen,
            markers_seen: m.markers_seen,
            points_tracked: m.points_tracked,
        });
        pipeline
            .queue
            .submit(frame.exposure_ns, now_ns, measured.features);
    }
}

impl MeasurementSource for CameraSource {
    /// Takes a frame if one is due, and measures the frames whose stamps the IMU has reached.
    fn sense(&mut self, truth: &TruthSnapshot, imu: &ImuBuffer) {
        let now_ns = truth.time_ns;
        let view = CameraView {
            world_from_body: truth.body.world_from_body,
            body_position_in_world_m: truth.body.position_in_world_m,
            deck_position_in_world_m: truth.deck.position_in_world_m,
            world_from_deck: truth.deck.world_from_deck,
            time_s: now_ns as f64 * 1e-9,
        };
        let half_span_ns = self.behaviour.half_span_ns;
        if half_span_ns > 0 {
            // Keep the views a frame's rows may still need (a frame is read out `half_span`
            // after its time, and its first rows saw `half_span` before it).
            self.history.push_back(view);
            while self
                .history
                .get(1)
                .is_some_and(|v| v.time_s * 1e9 < now_ns as f64 - 2.0 * half_span_ns as f64 - 2e6)
            {
                self.history.pop_front();
            }
        }
        // A camera clock behind the IMU's starts once its timestamps reach the run's start.
        let stamp = now_ns.checked_add_signed(self.imu_time_offset_ns);
        if self.schedule.poll(now_ns)
            && let Some(stamp_ns) = stamp
        {
            let dropped = self.behaviour.drop_probability > 0.0
                && self.behaviour.drop_rng.random::<f64>() < self.behaviour.drop_probability;
            if !dropped {
                self.exposing.push_back(ExposingFrame {
                    index: self.frame_index,
                    exposure_ns: now_ns,
                    stamp_ns,
                    truth: *truth,
                });
            }
            self.frame_index += 1;
        }
        // Frames whose last row has been read out are rendered.
        while self
            .exposing
            .front()
            .is_some_and(|frame| frame.exposure_ns + half_span_ns <= now_ns)
        {
            let Some(frame) = self.exposing.pop_front() else {
                break;
            };
            let track = if half_span_ns > 0 {
                ViewTrack::new(self.history.iter().copied().collect())
            } else {
                ViewTrack::still(view)
            };
            let gain = self.behaviour.auto_exposure.map_or(1.0, |ae| ae.gain());
            let started = Instant::now();
            let mut image = std::mem::replace(&mut self.spare, RgbImage::new(0, 0));
            self.renderer.render_frame(
                &track,
                frame.exposure_ns as f64 * 1e-9,
                frame.index,
                gain,
                &mut image,
            );
            if let Some(ae) = self.behaviour.auto_exposure.as_mut() {
                ae.meter(mean_level(&image));
            }
            self.times.render_s += started.elapsed().as_secs_f64();
            self.waiting.push_back(WaitingFrame {
                index: frame.index,
                exposure_ns: frame.exposure_ns,
                stamp_ns: frame.stamp_ns,
                truth: frame.truth,
                image,
            });
        }
        while self
            .waiting
            .front()
            .is_some_and(|frame| frame.stamp_ns <= now_ns)
        {
            let Some(frame) = self.waiting.pop_front() else {
                break;
            };
            self.measure(&frame, now_ns, imu);
            match self.recording.as_mut() {
                Some(recording) => recording.push(RecordedFrame {
                    index: frame.index,
                    exposure_ns: frame.exposure_ns,
                    stamp_ns: frame.stamp_ns,
                    image: frame.image,
                }),
                None => self.spare = frame.image,
            }
        }
    }

    fn take_recorded_frames(&mut self) -> Vec<RecordedFrame> {
        self.recording
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    fn take_frame_records(&mut self) -> (Vec<FrameRecord>, PipelineTimes) {
        (std::mem::take(&mut self.frames), self.times)
    }

    fn deliver(&mut self, now_ns: u64, stack: &mut FlightStack) {
        let Some(pipeline) = self.pipeline.as_mut() else {
            return;
        };
        while let Some((arrived_ns, features)) = pipeline.queue.pop_arrived(now_ns) {
            stack.on_frame(arrived_ns, &features);
        }
    }
}
