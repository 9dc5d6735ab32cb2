//! Control allocation: collective thrust and body torques to the four rotor thrusts.
//!
//! Each rotor `i` at `(x_i, y_i)` in the body plane with thrust `T_i` (along body −z) gives
//! roll torque `−y_i T_i`, pitch torque `x_i T_i` and yaw torque `s_i k_m T_i` (`s_i` from its
//! spin). Stacking the four gives the allocation matrix `A`: `[T, τx, τy, τz]ᵀ = A [T_1..T_4]ᵀ`,
//! which the mixer inverts.
//!
//! Saturation: thrust keeps priority over attitude, and attitude over yaw. The collective thrust
//! is first clamped to what four rotors can give; roll and pitch torques are then scaled down
//! until every rotor is within its limits; yaw, the least important axis for a landing, takes
//! whatever room is left.

use nalgebra::{Matrix4, Vector4};

use crate::error::VehicleError;
use crate::frames::limit;
use crate::params::QuadrotorParams;
use crate::rigid_body::BodyWrench;

/// Rotor thrusts for a commanded wrench, and what they actually produce.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixerOutput {
    /// Thrust commanded to each rotor (N), in [0, max rotor thrust].
    pub rotor_thrusts_n: [f64; 4],
    /// The wrench those rotor thrusts produce (equal to the command when nothing saturates).
    pub achieved: BodyWrench,
    /// True when any limit changed the command.
    pub saturated: bool,
}

/// Allocation matrix, its inverse and the rotor thrust limit.
#[derive(Debug, Clone, PartialEq)]
pub struct Mixer {
    wrench_from_rotor_thrusts: Matrix4<f64>,
    rotor_thrusts_from_wrench: Matrix4<f64>,
    max_rotor_thrust_n: f64,
}

impl Mixer {
    /// Builds the mixer for a rotor layout; fails if the layout cannot control all four axes.
    pub fn new(params: &QuadrotorParams) -> Result<Self, VehicleError> {
        let mut allocation = Matrix4::zeros();
        for (i, (position, spin)) in params
            .rotor_positions_in_body_m
            .iter()
            .zip(params.rotor_spins)
            .enumerate()
        {
            allocation.set_column(
                i,
                &Vector4::new(
                    1.0,
                    -position.y,
                    position.x,
                    spin.yaw_torque_sign() * params.rotor.torque_to_thrust_m,
                ),
            );
        }
        // A well-conditioned layout has singular values within a few orders of magnitude.
        let singular = allocation.singular_values();
        let condition = singular.max() / singular.min();
        let inverse = allocation
            .try_inverse()
            .filter(|_| condition.is_finite() && condition < 1e8);
        let inverse = inverse.ok_or(VehicleError::SingularAllocation)?;
        Ok(Self {
            wrench_from_rotor_thrusts: allocation,
            rotor_thrusts_from_wrench: inverse,
            max_rotor_thrust_n: params.rotor.max_thrust_n(),
        })
    }

    /// The wrench produced by four rotor thrusts.
    pub fn wrench_from_rotor_thrusts(&self, rotor_thrusts_n: &[f64; 4]) -> BodyWrench {
        let w = self.wrench_from_rotor_thrusts * Vector4::from(*rotor_thrusts_n);
        BodyWrench {
            thrust_n: w[0],
            torque_in_body_nm: w.fixed_rows::<3>(1).into_owned(),
        }
    }

    /// Rotor thrusts that realise `command` as closely as the limits allow (see module docs).
    pub fn mix(&self, command: &BodyWrench) -> MixerOutput {
        let b = &self.rotor_thrusts_from_wrench;
        let hi = self.max_rotor_thrust_n;
        let thrust = limit(command.thrust_n, 0.0, 4.0 * hi);
        let tau = &command.torque_in_body_nm;
        let mut rotors = [0.0; 4];
        let mut roll_pitch = [0.0; 4];
        let mut yaw = [0.0; 4];
        for i in 0..4 {
            rotors[i] = b[(i, 0)] * thrust;
            roll_pitch[i] = b[(i, 1)] * tau.x + b[(i, 2)] * tau.y;
            yaw[i] = b[(i, 3)] * tau.z;
        }
        let roll_pitch_scale = largest_feasible_scale(&rotors, &roll_pitch, hi);
        for i in 0..4 {
            rotors[i] += roll_pitch_scale * roll_pitch[i];
        }
        let yaw_scale = largest_feasible_scale(&rotors, &yaw, hi);
        for i in 0..4 {
            // Clamp only guards the last ulp; the scales above keep every rotor within limits.
            rotors[i] = limit(rotors[i] + yaw_scale * yaw[i], 0.0, hi);
        }
        let saturated = thrust != command.thrust_n || roll_pitch_scale < 1.0 || yaw_scale < 1.0;
        MixerOutput {
            rotor_thrusts_n: rotors,
            achieved: self.wrench_from_rotor_thrusts(&rotors),
            saturated,
        }
    }
}

/// Largest `s` in [0, 1] such that `base + s * delta` stays within [0, hi] for every rotor,
/// given that `base` already does.
fn largest_feasible_scale(base: &[f64; 4], delta: &[f64; 4], hi: f64) -> f64 {
    let mut scale: f64 = 1.0;
    for (b, d) in base.iter().zip(delta) {
        // Divide only for rotors that the full delta would push out of range (the common,
        // unsaturated case does no division at all).
        let end = b + d;
        if end > hi {
            scale = scale.min((hi - b) / d);
        } else if end < 0.0 {
            scale = scale.min(-b / d);
        }
    }
    limit(scale, 0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::Vector3;

    fn mixer() -> Mixer {
        Mixer::new(&QuadrotorParams::default()).unwrap()
    }

    #[test]
    fn unsaturated_commands_are_realised_exactly() {
        let m = mixer();
        let command = BodyWrench {
            thrust_n: 15.0,
            torque_in_body_nm: Vector3::new(0.3, -0.2, 0.05),
        };
        let out = m.mix(&command);
        assert!(!out.saturated);
        assert_relative_eq!(out.achieved.thrust_n, command.thrust_n, epsilon = 1e-12);
        assert_relative_eq!(
            out.achieved.torque_in_body_nm,
            command.torque_in_body_nm,
            epsilon = 1e-12
        );
    }

    #[test]
    fn positive_roll_torque_speeds_up_the_left_rotors() {
        // Roll right (positive about FRD x) needs more lift on the left (y < 0).
        let out = mixer().mix(&BodyWrench {
            thrust_n: 14.0,
            torque_in_body_nm: Vector3::new(0.2, 0.0, 0.0),
        });
        let params = QuadrotorParams::default();
        for (thrust, position) in out
            .rotor_thrusts_n
            .iter()
            .zip(params.rotor_positions_in_body_m)
        {
            assert_eq!(*thrust > 3.5, position.y < 0.0);
        }
    }

    #[test]
    fn saturation_keeps_thrust_and_gives_up_yaw_first() {
        let m = mixer();
        // Large yaw demand with a feasible roll demand: roll and thrust survive, yaw is cut.
        let command = BodyWrench {
            thrust_n: 20.0,
            torque_in_body_nm: Vector3::new(0.5, 0.0, 2.0),
        };
        let out = m.mix(&command);
        assert!(out.saturated);
        assert_relative_eq!(out.achieved.thrust_n, 20.0, epsilon = 1e-9);
        assert_relative_eq!(out.achieved.torque_in_body_nm.x, 0.5, epsilon = 1e-9);
        assert!(out.achieved.torque_in_body_nm.z > 0.0 && out.achieved.torque_in_body_nm.z < 2.0);

        // Infeasible roll demand: thrust is still kept, roll is scaled down, not reversed.
        let command = BodyWrench {
            thrust_n: 20.0,
            torque_in_body_nm: Vector3::new(5.0, 1.0, 0.0),
        };
        let out = m.mix(&command);
        assert_relative_eq!(out.achieved.thrust_n, 20.0, epsilon = 1e-9);
        let achieved = out.achieved.torque_in_body_nm;
        assert!(achieved.x > 0.0 && achieved.x < 5.0);
        // Scaling preserves the roll/pitch direction.
        assert_relative_eq!(achieved.y / achieved.x, 0.2, epsilon = 1e-9);
        for t in out.rotor_thrusts_n {
            assert!((0.0..=m.max_rotor_thrust_n + 1e-12).contains(&t));
        }
    }

    #[test]
    fn collective_thrust_is_clamped_to_the_rotor_limits() {
        let m = mixer();
        let out = m.mix(&BodyWrench {
            thrust_n: 1e3,
            torque_in_body_nm: Vector3::zeros(),
        });
        assert_relative_eq!(
            out.achieved.thrust_n,
            4.0 * m.max_rotor_thrust_n,
            epsilon = 1e-9
        );
        let out = m.mix(&BodyWrench {
            thrust_n: -5.0,
            torque_in_body_nm: Vector3::zeros(),
        });
        assert_relative_eq!(out.achieved.thrust_n, 0.0, epsilon = 1e-12);
    }

    #[test]
    fn collinear_rotors_are_rejected() {
        let mut params = QuadrotorParams::default();
        for p in &mut params.rotor_positions_in_body_m {
            p.y = 0.0;
        }
        assert_eq!(
            Mixer::new(&params).unwrap_err(),
            VehicleError::SingularAllocation
        );
    }
}
