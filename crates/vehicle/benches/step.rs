//! Inner-loop benchmarks: one physics step of the quadrotor (attitude PD, mixer, rotor lag and
//! the RK4 step), and the RK4 step alone. Run with `cargo bench -p deckland-vehicle`.

#![allow(clippy::unwrap_used, reason = "benchmark harness")]

use deckland_vehicle::{
    AttitudeReference, Autopilot, AutopilotParams, BodyWrench, EulerZyx, Quadrotor,
    QuadrotorParams, RigidBodyState,
};
use nalgebra::Vector3;

fn main() {
    divan::main();
}

const STEPS: usize = 1000;

fn quadrotor() -> Quadrotor {
    let body = RigidBodyState::at_rest(Vector3::new(0.0, 0.0, -10.0));
    Quadrotor::new(QuadrotorParams::default(), body, 1e-3).unwrap()
}

/// 1000 inner-loop steps (1 s simulated) tracking a 5° roll, 3° pitch reference.
#[divan::bench]
fn inner_loop_1000_steps(bencher: divan::Bencher) {
    let params = QuadrotorParams::default();
    let autopilot = Autopilot::new(AutopilotParams::default(), &params).unwrap();
    let reference = AttitudeReference::new(EulerZyx {
        roll_rad: 0.087,
        pitch_rad: 0.052,
        yaw_rad: 0.3,
    });
    bencher.with_inputs(quadrotor).bench_local_refs(|quad| {
        for _ in 0..STEPS {
            let state = *quad.state();
            let torque = autopilot.torque_command(
                &reference,
                &state.world_from_body,
                &state.angular_velocity_in_body_radps,
            );
            let command = BodyWrench {
                thrust_n: params.weight_n(),
                torque_in_body_nm: torque,
            };
            quad.step_with_wrench_command(&command, &Vector3::zeros());
        }
    });
}

/// 1000 RK4 steps of the rigid body with a constant wrench.
#[divan::bench]
fn rk4_1000_steps(bencher: divan::Bencher) {
    let params = QuadrotorParams::default();
    let wrench = BodyWrench {
        thrust_n: params.weight_n(),
        torque_in_body_nm: Vector3::new(1e-3, -2e-3, 5e-4),
    };
    let start = RigidBodyState {
        angular_velocity_in_body_radps: Vector3::new(0.1, 0.2, -0.1),
        ..RigidBodyState::at_rest(Vector3::zeros())
    };
    bencher.bench(|| {
        let mut state = start;
        for _ in 0..STEPS {
            state = deckland_vehicle::rk4_step(
                divan::black_box(&state),
                params.mass_kg,
                &params.inertia_diag_kgm2,
                1e-3,
                &[wrench; 3],
                &Vector3::zeros(),
            );
        }
        state
    });
}

/// 1000 attitude-loop torque evaluations on varying attitudes.
#[divan::bench]
fn torque_command_1000(bencher: divan::Bencher) {
    let params = QuadrotorParams::default();
    let autopilot = Autopilot::new(AutopilotParams::default(), &params).unwrap();
    let reference = AttitudeReference::new(EulerZyx {
        roll_rad: 0.087,
        pitch_rad: 0.052,
        yaw_rad: 0.3,
    });
    let attitudes: Vec<_> = (0..1000)
        .map(|k| {
            EulerZyx {
                roll_rad: 1e-4 * k as f64,
                pitch_rad: 0.05,
                yaw_rad: 0.29,
            }
            .world_from_body()
        })
        .collect();
    let omega = Vector3::new(0.1, -0.2, 0.05);
    bencher.bench(|| {
        let mut sum = Vector3::zeros();
        for q in &attitudes {
            sum += autopilot.torque_command(&reference, divan::black_box(q), &omega);
        }
        sum
    });
}

/// 1000 mixer calls.
#[divan::bench]
fn mix_1000(bencher: divan::Bencher) {
    let params = QuadrotorParams::default();
    let mixer = deckland_vehicle::Mixer::new(&params).unwrap();
    let commands: Vec<_> = (0..1000)
        .map(|k| BodyWrench {
            thrust_n: 14.0 + 1e-3 * k as f64,
            torque_in_body_nm: Vector3::new(0.01, -0.02, 0.001),
        })
        .collect();
    bencher.bench(|| {
        let mut sum = 0.0;
        for c in &commands {
            sum += mixer.mix(divan::black_box(c)).rotor_thrusts_n[0];
        }
        sum
    });
}
