//! The closed-loop landing run.
//!
//! Each physics step (1 kHz by default): if an outer-loop tick is due, read the deck and the
//! vehicle, measure `{q, W, η}`, check the touchdown cut, run the landing law and turn its
//! output into thrust and attitude references; then run the attitude loop and advance the
//! rotors and rigid body one RK4 step. The deck is read only at outer-loop ticks, so the
//! collision check (true height ≤ 0) is sampled at that rate too.
//!
//! Touchdown is the instant the motors are cut (`d ≤ d_cut`): the touchdown figures are the
//! relative velocity and lateral error at that instant. The drop of the last `d_cut` onto the
//! landing gear is not simulated.

use nalgebra::{UnitQuaternion, Vector3};

use deckland_ibvs::{
    ConvergenceCheck, DisturbanceBound, LandingController, TouchdownCut, VisualMeasurement,
    convergence_condition,
};
use deckland_vehicle::{
    Actuation, AttitudeThrustSetpoint, Autopilot, BodyWrench, Heading, Quadrotor, RigidBodyState,
    zyx_euler,
};
use deckland_vessel::{DeckMotion, IrregularSea, VelocityProfile};

use crate::measurement::{IdealMeasurement, MeasurementSource, TruthSnapshot};
use crate::rng::{RngStream, stream_rng};
use crate::scenario::{DeckSpec, MeasurementSpec, Scenario};
use crate::schedule::RateSchedule;
use crate::telemetry::TelemetryRecord;

/// A run could not be set up (the scenario passed validation, so this means an inconsistency
/// the validation missed).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The vehicle or autopilot rejected its parameters.
    #[error("vehicle: {0}")]
    Vehicle(#[from] deckland_vehicle::VehicleError),
    /// The deck motion rejected its parameters.
    #[error("deck: {0}")]
    Vessel(#[from] deckland_vessel::VesselError),
    /// The landing law rejected its gains.
    #[error("controller: {0}")]
    Ibvs(#[from] deckland_ibvs::IbvsError),
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LandingOutcome {
    /// The motors were cut at `d ≤ d_cut`.
    Touchdown,
    /// The true height reached zero before the cut.
    Collision,
    /// Neither happened within the scenario's duration.
    Timeout,
    /// The state stopped being finite (a numerical blow-up, e.g. an unstable gain set).
    Diverged,
}

impl LandingOutcome {
    /// The name used in `summary.json`.
    pub fn as_str(self) -> &'static str {
        match self {
            LandingOutcome::Touchdown => "touchdown",
            LandingOutcome::Collision => "collision",
            LandingOutcome::Timeout => "timeout",
            LandingOutcome::Diverged => "diverged",
        }
    }
}

/// The vehicle relative to the deck at the instant the motors were cut.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TouchdownReport {
    /// Time of the cut (s).
    pub time_s: f64,
    /// True height at the cut (m).
    pub height_m: f64,
    /// Relative vertical speed toward the deck (m/s, positive closing).
    pub vertical_speed_mps: f64,
    /// Relative horizontal speed (m/s).
    pub horizontal_speed_mps: f64,
    /// Horizontal distance from the target centre (m).
    pub lateral_error_m: f64,
}

/// Everything a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    /// How it ended.
    pub outcome: LandingOutcome,
    /// Touchdown figures, when the motors were cut.
    pub touchdown: Option<TouchdownReport>,
    /// Whether the touchdown met the scenario's limits (false without a touchdown).
    pub within_limits: bool,
    /// Smallest true height seen at an outer-loop tick up to the cut (m).
    pub min_height_before_touchdown_m: f64,
    /// The convergence condition evaluated for this scenario.
    pub convergence: ConvergenceCheck,
    /// Simulated time (s).
    pub simulated_time_s: f64,
    /// One record per outer-loop tick.
    pub records: Vec<TelemetryRecord>,
}

impl RunResult {
    /// True when the run reached touchdown.
    pub fn landed(&self) -> bool {
        self.outcome == LandingOutcome::Touchdown
    }
}

/// The deck motion a scenario describes (an irregular sea draws its waves from the seed).
pub fn build_deck(scenario: &Scenario) -> Result<Box<dyn DeckMotion>, SimError> {
    let heading = scenario.deck_heading_rad;
    Ok(match &scenario.deck {
        DeckSpec::VelocityProfile {
            position_in_world_m,
            velocity_in_world_mps,
            sinusoids,
        } => Box::new(
            VelocityProfile::new(
                *position_in_world_m,
                *velocity_in_world_mps,
                sinusoids.clone(),
            )?
            .with_heading(heading),
        ),
        DeckSpec::IrregularSea {
            position_in_world_m,
            velocity_in_world_mps,
            spectrum,
            components,
        } => {
            let mut rng = stream_rng(scenario.seed, RngStream::Sea);
            Box::new(
                IrregularSea::from_jonswap(
                    spectrum,
                    *components,
                    *position_in_world_m,
                    *velocity_in_world_mps,
                    &mut rng,
                )?
                .with_heading(heading),
            )
        }
    })
}

/// The theorem's condition for `scenario` on `deck`: its deck heave, disturbance force and
/// measurement-noise bounds against `k3 w_d`.
pub fn scenario_convergence(scenario: &Scenario, deck: &dyn DeckMotion) -> ConvergenceCheck {
    let MeasurementSpec::Ideal {
        flow_noise_bound_per_s,
        ..
    } = scenario.measurement;
    let bound = DisturbanceBound {
        deck_vertical_acceleration_mps2: deck.max_vertical_acceleration_mps2(scenario.duration_s),
        disturbance_vertical_acceleration_mps2: scenario.disturbance_force_in_world_n.z.abs()
            / scenario.vehicle.mass_kg,
        measurement_error_mps2: DisturbanceBound::flow_noise_share_mps2(
            &scenario.gains,
            flow_noise_bound_per_s,
        ),
    };
    convergence_condition(&scenario.gains, &bound)
}

/// Runs a scenario to touchdown, collision or timeout.
pub fn run(scenario: &Scenario) -> Result<RunResult, SimError> {
    let deck = build_deck(scenario)?;
    let convergence = scenario_convergence(scenario, deck.as_ref());
    let controller = LandingController::new(scenario.gains)?;
    let autopilot = Autopilot::new(scenario.autopilot, &scenario.vehicle)?;
    let mut cut = TouchdownCut::new(scenario.d_cut_m)?;
    let MeasurementSpec::Ideal {
        centroid_noise_bound,
        flow_noise_bound_per_s,
    } = scenario.measurement;
    let mut measurement = IdealMeasurement::new(
        scenario.target.landmarks_in_deck_m().to_vec(),
        centroid_noise_bound,
        flow_noise_bound_per_s,
        stream_rng(scenario.seed, RngStream::MeasurementNoise),
    );

    let initial = &scenario.initial;
    let deck_at_start = deck.state_at(0.0);
    let yaw_reference_rad = initial.yaw_rad;
    let heading = Heading::new(yaw_reference_rad);
    let mut body = RigidBodyState::at_rest(
        deck_at_start.position_in_world_m
            + Vector3::new(initial.north_m, initial.east_m, -initial.height_m),
    );
    body.velocity_in_world_mps = initial.velocity_in_world_mps;
    body.world_from_body = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_reference_rad);

    let step_ns = scenario.rates.physics_step_ns();
    let step_s = step_ns as f64 / 1e9;
    let mut quadrotor = Quadrotor::new(scenario.vehicle.clone(), body, step_s)?;
    let disturbance = scenario.disturbance_force_in_world_n;
    let mut schedule = RateSchedule::new(scenario.rates.control_hz);
    let last_tick = (scenario.duration_s * 1e9 / step_ns as f64).floor() as u64;

    let mut setpoint = autopilot.setpoint_from_acceleration(&Vector3::zeros(), &heading);
    let mut ideal_attitude = setpoint.attitude.world_from_body();
    let mut accel_setpoint = Vector3::zeros();
    let mut records =
        Vec::with_capacity((scenario.duration_s * scenario.rates.control_hz as f64) as usize + 2);
    let mut min_height = f64::INFINITY;
    let mut outcome = LandingOutcome::Timeout;
    let mut touchdown = None;
    let mut time_ns = 0;

    for tick in 0..=last_tick {
        time_ns = tick * step_ns;
        if schedule.poll(time_ns) {
            let truth = TruthSnapshot {
                time_ns,
                body: *quadrotor.state(),
                deck: deck.state_at(time_ns as f64 / 1e9),
            };
            let height = truth.height_m();
            min_height = min_height.min(height);
            // At or below the deck the features (all divided by d) are undefined: record NaN.
            let in_contact = height.is_nan() || height <= 0.0;
            let measured = if in_contact {
                undefined_measurement(time_ns)
            } else {
                measurement.measure(&truth)
            };
            let record =
                |setpoint: &AttitudeThrustSetpoint, accel: &Vector3<f64>, motors_cut: bool| {
                    make_record(
                        &truth,
                        &measured,
                        setpoint,
                        accel,
                        quadrotor.current_wrench(),
                        motors_cut,
                    )
                };
            if in_contact {
                outcome = if height.is_nan() {
                    LandingOutcome::Diverged
                } else {
                    LandingOutcome::Collision
                };
                records.push(record(&setpoint, &accel_setpoint, false));
                break;
            }
            if cut.update(measured.height_m) {
                outcome = LandingOutcome::Touchdown;
                touchdown = Some(touchdown_report(&truth));
                let off = AttitudeThrustSetpoint {
                    thrust_n: 0.0,
                    ..setpoint
                };
                records.push(record(&off, &accel_setpoint, true));
                break;
            }
            let command_in_body = controller.acceleration_command_in_body(&measured);
            accel_setpoint = truth
                .body
                .world_from_body
                .transform_vector(&command_in_body);
            setpoint = autopilot.setpoint_from_acceleration(&accel_setpoint, &heading);
            if scenario.actuation == Actuation::IdealForce {
                ideal_attitude = setpoint.attitude.world_from_body();
            }
            records.push(record(&setpoint, &accel_setpoint, false));
        }
        if tick == last_tick {
            break;
        }
        match scenario.actuation {
            Actuation::Rotors => {
                let state = quadrotor.state();
                let torque = autopilot.torque_command(
                    &setpoint.attitude,
                    &state.world_from_body,
                    &state.angular_velocity_in_body_radps,
                );
                let command = BodyWrench {
                    thrust_n: setpoint.thrust_n,
                    torque_in_body_nm: torque,
                };
                quadrotor.step_with_wrench_command(&command, &disturbance);
            }
            Actuation::IdealForce => {
                quadrotor.step_ideal_force(&ideal_attitude, setpoint.thrust_n, &disturbance)
            }
        }
    }

    let within_limits = touchdown.is_some_and(|t: TouchdownReport| {
        t.vertical_speed_mps.abs() <= scenario.limits.max_vertical_speed_mps
            && t.horizontal_speed_mps <= scenario.limits.max_horizontal_speed_mps
            && t.lateral_error_m <= scenario.limits.max_lateral_error_m
    });
    Ok(RunResult {
        outcome,
        touchdown,
        within_limits,
        min_height_before_touchdown_m: min_height,
        convergence,
        simulated_time_s: time_ns as f64 / 1e9,
        records,
    })
}

/// The measurement recorded when the features do not exist (the vehicle is at the deck).
fn undefined_measurement(time_ns: u64) -> VisualMeasurement {
    VisualMeasurement {
        time_ns,
        centroid_q: Vector3::repeat(f64::NAN),
        flow_w_per_s: Vector3::repeat(f64::NAN),
        deck_normal_in_body: Vector3::z_axis(),
        height_m: None,
    }
}

fn touchdown_report(truth: &TruthSnapshot) -> TouchdownReport {
    let relative = truth.relative_velocity_in_world_mps();
    TouchdownReport {
        time_s: truth.time_ns as f64 / 1e9,
        height_m: truth.height_m(),
        vertical_speed_mps: relative.z,
        horizontal_speed_mps: relative.xy().norm(),
        lateral_error_m: truth.lateral_error_m(),
    }
}

fn make_record(
    truth: &TruthSnapshot,
    measured: &VisualMeasurement,
    setpoint: &AttitudeThrustSetpoint,
    accel_setpoint: &Vector3<f64>,
    wrench: BodyWrench,
    motors_cut: bool,
) -> TelemetryRecord {
    let body = &truth.body;
    let euler = zyx_euler(&body.world_from_body);
    let height = truth.height_m();
    let true_w = if height > 0.0 {
        body.world_from_body
            .inverse_transform_vector(&truth.relative_velocity_in_world_mps())
            / height
    } else {
        Vector3::repeat(f64::NAN)
    };
    TelemetryRecord {
        time_s: truth.time_ns as f64 / 1e9,
        north_m: body.position_in_world_m.x,
        east_m: body.position_in_world_m.y,
        down_m: body.position_in_world_m.z,
        velocity_north_mps: body.velocity_in_world_mps.x,
        velocity_east_mps: body.velocity_in_world_mps.y,
        velocity_down_mps: body.velocity_in_world_mps.z,
        roll_rad: euler.roll_rad,
        pitch_rad: euler.pitch_rad,
        yaw_rad: euler.yaw_rad,
        rate_p_radps: body.angular_velocity_in_body_radps.x,
        rate_q_radps: body.angular_velocity_in_body_radps.y,
        rate_r_radps: body.angular_velocity_in_body_radps.z,
        deck_north_m: truth.deck.position_in_world_m.x,
        deck_east_m: truth.deck.position_in_world_m.y,
        deck_down_m: truth.deck.position_in_world_m.z,
        deck_yaw_rad: zyx_euler(&truth.deck.world_from_deck).yaw_rad,
        deck_velocity_north_mps: truth.deck.velocity_in_world_mps.x,
        deck_velocity_east_mps: truth.deck.velocity_in_world_mps.y,
        deck_velocity_down_mps: truth.deck.velocity_in_world_mps.z,
        height_m: truth.height_m(),
        q_x: measured.centroid_q.x,
        q_y: measured.centroid_q.y,
        q_z: measured.centroid_q.z,
        w_x_per_s: measured.flow_w_per_s.x,
        w_y_per_s: measured.flow_w_per_s.y,
        w_z_per_s: measured.flow_w_per_s.z,
        true_w_x_per_s: true_w.x,
        true_w_y_per_s: true_w.y,
        true_w_z_per_s: true_w.z,
        accel_setpoint_north_mps2: accel_setpoint.x,
        accel_setpoint_east_mps2: accel_setpoint.y,
        accel_setpoint_down_mps2: accel_setpoint.z,
        thrust_setpoint_n: setpoint.thrust_n,
        roll_setpoint_rad: setpoint.attitude.angles().roll_rad,
        pitch_setpoint_rad: setpoint.attitude.angles().pitch_rad,
        thrust_n: wrench.thrust_n,
        motors_cut,
    }
}
