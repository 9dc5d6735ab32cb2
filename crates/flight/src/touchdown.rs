//! Touchdown by contact: descend until the landing gear meets the deck, feel it in the IMU,
//! then cut the motors, as a real multirotor's land detector does.
//!
//! The paper cuts at a measured height `d_cut` (0.4 m) and lets the vehicle drop the rest. That
//! needs a trusted height to the last centimetre, and drops the vehicle onto a deck that may be
//! rising toward it. Here the landing law keeps flying down until the deck carries the
//! vehicle: once the gear touches, the accelerometer's specific force exceeds what the thrust
//! the stack commanded explains. The residual
//! `r = −e3 · (R f − (u_f − g e3))` (world up, m/s²; `f` the IMU's specific force in body axes,
//! `u_f` the acceleration commanded, gravity included) is zero in free flight up to the
//! autopilot's tracking error and drag, and on the deck is the load the deck takes per unit
//! mass: the law's `k3 w_d` push into the deck once the vehicle stops (0.7 m/s² with the default
//! gains), more at the moment of impact.
//!
//! The detector arms once a measured height falls to `arm_height_m` (high above the deck a
//! gust is never a touchdown) and fires when the residual, averaged with the time constant
//! `window_s`, exceeds `residual_mps2`, or a single sample exceeds `jolt_mps2` (a hard touch).

use nalgebra::{UnitQuaternion, Vector3};

use deckland_core::{GRAVITY_MPS2, Nanos, OutOfRange, check_range};
use deckland_ibvs::InertialSample;

/// The land detector's thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactDetection {
    /// Armed once a measured height is at or below this (m).
    pub arm_height_m: f64,
    /// Fires when the averaged residual exceeds this (m/s²): half the default law's push.
    pub residual_mps2: f64,
    /// The averaging time constant (s).
    pub window_s: f64,
    /// Fires at once when one sample's residual exceeds this (m/s²).
    pub jolt_mps2: f64,
}

impl Default for ContactDetection {
    fn default() -> Self {
        Self {
            arm_height_m: 1.0,
            residual_mps2: 0.35,
            window_s: 0.1,
            jolt_mps2: 3.0,
        }
    }
}

impl ContactDetection {
    /// Checks the thresholds (named by their scenario keys).
    pub fn validate(&self) -> Result<(), OutOfRange> {
        check_range(
            "touchdown.contact_arm_height_m",
            self.arm_height_m,
            0.01,
            100.0,
            "[0.01, 100] m",
        )?;
        check_range(
            "touchdown.contact_residual_mps2",
            self.residual_mps2,
            0.01,
            100.0,
            "[0.01, 100] m/s²",
        )?;
        check_range(
            "touchdown.contact_window_s",
            self.window_s,
            1e-3,
            10.0,
            "[0.001, 10] s",
        )?;
        check_range(
            "touchdown.contact_jolt_mps2",
            self.jolt_mps2,
            0.1,
            1000.0,
            "[0.1, 1000] m/s²",
        )?;
        Ok(())
    }
}

/// The land detector's state (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct ContactDetector {
    config: ContactDetection,
    armed: bool,
    /// The averaged residual (m/s²).
    residual_mps2: f64,
    /// The newest IMU sample already counted (ns).
    counted_ns: Option<Nanos>,
    detected: bool,
    /// A floor under the residual threshold (m/s²), and twice it under the jolt's.
    residual_floor_mps2: f64,
}

impl ContactDetector {
    /// A disarmed detector.
    pub fn new(config: ContactDetection) -> Self {
        Self {
            config,
            armed: false,
            residual_mps2: 0.0,
            counted_ns: None,
            detected: false,
            residual_floor_mps2: 0.0,
        }
    }

    /// Raises the residual threshold to at least `floor_mps2` (and the jolt's to twice it):
    /// the law at sea pushes into the deck with `k3 w_d`, more than a gust's innovation, and
    /// sets the floor at half of that push.
    pub fn set_residual_floor(&mut self, floor_mps2: f64) {
        self.residual_floor_mps2 = floor_mps2.max(0.0);
    }

    /// The averaged residual (m/s²).
    pub fn residual_mps2(&self) -> f64 {
        self.residual_mps2
    }

    /// The newest IMU sample counted (ns).
    pub fn counted_ns(&self) -> Option<Nanos> {
        self.counted_ns
    }

    /// Whether a measured height has armed it.
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// Feeds the newest measured height (m), if any.
    pub fn on_height(&mut self, height_m: Option<f64>) {
        self.armed |= height_m.is_some_and(|d| d <= self.config.arm_height_m);
    }

    /// Counts the IMU samples not yet counted, against the acceleration the stack commanded
    /// over them (`None`: it commanded none, so nothing can be told) and the attitude estimate
    /// `attitude_at`; returns whether the deck has been felt (latched).
    pub fn update(
        &mut self,
        samples: &[InertialSample],
        commanded_acceleration_in_world_mps2: Option<&Vector3<f64>>,
        attitude_at: impl Fn(Nanos) -> Option<UnitQuaternion<f64>>,
    ) -> bool {
        for sample in samples {
            if self.counted_ns.is_some_and(|t| sample.time_ns <= t) {
                continue;
            }
            let previous = self.counted_ns.replace(sample.time_ns);
            let (Some(commanded), Some(attitude), true) = (
                commanded_acceleration_in_world_mps2,
                attitude_at(sample.time_ns),
                self.armed,
            ) else {
                continue;
            };
            let measured = attitude.transform_vector(&sample.specific_force_in_body_mps2);
            let expected = commanded - Vector3::z() * GRAVITY_MPS2;
            let residual = -(measured - expected).z;
            let dt_s = previous.map_or(0.0, |t| (sample.time_ns - t) as f64 * 1e-9);
            let weight = (dt_s / self.config.window_s).min(1.0);
            self.residual_mps2 += weight * (residual - self.residual_mps2);
            let floor = self.residual_floor_mps2;
            self.detected |= self.residual_mps2 > self.config.residual_mps2.max(floor)
                || residual > self.config.jolt_mps2.max(2.0 * floor);
        }
        self.detected
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(time_ns: Nanos, up_mps2: f64) -> InertialSample {
        InertialSample {
            time_ns,
            gyro_in_body_radps: Vector3::zeros(),
            specific_force_in_body_mps2: Vector3::new(0.0, 0.0, -up_mps2),
        }
    }

    /// Level, commanding a hover: the expected specific force is g up.
    fn feed(detector: &mut ContactDetector, from_ms: u64, to_ms: u64, up_mps2: f64) -> bool {
        let samples: Vec<_> = (from_ms..to_ms)
            .map(|ms| sample(ms * 1_000_000, up_mps2))
            .collect();
        detector.update(&samples, Some(&Vector3::zeros()), |_| {
            Some(UnitQuaternion::identity())
        })
    }

    #[test]
    fn free_flight_is_not_a_touchdown_and_a_carried_load_is() {
        let mut detector = ContactDetector::new(ContactDetection::default());
        detector.on_height(Some(0.5));
        assert!(!feed(&mut detector, 0, 1000, GRAVITY_MPS2 + 0.1));
        // The deck takes 0.7 m/s² of the law's push: detected within a few windows.
        assert!(!feed(&mut detector, 1000, 1010, GRAVITY_MPS2 + 0.7));
        assert!(feed(&mut detector, 1010, 1300, GRAVITY_MPS2 + 0.7));
        // Latched.
        assert!(feed(&mut detector, 1300, 1400, GRAVITY_MPS2));
    }

    #[test]
    fn a_jolt_is_felt_at_once_but_only_once_armed() {
        let mut detector = ContactDetector::new(ContactDetection::default());
        assert!(!feed(&mut detector, 0, 5, GRAVITY_MPS2 + 20.0), "not armed");
        detector.on_height(Some(2.0));
        assert!(!detector.armed());
        detector.on_height(Some(0.9));
        assert!(feed(&mut detector, 5, 6, GRAVITY_MPS2 + 20.0));
    }

    #[test]
    fn without_a_commanded_acceleration_nothing_is_told() {
        let mut detector = ContactDetector::new(ContactDetection::default());
        detector.on_height(Some(0.5));
        let samples: Vec<_> = (0..500)
            .map(|ms| sample(ms * 1_000_000, GRAVITY_MPS2 + 5.0))
            .collect();
        assert!(!detector.update(&samples, None, |_| Some(UnitQuaternion::identity())));
    }
}
