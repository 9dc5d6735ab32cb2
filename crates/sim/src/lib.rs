//! The simulator around the flight stack: scenario files, the world (the deck moving with the
//! sea, the quadrotor and its autopilot), the vehicle's sensors (IMU, GPS-like fixes, the
//! camera rendered and measured in the loop, a rangefinder, latency), the closed loop that
//! steps them with `deckland-flight`'s stack, and its telemetry.
//!
//! Data flow (see `ARCHITECTURE.md`): [`Simulation::step`] advances one physics step (1 kHz):
//! the IMU feeds the stack's history, the source takes its fix or frame and hands over what has
//! waited out its latency, and at the outer-loop rate (150 Hz) the stack's tick turns the
//! autopilot's estimate and its features into a command that the autopilot flies. One
//! [`TelemetryRecord`] is kept per outer-loop tick and one [`FrameRecord`] per camera frame.
//!
//! Frames: world NED, body FRD, as in the algorithm crates. Time is an integer count of
//! nanoseconds since the start of the run, so schedules at different rates never drift.
//!
//! Around single runs: [`SweepGrid`] (grids of `--set` values) and [`campaign`] (Monte-Carlo
//! campaigns: randomised inputs, the runs table and its statistics).
//!
//! This crate is an adapter: it may read scenario text and write CSV, but the algorithms it
//! wires together (vehicle, vessel, vision, ibvs, flight) stay pure.

mod air;
pub mod camera;
pub mod campaign;
mod contact;
mod margin;
mod outcome;
mod records;
mod rng;
mod scenario;
mod schedule;
mod sensors;
mod simulation;
mod summary;
mod sweep;
mod truth;
mod world;

pub use contact::{
    ContactReport, SETTLE_S, SETTLE_TIMEOUT_S, SETTLED_RATE_RADPS, SETTLED_SPEED_MPS, TIP_OVER_DEG,
};
pub use margin::RunMargin;
pub use outcome::{LandingOutcome, RunResult, SimError, TouchdownReport};
pub use records::{EstimateRecord, TelemetryRecord, write_estimates_csv, write_trajectory_csv};
pub use rng::{RngStream, stream_rng};
pub use scenario::{
    AutoExposureSpec, BUILT_IN_SCENARIOS, CameraPipelineSpec, CameraSpec, DEFAULT_SCENARIO_TOML,
    DeckSpec, GlintSpec, InitialCondition, MeasurementSpec, Rates, RenderSpec, Scenario,
    ScenarioError, ScenarioSource, ShipSpec, TouchdownLimits, TouchdownSpec, WindSpec,
    apply_override, built_in_names, built_in_scenario,
};
pub use schedule::RateSchedule;
pub use sensors::gps::GpsSpec;
pub use sensors::imu::{Imu, ImuSpec, Vibration};
pub use sensors::latency::MeasurementTiming;
pub use sensors::{FrameRecord, PipelineTimes, RecordedFrame};
pub use simulation::{
    ControlTickInputs, RecordedImu, Simulation, flight_config, run, scenario_convergence,
};
pub use summary::{
    ErrorStats, EstimatorErrors, FeatureErrors, RunSummary, TheoremCheck, VisionSummary,
    summary_cells,
};
pub use sweep::{SweepError, SweepGrid, SweepPoint, describe_point};
pub use truth::TruthSnapshot;
pub use world::build_deck;
