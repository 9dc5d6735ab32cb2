//! Scenario files: TOML, parsed into raw serde structs (unknown keys rejected), then validated
//! into a [`Scenario`] whose every value is in range. One module per TOML section holds its raw
//! struct, its validation and its validated type (`sections`); `error` has the error type and
//! the checks, `builtin` the shipped scenarios, `resolve` finding a scenario by file or name,
//! `overrides` the `--set KEY=VALUE` edits.
//!
//! Every section and key is optional except `name`; what is left out takes the built-in default,
//! whose reasons are documented beside the default in the crate that owns it. Keys carry their
//! units (`height_m`, `period_s`, `yaw_deg`). Error messages name the key, the value and the
//! allowed range; syntax errors give the line and column.

mod builtin;
mod error;
mod overrides;
mod resolve;
pub(crate) mod sections;

use nalgebra::Vector3;
use serde::Deserialize;

use deckland_flight::MissionSpec;
use deckland_ibvs::LandingGains;
use deckland_vehicle::{Actuation, AutopilotParams, QuadrotorParams};
use deckland_vision::target::TargetLayout;

pub use builtin::{BUILT_IN_SCENARIOS, DEFAULT_SCENARIO_TOML, built_in_scenario};
pub use error::ScenarioError;
use error::{check, invalid};
pub use overrides::apply_override;
pub use resolve::{ScenarioSource, built_in_names};
pub use sections::camera::{AutoExposureSpec, CameraSpec};
pub use sections::deck::{DeckSpec, ShipSpec};
pub use sections::initial::InitialCondition;
pub use sections::measurement::{CameraPipelineSpec, MeasurementSpec};
pub use sections::rates::Rates;
pub use sections::render::{GlintSpec, RenderSpec};
pub use sections::touchdown::{TouchdownLimits, TouchdownSpec};
pub use sections::wind::WindSpec;

use crate::sensors::imu::ImuSpec;
use error::{field_error, syntax_error};
use sections::autopilot::RawAutopilot;
use sections::camera::RawCamera;
use sections::controller::RawController;
use sections::deck::RawDeck;
use sections::disturbance::RawDisturbance;
use sections::imu::RawImu;
use sections::initial::RawInitial;
use sections::measurement::RawMeasurement;
use sections::mission::RawMission;
use sections::rates::RawRates;
use sections::render::RawRender;
use sections::target::RawTarget;
use sections::touchdown::RawTouchdown;
use sections::vehicle::RawVehicle;
use sections::wind::RawWind;

/// Most outer-loop ticks a run may have: 5 million records are about 1.5 GB.
const MAX_OUTER_LOOP_TICKS: f64 = 5e6;

// ---------------------------------------------------------------------------------------------
// Raw file layout

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default = "default_seed")]
    seed: u64,
    #[serde(default = "default_duration_s")]
    duration_s: f64,
    #[serde(default)]
    initial: RawInitial,
    #[serde(default)]
    deck: RawDeck,
    #[serde(default)]
    target: RawTarget,
    #[serde(default)]
    controller: RawController,
    #[serde(default)]
    touchdown: RawTouchdown,
    #[serde(default)]
    measurement: RawMeasurement,
    #[serde(default)]
    vehicle: RawVehicle,
    #[serde(default)]
    autopilot: RawAutopilot,
    #[serde(default)]
    disturbance: RawDisturbance,
    #[serde(default)]
    rates: RawRates,
    #[serde(default)]
    camera: RawCamera,
    #[serde(default)]
    render: RawRender,
    #[serde(default)]
    imu: RawImu,
    #[serde(default)]
    mission: RawMission,
    wind: Option<RawWind>,
}

fn default_seed() -> u64 {
    1
}

fn default_duration_s() -> f64 {
    // Long enough for a landing from 15 m at w_d = 0.1 /s (ln(15/0.4)/0.1 ≈ 36 s) plus approach.
    60.0
}

// ---------------------------------------------------------------------------------------------
// Validated scenario

/// A validated scenario.
/// A validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Short name; names the default output directory.
    pub name: String,
    /// What the scenario is for.
    pub description: String,
    /// Seed of every random stream.
    pub seed: u64,
    /// Longest simulated time (s); a run that has not touched down by then reports `landed: false`.
    pub duration_s: f64,
    /// Start state.
    pub initial: InitialCondition,
    /// Deck motion.
    pub deck: DeckSpec,
    /// The ship's heading (rad, from north toward east): the deck frame's x axis (toward the
    /// bow) points this way, and the target and deck are laid out in that frame.
    pub deck_heading_rad: f64,
    /// The landing target: the red square whose corners are the landmarks, its markers and the
    /// deck's extent.
    pub target: TargetLayout,
    /// Landing-law gains.
    pub gains: LandingGains,
    /// Which law flies (`controller.law`), with its estimators.
    pub law: deckland_flight::Law,
    /// Height at which the motors are cut (m), when the cut is at a height.
    pub d_cut_m: f64,
    /// When the motors are cut, and what counts as a hard contact.
    pub touchdown: TouchdownSpec,
    /// Soft-landing bounds.
    pub limits: TouchdownLimits,
    /// Measurement source.
    pub measurement: MeasurementSpec,
    /// The IMU.
    pub imu: ImuSpec,
    /// The flight's phases and target-loss policy.
    pub mission: MissionSpec,
    /// How commands reach the body.
    pub actuation: Actuation,
    /// Vehicle parameters.
    pub vehicle: QuadrotorParams,
    /// Inner-loop parameters.
    pub autopilot: AutopilotParams,
    /// Constant disturbance force `μ_w` on the vehicle (NED, N).
    pub disturbance_force_in_world_n: Vector3<f64>,
    /// The wind (`None`: still air).
    pub wind: Option<WindSpec>,
    /// Loop rates.
    pub rates: Rates,
    /// The downward camera.
    pub camera: CameraSpec,
    /// How camera frames are drawn.
    pub render: RenderSpec,
}

impl Scenario {
    /// Parses and validates scenario text, then applies `--set KEY=VALUE` overrides before
    /// validation. `origin` names the text in error messages (a path, usually).
    pub fn from_toml(
        text: &str,
        origin: &str,
        overrides: &[String],
    ) -> Result<Self, ScenarioError> {
        Self::from_toml_in(text, origin, None, overrides)
    }

    /// As [`Scenario::from_toml`], with files the scenario names (a camera calibration)
    /// resolved relative to `base_dir` (the scenario file's directory) instead of the working
    /// directory.
    pub fn from_toml_in(
        text: &str,
        origin: &str,
        base_dir: Option<&std::path::Path>,
        overrides: &[String],
    ) -> Result<Self, ScenarioError> {
        let mut table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| syntax_error(text, origin, &e))?;
        for assignment in overrides {
            apply_override(&mut table, assignment)?;
        }
        let raw: RawScenario =
            serde_path_to_error::deserialize(table).map_err(|e| field_error(origin, &e))?;
        validate(raw, origin, base_dir)
    }

    /// The built-in default scenario.
    pub fn default_scenario() -> Result<Self, ScenarioError> {
        Self::from_toml(DEFAULT_SCENARIO_TOML, "built-in default scenario", &[])
    }
}

/// Validates each section, in the file's order, then what spans sections.
fn validate(
    raw: RawScenario,
    origin: &str,
    base_dir: Option<&std::path::Path>,
) -> Result<Scenario, ScenarioError> {
    if raw.name.trim().is_empty()
        || raw.name.starts_with('.')
        || !raw
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
    {
        return Err(invalid(
            origin,
            "name",
            format!("{:?}", raw.name),
            "a name of letters, digits, '-', '_' and '.' that does not start with '.' (it names the output directory)",
        ));
    }
    let duration_s = check(
        origin,
        "duration_s",
        raw.duration_s,
        0.01,
        7200.0,
        "[0.01, 7200] s",
    )?;
    let initial = sections::initial::validate(&raw.initial, origin)?;
    let deck = sections::deck::validate(&raw.deck, origin, base_dir)?;
    let deck_heading_rad = sections::deck::heading_rad(&raw.deck, origin)?;
    let target = sections::target::validate(&raw.target, origin)?;
    let (gains, law) = sections::controller::validate(&raw.controller, origin)?;
    let (d_cut_m, touchdown, limits) =
        sections::touchdown::validate(&raw.touchdown, initial.height_m, origin)?;
    let imu = sections::imu::validate(&raw.imu, origin)?;
    let mission = sections::mission::validate(&raw.mission, origin)?;
    let (actuation, vehicle) = sections::vehicle::validate(&raw.vehicle, origin)?;
    let autopilot = sections::autopilot::validate(&raw.autopilot, &vehicle, origin)?;
    let disturbance_force_in_world_n = sections::disturbance::validate(&raw.disturbance, origin)?;
    let wind =
        sections::wind::validate(raw.wind.as_ref(), matches!(deck, DeckSpec::Ship(_)), origin)?;
    if wind.is_some() && vehicle.drag.is_none() {
        return Err(invalid(
            origin,
            "vehicle.drag",
            "\"none\"",
            "\"iris\" when there is a [wind] (the wind acts on the vehicle through its drag)",
        ));
    }
    let rates = sections::rates::validate(&raw.rates, origin)?;
    // The run keeps one telemetry record (≈ 300 bytes) per outer-loop tick in memory.
    let ticks = duration_s * rates.control_hz as f64;
    if ticks > MAX_OUTER_LOOP_TICKS {
        return Err(invalid(
            origin,
            "duration_s",
            duration_s,
            format!(
                "short enough that duration_s × rates.control_hz ({ticks:.0} ticks) stays within {MAX_OUTER_LOOP_TICKS:.0}, as every tick is kept in memory"
            ),
        ));
    }

    let camera = sections::camera::validate(&raw.camera, origin, base_dir)?;
    let mut measurement = sections::measurement::validate(
        &raw.measurement,
        camera.rate_hz,
        target.square_side_m,
        target.deck_size_m,
        origin,
    )?;
    // The pipeline knows its camera's rolling shutter, as a calibration file tells `perceive`.
    if let MeasurementSpec::Camera { pipeline, .. } = &mut measurement {
        pipeline.perception.readout_s = camera.readout_s;
    }
    // Ideal actuators set the attitude outright each outer-loop tick: the body has no rates for
    // an IMU to measure, so the gyro (derotation, propagation) would read zero.
    if actuation == Actuation::IdealForce && !matches!(measurement, MeasurementSpec::Ideal { .. }) {
        return Err(invalid(
            origin,
            "vehicle.actuators",
            "\"ideal\"",
            format!(
                "\"rotors\" when measurement.source = \"{}\" (ideal actuators have no body rates for the IMU)",
                measurement.name()
            ),
        ));
    }
    let render = sections::render::validate(&raw.render, origin)?;
    // The deck texture is baked at render.deck_texel_m: bound its size (16384² texels, 1 GB).
    let texels_along = target.deck_size_m.max() / render.deck_texel_m;
    if texels_along > 16384.0 {
        return Err(invalid(
            origin,
            "render.deck_texel_m",
            render.deck_texel_m,
            format!(
                "large enough that the deck ({} m) is at most 16384 texels across",
                target.deck_size_m.max()
            ),
        ));
    }

    Ok(Scenario {
        name: raw.name,
        description: raw.description,
        seed: raw.seed,
        duration_s,
        initial,
        deck,
        deck_heading_rad,
        target,
        gains,
        law,
        d_cut_m,
        touchdown,
        limits,
        measurement,
        imu,
        mission,
        actuation,
        vehicle,
        autopilot,
        disturbance_force_in_world_n,
        wind,
        rates,
        camera,
        render,
    })
}
