//! The simulated world around the flight stack: the deck moving with the sea, the quadrotor
//! with its rotors, the autopilot (inner attitude loop and its position loop: the simulated
//! PX4), and the disturbance force.
//!
//! Frames: world NED, body FRD. One physics step advances the rotors and the rigid body by one
//! RK4 step under the autopilot's current thrust and attitude references.

use std::cell::Cell;

use nalgebra::{UnitQuaternion, Vector2, Vector3};

use deckland_flight::{Command, VehicleEstimate};
use deckland_vehicle::{
    Actuation, AttitudeThrustSetpoint, Autopilot, BodyWrench, Heading, PositionLoop, Quadrotor,
    RigidBodyState,
};
use deckland_vessel::rao::ClosedFormRao;
use deckland_vessel::waves::{Spreading, WaveField};
use deckland_vessel::{
    DeckMotion, DeckState, IrregularSea, ShipCourse, ShipMotion, VelocityProfile,
};

use crate::air::Air;
use crate::contact::{gear_may_reach, surface_in_reach};
use crate::outcome::SimError;
use crate::rng::{RngStream, stream_rng};
use crate::scenario::{DeckSpec, Scenario};
use crate::truth::TruthSnapshot;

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
        DeckSpec::Ship(ship) => {
            let mut rng = stream_rng(scenario.seed, RngStream::Sea);
            let field = WaveField::draw(
                &ship.spectrum,
                &Spreading {
                    s: ship.spreading_s,
                },
                ship.waves_from_rad,
                ship.wave_frequencies,
                ship.wave_directions,
                &mut rng,
            )?;
            let course = ShipCourse {
                position_in_world_m: ship.position_in_world_m,
                heading_rad: heading,
                speed_mps: ship.speed_mps,
                pad_in_ship_m: ship.pad_in_ship_m,
            };
            match &ship.rao_table {
                Some((_, table)) => Box::new(ShipMotion::new(course, field, table)),
                None => Box::new(ShipMotion::new(
                    course,
                    field,
                    &ClosedFormRao { hull: ship.hull },
                )),
            }
        }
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

/// The deck at `time_ns`, from `cache` if it holds that instant.
fn cached_deck_state(
    deck: &dyn DeckMotion,
    cache: &Cell<Option<(u64, DeckState)>>,
    time_ns: u64,
) -> DeckState {
    if let Some((t, state)) = cache.get()
        && t == time_ns
    {
        return state;
    }
    let state = deck.state_at(time_ns as f64 / 1e9);
    cache.set(Some((time_ns, state)));
    state
}

/// The thrust and attitude of steady flight at the start: the vehicle leaning into the drag of
/// the air past it (`wind_in_world_mps` against its velocity) and the scenario's disturbance
/// force, as it would be after flying with the deck for a while. `None` when nothing pushes it
/// (it starts level at hover thrust, exactly as without a trim).
///
/// The drag depends on the attitude (its coefficients are per body axis), so the attitude is
/// found by fixed-point iteration: a handful of steps settle it to far below a microradian.
fn steady_flight(
    autopilot: &Autopilot,
    scenario: &Scenario,
    heading: &Heading,
    body: &RigidBodyState,
    wind_in_world_mps: &Vector3<f64>,
) -> Option<AttitudeThrustSetpoint> {
    let vehicle = &scenario.vehicle;
    let air_relative_in_world = body.velocity_in_world_mps - wind_in_world_mps;
    let pushes = scenario.disturbance_force_in_world_n != Vector3::zeros()
        || (!vehicle.drag.is_none() && air_relative_in_world != Vector3::zeros());
    if !pushes {
        return None;
    }
    let mut world_from_body = body.world_from_body;
    let mut setpoint = autopilot.setpoint_from_acceleration(&Vector3::zeros(), heading);
    for _ in 0..20 {
        let drag_in_world_n =
            world_from_body.transform_vector(&vehicle.drag.force_in_body_n(
                &world_from_body.inverse_transform_vector(&air_relative_in_world),
            ));
        let push_mps2 = (drag_in_world_n + scenario.disturbance_force_in_world_n) / vehicle.mass_kg;
        setpoint = autopilot.setpoint_from_acceleration(&-push_mps2, heading);
        world_from_body = setpoint.attitude.world_from_body();
    }
    Some(setpoint)
}

/// The deck, the vehicle and its autopilot.
pub(crate) struct World {
    deck: Box<dyn DeckMotion>,
    quadrotor: Quadrotor,
    autopilot: Autopilot,
    position_loop: PositionLoop,
    heading: Heading,
    actuation: Actuation,
    disturbance_force_in_world_n: Vector3<f64>,
    /// The thrust and attitude references the inner loop follows.
    setpoint: AttitudeThrustSetpoint,
    /// With ideal actuators, the attitude the body is set to.
    ideal_attitude: UnitQuaternion<f64>,
    /// The last acceleration setpoint `u_f` (world NED, m/s²).
    acceleration_setpoint_in_world_mps2: Vector3<f64>,
    /// The air, when it acts on the vehicle (a wind, or drag in still air).
    air: Option<Air>,
    /// A wind is blowing (otherwise the air is still and costs nothing to model).
    windy: bool,
    /// Half the deck's length and width (m): where the landing gear finds the deck.
    deck_half_size_m: Vector2<f64>,
    /// The motors have been cut: the rotors spin down (or, ideal, stop) and nothing steers.
    motors_cut: bool,
    /// The spool-down after the cut: its end (ns), the rotors' thrust at the cut (N) and how long
    /// it lasts (ns); until its end the autopilot holds the vehicle level on a falling thrust.
    spool_down: Option<(u64, f64, u64)>,
    /// The deck's state at the last instant asked for (the step and the truth of one instant
    /// share it: an irregular sea costs a microsecond to evaluate).
    deck_cache: Cell<Option<(u64, DeckState)>>,
    /// Some contact point could come within reach of the deck before the next look
    /// ([`gear_may_reach`]): only then are the landing gear and the deck checked every step.
    near_deck: Cell<bool>,
    /// The longest time between two looks at the truth (s).
    look_ahead_s: f64,
    /// Some contact point was within reach of the deck at the start of the last physics step
    /// (see `contact::surface_in_reach`).
    gear_in_reach: bool,
}

impl World {
    /// The world at the start of `scenario`: the vehicle at rest (or at its initial velocity)
    /// at its start offset from the target, holding its heading.
    pub(crate) fn new(scenario: &Scenario, deck: Box<dyn DeckMotion>) -> Result<Self, SimError> {
        let autopilot = Autopilot::new(scenario.autopilot, &scenario.vehicle)?;
        let initial = &scenario.initial;
        let deck_at_start = deck.state_at(0.0);
        let heading = Heading::new(initial.yaw_rad);
        let mut body = RigidBodyState::at_rest(
            deck_at_start.position_in_world_m
                + Vector3::new(initial.north_m, initial.east_m, -initial.height_m),
        );
        body.velocity_in_world_mps = initial.velocity_in_world_mps;
        body.world_from_body = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), initial.yaw_rad);
        let step_s = scenario.rates.physics_step_ns() as f64 / 1e9;
        // The truth is looked at every outer-loop tick: the longest gap between two looks, with
        // a physics step either side.
        let look_ahead_s = (1e9 / scenario.rates.control_hz as f64).ceil() * 1e-9 + 2.0 * step_s;
        let air = (!scenario.vehicle.drag.is_none()).then(|| {
            let mut air = Air::new(scenario);
            if scenario.wind.is_some() {
                // The air at the start, for the first record and the trim.
                air.advance(0.0, &body, || deck_at_start);
            }
            air
        });
        let trim = if initial.trim {
            steady_flight(
                &autopilot,
                scenario,
                &heading,
                &body,
                &air.as_ref()
                    .map_or_else(Vector3::zeros, Air::wind_in_world_mps),
            )
        } else {
            None
        };
        let setpoint = match trim {
            Some(setpoint) => {
                body.world_from_body = setpoint.attitude.world_from_body();
                setpoint
            }
            None => autopilot.setpoint_from_acceleration(&Vector3::zeros(), &heading),
        };
        let body_at_start = body;
        let mut quadrotor = Quadrotor::new(scenario.vehicle.clone(), body, step_s)?;
        if trim.is_some() && scenario.actuation == Actuation::Rotors {
            quadrotor.spin_rotors_for_thrust(setpoint.thrust_n);
        }
        Ok(Self {
            deck,
            quadrotor,
            position_loop: PositionLoop::default(),
            heading,
            actuation: scenario.actuation,
            disturbance_force_in_world_n: scenario.disturbance_force_in_world_n,
            ideal_attitude: setpoint.attitude.world_from_body(),
            setpoint,
            autopilot,
            acceleration_setpoint_in_world_mps2: Vector3::zeros(),
            air,
            windy: scenario.wind.is_some(),
            deck_half_size_m: scenario.target.deck_size_m * 0.5,
            motors_cut: false,
            spool_down: None,
            deck_cache: Cell::new(None),
            near_deck: Cell::new(gear_may_reach(
                &scenario.vehicle.landing_gear,
                &body_at_start,
                &deck_at_start,
                look_ahead_s,
            )),
            look_ahead_s,
            gear_in_reach: false,
        })
    }

    /// Cuts the motors at `time_ns` for the rest of the run, spooling them down over
    /// `spool_down_s` (0: at once).
    pub(crate) fn cut_motors(&mut self, time_ns: u64, spool_down_s: f64) {
        self.motors_cut = true;
        let duration_ns = (spool_down_s * 1e9).round() as u64;
        if duration_ns > 0 {
            // From the thrust the rotors give now: the last setpoint may be the law's own
            // transient at the instant the detector fired.
            let thrust_n = match self.actuation {
                Actuation::Rotors => self.quadrotor.current_wrench().thrust_n,
                Actuation::IdealForce => self.setpoint.thrust_n,
            };
            self.spool_down = Some((time_ns + duration_ns, thrust_n, duration_ns));
        }
    }

    /// The level attitude at the held heading and the thrust of the spool-down at `time_ns`,
    /// while it lasts.
    fn spooling_setpoint(&self, time_ns: u64) -> Option<AttitudeThrustSetpoint> {
        let (end_ns, thrust_at_cut_n, duration_ns) = self.spool_down?;
        if time_ns >= end_ns {
            return None;
        }
        let remaining = (end_ns - time_ns) as f64 / duration_ns as f64;
        let level = self
            .autopilot
            .setpoint_from_acceleration(&Vector3::zeros(), &self.heading);
        Some(AttitudeThrustSetpoint {
            thrust_n: thrust_at_cut_n * remaining,
            ..level
        })
    }

    /// Half the deck's length and width (m).
    pub(crate) fn deck_half_size_m(&self) -> Vector2<f64> {
        self.deck_half_size_m
    }

    /// The landing gear.
    pub(crate) fn landing_gear(&self) -> &deckland_vehicle::LandingGear {
        &self.quadrotor.params().landing_gear
    }

    /// The vehicle's state.
    pub(crate) fn body(&self) -> &RigidBodyState {
        self.quadrotor.state()
    }

    /// The deck at `time_ns`.
    fn deck_at(&self, time_ns: u64) -> DeckState {
        cached_deck_state(self.deck.as_ref(), &self.deck_cache, time_ns)
    }

    /// Some contact point was within reach of the deck (a few centimetres) at the start of the
    /// last physics step: a point cannot come from further than that to touching in one step,
    /// so the landing gear need not be looked at otherwise.
    pub(crate) fn gear_in_reach(&self) -> bool {
        self.gear_in_reach
    }

    /// Everything at `time_ns`.
    pub(crate) fn truth(&self, time_ns: u64) -> TruthSnapshot {
        let deck = self.deck_at(time_ns);
        let body = *self.quadrotor.state();
        self.near_deck.set(gear_may_reach(
            &self.quadrotor.params().landing_gear,
            &body,
            &deck,
            self.look_ahead_s,
        ));
        TruthSnapshot {
            time_ns,
            body,
            deck,
            wind_in_world_mps: self
                .air
                .as_ref()
                .map_or_else(Vector3::zeros, Air::wind_in_world_mps),
        }
    }

    /// What the autopilot reports of the vehicle: here the true state.
    pub(crate) fn estimate(&self) -> VehicleEstimate {
        let body = self.quadrotor.state();
        VehicleEstimate {
            world_from_body: body.world_from_body,
            position_in_world_m: Some(body.position_in_world_m),
            velocity_in_world_mps: Some(body.velocity_in_world_mps),
        }
    }

    /// The thrust and attitude references.
    pub(crate) fn setpoint(&self) -> &AttitudeThrustSetpoint {
        &self.setpoint
    }

    /// The last acceleration setpoint (world NED, m/s²).
    pub(crate) fn acceleration_setpoint_in_world_mps2(&self) -> &Vector3<f64> {
        &self.acceleration_setpoint_in_world_mps2
    }

    /// The collective thrust and torque the rotors produce now.
    pub(crate) fn wrench(&self) -> BodyWrench {
        self.quadrotor.current_wrench()
    }

    /// The autopilot takes the stack's command (anything but a cut or an abort): the position
    /// or velocity loop on its estimate, if the command is a reference, then thrust and attitude.
    pub(crate) fn command(&mut self, command: &Command, estimate: &VehicleEstimate) {
        let loop_ = &self.position_loop;
        let velocity = estimate
            .velocity_in_world_mps
            .unwrap_or_else(Vector3::zeros);
        let acceleration = match command {
            Command::AccelerationInWorld {
                acceleration_in_world_mps2,
            } => *acceleration_in_world_mps2,
            Command::Position(reference) => match estimate.position_in_world_m {
                Some(position) => loop_.acceleration_for_position(
                    &reference.position_in_world_m,
                    &reference.velocity_in_world_mps,
                    &reference.acceleration_in_world_mps2,
                    &position,
                    &velocity,
                ),
                None => loop_.acceleration_for_velocity(
                    &reference.velocity_in_world_mps,
                    &reference.acceleration_in_world_mps2,
                    &velocity,
                ),
            },
            Command::Velocity {
                velocity_in_world_mps,
                acceleration_in_world_mps2,
            } => loop_.acceleration_for_velocity(
                velocity_in_world_mps,
                acceleration_in_world_mps2,
                &velocity,
            ),
            Command::CutMotors | Command::Abort => return,
        };
        self.acceleration_setpoint_in_world_mps2 = acceleration;
        self.setpoint = self
            .autopilot
            .setpoint_from_acceleration(&acceleration, &self.heading);
        if self.actuation == Actuation::IdealForce {
            self.ideal_attitude = self.setpoint.attitude.world_from_body();
        }
    }

    /// One physics step from `time_ns`: the air at the vehicle, the attitude loop, the rotors
    /// and the rigid body.
    pub(crate) fn step(&mut self, time_ns: u64) {
        let surface = if self.near_deck.get() {
            surface_in_reach(
                &self.quadrotor.params().landing_gear,
                self.quadrotor.state(),
                &self.deck_at(time_ns),
                self.deck_half_size_m,
            )
        } else {
            None
        };
        self.gear_in_reach = surface.is_some();
        let wind = match self.air.as_mut() {
            Some(air) if self.windy => {
                let (deck, cache) = (&self.deck, &self.deck_cache);
                Some(
                    air.advance(self.quadrotor.step_s(), self.quadrotor.state(), || {
                        cached_deck_state(deck.as_ref(), cache, time_ns)
                    }),
                )
            }
            Some(_) => Some(Vector3::zeros()),
            None => None,
        };
        self.quadrotor.set_surroundings(wind, surface);
        if let Some(spooling) = self
            .motors_cut
            .then(|| self.spooling_setpoint(time_ns))
            .flatten()
        {
            self.setpoint = spooling;
            self.ideal_attitude = spooling.attitude.world_from_body();
        } else if self.motors_cut {
            match self.actuation {
                // The rotors spin down with their lag.
                Actuation::Rotors => self
                    .quadrotor
                    .step_with_rotor_thrust_commands(&[0.0; 4], &self.disturbance_force_in_world_n),
                Actuation::IdealForce => self.quadrotor.step_unpowered(),
            }
            return;
        }
        match self.actuation {
            Actuation::Rotors => {
                let state = self.quadrotor.state();
                let torque = self.autopilot.torque_command(
                    &self.setpoint.attitude,
                    &state.world_from_body,
                    &state.angular_velocity_in_body_radps,
                );
                let command = BodyWrench {
                    thrust_n: self.setpoint.thrust_n,
                    torque_in_body_nm: torque,
                };
                self.quadrotor
                    .step_with_wrench_command(&command, &self.disturbance_force_in_world_n);
            }
            Actuation::IdealForce => self.quadrotor.step_ideal_force(
                &self.ideal_attitude,
                self.setpoint.thrust_n,
                &self.disturbance_force_in_world_n,
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The patrol boat's vehicle in a steady 8 m/s headwind, flying with the boat at 5 m/s:
    /// after 0.2 s of holding its first setpoint, how much its velocity has changed (m/s).
    fn velocity_change_holding_the_start(trim: bool) -> f64 {
        let overrides = [
            "wind.turbulence=\"none\"".to_string(),
            "wind.air_wake=false".to_string(),
            "wind.from_deg=0.0".to_string(),
            format!("initial.trim={trim}"),
        ];
        let scenario = Scenario::from_toml(
            include_str!("../../../scenarios/patrol-ss4.toml"),
            "patrol-ss4",
            &overrides,
        )
        .unwrap();
        let mut world = World::new(&scenario, build_deck(&scenario).unwrap()).unwrap();
        let start = world.body().velocity_in_world_mps;
        let step_ns = scenario.rates.physics_step_ns();
        for step in 0..200_000_000 / step_ns {
            world.step(step * step_ns);
        }
        (world.body().velocity_in_world_mps - start).norm()
    }

    #[test]
    fn the_spool_down_levels_the_vehicle_on_a_falling_thrust() {
        let scenario = Scenario::from_toml(
            include_str!("../../../scenarios/patrol-ss4.toml"),
            "patrol-ss4",
            &[],
        )
        .unwrap();
        let mut world = World::new(&scenario, build_deck(&scenario).unwrap()).unwrap();
        let tilt_deg = |world: &World| {
            let body_z = world.body().world_from_body * Vector3::z();
            body_z.angle(&Vector3::z()).to_degrees()
        };
        // Trimmed against 13 m/s of relative wind: leaning well over.
        let leaning_deg = tilt_deg(&world);
        assert!(leaning_deg > 15.0, "{leaning_deg}°");
        let thrust_at_cut_n = world.setpoint().thrust_n;
        let step_ns = scenario.rates.physics_step_ns();
        world.cut_motors(0, 0.5);
        let mut time_ns = 0;
        while time_ns < 250_000_000 {
            world.step(time_ns);
            time_ns += step_ns;
        }
        let halfway = *world.setpoint();
        assert!((halfway.thrust_n - 0.5 * thrust_at_cut_n).abs() < 0.01 * thrust_at_cut_n);
        assert!(
            tilt_deg(&world) < 0.3 * leaning_deg,
            "{}°",
            tilt_deg(&world)
        );
        while time_ns < 600_000_000 {
            world.step(time_ns);
            time_ns += step_ns;
        }
        // Spooled down: the rotors stopped, as after an instant cut.
        let thrust_n: f64 = world.quadrotor.rotor_thrusts_n().iter().sum();
        assert!(thrust_n < 0.05 * thrust_at_cut_n, "{thrust_n} N");
    }

    #[test]
    fn a_trimmed_start_is_steady_flight_in_the_relative_wind() {
        let trimmed = velocity_change_holding_the_start(true);
        let level = velocity_change_holding_the_start(false);
        // 13 m/s of relative wind decelerates a level Iris at some 4 m/s².
        assert!(level > 0.5, "level start: {level} m/s");
        assert!(trimmed < 0.01, "trimmed start: {trimmed} m/s");
    }
}
