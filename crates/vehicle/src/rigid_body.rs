//! The 6-DOF rigid body of the paper's section II and its RK4 integrator.
//!
//! State: position and velocity of the centre of mass in the world (NED) frame, attitude
//! `world_from_body`, and angular velocity in the body (FRD) frame. The paper writes the
//! translational equation in body coordinates, `m V̇ = −m Ω×V + F + Rᵀμ_w`; in world coordinates
//! the same law reads `m v̇ = m g e3 − T R e3 + μ_w`, which is what we integrate (no Ω×V term to
//! get wrong). Rotation: `I Ω̇ = −Ω×IΩ + Γ`, `q̇ = ½ q ⊗ (0, Ω)`.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use deckland_core::GRAVITY_MPS2;

/// Kinematic state of the rigid body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBodyState {
    /// Centre of mass in the world frame (NED, m).
    pub position_in_world_m: Vector3<f64>,
    /// Velocity of the centre of mass in the world frame (NED, m/s).
    pub velocity_in_world_mps: Vector3<f64>,
    /// Attitude: rotates body vectors into the world frame (the paper's `R`).
    pub world_from_body: UnitQuaternion<f64>,
    /// Angular velocity of the body relative to the world, in body axes (rad/s), the paper's `Ω`.
    pub angular_velocity_in_body_radps: Vector3<f64>,
}

impl RigidBodyState {
    /// A body at rest at `position_in_world_m`, level, facing north.
    pub fn at_rest(position_in_world_m: Vector3<f64>) -> Self {
        Self {
            position_in_world_m,
            velocity_in_world_mps: Vector3::zeros(),
            world_from_body: UnitQuaternion::identity(),
            angular_velocity_in_body_radps: Vector3::zeros(),
        }
    }

    /// Velocity in body axes, the paper's `V = Rᵀ ξ̇` (m/s).
    pub fn velocity_in_body_mps(&self) -> Vector3<f64> {
        self.world_from_body
            .inverse_transform_vector(&self.velocity_in_world_mps)
    }

    /// Angular momentum about the centre of mass in world axes, `R I Ω` (kg·m²/s).
    pub fn angular_momentum_in_world(&self, inertia_diag_kgm2: &Vector3<f64>) -> Vector3<f64> {
        self.world_from_body.transform_vector(
            &inertia_diag_kgm2.component_mul(&self.angular_velocity_in_body_radps),
        )
    }
}

/// Forces and torques that depend on the state within a step: aerodynamic drag on the
/// air-relative velocity, the landing gear's contact with a moving deck.
pub trait StateLoads {
    /// The force (world axes, N) and the torque about the centre of mass (body axes, N·m) on
    /// the body in `state`, `elapsed_s` into the step.
    fn loads(&self, elapsed_s: f64, state: &RigidBodyState) -> (Vector3<f64>, Vector3<f64>);
}

/// Collective rotor thrust (along body −z) and torque about the centre of mass.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyWrench {
    /// Collective thrust magnitude, acting along body −z (N).
    pub thrust_n: f64,
    /// Torque about the centre of mass in body axes (N·m), the paper's `Γ`.
    pub torque_in_body_nm: Vector3<f64>,
}

/// The state in the vector space RK4 works in: the quaternion is not kept unit inside a step.
#[derive(Clone, Copy)]
struct Stage {
    position: Vector3<f64>,
    velocity: Vector3<f64>,
    attitude: Quaternion<f64>,
    angular_velocity: Vector3<f64>,
}

impl Stage {
    fn from_state(state: &RigidBodyState) -> Self {
        Self {
            position: state.position_in_world_m,
            velocity: state.velocity_in_world_mps,
            attitude: *state.world_from_body.quaternion(),
            angular_velocity: state.angular_velocity_in_body_radps,
        }
    }

    /// `self + h * rate`.
    fn advanced(&self, rate: &Stage, h: f64) -> Stage {
        Stage {
            position: self.position + rate.position * h,
            velocity: self.velocity + rate.velocity * h,
            attitude: self.attitude + rate.attitude * h,
            angular_velocity: self.angular_velocity + rate.angular_velocity * h,
        }
    }
}

/// Per-step constants of the right-hand side, so the stages multiply instead of divide.
struct RateConstants {
    inverse_mass_per_kg: f64,
    /// `(I_z − I_y)/I_x, (I_x − I_z)/I_y, (I_y − I_x)/I_z`: Euler's equations for a diagonal
    /// inertia, `Ω̇ = I⁻¹Γ − (c_x q r, c_y r p, c_z p q)`.
    gyroscopic: Vector3<f64>,
    inverse_inertia_diag: Vector3<f64>,
}

/// Time derivative of the state under a wrench, a world-frame disturbance force and the
/// state-dependent `loads` (evaluated `elapsed_s` into the step).
/// `angular_acceleration_from_torque` is `I⁻¹Γ` for the stage's wrench.
#[inline]
fn rate(
    stage: &Stage,
    thrust_n: f64,
    angular_acceleration_from_torque: &Vector3<f64>,
    disturbance_force_in_world_n: &Vector3<f64>,
    constants: &RateConstants,
    loads: Option<(&dyn StateLoads, f64)>,
) -> Stage {
    let q = &stage.attitude;
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    // Third column of R (body z in world). Inside a step the quaternion leaves the unit sphere
    // by O(h²); using the unit-quaternion formula there is still a consistent fourth-order
    // scheme (the exact solution keeps |q| = 1), and saves a division per stage.
    let body_z_in_world = Vector3::new(
        2.0 * (x * z + w * y),
        2.0 * (y * z - w * x),
        w * w - x * x - y * y + z * z,
    );
    let mut acceleration = Vector3::new(0.0, 0.0, GRAVITY_MPS2)
        + (disturbance_force_in_world_n - body_z_in_world * thrust_n)
            * constants.inverse_mass_per_kg;

    let omega = &stage.angular_velocity;
    let c = &constants.gyroscopic;
    let mut angular_acceleration = angular_acceleration_from_torque
        - Vector3::new(
            c.x * omega.y * omega.z,
            c.y * omega.z * omega.x,
            c.z * omega.x * omega.y,
        );
    if let Some((loads, elapsed_s)) = loads {
        let state = RigidBodyState {
            position_in_world_m: stage.position,
            velocity_in_world_mps: stage.velocity,
            // Off the unit sphere by O(h²) inside a step, as for `body_z_in_world` above.
            world_from_body: UnitQuaternion::new_unchecked(stage.attitude),
            angular_velocity_in_body_radps: stage.angular_velocity,
        };
        let (force, torque) = loads.loads(elapsed_s, &state);
        acceleration += force * constants.inverse_mass_per_kg;
        angular_acceleration += torque.component_mul(&constants.inverse_inertia_diag);
    }

    Stage {
        position: stage.velocity,
        velocity: acceleration,
        attitude: q * Quaternion::from_imag(*omega) * 0.5,
        angular_velocity: angular_acceleration,
    }
}

/// One classical RK4 step of length `step_s`.
///
/// `wrenches` holds the wrench at the start, the middle and the end of the step (RK4 evaluates
/// the right-hand side at those three instants), so a rotor model whose output is known in
/// closed form over the step keeps the full fourth order. The quaternion is renormalised after
/// the step, which does not change the order.
pub fn rk4_step(
    state: &RigidBodyState,
    mass_kg: f64,
    inertia_diag_kgm2: &Vector3<f64>,
    step_s: f64,
    wrenches: &[BodyWrench; 3],
    disturbance_force_in_world_n: &Vector3<f64>,
) -> RigidBodyState {
    rk4_step_with_loads(
        state,
        mass_kg,
        inertia_diag_kgm2,
        step_s,
        wrenches,
        disturbance_force_in_world_n,
        None,
    )
}

/// [`rk4_step`] with state-dependent `loads` added at every stage.
pub fn rk4_step_with_loads(
    state: &RigidBodyState,
    mass_kg: f64,
    inertia_diag_kgm2: &Vector3<f64>,
    step_s: f64,
    wrenches: &[BodyWrench; 3],
    disturbance_force_in_world_n: &Vector3<f64>,
    loads: Option<&dyn StateLoads>,
) -> RigidBodyState {
    let h = step_s;
    let x0 = Stage::from_state(state);
    // Divisions once per step, off the stages' critical path.
    let i = inertia_diag_kgm2;
    let inverse_inertia_diag = i.map(|v| 1.0 / v);
    let constants = RateConstants {
        inverse_mass_per_kg: 1.0 / mass_kg,
        gyroscopic: Vector3::new(
            (i.z - i.y) * inverse_inertia_diag.x,
            (i.x - i.z) * inverse_inertia_diag.y,
            (i.y - i.x) * inverse_inertia_diag.z,
        ),
        inverse_inertia_diag,
    };
    let from_torque = wrenches.map(|w| {
        w.torque_in_body_nm
            .component_mul(&constants.inverse_inertia_diag)
    });
    let f = |s: &Stage, stage: usize, elapsed_s: f64| {
        rate(
            s,
            wrenches[stage].thrust_n,
            &from_torque[stage],
            disturbance_force_in_world_n,
            &constants,
            loads.map(|l| (l, elapsed_s)),
        )
    };
    let k1 = f(&x0, 0, 0.0);
    let k2 = f(&x0.advanced(&k1, 0.5 * h), 1, 0.5 * h);
    let k3 = f(&x0.advanced(&k2, 0.5 * h), 1, 0.5 * h);
    let k4 = f(&x0.advanced(&k3, h), 2, h);
    let sixth = h / 6.0;
    let combine = |a: Vector3<f64>, b, c, d| a + b * 2.0 + c * 2.0 + d;
    RigidBodyState {
        position_in_world_m: x0.position
            + combine(k1.position, k2.position, k3.position, k4.position) * sixth,
        velocity_in_world_mps: x0.velocity
            + combine(k1.velocity, k2.velocity, k3.velocity, k4.velocity) * sixth,
        world_from_body: {
            let q = x0.attitude
                + (k1.attitude + k2.attitude * 2.0 + k3.attitude * 2.0 + k4.attitude) * sixth;
            // One Newton step of 1/√(|q|²) from 1: |q|² − 1 is O(1e-12) after a step, so this
            // is exact to rounding and keeps a square root and a division off the critical path.
            UnitQuaternion::new_unchecked(q * (1.5 - 0.5 * q.norm_squared()))
        },
        angular_velocity_in_body_radps: x0.angular_velocity
            + combine(
                k1.angular_velocity,
                k2.angular_velocity,
                k3.angular_velocity,
                k4.angular_velocity,
            ) * sixth,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const MASS: f64 = 1.5;

    fn inertia() -> Vector3<f64> {
        // Strongly asymmetric so torque-free motion tumbles (a real test of the Euler equations).
        Vector3::new(0.02, 0.035, 0.06)
    }

    fn integrate(
        mut state: RigidBodyState,
        wrench: BodyWrench,
        step_s: f64,
        duration_s: f64,
    ) -> RigidBodyState {
        let steps = (duration_s / step_s).round() as usize;
        for _ in 0..steps {
            state = rk4_step(
                &state,
                MASS,
                &inertia(),
                step_s,
                &[wrench; 3],
                &Vector3::zeros(),
            );
        }
        state
    }

    fn tumbling() -> RigidBodyState {
        RigidBodyState {
            angular_velocity_in_body_radps: Vector3::new(1.0, 3.0, -0.5),
            ..RigidBodyState::at_rest(Vector3::zeros())
        }
    }

    #[test]
    fn free_fall_matches_gravity() {
        let start = RigidBodyState {
            velocity_in_world_mps: Vector3::new(1.0, -2.0, 0.5),
            ..RigidBodyState::at_rest(Vector3::new(0.0, 0.0, -100.0))
        };
        let t = 3.0;
        let end = integrate(start, BodyWrench::default(), 1e-3, t);
        let g = GRAVITY_MPS2;
        let expected = Vector3::new(1.0 * t, -2.0 * t, -100.0 + 0.5 * t + 0.5 * g * t * t);
        assert_relative_eq!(end.position_in_world_m, expected, epsilon = 1e-9);
        assert_relative_eq!(
            end.velocity_in_world_mps,
            Vector3::new(1.0, -2.0, 0.5 + g * t),
            epsilon = 1e-9
        );
    }

    #[test]
    fn hover_thrust_holds_the_body_still() {
        let start = RigidBodyState::at_rest(Vector3::new(1.0, 2.0, -5.0));
        let wrench = BodyWrench {
            thrust_n: MASS * GRAVITY_MPS2,
            ..Default::default()
        };
        let end = integrate(start, wrench, 1e-3, 20.0);
        assert_relative_eq!(
            end.position_in_world_m,
            start.position_in_world_m,
            epsilon = 1e-9
        );
        assert_relative_eq!(end.velocity_in_world_mps.norm(), 0.0, epsilon = 1e-9);
        assert_relative_eq!(end.world_from_body.angle(), 0.0, epsilon = 1e-12);
    }

    #[test]
    fn torque_free_rotation_conserves_world_angular_momentum_and_energy() {
        let start = tumbling();
        let l0 = start.angular_momentum_in_world(&inertia());
        let energy = |s: &RigidBodyState| {
            0.5 * s
                .angular_velocity_in_body_radps
                .dot(&inertia().component_mul(&s.angular_velocity_in_body_radps))
        };
        let e0 = energy(&start);
        let mut state = start;
        for _ in 0..10 {
            state = integrate(state, BodyWrench::default(), 1e-3, 1.0);
            let l = state.angular_momentum_in_world(&inertia());
            assert_relative_eq!(l, l0, epsilon = 1e-8 * l0.norm());
            assert_relative_eq!(energy(&state), e0, epsilon = 1e-8 * e0);
        }
        // It did tumble: the body axes moved a long way.
        assert!(state.world_from_body.angle() > 0.5);
    }

    #[test]
    fn rk4_error_falls_sixteen_fold_when_the_step_halves() {
        let start = tumbling();
        let duration = 2.0;
        let reference = integrate(start, BodyWrench::default(), 1e-3 / 16.0, duration);
        let error = |step: f64| {
            let end = integrate(start, BodyWrench::default(), step, duration);
            (end.angular_velocity_in_body_radps - reference.angular_velocity_in_body_radps).norm()
                + (end.world_from_body.coords - reference.world_from_body.coords).norm()
        };
        let coarse = error(0.02);
        let fine = error(0.01);
        let ratio = coarse / fine;
        assert!(
            (13.0..19.0).contains(&ratio),
            "error ratio {ratio} (coarse {coarse}, fine {fine})"
        );
    }

    #[test]
    fn constant_torque_spins_up_about_a_principal_axis() {
        let torque = Vector3::new(0.0, 0.0, 0.012);
        let wrench = BodyWrench {
            torque_in_body_nm: torque,
            ..Default::default()
        };
        let end = integrate(RigidBodyState::at_rest(Vector3::zeros()), wrench, 1e-3, 2.0);
        let expected_rate = torque.z / inertia().z * 2.0;
        assert_relative_eq!(
            end.angular_velocity_in_body_radps.z,
            expected_rate,
            epsilon = 1e-9
        );
        let expected_angle = 0.5 * torque.z / inertia().z * 4.0;
        assert_relative_eq!(end.world_from_body.angle(), expected_angle, epsilon = 1e-9);
    }
}
