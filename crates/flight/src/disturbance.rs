//! The disturbance observer: the external force per unit mass on the vehicle (wind, drag, a
//! mass or thrust error), estimated from what the flight computer has.
//!
//! The stack commands an acceleration `u` (world NED, m/s², kinematic, gravity included as the
//! autopilot adds it). The vehicle's kinematic acceleration is `a = R f + g e3` from the
//! accelerometer's specific force `f` and the attitude estimate `R`. If the autopilot realised
//! `u` exactly, `a − u` would be the disturbance `μ_w/m`. It realises it late: its attitude loop
//! turns the thrust in about a tenth of a second. So the command is first passed through a
//! first-order model of that lag (time constant `autopilot_lag_s`), `u_lag`, and the residual
//! `r = a − u_lag` is low-pass filtered with the observer's time constant `time_constant_s`:
//!
//! ```text
//! u̇_lag = (u − u_lag)/τ_ap,     μ̂̇ = (a − u_lag − μ̂)/τ.
//! ```
//!
//! With an exact lag model the estimation error `μ̃ = μ_w/m − μ̂` obeys `μ̃̇ = −μ̃/τ + μ̇_w/m`
//! whatever the control does (the separation that makes a feedforward of `μ̂` safe): a steady
//! force is learnt in a few `τ`, and a slowly varying one is followed with an error of at most
//! `τ · max|μ̇_w|/m`. What the lag model misses (rotor lag, tilt or thrust limits) enters `μ̂`
//! too; the estimate's norm is clamped to `max_mps2` so that a saturated autopilot cannot wind
//! it up. An accelerometer bias `b` enters `μ̂` as `R b`: the vehicle is then steered by `b`,
//! a residual of the bias's size.
//!
//! The observer learns only while the stack itself commands the acceleration (the landing
//! law): under the autopilot's own position loop the stack does not know `u`, and the estimate
//! is held.
//!
//! Frames: world NED. Pure: times are the IMU's nanoseconds.

use nalgebra::{UnitQuaternion, Vector3};

use deckland_core::{GRAVITY_MPS2, Nanos, OutOfRange, check_range};
use deckland_ibvs::InertialSample;

/// The observer's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceObserverConfig {
    /// The estimate's time constant `τ` (s).
    pub time_constant_s: f64,
    /// The time constant of the autopilot's acceleration response `τ_ap` (s).
    pub autopilot_lag_s: f64,
    /// The largest estimate (m/s²).
    pub max_mps2: f64,
}

impl Default for DisturbanceObserverConfig {
    fn default() -> Self {
        Self {
            // A quarter second: three times the autopilot's lag (the lag model's error averages
            // out), fast enough to follow the gusts of 13 m/s of relative wind. Chosen on the
            // sea-state-4-ideal campaign: 0.25 s landed 99.0 % (lateral error p95 0.097 m)
            // where 0.5 s landed 98.9 % (0.140 m).
            time_constant_s: 0.25,
            // The simulated PX4's attitude loop with rotor lag settles a tilt step in about
            // 0.2 s: a first-order lag of a tenth of that is its centre of mass.
            autopilot_lag_s: 0.08,
            // 5 m/s²: a 30° tilt's worth of thrust; more than a Beaufort-6 gust pushes a 1.5 kg
            // quadrotor with, far less than the autopilot's tilt limit allows.
            max_mps2: 5.0,
        }
    }
}

impl DisturbanceObserverConfig {
    /// Checks the settings, named by their scenario keys.
    pub fn validate(&self) -> Result<(), OutOfRange> {
        check_range(
            "controller.disturbance_time_constant_s",
            self.time_constant_s,
            0.01,
            100.0,
            "[0.01, 100] s",
        )?;
        check_range(
            "controller.autopilot_lag_s",
            self.autopilot_lag_s,
            0.0,
            1.0,
            "[0, 1] s",
        )?;
        check_range(
            "controller.max_disturbance_mps2",
            self.max_mps2,
            0.0,
            50.0,
            "[0, 50] m/s²",
        )?;
        Ok(())
    }
}

/// The observer's state.
#[derive(Debug, Clone, PartialEq)]
pub struct DisturbanceObserver {
    config: DisturbanceObserverConfig,
    estimate_in_world_mps2: Vector3<f64>,
    /// The command through the lag model (world, m/s²); `None` before the first command.
    lagged_command_in_world_mps2: Option<Vector3<f64>>,
    /// The newest IMU sample counted (ns).
    counted_ns: Option<Nanos>,
}

impl DisturbanceObserver {
    /// An observer that has learnt nothing (the estimate is zero).
    pub fn new(config: DisturbanceObserverConfig) -> Self {
        Self {
            config,
            estimate_in_world_mps2: Vector3::zeros(),
            lagged_command_in_world_mps2: None,
            counted_ns: None,
        }
    }

    /// The settings.
    pub fn config(&self) -> &DisturbanceObserverConfig {
        &self.config
    }

    /// `μ̂`, the estimated disturbance per unit mass (world NED, m/s²).
    pub fn estimate_in_world_mps2(&self) -> Vector3<f64> {
        self.estimate_in_world_mps2
    }

    /// Counts the IMU samples newer than the last counted, each against the acceleration the
    /// stack commanded over it (`None`: the autopilot's own loop flew it, so the estimate is
    /// held and the lag model restarts at the next command), with the attitude estimate
    /// `attitude_at`.
    pub fn update(
        &mut self,
        samples: &[InertialSample],
        commanded_in_world_mps2: Option<&Vector3<f64>>,
        attitude_at: impl Fn(Nanos) -> Option<UnitQuaternion<f64>>,
    ) {
        let first = samples.partition_point(|s| self.counted_ns.is_some_and(|t| s.time_ns <= t));
        for sample in &samples[first..] {
            let previous = self.counted_ns.replace(sample.time_ns);
            let Some(commanded) = commanded_in_world_mps2 else {
                self.lagged_command_in_world_mps2 = None;
                continue;
            };
            let Some(attitude) = attitude_at(sample.time_ns) else {
                continue;
            };
            let dt_s = previous.map_or(0.0, |t| (sample.time_ns - t) as f64 * 1e-9);
            let lagged = self.lagged_command_in_world_mps2.get_or_insert(*commanded);
            *lagged += (commanded - *lagged) * fraction(dt_s, self.config.autopilot_lag_s);
            let measured = attitude.transform_vector(&sample.specific_force_in_body_mps2)
                + Vector3::z() * GRAVITY_MPS2;
            let residual = measured - *lagged;
            self.estimate_in_world_mps2 += (residual - self.estimate_in_world_mps2)
                * fraction(dt_s, self.config.time_constant_s);
            let norm = self.estimate_in_world_mps2.norm();
            if norm > self.config.max_mps2 {
                self.estimate_in_world_mps2 *= self.config.max_mps2 / norm;
            }
        }
    }
}

/// The exact step of a first-order lag over `dt_s` with time constant `tau_s` (1 for no lag).
fn fraction(dt_s: f64, tau_s: f64) -> f64 {
    if tau_s <= 0.0 {
        1.0
    } else {
        1.0 - (-dt_s / tau_s).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// A vehicle whose autopilot realises the command through the same first-order lag, under
    /// a disturbance `disturbance(t)`: the observer's input at 1 kHz, level attitude.
    fn run(
        observer: &mut DisturbanceObserver,
        from_ms: u64,
        to_ms: u64,
        command: impl Fn(f64) -> Vector3<f64>,
        disturbance: impl Fn(f64) -> Vector3<f64>,
        realised: &mut Vector3<f64>,
    ) {
        let lag = observer.config.autopilot_lag_s;
        for ms in from_ms..to_ms {
            let t = ms as f64 * 1e-3;
            let u = command(t);
            *realised += (u - *realised) * fraction(1e-3, lag);
            let acceleration = *realised + disturbance(t);
            let sample = InertialSample {
                time_ns: ms * 1_000_000,
                gyro_in_body_radps: Vector3::zeros(),
                specific_force_in_body_mps2: acceleration - Vector3::z() * GRAVITY_MPS2,
            };
            observer.update(&[sample], Some(&u), |_| Some(UnitQuaternion::identity()));
        }
    }

    #[test]
    fn a_steady_force_is_learnt_in_a_few_time_constants_whatever_is_commanded() {
        let mut observer = DisturbanceObserver::new(DisturbanceObserverConfig::default());
        let force = Vector3::new(2.0, -1.0, -1.3);
        // A command that swings by 1 m/s² at 1 Hz: the lag model takes it out. The vehicle
        // starts flying it, as the lag model assumes of its first command.
        let command = |t: f64| Vector3::new((std::f64::consts::TAU * t).sin(), 0.0, 0.2);
        let mut realised = command(0.0);
        let tau_ms = (observer.config.time_constant_s * 1e3).round() as u64;
        run(&mut observer, 1, tau_ms, command, |_| force, &mut realised);
        let after_one_tau = observer.estimate_in_world_mps2();
        assert_relative_eq!(
            after_one_tau,
            force * (1.0 - (-1.0f64).exp()),
            epsilon = 0.02
        );
        run(
            &mut observer,
            tau_ms,
            10 * tau_ms,
            command,
            |_| force,
            &mut realised,
        );
        assert_relative_eq!(observer.estimate_in_world_mps2(), force, epsilon = 1e-3);
    }

    #[test]
    fn a_slowly_varying_force_is_followed_within_tau_times_its_rate() {
        let config = DisturbanceObserverConfig::default();
        let mut observer = DisturbanceObserver::new(config);
        let mut realised = Vector3::zeros();
        // A ramp of 0.4 m/s³: the first-order filter lags it by τ·0.4.
        let ramp = |t: f64| Vector3::new(0.4 * t, 0.0, 0.0);
        run(
            &mut observer,
            1,
            5000,
            |_| Vector3::zeros(),
            ramp,
            &mut realised,
        );
        let error = ramp(4.999) - observer.estimate_in_world_mps2();
        assert_relative_eq!(error.x, 0.4 * config.time_constant_s, epsilon = 2e-3);
    }

    #[test]
    fn the_estimate_is_held_without_a_command_and_clamped() {
        let config = DisturbanceObserverConfig::default();
        let mut observer = DisturbanceObserver::new(config);
        let mut realised = Vector3::zeros();
        run(
            &mut observer,
            1,
            5000,
            |_| Vector3::zeros(),
            |_| Vector3::new(0.0, 20.0, 0.0),
            &mut realised,
        );
        assert_relative_eq!(
            observer.estimate_in_world_mps2(),
            Vector3::new(0.0, config.max_mps2, 0.0),
            epsilon = 1e-9
        );
        // A sample the stack did not command: held.
        let sample = InertialSample {
            time_ns: 6_000_000_000,
            gyro_in_body_radps: Vector3::zeros(),
            specific_force_in_body_mps2: Vector3::zeros(),
        };
        observer.update(&[sample], None, |_| Some(UnitQuaternion::identity()));
        assert_relative_eq!(observer.estimate_in_world_mps2().y, config.max_mps2);
        // An old sample again is not counted twice.
        observer.update(&[sample], Some(&Vector3::zeros()), |_| {
            Some(UnitQuaternion::identity())
        });
        assert_relative_eq!(observer.estimate_in_world_mps2().y, config.max_mps2);
    }

    #[test]
    fn the_specific_force_is_turned_into_the_world_with_the_attitude() {
        // Tilted 30° in roll and hovering with a 1 m/s² push east: the body reads it rotated.
        let mut observer = DisturbanceObserver::new(DisturbanceObserverConfig {
            autopilot_lag_s: 0.0,
            ..Default::default()
        });
        let attitude = UnitQuaternion::from_euler_angles(0.5, 0.0, 0.0);
        let acceleration = Vector3::new(0.0, 1.0, 0.0);
        let samples: Vec<_> = (1..5000u64)
            .map(|ms| InertialSample {
                time_ns: ms * 1_000_000,
                gyro_in_body_radps: Vector3::zeros(),
                specific_force_in_body_mps2: attitude
                    .inverse_transform_vector(&(acceleration - Vector3::z() * GRAVITY_MPS2)),
            })
            .collect();
        observer.update(&samples, Some(&Vector3::zeros()), |_| Some(attitude));
        assert_relative_eq!(
            observer.estimate_in_world_mps2(),
            acceleration,
            epsilon = 1e-3
        );
    }

    #[test]
    fn settings_out_of_range_are_named() {
        let bad = DisturbanceObserverConfig {
            time_constant_s: 0.0,
            ..Default::default()
        };
        let err = bad.validate().unwrap_err();
        assert!(
            err.to_string().contains("disturbance_time_constant_s"),
            "{err}"
        );
    }
}
