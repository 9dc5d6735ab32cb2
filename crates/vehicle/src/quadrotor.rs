//! The quadrotor: rigid body plus rotors, stepped at a fixed rate.
//!
//! Each rotor's speed follows its command with a first-order lag, `ω̇ = (ω_c − ω)/τ`, with
//! separate spin-up and spin-down time constants. The command is held over a step, so the lag
//! has a closed-form solution; the wrench is evaluated from it exactly at the three instants RK4
//! needs, and the whole model keeps fourth-order accuracy at the cost of no extra state.

use nalgebra::{UnitQuaternion, Vector3};

use deckland_core::check_range;

use crate::error::VehicleError;
use crate::loads::{ContactSurface, Surroundings};
use crate::mixer::{Mixer, MixerOutput};
use crate::params::QuadrotorParams;
use crate::rigid_body::{BodyWrench, RigidBodyState, StateLoads, rk4_step_with_loads};

/// How commands reach the rigid body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Actuation {
    /// Four rotors with speed lag and limits, driven through the [`Mixer`].
    #[default]
    Rotors,
    /// The paper's idealisation `F = F_d`: the commanded attitude and thrust are applied at once
    /// and exactly, so the force on the body equals the force the autopilot asks for (within
    /// its tilt and thrust limits, which are the autopilot's, not the actuators').
    IdealForce,
}

/// `exp(−h/τ)` for the half and full step, spin-up and spin-down.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LagDecay {
    half_up: f64,
    full_up: f64,
    half_down: f64,
    full_down: f64,
}

/// A quadrotor integrated with a fixed step.
#[derive(Debug, Clone, PartialEq)]
pub struct Quadrotor {
    params: QuadrotorParams,
    mixer: Mixer,
    body: RigidBodyState,
    rotor_speeds_radps: [f64; 4],
    /// The wrench at `rotor_speeds_radps`, kept so each step evaluates it once.
    wrench: BodyWrench,
    /// `1/k_f`, for the speed that gives a thrust.
    inverse_thrust_coefficient: f64,
    step_s: f64,
    decay: LagDecay,
    /// The air's velocity at the vehicle over the next step (world, m/s); `None`: no air model
    /// (no drag at all).
    air_velocity_in_world_mps: Option<Vector3<f64>>,
    /// The deck the landing gear may touch over the next step.
    contact_surface: Option<ContactSurface>,
}

impl Quadrotor {
    /// A quadrotor in state `body`, with rotors spinning at hover speed, stepped every `step_s`.
    pub fn new(
        params: QuadrotorParams,
        body: RigidBodyState,
        step_s: f64,
    ) -> Result<Self, VehicleError> {
        params.validate()?;
        check_range("step_s", step_s, 1e-6, 0.1, "[1e-6, 0.1] s")?;
        let mixer = Mixer::new(&params)?;
        let rotor = &params.rotor;
        let decay = LagDecay {
            half_up: (-0.5 * step_s / rotor.time_constant_up_s).exp(),
            full_up: (-step_s / rotor.time_constant_up_s).exp(),
            half_down: (-0.5 * step_s / rotor.time_constant_down_s).exp(),
            full_down: (-step_s / rotor.time_constant_down_s).exp(),
        };
        let inverse_thrust_coefficient = 1.0 / rotor.thrust_coefficient_n_per_radps2;
        let mut quadrotor = Self {
            params,
            mixer,
            body,
            rotor_speeds_radps: [0.0; 4],
            wrench: BodyWrench::default(),
            inverse_thrust_coefficient,
            step_s,
            decay,
            air_velocity_in_world_mps: None,
            contact_surface: None,
        };
        quadrotor
            .set_rotor_speeds([quadrotor.speed_for_thrust(quadrotor.params.weight_n() / 4.0); 4]);
        Ok(quadrotor)
    }

    /// Spins every rotor to a quarter of `total_thrust_n` (within the rotors' speed limit): a
    /// vehicle that starts in steady flight rather than at hover thrust.
    pub fn spin_rotors_for_thrust(&mut self, total_thrust_n: f64) {
        self.set_rotor_speeds([self.speed_for_thrust(0.25 * total_thrust_n); 4]);
    }

    /// The vehicle's parameters.
    pub fn params(&self) -> &QuadrotorParams {
        &self.params
    }

    /// The mixer built from the parameters.
    pub fn mixer(&self) -> &Mixer {
        &self.mixer
    }

    /// Current rigid-body state.
    pub fn state(&self) -> &RigidBodyState {
        &self.body
    }

    /// Integration step (s).
    pub fn step_s(&self) -> f64 {
        self.step_s
    }

    /// Current rotor speeds (rad/s).
    pub fn rotor_speeds_radps(&self) -> [f64; 4] {
        self.rotor_speeds_radps
    }

    /// Current rotor thrusts (N).
    pub fn rotor_thrusts_n(&self) -> [f64; 4] {
        self.rotor_speeds_radps
            .map(|w| self.params.rotor.thrust_coefficient_n_per_radps2 * w * w)
    }

    /// The wrench the rotors produce right now.
    pub fn current_wrench(&self) -> BodyWrench {
        self.wrench
    }

    /// Sets what surrounds the vehicle for the steps that follow: the air's velocity at it
    /// (`None`: no aerodynamic loads) and the deck its landing gear may touch (`None`: none).
    pub fn set_surroundings(
        &mut self,
        air_velocity_in_world_mps: Option<Vector3<f64>>,
        contact_surface: Option<ContactSurface>,
    ) {
        self.air_velocity_in_world_mps = air_velocity_in_world_mps;
        self.contact_surface = contact_surface;
    }

    /// The loads of the current surroundings, or `None` when there are none (then the
    /// integrator runs exactly as without loads).
    fn surroundings(&self) -> Option<Surroundings<'_>> {
        let drag = self
            .air_velocity_in_world_mps
            .filter(|_| !self.params.drag.is_none());
        if drag.is_none() && self.contact_surface.is_none() {
            return None;
        }
        Some(Surroundings {
            air_velocity_in_world_mps: drag.unwrap_or_else(Vector3::zeros),
            drag: if drag.is_some() {
                &self.params.drag
            } else {
                &crate::loads::AirDrag::NONE
            },
            contact: self
                .contact_surface
                .as_ref()
                .map(|surface| (&self.params.landing_gear, surface)),
        })
    }

    /// Advances one step with the rotors off (cut): no thrust, no torque, the rotors stopped.
    pub fn step_unpowered(&mut self) {
        self.set_rotor_speeds([0.0; 4]);
        self.integrate(&[BodyWrench::default(); 3], &Vector3::zeros());
    }

    /// One RK4 step of the body under `wrenches` (start, middle, end of the step), the
    /// disturbance and the surroundings' loads.
    fn integrate(
        &mut self,
        wrenches: &[BodyWrench; 3],
        disturbance_force_in_world_n: &Vector3<f64>,
    ) {
        let surroundings = self.surroundings();
        self.body = rk4_step_with_loads(
            &self.body,
            self.params.mass_kg,
            &self.params.inertia_diag_kgm2,
            self.step_s,
            wrenches,
            disturbance_force_in_world_n,
            surroundings.as_ref().map(|s| s as &dyn StateLoads),
        );
    }

    fn set_rotor_speeds(&mut self, speeds_radps: [f64; 4]) {
        self.rotor_speeds_radps = speeds_radps;
        self.wrench = self
            .mixer
            .wrench_from_rotor_thrusts(&self.rotor_thrusts_n());
    }

    fn speed_for_thrust(&self, thrust_n: f64) -> f64 {
        // One-sided comparisons (not `max`/`min`): this sits on the 1 kHz loop's critical path.
        let thrust_n = if thrust_n > 0.0 { thrust_n } else { 0.0 };
        let speed = (thrust_n * self.inverse_thrust_coefficient).sqrt();
        let max_speed = self.params.rotor.max_speed_radps;
        if speed < max_speed { speed } else { max_speed }
    }

    /// Mixes `command` into rotor thrusts and advances one step with the rotor model.
    pub fn step_with_wrench_command(
        &mut self,
        command: &BodyWrench,
        disturbance_force_in_world_n: &Vector3<f64>,
    ) -> MixerOutput {
        let mixed = self.mixer.mix(command);
        self.step_with_rotor_thrust_commands(&mixed.rotor_thrusts_n, disturbance_force_in_world_n);
        mixed
    }

    /// Advances one step with each rotor chasing its commanded thrust through the speed lag.
    pub fn step_with_rotor_thrust_commands(
        &mut self,
        rotor_thrust_commands_n: &[f64; 4],
        disturbance_force_in_world_n: &Vector3<f64>,
    ) {
        let k_f = self.params.rotor.thrust_coefficient_n_per_radps2;
        let mut half = [0.0; 4];
        let mut full = [0.0; 4];
        for i in 0..4 {
            let command = self.speed_for_thrust(rotor_thrust_commands_n[i]);
            let now = self.rotor_speeds_radps[i];
            // The lag is monotone over a step, so one time constant applies to the whole step.
            let (decay_half, decay_full) = if command > now {
                (self.decay.half_up, self.decay.full_up)
            } else {
                (self.decay.half_down, self.decay.full_down)
            };
            half[i] = command + (now - command) * decay_half;
            full[i] = command + (now - command) * decay_full;
        }
        let thrusts = |speeds: &[f64; 4]| speeds.map(|w| k_f * w * w);
        let end_wrench = self.mixer.wrench_from_rotor_thrusts(&thrusts(&full));
        let wrenches = [
            self.wrench,
            self.mixer.wrench_from_rotor_thrusts(&thrusts(&half)),
            end_wrench,
        ];
        self.integrate(&wrenches, disturbance_force_in_world_n);
        self.rotor_speeds_radps = full;
        self.wrench = end_wrench;
    }

    /// Advances one step with ideal actuation: the attitude is set to `world_from_body`, the
    /// angular velocity to zero, and `thrust_n` acts exactly over the step (the paper's `F = F_d`).
    pub fn step_ideal_force(
        &mut self,
        world_from_body: &UnitQuaternion<f64>,
        thrust_n: f64,
        disturbance_force_in_world_n: &Vector3<f64>,
    ) {
        self.body.world_from_body = *world_from_body;
        self.body.angular_velocity_in_body_radps = Vector3::zeros();
        let wrench = BodyWrench {
            thrust_n,
            torque_in_body_nm: Vector3::zeros(),
        };
        self.integrate(&[wrench; 3], disturbance_force_in_world_n);
        // Keep the rotor state consistent for telemetry: the thrust shared evenly.
        self.set_rotor_speeds([self.speed_for_thrust(thrust_n / 4.0); 4]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn hovering() -> Quadrotor {
        Quadrotor::new(
            QuadrotorParams::default(),
            RigidBodyState::at_rest(Vector3::new(0.0, 0.0, -10.0)),
            1e-3,
        )
        .unwrap()
    }

    #[test]
    fn hover_equilibrium_holds_with_the_rotor_model() {
        let mut quad = hovering();
        let hover = quad.params().weight_n() / 4.0;
        for _ in 0..10_000 {
            quad.step_with_rotor_thrust_commands(&[hover; 4], &Vector3::zeros());
        }
        let state = quad.state();
        assert_relative_eq!(
            state.position_in_world_m,
            Vector3::new(0.0, 0.0, -10.0),
            epsilon = 1e-9
        );
        assert_relative_eq!(state.velocity_in_world_mps.norm(), 0.0, epsilon = 1e-9);
        assert_relative_eq!(
            state.angular_velocity_in_body_radps.norm(),
            0.0,
            epsilon = 1e-12
        );
    }

    #[test]
    fn rotor_speed_follows_a_first_order_lag() {
        let mut quad = hovering();
        let start = quad.rotor_speeds_radps()[0];
        let max_speed = quad.params().rotor.max_speed_radps;
        let tau_up = quad.params().rotor.time_constant_up_s;
        let big = 1e3;
        // About one spin-up time constant later the speed has covered 1 − 1/e of the way.
        let steps = (tau_up / quad.step_s()).round() as usize;
        for _ in 0..steps {
            quad.step_with_rotor_thrust_commands(&[big; 4], &Vector3::zeros());
        }
        let elapsed = steps as f64 * quad.step_s();
        let expected = max_speed + (start - max_speed) * (-elapsed / tau_up).exp();
        assert_relative_eq!(quad.rotor_speeds_radps()[0], expected, epsilon = 1e-6);
        // Spin-down uses the slower time constant.
        let top = quad.rotor_speeds_radps()[0];
        let tau_down = quad.params().rotor.time_constant_down_s;
        let steps = (tau_down / quad.step_s()).round() as usize;
        for _ in 0..steps {
            quad.step_with_rotor_thrust_commands(&[0.0; 4], &Vector3::zeros());
        }
        let elapsed = steps as f64 * quad.step_s();
        assert_relative_eq!(
            quad.rotor_speeds_radps()[0],
            top * (-elapsed / tau_down).exp(),
            epsilon = 1e-6
        );
    }

    /// Motors cut at hover: each rotor spins down as ω0 e^(−t/τ), so the thrust is
    /// W e^(−2t/τ) and the fall follows v = g t − g τ/2 (1 − e^(−2t/τ)) exactly.
    #[test]
    fn cutting_the_motors_at_hover_gives_the_analytic_spin_down_fall() {
        let mut quad = hovering();
        let tau = quad.params().rotor.time_constant_down_s;
        let g = deckland_core::GRAVITY_MPS2;
        let steps = 1500;
        for _ in 0..steps {
            quad.step_with_rotor_thrust_commands(&[0.0; 4], &Vector3::zeros());
        }
        let t = steps as f64 * quad.step_s();
        let decay = 1.0 - (-2.0 * t / tau).exp();
        let velocity = g * t - g * tau / 2.0 * decay;
        let drop = g * t * t / 2.0 - g * tau / 2.0 * (t - tau / 2.0 * decay);
        let state = quad.state();
        // RK4's truncation error with a 12.5 ms thrust decay and 1 ms steps is ~1e-9 m/s.
        assert_relative_eq!(state.velocity_in_world_mps.z, velocity, epsilon = 1e-8);
        assert_relative_eq!(state.position_in_world_m.z, -10.0 + drop, epsilon = 1e-8);
        assert_relative_eq!(
            state.angular_velocity_in_body_radps.norm(),
            0.0,
            epsilon = 1e-12
        );
    }

    /// With unequal rotor commands (thrust change, roll, pitch and yaw torques, all through the
    /// spin-up and spin-down lags) the coupled model still converges at fourth order.
    #[test]
    fn rotor_model_and_rigid_body_together_keep_fourth_order() {
        let commands = [4.6, 2.9, 3.4, 4.1];
        let run = |step_s: f64| {
            let mut quad = Quadrotor::new(
                QuadrotorParams::default(),
                RigidBodyState::at_rest(Vector3::new(0.0, 0.0, -10.0)),
                step_s,
            )
            .unwrap();
            let steps = (0.4 / step_s).round() as usize;
            for _ in 0..steps {
                quad.step_with_rotor_thrust_commands(&commands, &Vector3::zeros());
            }
            *quad.state()
        };
        let reference = run(0.01 / 32.0);
        let error = |step_s: f64| {
            let s = run(step_s);
            (s.position_in_world_m - reference.position_in_world_m).norm()
                + (s.velocity_in_world_mps - reference.velocity_in_world_mps).norm()
                + (s.world_from_body.coords - reference.world_from_body.coords).norm()
                + (s.angular_velocity_in_body_radps - reference.angular_velocity_in_body_radps)
                    .norm()
        };
        let ratio = error(0.01) / error(0.005);
        assert!((13.0..19.0).contains(&ratio), "error ratio {ratio}");
        // The commands did move the vehicle: it rolled, pitched and yawed.
        assert!(reference.world_from_body.angle() > 0.1);
    }

    #[test]
    fn disturbance_force_accelerates_the_body() {
        let mut quad = hovering();
        let force = Vector3::new(1.5, -3.0, 0.0);
        let weight = quad.params().weight_n();
        for _ in 0..1000 {
            quad.step_ideal_force(&UnitQuaternion::identity(), weight, &force);
        }
        let expected_velocity = force / quad.params().mass_kg;
        assert_relative_eq!(
            quad.state().velocity_in_world_mps,
            expected_velocity,
            epsilon = 1e-9
        );
    }

    #[test]
    fn bad_step_is_rejected() {
        let err = Quadrotor::new(
            QuadrotorParams::default(),
            RigidBodyState::at_rest(Vector3::zeros()),
            0.0,
        )
        .unwrap_err();
        assert!(err.to_string().contains("step_s"));
    }
}
