//! `[measurement]`: which source feeds the flight stack (ideal features, GPS-like fixes or the
//! camera), its latency and clock offset, how the stack carries it to the control time, the
//! camera pipeline's settings and the rangefinder.
//!
//! ```toml
//! [measurement]
//! source = "camera"          # ideal | sensors | camera (frames at camera.rate_hz)
//! latency_ms = 30.0          # exposure → measurement available (camera, sensors)
//! latency_jitter_ms = 0.0    # plus a uniform random extra in [0, jitter]
//! imu_time_offset_ms = 0.0   # the frames' timestamps minus the IMU clock's
//! compensation = "imu"       # none | gyro | imu: carry it to the control time
//! flow_gate = true           # reject a W the carried flow cannot explain (camera, sensors)
//! estimator = "wls"          # wls | annulus (camera)
//! derotation = true          # subtract the gyro's rotation from the flow (camera)
//! points = 300               # flow points per frame (camera)
//! pyramid_levels = 3         # Lucas–Kanade pyramid levels (camera)
//! predict_tracks = true      # start each track where the gyro and the last W carry it (camera)
//! deck_normal = "attitude"   # attitude | image: η from the attitude (a level deck) or fused
//!                            # with the deck plane measured from the square's corners (camera)
//! flow_region = "annulus"   # annulus | deck: the flow's points from the paper's annulus, or
//!                            # from the deck around the detected target (camera, wls)
//! markers = false            # q and the height from the AprilTag markers when the red square
//!                            # is not whole in the view: down to contact (camera)
//! compare_without_derotation = false  # also measure W without derotation, for the summary
//! gps_hz = 10                # GPS fix rate (sensors)
//! gps_position_noise_m = 0.05
//! gps_velocity_noise_mps = 0.05
//! range_sensor = false       # a downward rangefinder gives the touchdown cut its height
//! range_noise_m = 0.01       # (camera, sensors)
//! ```

use serde::Deserialize;

use deckland_flight::{Compensation, Tracking};
use deckland_ibvs::FlowGate;
use deckland_vision::flow::FlowEstimator;
use deckland_vision::perception::{DeckNormalSource, PerceptionSettings};

use crate::scenario::error::{ScenarioError, check, invalid};
use crate::sensors::gps::GpsSpec;
use crate::sensors::latency::MeasurementTiming;

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum RawMeasurementSource {
    Ideal,
    Sensors,
    Camera,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
enum RawCompensation {
    None,
    Gyro,
    Imu,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
enum RawDeckNormal {
    Attitude,
    Image,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
enum RawFlowRegion {
    Annulus,
    Deck,
}

/// The flow's points stay this far inside the deck's edge (m): a tracking window there would
/// straddle the sea.
const DECK_FLOW_EDGE_MARGIN_M: f64 = 0.3;

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
enum RawEstimator {
    Wls,
    Annulus,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct RawMeasurement {
    pub(crate) source: RawMeasurementSource,
    pub(crate) centroid_noise_bound: f64,
    pub(crate) flow_noise_bound_per_s: f64,
    latency_ms: f64,
    latency_jitter_ms: f64,
    imu_time_offset_ms: f64,
    compensation: RawCompensation,
    flow_gate: bool,
    estimator: RawEstimator,
    derotation: bool,
    points: i64,
    pyramid_levels: i64,
    predict_tracks: bool,
    deck_normal: RawDeckNormal,
    flow_region: RawFlowRegion,
    markers: bool,
    compare_without_derotation: bool,
    gps_hz: i64,
    gps_position_noise_m: f64,
    gps_velocity_noise_mps: f64,
    range_sensor: bool,
    range_noise_m: f64,
}

impl Default for RawMeasurement {
    fn default() -> Self {
        let tracking = Tracking::default();
        let perception = PerceptionSettings::default();
        Self {
            source: RawMeasurementSource::Ideal,
            centroid_noise_bound: 0.0,
            flow_noise_bound_per_s: 0.0,
            // About what an onboard computer takes to run the pipeline on a 640×480 frame.
            latency_ms: 30.0,
            latency_jitter_ms: 0.0,
            imu_time_offset_ms: 0.0,
            compensation: match tracking.compensation {
                Compensation::None => RawCompensation::None,
                Compensation::Gyro => RawCompensation::Gyro,
                Compensation::Imu => RawCompensation::Imu,
            },
            flow_gate: tracking.flow_gate.is_some(),
            // The vision pipeline's defaults (reasons there).
            estimator: match perception.estimator {
                FlowEstimator::WeightedLeastSquares => RawEstimator::Wls,
                FlowEstimator::Annulus => RawEstimator::Annulus,
            },
            derotation: perception.derotate,
            points: perception.points as i64,
            pyramid_levels: perception.pyramid_levels as i64,
            predict_tracks: perception.predict_tracks,
            deck_normal: match perception.deck_normal {
                DeckNormalSource::Attitude => RawDeckNormal::Attitude,
                DeckNormalSource::Image { .. } => RawDeckNormal::Image,
            },
            flow_region: RawFlowRegion::Annulus,
            markers: perception.markers,
            compare_without_derotation: false,
            gps_hz: 10,
            // A consumer GNSS receiver with SBAS: a few centimetres of short-term noise.
            gps_position_noise_m: 0.05,
            gps_velocity_noise_mps: 0.05,
            range_sensor: false,
            // A small lidar rangefinder's centimetre.
            range_noise_m: 0.01,
        }
    }
}

/// The camera pipeline's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPipelineSpec {
    /// Frame rate (Hz).
    pub camera_hz: u64,
    /// The vision pipeline's settings (estimator, derotation, points, pyramid levels, track
    /// prediction, the target's size).
    pub perception: PerceptionSettings,
    /// Also measure `W` without derotation (reported in the summary only).
    pub compare_without_derotation: bool,
}

/// Which measurement source feeds the law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MeasurementSpec {
    /// Features computed from the true state, with optional bounded noise.
    Ideal {
        /// Bound on the norm of the noise added to `q`.
        centroid_noise_bound: f64,
        /// Bound on the norm of the noise added to `W` (1/s).
        flow_noise_bound_per_s: f64,
    },
    /// Features from GPS-like position and velocity fixes and the IMU's attitude (result C).
    Sensors {
        /// The receiver.
        gps: GpsSpec,
        /// Latency and the rangefinder.
        timing: MeasurementTiming,
        /// How the fixes are carried to the control time.
        tracking: Tracking,
    },
    /// Features from rendered frames through the vision pipeline (results D, E).
    Camera {
        /// The pipeline.
        pipeline: CameraPipelineSpec,
        /// Latency and the rangefinder.
        timing: MeasurementTiming,
        /// How the frames are carried to the control time.
        tracking: Tracking,
    },
}

impl MeasurementSpec {
    /// The name used in `summary.json`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Ideal { .. } => "ideal",
            Self::Sensors { .. } => "sensors",
            Self::Camera { .. } => "camera",
        }
    }
}

fn ms_to_ns(ms: f64) -> i64 {
    (ms * 1e6).round() as i64
}

/// Validates every key of the section, whichever source it chooses (a value the chosen source
/// does not use must still be valid), then builds the chosen source's spec.
pub(crate) fn validate(
    m: &RawMeasurement,
    camera_rate_hz: f64,
    square_side_m: f64,
    deck_size_m: nalgebra::Vector2<f64>,
    origin: &str,
) -> Result<MeasurementSpec, ScenarioError> {
    let centroid_noise_bound = check(
        origin,
        "measurement.centroid_noise_bound",
        m.centroid_noise_bound,
        0.0,
        10.0,
        "[0, 10]",
    )?;
    let flow_noise_bound_per_s = check(
        origin,
        "measurement.flow_noise_bound_per_s",
        m.flow_noise_bound_per_s,
        0.0,
        10.0,
        "[0, 10] 1/s",
    )?;
    let latency = check(
        origin,
        "measurement.latency_ms",
        m.latency_ms,
        0.0,
        2000.0,
        "[0, 2000] ms",
    )?;
    let jitter = check(
        origin,
        "measurement.latency_jitter_ms",
        m.latency_jitter_ms,
        0.0,
        2000.0,
        "[0, 2000] ms",
    )?;
    let offset = check(
        origin,
        "measurement.imu_time_offset_ms",
        m.imu_time_offset_ms,
        -500.0,
        500.0,
        "[−500, 500] ms",
    )?;
    let range_noise = check(
        origin,
        "measurement.range_noise_m",
        m.range_noise_m,
        0.0,
        10.0,
        "[0, 10] m",
    )?;
    if !(1..=1000).contains(&m.gps_hz) {
        return Err(invalid(
            origin,
            "measurement.gps_hz",
            m.gps_hz,
            "1 to 1000 Hz",
        ));
    }
    let gps = GpsSpec {
        rate_hz: m.gps_hz as u64,
        position_noise_m: check(
            origin,
            "measurement.gps_position_noise_m",
            m.gps_position_noise_m,
            0.0,
            100.0,
            "[0, 100] m",
        )?,
        velocity_noise_mps: check(
            origin,
            "measurement.gps_velocity_noise_mps",
            m.gps_velocity_noise_mps,
            0.0,
            100.0,
            "[0, 100] m/s",
        )?,
    };
    if !(1..=6).contains(&m.pyramid_levels) {
        return Err(invalid(
            origin,
            "measurement.pyramid_levels",
            m.pyramid_levels,
            "1 to 6",
        ));
    }
    if !(12..=5000).contains(&m.points) {
        return Err(invalid(
            origin,
            "measurement.points",
            m.points,
            "12 to 5000",
        ));
    }
    let timing = MeasurementTiming {
        range_noise_m: m.range_sensor.then_some(range_noise),
        latency_ns: ms_to_ns(latency) as u64,
        latency_jitter_ns: ms_to_ns(jitter) as u64,
        imu_time_offset_ns: ms_to_ns(offset),
    };
    let tracking = Tracking {
        compensation: match m.compensation {
            RawCompensation::None => Compensation::None,
            RawCompensation::Gyro => Compensation::Gyro,
            RawCompensation::Imu => Compensation::Imu,
        },
        flow_gate: m.flow_gate.then(FlowGate::default),
    };
    Ok(match m.source {
        RawMeasurementSource::Ideal => MeasurementSpec::Ideal {
            centroid_noise_bound,
            flow_noise_bound_per_s,
        },
        RawMeasurementSource::Sensors => MeasurementSpec::Sensors {
            gps,
            timing,
            tracking,
        },
        RawMeasurementSource::Camera => {
            // The frames are scheduled on the integer-nanosecond clock at a whole rate.
            if camera_rate_hz.fract() != 0.0 || camera_rate_hz < 1.0 {
                return Err(invalid(
                    origin,
                    "camera.rate_hz",
                    camera_rate_hz,
                    "a whole number of Hz (at least 1) when measurement.source = \"camera\"",
                ));
            }
            // The annulus integral needs the annulus: the deck's points go with least squares.
            if m.flow_region == RawFlowRegion::Deck && m.estimator == RawEstimator::Annulus {
                return Err(invalid(
                    origin,
                    "measurement.flow_region",
                    "\"deck\"",
                    "\"annulus\" with measurement.estimator = \"annulus\" (the deck's points need \"wls\")",
                ));
            }
            MeasurementSpec::Camera {
                pipeline: CameraPipelineSpec {
                    camera_hz: camera_rate_hz as u64,
                    perception: PerceptionSettings {
                        estimator: match m.estimator {
                            RawEstimator::Wls => FlowEstimator::WeightedLeastSquares,
                            RawEstimator::Annulus => FlowEstimator::Annulus,
                        },
                        derotate: m.derotation,
                        points: m.points as usize,
                        pyramid_levels: m.pyramid_levels as usize,
                        predict_tracks: m.predict_tracks,
                        square_side_m,
                        deck_normal: match m.deck_normal {
                            RawDeckNormal::Attitude => DeckNormalSource::Attitude,
                            RawDeckNormal::Image => DeckNormalSource::IMAGE,
                        },
                        deck_flow_radius_m: match m.flow_region {
                            RawFlowRegion::Annulus => None,
                            RawFlowRegion::Deck => Some(
                                (0.5 * deck_size_m.min() - DECK_FLOW_EDGE_MARGIN_M)
                                    .max(0.5 * square_side_m),
                            ),
                        },
                        markers: m.markers,
                        // Set from the camera's readout (`scenario::validate`).
                        readout_s: 0.0,
                    },
                    compare_without_derotation: m.compare_without_derotation,
                },
                timing,
                tracking,
            }
        }
    })
}
