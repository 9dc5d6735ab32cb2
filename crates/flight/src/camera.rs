//! The camera front end: the vision pipeline on one camera's frames, fed from the flight
//! computer's IMU history. The simulator's camera source and `deckland perceive` on a recording
//! both measure frames through it, so the same frames and IMU give the same features.
//!
//! For a frame stamped `t` (on the IMU's clock): the attitude estimate at `t`, the gyro's mean
//! over the interval since the previous measured frame's stamp (the frame's own instant for the
//! first), and `η` from the attitude and the deck's normal in world axes.

use nalgebra::Vector3;

use deckland_core::{Nanos, deck_normal_in_body};
use deckland_ibvs::FrameFeatures;
use deckland_vision::camera::{CameraModel, CameraMount};
use deckland_vision::image::RgbImageRef;
use deckland_vision::perception::{FrameContext, FrameMeasurement, Perception, PerceptionConfig};

use crate::error::FlightError;
use crate::imu::ImuBuffer;

/// One measured frame: the pipeline's result, the features for the stack, and what the IMU gave
/// the pipeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredFrame {
    /// The vision pipeline's measurement.
    pub measurement: FrameMeasurement,
    /// What the flight stack takes from it.
    pub features: FrameFeatures,
    /// The gyro and `η` the pipeline used.
    pub context: FrameContext,
}

/// The vision pipeline of one camera, with the previous frame's stamp.
pub struct CameraFrontEnd {
    perception: Perception,
    deck_normal_in_world: Vector3<f64>,
    previous_stamp_ns: Option<Nanos>,
}

impl CameraFrontEnd {
    /// A front end for `camera` on `mount`, over a deck whose normal in world axes is
    /// `deck_normal_in_world` (NED down for a level deck).
    pub fn new(
        camera: CameraModel,
        mount: CameraMount,
        config: PerceptionConfig,
        deck_normal_in_world: Vector3<f64>,
    ) -> Self {
        Self {
            perception: Perception::new(camera, mount, config),
            deck_normal_in_world,
            previous_stamp_ns: None,
        }
    }

    /// The pipeline (its configuration, the last frame's tracks).
    pub fn perception(&self) -> &Perception {
        &self.perception
    }

    /// Forgets the previous frame (after a gap or a corrupt frame): the next frame has no flow.
    pub fn reset(&mut self) {
        self.perception.reset();
        self.previous_stamp_ns = None;
    }

    /// Measures a frame stamped `stamp_ns`, with `imu` holding the samples up to at least the
    /// stamp.
    pub fn measure(
        &mut self,
        frame: &RgbImageRef,
        stamp_ns: Nanos,
        imu: &ImuBuffer,
    ) -> Result<MeasuredFrame, FlightError> {
        let world_from_body = imu
            .attitude_at(stamp_ns)
            .ok_or(FlightError::NoAttitude { time_ns: stamp_ns })?;
        // A rolling shutter's rows span half its readout either side of the stamp.
        let half_readout_ns = (0.5 * self.perception.config().readout_s * 1e9).round() as Nanos;
        let context = FrameContext {
            gyro_mean_in_body_radps: imu
                .mean_gyro(self.previous_stamp_ns.unwrap_or(stamp_ns), stamp_ns),
            // Used only with a rolling shutter.
            gyro_over_readout_in_body_radps: if half_readout_ns > 0 {
                imu.mean_gyro(
                    stamp_ns.saturating_sub(half_readout_ns),
                    stamp_ns + half_readout_ns,
                )
            } else {
                Vector3::zeros()
            },
            deck_normal_in_body: deck_normal_in_body(&world_from_body, &self.deck_normal_in_world),
        };
        // The pipeline's time in seconds, as the loop has always computed it (× 1e-9, which
        // rounds differently from ÷ 1e9 for some stamps).
        let t_s = stamp_ns as f64 * 1e-9;
        let measurement = self.perception.process(frame, t_s, &context)?;
        self.previous_stamp_ns = Some(stamp_ns);
        Ok(MeasuredFrame {
            measurement,
            features: FrameFeatures {
                time_ns: stamp_ns,
                world_from_body,
                centroid_q: measurement.q_in_body.ok(),
                flow_w_per_s: measurement.w_in_body_per_s.ok(),
                height_m: measurement.height_m.ok(),
                deck_normal_in_body: measurement.image_plane.map(|_| measurement.eta_in_body),
            },
            context,
        })
    }
}
