//! The closed loop: the world and its sensors around the flight stack, one physics step at a
//! time.
//!
//! One [`Simulation::step`] at simulation time `t` (a multiple of the physics step, 1 ms by
//! default):
//! 1. with sensors or a camera (or when recording), the IMU sample over the step that ended at
//!    `t` and the autopilot's attitude estimate at `t` go to the stack's IMU history;
//! 2. above the deck, the source takes its fix or frame if one is due (a camera frame is
//!    rendered, then measured once the IMU has reached its stamp), and whatever has waited out
//!    its latency by `t` is handed to the stack;
//! 3. if an outer-loop tick is due at `t`: the collision check (true height ≤ 0 ends the run),
//!    the source's direct features and the rangefinder reading, then the stack's tick with the
//!    autopilot's estimate; its command goes to the autopilot (a cut or an abort ends the run),
//!    and one telemetry record is kept;
//! 4. unless the run has ended (or `t` is its last instant), the attitude loop, rotors and rigid
//!    body advance one RK4 step from `t` to `t + dt`.
//!
//! Touchdown is the instant the motors are cut (`d ≤ d_cut`): the touchdown figures are the
//! relative velocity and lateral error at that instant. The drop of the last `d_cut` onto the
//! landing gear is not simulated.

use nalgebra::Vector3;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use deckland_core::GRAVITY_MPS2;
use deckland_flight::{
    CameraFrontEnd, Command, FeatureInput, FlightConfig, FlightStack, MissionMode, Phase,
    PositionReference,
};
use deckland_ibvs::{ConvergenceCheck, DisturbanceBound, InertialSample, convergence_condition};
use deckland_vehicle::{AttitudeThrustSetpoint, RigidBodyState};
use deckland_vessel::DeckMotion;
use deckland_vision::perception::PerceptionConfig;

use crate::camera::{AutoExposure, scenario_effects, scenario_renderer};
use crate::contact::{ContactMonitor, SETTLE_TIMEOUT_S};
use crate::margin::{MARGIN_MIN_HEIGHT_M, MarginSample, RunMargin};
use crate::outcome::{LandingOutcome, RunResult, SimError, TouchdownReport};
use crate::records::{EstimateRecord, TelemetryRecord};
use crate::rng::{RngStream, stream_rng};
use crate::scenario::{MeasurementSpec, Scenario};
use crate::schedule::RateSchedule;
use crate::sensors::camera::{CameraBehaviour, CameraPipeline, CameraSource};
use crate::sensors::gps::GpsSource;
use crate::sensors::ideal::IdealSource;
use crate::sensors::imu::Imu;
use crate::sensors::latency::LatencyQueue;
use crate::sensors::{MeasurementSource, RecordedFrame};
use crate::truth::{TruthSnapshot, undefined_measurement};
use crate::world::{World, build_deck};

/// The theorem's condition for `scenario` on `deck`: its deck heave, disturbance force and
/// measurement-noise bounds against `k3 w_d`.
pub fn scenario_convergence(scenario: &Scenario, deck: &dyn DeckMotion) -> ConvergenceCheck {
    // Only the ideal source has a known bound on its error; the others enter with none.
    let flow_noise_bound_per_s = match scenario.measurement {
        MeasurementSpec::Ideal {
            flow_noise_bound_per_s,
            ..
        } => flow_noise_bound_per_s,
        _ => 0.0,
    };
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

/// The flight stack's settings for `scenario`.
pub fn flight_config(scenario: &Scenario) -> FlightConfig {
    let (features, timing, frame_interval_ns) = match scenario.measurement {
        MeasurementSpec::Ideal { .. } => (FeatureInput::Direct, None, 0),
        MeasurementSpec::Sensors {
            gps,
            timing,
            tracking,
        } => (
            FeatureInput::Tracked(tracking),
            Some(timing),
            1_000_000_000 / gps.rate_hz,
        ),
        MeasurementSpec::Camera {
            pipeline,
            timing,
            tracking,
        } => (
            FeatureInput::Tracked(tracking),
            Some(timing),
            1_000_000_000 / pipeline.camera_hz,
        ),
    };
    FlightConfig {
        gains: scenario.gains,
        law: scenario.law,
        d_cut_m: scenario.d_cut_m,
        contact_touchdown: scenario.touchdown.contact,
        mission: scenario.mission,
        features,
        control_hz: scenario.rates.control_hz,
        imu_history_ns: timing.map_or(1_000_000_000, |t| t.imu_history_ns(frame_interval_ns)),
        range_sensor: timing.is_some_and(|t| t.range_noise_m.is_some()),
        landmarks_in_deck_m: scenario.target.landmarks_in_deck_m().to_vec(),
        deck_normal_in_world: deckland_core::LEVEL_DECK_NORMAL_IN_WORLD,
    }
}

/// What the flight computer's IMU history received at one instant, as a recording keeps it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedImu {
    /// The instant (ns).
    pub time_ns: u64,
    /// The IMU sample ending there (the mean over its interval); `None` for the attitude
    /// estimate at switch-on, which comes before the first sample.
    pub sample: Option<InertialSample>,
    /// The autopilot's attitude estimate there.
    pub world_from_body: nalgebra::UnitQuaternion<f64>,
}

/// A downward rangefinder: the true height with Gaussian noise.
struct Rangefinder {
    noise_m: f64,
    rng: ChaCha8Rng,
}

/// A scenario being simulated: the world, its sensors and the flight stack, advanced by
/// [`Simulation::step`]. Everything is readable between steps.
pub struct Simulation {
    scenario: Scenario,
    world: World,
    stack: FlightStack,
    source: Box<dyn MeasurementSource>,
    /// A camera that only records frames, when recording a run whose source is not the camera.
    recorder: Option<CameraSource>,
    imu: Option<Imu>,
    rangefinder: Option<Rangefinder>,
    schedule: RateSchedule,
    convergence: ConvergenceCheck,
    landmarks_in_deck_m: Vec<Vector3<f64>>,
    step_ns: u64,
    last_tick: u64,
    tick: u64,
    time_ns: u64,
    previous_body: RigidBodyState,
    /// The vehicle's true acceleration over the last physics step (world NED, m/s²), from its
    /// velocity at the step before.
    true_acceleration_in_world_mps2: Vector3<f64>,
    previous_velocity_in_world_mps: Vector3<f64>,
    /// What the margin of the run counts, at each landing tick (see [`RunMargin`]).
    margin_samples: Vec<MarginSample>,
    /// The law at sea's estimates, one per tick.
    estimates: Vec<EstimateRecord>,
    records: Vec<TelemetryRecord>,
    min_height_m: f64,
    outcome: Option<LandingOutcome>,
    touchdown: Option<TouchdownReport>,
    recorded_imu: Option<Vec<RecordedImu>>,
    /// The landing gear against the deck, and how the run ends once it touches.
    contact: ContactMonitor,
    /// When the motors were cut (ns).
    cut_ns: Option<u64>,
    /// The command flown at each tick when the vehicle is flown from outside (a MAVLink
    /// companion, Python) instead of by the in-process stack.
    external_command: Option<Command>,
}

/// What a control tick gives an outside pilot ([`Simulation::step_with`]): the inputs the
/// in-process stack's law used at this tick and what the stack decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlTickInputs {
    /// The tick's time (ns).
    pub time_ns: u64,
    /// What the autopilot reports of the vehicle (the stack's estimate).
    pub estimate: deckland_flight::VehicleEstimate,
    /// The features the stack carried to this tick (body FRD), if it has any.
    pub measurement: Option<deckland_ibvs::VisualMeasurement>,
    /// The stack's phase after this tick.
    pub phase: Phase,
    /// The stack's own command at this tick (not flown).
    pub stack_command: Command,
}

impl Simulation {
    /// A simulation of `scenario` at its start.
    pub fn new(scenario: &Scenario) -> Result<Self, SimError> {
        Self::build(scenario, false)
    }

    /// As [`Simulation::new`], keeping every camera frame as rendered and every IMU sample for
    /// a recording ([`Simulation::take_recorded_frames`], [`Simulation::take_recorded_imu`]).
    /// Runs whose source is not the camera render frames at the camera's rate for it; the
    /// flight is the same either way.
    pub fn recording(scenario: &Scenario) -> Result<Self, SimError> {
        Self::build(scenario, true)
    }

    /// As [`Simulation::recording`], flown from outside: each tick flies the command last given
    /// to [`Simulation::set_external_command`] (a position hold at the start until the first),
    /// not the in-process stack's. The stack still receives every IMU sample and frame and
    /// measures as usual, so its measurements can be compared with the outside pilot's.
    pub fn externally_flown(scenario: &Scenario) -> Result<Self, SimError> {
        let mut simulation = Self::build(scenario, true)?;
        let body = *simulation.world.body();
        simulation.external_command = Some(Command::Position(PositionReference {
            position_in_world_m: body.position_in_world_m,
            velocity_in_world_mps: Vector3::zeros(),
            acceleration_in_world_mps2: Vector3::zeros(),
        }));
        Ok(simulation)
    }

    /// Sets the command flown from the next tick on (externally flown simulations only; a
    /// [`Command::CutMotors`] cuts the motors as the stack's cut would, and stays).
    pub fn set_external_command(&mut self, command: Command) -> Result<(), SimError> {
        match self.external_command.as_mut() {
            Some(current) => {
                if *current != Command::CutMotors {
                    *current = command;
                }
                Ok(())
            }
            None => Err(SimError::NotExternallyFlown),
        }
    }

    /// What the autopilot reports of the vehicle now (here the true state).
    pub fn vehicle_estimate(&self) -> deckland_flight::VehicleEstimate {
        self.world.estimate()
    }

    /// The acceleration the autopilot last flew (world NED, m/s², kinematic).
    pub fn acceleration_setpoint_in_world_mps2(&self) -> Vector3<f64> {
        *self.world.acceleration_setpoint_in_world_mps2()
    }

    /// Whether the landing gear has touched the deck.
    pub fn touched_deck(&self) -> bool {
        self.contact.first_contact().is_some()
    }

    /// When the motors were cut (ns), if they were.
    pub fn cut_ns(&self) -> Option<u64> {
        self.cut_ns
    }

    fn build(scenario: &Scenario, record: bool) -> Result<Self, SimError> {
        let deck = build_deck(scenario)?;
        let convergence = scenario_convergence(scenario, deck.as_ref());
        let world = World::new(scenario, deck)?;
        let mut stack = FlightStack::new(flight_config(scenario))?;
        let landmarks = scenario.target.landmarks_in_deck_m().to_vec();
        let seed = scenario.seed;
        let source: Box<dyn MeasurementSource> = match scenario.measurement {
            MeasurementSpec::Ideal {
                centroid_noise_bound,
                flow_noise_bound_per_s,
            } => Box::new(IdealSource::new(
                landmarks.clone(),
                centroid_noise_bound,
                flow_noise_bound_per_s,
                stream_rng(seed, RngStream::MeasurementNoise),
            )),
            MeasurementSpec::Sensors { gps, timing, .. } => Box::new(GpsSource::new(
                gps,
                stream_rng(seed, RngStream::Gps),
                LatencyQueue::new(timing, stream_rng(seed, RngStream::CameraLatency)),
            )),
            MeasurementSpec::Camera {
                pipeline, timing, ..
            } => {
                let config = pipeline.perception.config();
                let normal = stack.config().deck_normal_in_world;
                let front_end = |config| {
                    CameraFrontEnd::new(
                        scenario.camera.model,
                        scenario.camera.mount,
                        config,
                        normal,
                    )
                };
                let without = pipeline.compare_without_derotation.then(|| {
                    front_end(PerceptionConfig {
                        derotate: false,
                        ..config
                    })
                });
                Box::new(CameraSource::new(
                    scenario_renderer(scenario),
                    pipeline.camera_hz,
                    timing.imu_time_offset_ns,
                    camera_behaviour(scenario),
                    Some(CameraPipeline::new(
                        front_end(config),
                        without,
                        LatencyQueue::new(timing, stream_rng(seed, RngStream::CameraLatency)),
                        landmarks.clone(),
                    )),
                    record,
                ))
            }
        };
        let camera_source = matches!(scenario.measurement, MeasurementSpec::Camera { .. });
        let recorder = (record && !camera_source).then(|| {
            CameraSource::new(
                scenario_renderer(scenario),
                scenario.camera.rate_hz.round().max(1.0) as u64,
                0,
                camera_behaviour(scenario),
                None,
                true,
            )
        });
        // The land detector of the contact cut feels the deck through the IMU.
        // So does the law at sea's disturbance observer.
        let needs_imu = record
            || source.needs_imu()
            || scenario.touchdown.contact.is_some()
            || matches!(scenario.law, deckland_flight::Law::Sea(_));
        let timing = match scenario.measurement {
            MeasurementSpec::Ideal { .. } => None,
            MeasurementSpec::Sensors { timing, .. } | MeasurementSpec::Camera { timing, .. } => {
                Some(timing)
            }
        };
        let rangefinder = timing
            .and_then(|t| t.range_noise_m)
            .map(|noise_m| Rangefinder {
                noise_m,
                rng: stream_rng(seed, RngStream::Range),
            });
        let body = *world.body();
        if needs_imu {
            // The autopilot's attitude estimate from switch-on: frames and fixes at the start
            // have an attitude before the first IMU sample.
            stack.on_attitude(0, body.world_from_body);
        }
        let step_ns = scenario.rates.physics_step_ns();
        Ok(Self {
            scenario: scenario.clone(),
            stack,
            source,
            recorder,
            imu: needs_imu.then(|| Imu::new(scenario.imu, stream_rng(seed, RngStream::Imu))),
            rangefinder,
            schedule: RateSchedule::new(scenario.rates.control_hz),
            convergence,
            landmarks_in_deck_m: landmarks,
            step_ns,
            last_tick: (scenario.duration_s * 1e9 / step_ns as f64).floor() as u64,
            tick: 0,
            time_ns: 0,
            previous_body: body,
            true_acceleration_in_world_mps2: Vector3::zeros(),
            previous_velocity_in_world_mps: body.velocity_in_world_mps,
            margin_samples: Vec::new(),
            estimates: Vec::new(),
            records: Vec::with_capacity(
                (scenario.duration_s * scenario.rates.control_hz as f64) as usize + 2,
            ),
            min_height_m: f64::INFINITY,
            outcome: None,
            touchdown: None,
            recorded_imu: record.then(|| {
                vec![RecordedImu {
                    time_ns: 0,
                    sample: None,
                    world_from_body: body.world_from_body,
                }]
            }),
            contact: ContactMonitor::new(
                *world.landing_gear(),
                world.deck_half_size_m(),
                scenario.touchdown.hard_contact_mps,
                scenario.touchdown.contact.is_none(),
            ),
            cut_ns: None,
            external_command: None,
            world,
        })
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The simulation time of the next step (ns); after the end, the time of the last.
    pub fn time_ns(&self) -> u64 {
        self.time_ns
    }

    /// The true state now.
    pub fn truth(&self) -> TruthSnapshot {
        self.world.truth(self.time_ns)
    }

    /// The flight stack (its phase, events, the features it last used).
    pub fn flight_stack(&self) -> &FlightStack {
        &self.stack
    }

    /// The telemetry so far.
    pub fn records(&self) -> &[TelemetryRecord] {
        &self.records
    }

    /// How the run ended, once it has.
    pub fn outcome(&self) -> Option<LandingOutcome> {
        self.outcome
    }

    /// Whether the run has ended.
    pub fn finished(&self) -> bool {
        self.outcome.is_some()
    }

    /// The frames rendered since the last call (recording simulations only).
    pub fn take_recorded_frames(&mut self) -> Vec<RecordedFrame> {
        let mut frames = self.source.take_recorded_frames();
        if let Some(recorder) = self.recorder.as_mut() {
            frames.extend(recorder.take_recorded_frames());
        }
        frames
    }

    /// The IMU samples taken since the last call (recording simulations only).
    pub fn take_recorded_imu(&mut self) -> Vec<RecordedImu> {
        self.recorded_imu
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    /// Advances one physics step (see the module documentation); returns false once the run
    /// has ended (and then does nothing).
    pub fn step(&mut self) -> bool {
        self.step_with(&mut |_| None)
    }

    /// As [`Simulation::step`], calling `pilot` at a control tick after the in-process stack has
    /// measured and decided: the command it returns is flown at this very tick (externally flown
    /// simulations only; `None` keeps the last command). Inside a tick, not from the next one,
    /// so an outside law on the stack's inputs flies exactly as the stack's own law would.
    pub fn step_with(
        &mut self,
        pilot: &mut dyn FnMut(&ControlTickInputs) -> Option<Command>,
    ) -> bool {
        if self.outcome.is_some() {
            return false;
        }
        self.time_ns = self.tick * self.step_ns;
        let time_ns = self.time_ns;
        let velocity = self.world.body().velocity_in_world_mps;
        if self.tick > 0 {
            self.true_acceleration_in_world_mps2 =
                (velocity - self.previous_velocity_in_world_mps) * (1e9 / self.step_ns as f64);
        }
        self.previous_velocity_in_world_mps = velocity;
        if let Some(imu) = self.imu.as_mut() {
            let state = *self.world.body();
            if self.tick > 0 {
                // The IMU reports the mean rate and specific force over the step just taken.
                let previous = &self.previous_body;
                let step_s = self.step_ns as f64 / 1e9;
                let rate = 0.5
                    * (previous.angular_velocity_in_body_radps
                        + state.angular_velocity_in_body_radps);
                let acceleration =
                    (state.velocity_in_world_mps - previous.velocity_in_world_mps) / step_s;
                let mid_attitude = previous
                    .world_from_body
                    .try_slerp(&state.world_from_body, 0.5, 1e-12)
                    .unwrap_or(state.world_from_body);
                let specific_force = mid_attitude
                    .inverse_transform_vector(&(acceleration - GRAVITY_MPS2 * Vector3::z()));
                let sample = imu.sample(time_ns, step_s, &rate, &specific_force);
                self.stack.on_imu(&sample);
                self.stack.on_attitude(time_ns, state.world_from_body);
                if let Some(recorded) = self.recorded_imu.as_mut() {
                    recorded.push(RecordedImu {
                        time_ns,
                        sample: Some(sample),
                        world_from_body: state.world_from_body,
                    });
                }
            }
            self.previous_body = state;
            if self.source.senses() || self.recorder.is_some() {
                let truth = self.world.truth(time_ns);
                // No frame or fix at or below the deck (the features divide by the height),
                // nor once the motors are cut (the flight is over; only the physics goes on).
                if truth.height_m() > 0.0 && self.cut_ns.is_none() {
                    self.source.sense(&truth, self.stack.imu());
                    if let Some(recorder) = self.recorder.as_mut() {
                        recorder.sense(&truth, self.stack.imu());
                    }
                }
            }
            self.source.deliver(time_ns, &mut self.stack);
        }
        // The landing gear against the deck: how the run ends once it has touched.
        // Before the first contact and the cut nothing can happen unless the gear is in reach.
        let watching = self.world.gear_in_reach()
            || self.cut_ns.is_some()
            || self.contact.first_contact().is_some();
        if watching
            && let truth = self.world.truth(time_ns)
            && let Some(outcome) =
                self.contact
                    .observe(time_ns, &truth.body, &truth.deck, self.cut_ns)
        {
            self.outcome = Some(outcome);
            let undefined = undefined_measurement(time_ns);
            let true_features = truth
                .exact_features(&self.landmarks_in_deck_m)
                .unwrap_or(undefined);
            let setpoint = *self.world.setpoint();
            self.push_record(
                &truth,
                &undefined,
                &true_features,
                &setpoint,
                self.cut_ns.is_some(),
            );
            return false;
        }
        if self.schedule.poll(time_ns) && self.control_tick(time_ns, pilot) {
            return false;
        }
        if self.tick == self.last_tick {
            self.outcome = Some(match self.scenario.mission.mode {
                MissionMode::TrackSinusoid { .. } => LandingOutcome::Completed,
                _ => LandingOutcome::Timeout,
            });
            return false;
        }
        self.world.step(time_ns);
        self.tick += 1;
        true
    }

    /// Runs to the end and returns the result.
    pub fn run(mut self) -> RunResult {
        while self.step() {}
        self.into_result()
    }

    /// The result of a run that has ended (or what it has so far).
    pub fn into_result(mut self) -> RunResult {
        let limits = &self.scenario.limits;
        let within_limits = self.touchdown.is_some_and(|t| {
            t.vertical_speed_mps.abs() <= limits.max_vertical_speed_mps
                && t.horizontal_speed_mps <= limits.max_horizontal_speed_mps
                && t.lateral_error_m <= limits.max_lateral_error_m
        });
        let (frames, pipeline_times) = self.source.take_frame_records();
        RunResult {
            outcome: self.outcome.unwrap_or(LandingOutcome::Timeout),
            touchdown: self.touchdown,
            contact: self.contact.first_contact(),
            within_limits,
            min_height_before_touchdown_m: self.min_height_m,
            convergence: self.convergence,
            simulated_time_s: self.time_ns as f64 / 1e9,
            records: self.records,
            frames,
            events: *self.stack.events(),
            pipeline_times,
            estimates: self.estimates,
            margin: RunMargin::of_samples(&self.scenario, &self.margin_samples),
        }
    }

    /// The outer-loop tick at `time_ns`; true when it ended the run.
    fn control_tick(
        &mut self,
        time_ns: u64,
        pilot: &mut dyn FnMut(&ControlTickInputs) -> Option<Command>,
    ) -> bool {
        let truth = self.world.truth(time_ns);
        let height = truth.height_m();
        if self.stack.phase().is_landing() && self.cut_ns.is_none() {
            self.min_height_m = self.min_height_m.min(height);
        }
        // A state that is not finite ends the run (the contact monitor ends it at or below the
        // deck).
        if height.is_nan() {
            self.outcome = Some(LandingOutcome::Diverged);
            let undefined = undefined_measurement(time_ns);
            let setpoint = *self.world.setpoint();
            self.push_record(&truth, &undefined, &undefined, &setpoint, false);
            return true;
        }
        let true_features = truth
            .exact_features(&self.landmarks_in_deck_m)
            .unwrap_or_else(|| undefined_measurement(time_ns));
        self.source.before_tick(&truth, &mut self.stack);
        if let Some(range) = self.rangefinder.as_mut() {
            let noise: f64 = StandardNormal.sample(&mut range.rng);
            self.stack.on_range(height + range.noise_m * noise);
        }
        let estimate = self.world.estimate();
        let stack_command = self.stack.tick(time_ns, &estimate);
        if self.external_command.is_some() {
            let inputs = ControlTickInputs {
                time_ns,
                estimate,
                measurement: self.stack.measurement().copied(),
                phase: self.stack.phase(),
                stack_command,
            };
            if let Some(command) = pilot(&inputs) {
                // Externally flown: the command is always accepted.
                let _ = self.set_external_command(command);
            }
        }
        let command = self.external_command.unwrap_or(stack_command);
        let shown = self
            .stack
            .measurement()
            .copied()
            .unwrap_or_else(|| undefined_measurement(time_ns));
        match command {
            Command::CutMotors => {
                if self.cut_ns.is_none() {
                    // The cut: the paper's touchdown figures, then the run goes on until the
                    // vehicle has settled on the deck or failed to.
                    self.cut_ns = Some(time_ns);
                    self.touchdown = Some(TouchdownReport::at(&truth));
                    self.world
                        .cut_motors(time_ns, self.scenario.touchdown.spool_down_s);
                    let settle_ticks = (SETTLE_TIMEOUT_S * 1e9 / self.step_ns as f64).ceil() as u64;
                    self.last_tick = self.last_tick.max(self.tick + settle_ticks + 1);
                }
                let off = AttitudeThrustSetpoint {
                    thrust_n: 0.0,
                    ..*self.world.setpoint()
                };
                self.push_record(&truth, &shown, &true_features, &off, true);
                false
            }
            Command::Abort => {
                self.outcome = Some(LandingOutcome::Aborted);
                let setpoint = *self.world.setpoint();
                self.push_record(&truth, &shown, &true_features, &setpoint, false);
                true
            }
            command => {
                self.world.command(&command, &estimate);
                let setpoint = *self.world.setpoint();
                self.push_record(&truth, &shown, &true_features, &setpoint, false);
                false
            }
        }
    }

    fn push_record(
        &mut self,
        truth: &TruthSnapshot,
        measured: &deckland_ibvs::VisualMeasurement,
        true_features: &deckland_ibvs::VisualMeasurement,
        setpoint: &AttitudeThrustSetpoint,
        motors_cut: bool,
    ) {
        let phase: Phase = self.stack.phase();
        self.records.push(TelemetryRecord::new(
            truth,
            measured,
            true_features,
            setpoint,
            self.world.acceleration_setpoint_in_world_mps2(),
            self.world.wrench(),
            motors_cut,
            phase.name(),
        ));
        if let Some(descent) = self.stack.descent() {
            self.push_estimate(truth, descent.name());
        }
        if phase == Phase::Land && !motors_cut && truth.height_m() > MARGIN_MIN_HEIGHT_M {
            self.push_margin_sample(truth, measured, true_features);
        }
    }

    /// The residual the law leaves to its gains at this tick: the true external acceleration
    /// and deck acceleration less what the stack estimates of them, and the flow's error.
    fn push_margin_sample(
        &mut self,
        truth: &TruthSnapshot,
        measured: &deckland_ibvs::VisualMeasurement,
        true_features: &deckland_ibvs::VisualMeasurement,
    ) {
        let now_ns = truth.time_ns;
        let external = self.true_external_acceleration_in_world_mps2(truth);
        let mut residual = external - truth.deck.acceleration_in_world_mps2;
        if let Some(disturbance) = self.stack.estimated_disturbance_in_world_mps2() {
            residual -= disturbance;
        }
        if let (deckland_flight::Law::Sea(sea), Some(deck)) =
            (self.scenario.law, self.stack.estimated_deck(now_ns))
            && sea.deck_feedforward
        {
            residual.z += deck.acceleration_down_mps2;
        }
        let normal = truth.deck.world_from_deck.transform_vector(&Vector3::z());
        let along = normal.dot(&residual);
        let flow_error = (measured.flow_w_per_s - true_features.flow_w_per_s)
            .dot(&measured.deck_normal_in_body.into_inner());
        self.margin_samples.push(MarginSample {
            time_s: now_ns as f64 / 1e9,
            vertical_residual_mps2: along,
            lateral_residual_in_world_mps2: residual - normal * along,
            flow_error_per_s: if flow_error.is_finite() {
                flow_error.abs()
            } else {
                0.0
            },
        });
    }

    /// The true external acceleration over the last step (world NED, m/s²): the vehicle's
    /// acceleration less the rotors' thrust and gravity (drag, wind, a disturbance force).
    fn true_external_acceleration_in_world_mps2(&self, truth: &TruthSnapshot) -> Vector3<f64> {
        let thrust_n = self.world.wrench().thrust_n;
        let thrust_acceleration = truth.body.world_from_body.transform_vector(&Vector3::new(
            0.0,
            0.0,
            -thrust_n / self.scenario.vehicle.mass_kg,
        ));
        self.true_acceleration_in_world_mps2 - thrust_acceleration - GRAVITY_MPS2 * Vector3::z()
    }

    fn push_estimate(&mut self, truth: &TruthSnapshot, descent: &'static str) {
        let now_ns = truth.time_ns;
        let disturbance = self
            .stack
            .estimated_disturbance_in_world_mps2()
            .unwrap_or_else(Vector3::zeros);
        let true_disturbance = self.true_external_acceleration_in_world_mps2(truth);
        let deck = self.stack.estimated_deck(now_ns);
        let nan = f64::NAN;
        self.estimates.push(EstimateRecord {
            time_s: now_ns as f64 / 1e9,
            descent,
            disturbance_north_mps2: disturbance.x,
            disturbance_east_mps2: disturbance.y,
            disturbance_down_mps2: disturbance.z,
            true_disturbance_north_mps2: true_disturbance.x,
            true_disturbance_east_mps2: true_disturbance.y,
            true_disturbance_down_mps2: true_disturbance.z,
            deck_down_m: deck.map_or(nan, |d| d.down_m),
            deck_velocity_down_mps: deck.map_or(nan, |d| d.velocity_down_mps),
            deck_acceleration_down_mps2: deck.map_or(nan, |d| d.acceleration_down_mps2),
            true_deck_acceleration_down_mps2: truth.deck.acceleration_in_world_mps2.z,
            deck_predicted_1s_down_m: self
                .stack
                .predicted_deck(now_ns + 1_000_000_000)
                .map_or(nan, |d| d.down_m),
            heave_amplitude_m: self.stack.estimated_heave_amplitude_m().unwrap_or(nan),
        });
    }
}

/// Runs a scenario to touchdown, collision, abort or the end of its duration.
pub fn run(scenario: &Scenario) -> Result<RunResult, SimError> {
    Ok(Simulation::new(scenario)?.run())
}

/// How the scenario's camera takes frames beyond what the renderer draws.
fn camera_behaviour(scenario: &Scenario) -> CameraBehaviour {
    let half_span_s = scenario_effects(scenario).half_span_s();
    CameraBehaviour {
        half_span_ns: (half_span_s * 1e9).ceil() as u64,
        drop_probability: scenario.camera.frame_drop_probability,
        drop_rng: stream_rng(scenario.seed, RngStream::FrameDrops),
        auto_exposure: scenario
            .camera
            .auto_exposure
            .map(|ae| AutoExposure::new(ae.target_level, ae.rate)),
    }
}
