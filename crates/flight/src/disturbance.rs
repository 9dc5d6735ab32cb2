//! The disturbance observer: the external force per unit mass on the vehicle (wind, drag, a
//! mass or thrust error), estimated from what the flight computer has.
//!
//! The stack commands an acceleration `u` (world NED, m/s², kinematic, gravity included as the
//! autopilot adds it). The vehicle's kinematic acceleration is `a = R f + g e3` from the
//! accelerometer's specific force `f` and the attitude estimate `R`. If the autopilot realised
//! `u` exactly, `a − u` would be the disturbance `μ_w/m`. It realises it late: its attitude loop
//! turns the thrust in about a tenth of a second. So the command is first passed through a
//! first-order model of that lag (time constant `autopilot_lag_s`), `u_lag`, and the residual
//! `r = a − u_lag` is low-pass filtered with the observer's time constant `τ`
//! (`time_constant_s` horizontally, `vertical_time_constant_s` along the vertical):
//!
//! ```text
//! u̇_lag = (u − u_lag)/τ_ap,     μ̂̇ = (a − u_lag − μ̂)/τ.
//! ```
//!
//! The vertical estimate is slower. It is fed forward into the vertical loop whose own gain
//! `k3/d` grows as the deck nears, behind the camera's latency: a fast vertical estimate closes
//! a second loop around the same delay, and in a strong headwind (the vehicle tilted 30°, its
//! thrust near its limits) the two rang at about 1.5 Hz, swinging the thrust from its floor to
//! its ceiling and the tilt with it until the target left the view. Horizontally the speed is
//! what holds the lateral error at contact down.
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
//! is held. When the stack takes over, the lag model starts from what the attitude realises,
//! `u_att`: the thrust along the body's −z axis, its size from the vertical balance.
//!
//! The estimate starts at the first IMU sample as `a − u_att`, assuming the vehicle is in
//! steady flight when the stack starts (the autopilot has been flying it): it then leans by
//! exactly the horizontal force it resists (13 m/s of relative wind: some 25°). Starting from
//! zero instead, the hover's hold would level the vehicle and let that force push it a couple
//! of metres back, out of the camera's view, before the filter caught up. The vertical part
//! is not observable from the attitude and starts at zero.
//!
//! Frames: world NED. Pure: times are the IMU's nanoseconds.

use nalgebra::{UnitQuaternion, Vector3};

use deckland_core::{GRAVITY_MPS2, Nanos, OutOfRange, check_range};
use deckland_ibvs::InertialSample;

/// The observer's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceObserverConfig {
    /// The estimate's time constant `τ` in the horizontal (s).
    pub time_constant_s: f64,
    /// The estimate's time constant along the vertical (s).
    pub vertical_time_constant_s: f64,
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
            // Half a second: on the sea-state-4 camera campaign (200 runs) the vertical at
            // 0.25 s rang in 2 strong headwinds (timeouts), and 0.5 s in both axes landed
            // 99.5 % but let the lateral error at contact grow (p95 0.108 m against 0.079).
            vertical_time_constant_s: 0.5,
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
            "controller.vertical_disturbance_time_constant_s",
            self.vertical_time_constant_s,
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
    /// The estimate has been started from the attitude at the first sample.
    started: bool,
}

impl DisturbanceObserver {
    /// An observer that has seen nothing (the estimate is zero until the first IMU sample).
    pub fn new(config: DisturbanceObserverConfig) -> Self {
        Self {
            config,
            estimate_in_world_mps2: Vector3::zeros(),
            lagged_command_in_world_mps2: None,
            counted_ns: None,
            started: false,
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
            let Some(attitude) = attitude_at(sample.time_ns) else {
                continue;
            };
            let measured = attitude.transform_vector(&sample.specific_force_in_body_mps2)
                + Vector3::z() * GRAVITY_MPS2;
            if !self.started {
                // A vehicle in steady flight leans by exactly the force it resists.
                self.estimate_in_world_mps2 =
                    self.clamped(measured - self.realised_by_attitude(&attitude, &measured));
                self.started = true;
            }
            let Some(commanded) = commanded_in_world_mps2 else {
                self.lagged_command_in_world_mps2 = None;
                continue;
            };
            let dt_s = previous.map_or(0.0, |t| (sample.time_ns - t) as f64 * 1e-9);
            let lagged = match &mut self.lagged_command_in_world_mps2 {
                Some(lagged) => lagged,
                // Taking over: the autopilot is still realising what its attitude says.
                None => {
                    let realised = self.realised_by_attitude(&attitude, &measured);
                    self.lagged_command_in_world_mps2.insert(realised)
                }
            };
            *lagged += (commanded - *lagged) * fraction(dt_s, self.config.autopilot_lag_s);
            let residual = measured - *lagged;
            let (horizontal, vertical) = (
                fraction(dt_s, self.config.time_constant_s),
                fraction(dt_s, self.config.vertical_time_constant_s),
            );
            let filtered = self.estimate_in_world_mps2
                + (residual - self.estimate_in_world_mps2)
                    .component_mul(&Vector3::new(horizontal, horizontal, vertical));
            self.estimate_in_world_mps2 = self.clamped(filtered);
        }
    }
}

impl DisturbanceObserver {
    /// `estimate` with its norm clamped to the largest estimate.
    fn clamped(&self, estimate: Vector3<f64>) -> Vector3<f64> {
        let norm = estimate.norm();
        if norm > self.config.max_mps2 {
            estimate * (self.config.max_mps2 / norm)
        } else {
            estimate
        }
    }

    /// The acceleration the thrust along the body's −z axis gives at `attitude` (plus gravity,
    /// as a command counts it), its size from the vertical balance: the measured vertical
    /// acceleration less gravity and the estimated vertical disturbance.
    fn realised_by_attitude(
        &self,
        attitude: &UnitQuaternion<f64>,
        measured_in_world_mps2: &Vector3<f64>,
    ) -> Vector3<f64> {
        let body_down_in_world = attitude.transform_vector(&Vector3::z());
        // Within 84° of level; beyond, the vertical balance says nothing of the thrust.
        let cos_tilt = body_down_in_world.z.max(0.1);
        let thrust_down_mps2 =
            measured_in_world_mps2.z - GRAVITY_MPS2 - self.estimate_in_world_mps2.z;
        body_down_in_world * (thrust_down_mps2 / cos_tilt) + Vector3::z() * GRAVITY_MPS2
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

    /// The attitude that points the thrust for the kinematic acceleration `realised` (gravity
    /// included): the body's z axis along `g e3 − realised`.
    fn attitude_for(realised: &Vector3<f64>) -> UnitQuaternion<f64> {
        let body_down = Vector3::z() * GRAVITY_MPS2 - realised;
        UnitQuaternion::rotation_between(&Vector3::z(), &body_down)
            .unwrap_or_else(UnitQuaternion::identity)
    }

    /// A vehicle whose autopilot realises the command through the same first-order lag, its
    /// attitude turning the thrust to it, under a disturbance `disturbance(t)`: the observer's
    /// input at 1 kHz.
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
            let attitude = attitude_for(realised);
            let acceleration = *realised + disturbance(t);
            let sample = InertialSample {
                time_ns: ms * 1_000_000,
                gyro_in_body_radps: Vector3::zeros(),
                specific_force_in_body_mps2: attitude
                    .inverse_transform_vector(&(acceleration - Vector3::z() * GRAVITY_MPS2)),
            };
            observer.update(&[sample], Some(&u), |_| Some(attitude));
        }
    }

    #[test]
    fn a_force_that_sets_in_is_learnt_in_a_few_time_constants_whatever_is_commanded() {
        let mut observer = DisturbanceObserver::new(DisturbanceObserverConfig::default());
        let force = Vector3::new(2.0, -1.0, -1.3);
        let sets_in_s = 0.5;
        let disturbance = |t: f64| {
            if t < sets_in_s {
                Vector3::zeros()
            } else {
                force
            }
        };
        // A command that swings by 1 m/s² at 1 Hz: the lag model takes it out. The vehicle
        // starts flying it steadily, undisturbed.
        let command = |t: f64| Vector3::new((std::f64::consts::TAU * t).sin(), 0.0, 0.2);
        let mut realised = command(0.0);
        let sets_in_ms = (sets_in_s * 1e3) as u64;
        run(
            &mut observer,
            1,
            sets_in_ms,
            command,
            disturbance,
            &mut realised,
        );
        assert_relative_eq!(
            observer.estimate_in_world_mps2(),
            Vector3::zeros(),
            epsilon = 1e-3
        );
        let tau_ms = (observer.config.time_constant_s * 1e3).round() as u64;
        run(
            &mut observer,
            sets_in_ms,
            sets_in_ms + tau_ms,
            command,
            disturbance,
            &mut realised,
        );
        // One horizontal τ: the horizontal parts at 1 − 1/e, the vertical one at its own τ.
        let vertical_fraction = 1.0
            - (-observer.config.time_constant_s / observer.config.vertical_time_constant_s).exp();
        assert_relative_eq!(
            observer.estimate_in_world_mps2(),
            force.component_mul(&Vector3::new(
                1.0 - (-1.0f64).exp(),
                1.0 - (-1.0f64).exp(),
                vertical_fraction
            )),
            epsilon = 0.02
        );
        run(
            &mut observer,
            sets_in_ms + tau_ms,
            sets_in_ms + 20 * tau_ms,
            command,
            disturbance,
            &mut realised,
        );
        assert_relative_eq!(observer.estimate_in_world_mps2(), force, epsilon = 1e-3);
    }

    #[test]
    fn a_vehicle_in_steady_flight_starts_with_the_horizontal_force_it_leans_against() {
        let mut observer = DisturbanceObserver::new(DisturbanceObserverConfig::default());
        // 13 m/s of relative wind on an Iris: some 4.5 m/s² from ahead, 1 m/s² from the side.
        let force = Vector3::new(-4.5, 1.0, 0.0);
        // The autopilot has been flying it: its acceleration cancels the force.
        let mut realised = -force;
        run(&mut observer, 1, 2, |_| -force, |_| force, &mut realised);
        assert_relative_eq!(observer.estimate_in_world_mps2(), force, epsilon = 1e-9);
        // It stays there while the vehicle keeps flying steadily.
        run(&mut observer, 2, 2000, |_| -force, |_| force, &mut realised);
        assert_relative_eq!(observer.estimate_in_world_mps2(), force, epsilon = 1e-9);
        // Without a command (the autopilot's own loop flying), the start is the same.
        let mut held = DisturbanceObserver::new(DisturbanceObserverConfig::default());
        let attitude = attitude_for(&-force);
        let sample = InertialSample {
            time_ns: 1_000_000,
            gyro_in_body_radps: Vector3::zeros(),
            specific_force_in_body_mps2: attitude
                .inverse_transform_vector(&(-Vector3::z() * GRAVITY_MPS2)),
        };
        held.update(&[sample], None, |_| Some(attitude));
        assert_relative_eq!(held.estimate_in_world_mps2(), force, epsilon = 1e-9);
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
        let bad = DisturbanceObserverConfig {
            vertical_time_constant_s: -1.0,
            ..Default::default()
        };
        let err = bad.validate().unwrap_err();
        assert!(
            err.to_string()
                .contains("vertical_disturbance_time_constant_s"),
            "{err}"
        );
    }
}
