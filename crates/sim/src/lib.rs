//! The simulator around the flight stack: scenario files, the IMU, the measurement sources (ideal,
//! GPS-like sensors, the camera through the vision pipeline), the closed-loop landing run with its
//! flight phases, and its telemetry.
//!
//! Data flow of a run (see `ARCHITECTURE.md`): the deck motion, the quadrotor and the IMU are
//! integrated at the physics rate (1 kHz); the camera renders frames at its rate (30 fps) and the
//! vision pipeline measures them, each result held back by the processing latency; at the
//! outer-loop rate (150 Hz) the source gives the paper's features `{q, W, η}` (carried to the
//! control time on the IMU), the landing law turns them into an acceleration setpoint, and the
//! autopilot into thrust and attitude references; the attitude loop and rotors run at the physics
//! rate. One [`TelemetryRecord`] is kept per outer-loop tick and one [`FrameRecord`] per frame.
//!
//! Frames: world NED, body FRD, as in the algorithm crates. Time is an integer count of
//! nanoseconds since the start of the run, so schedules at different rates never drift.
//!
//! This crate is an adapter: it may read scenario text and write CSV, but the algorithms it
//! wires together (vehicle, vessel, ibvs) stay pure.

pub mod camera;
mod camera_config;
mod imu;
mod loop_config;
mod measurement;
mod overrides;
mod rng;
mod run;
mod scenario;
mod schedule;
mod sources;
mod summary;
mod telemetry;

pub use camera_config::{CameraSpec, RenderSpec};
pub use imu::{Imu, ImuSpec, Vibration};
pub use loop_config::{
    CameraPipelineSpec, Compensation, GpsSpec, HoldFrame, MeasurementTiming, MissionMode,
    MissionSpec, TargetLostPolicy,
};
pub use measurement::{IdealMeasurement, MeasurementSource, TruthSnapshot};
pub use overrides::apply_override;
pub use rng::{RngStream, stream_rng};
pub use run::{
    LandingOutcome, MissionEvents, RunResult, SimError, TouchdownReport, build_deck, run,
    scenario_convergence,
};
pub use scenario::{
    BUILT_IN_SCENARIOS, DEFAULT_SCENARIO_TOML, DeckSpec, InitialCondition, MeasurementSpec, Rates,
    Scenario, ScenarioError, TouchdownLimits, built_in_scenario,
};
pub use schedule::RateSchedule;
pub use sources::{FrameRecord, PipelineTimes};
pub use summary::{ErrorStats, FeatureErrors, RunSummary, VisionSummary};
pub use telemetry::{TelemetryRecord, write_trajectory_csv};
