//! The flight stack: what runs on the flight computer. Camera features, IMU samples, fixes and
//! rangefinder readings in; one command for the autopilot per control tick out.
//!
//! - [`FlightStack`] owns the mission phases (hover, land, track, target lost), the target-loss
//!   policies, the feature tracker with its flow gate and latency compensation, the touchdown cut
//!   (at a height, or on contact felt by the IMU: [`ContactDetector`]) and the landing law.
//! - [`ImuBuffer`] is the one IMU history: the attitude estimate at an instant and the mean gyro
//!   over an interval, the same for the simulator and for `perceive` on a recording.
//! - [`CameraFrontEnd`] runs the vision pipeline on a camera's frames with that history.
//!
//! The stack never sees the true state: the autopilot's estimate comes in as a
//! [`VehicleEstimate`] (the simulator passes the truth through it, so that estimation error has
//! one obvious place to enter).
//!
//! Frames: world NED, body FRD. Time: integer nanoseconds on the flight computer's (IMU's)
//! clock. Pure: no I/O, no clock, no printing.

mod at_sea;
mod camera;
mod command;
mod config;
mod deck;
mod disturbance;
mod error;
mod fix;
mod imu;
mod mission;
mod stack;
mod touchdown;

pub use at_sea::{CommitReason, Descent};
pub use camera::{CameraFrontEnd, MeasuredFrame};
pub use command::{Command, PositionReference, VehicleEstimate};
pub use config::{
    Commit, Compensation, FeatureInput, FlightConfig, HoldFrame, Law, MissionMode, MissionSpec,
    PAPER_CONTROL_HZ, SeaLaw, TargetLostPolicy, Tracking,
};
pub use deck::{DeckEstimatorConfig, DeckMotionEstimator, DeckVertical};
pub use disturbance::{DisturbanceObserver, DisturbanceObserverConfig};
pub use error::FlightError;
pub use fix::DeckFix;
pub use imu::ImuBuffer;
pub use mission::{LostTarget, MissionEvents, Phase};
pub use stack::FlightStack;
pub use touchdown::{ContactDetection, ContactDetector};
