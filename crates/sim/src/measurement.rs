//! Measurement sources: what turns the world into the paper's visual features.
//!
//! [`IdealMeasurement`] computes `{q, W, η}` from the true state, exactly as the paper defines
//! them, plus optional bounded noise (the theorem's `μ_m`). It is the seam the camera pipeline
//! replaces: anything implementing [`MeasurementSource`] can drive the landing law.

use nalgebra::{UnitVector3, Vector3};
use rand::RngExt;
use rand::rngs::ChaCha8Rng;

use deckland_ibvs::VisualMeasurement;
use deckland_vehicle::RigidBodyState;
use deckland_vessel::DeckState;

/// The true state of the world at one instant, as the simulator knows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthSnapshot {
    /// Simulation time (ns).
    pub time_ns: u64,
    /// The vehicle.
    pub body: RigidBodyState,
    /// The deck's reference point (target centre).
    pub deck: DeckState,
}

impl TruthSnapshot {
    /// Height of the vehicle above the (level) deck plane, `d` (m).
    pub fn height_m(&self) -> f64 {
        self.deck.position_in_world_m.z - self.body.position_in_world_m.z
    }

    /// Vehicle velocity relative to the deck, world frame (m/s).
    pub fn relative_velocity_in_world_mps(&self) -> Vector3<f64> {
        self.body.velocity_in_world_mps - self.deck.velocity_in_world_mps
    }

    /// Horizontal distance from the vehicle to the target centre (m).
    pub fn lateral_error_m(&self) -> f64 {
        (self.body.position_in_world_m - self.deck.position_in_world_m)
            .xy()
            .norm()
    }
}

/// Produces the landing law's input.
pub trait MeasurementSource {
    /// The measurement at `truth.time_ns`.
    fn measure(&mut self, truth: &TruthSnapshot) -> VisualMeasurement;
}

/// Features from the true state, with optional noise drawn uniformly from balls of the given
/// radii (so the bounds the convergence condition needs hold by construction).
#[derive(Debug)]
pub struct IdealMeasurement {
    landmarks_in_deck_m: Vec<Vector3<f64>>,
    centroid_noise_bound: f64,
    flow_noise_bound_per_s: f64,
    rng: ChaCha8Rng,
}

impl IdealMeasurement {
    /// A source seeing `landmarks_in_deck_m` (offsets from the deck reference point, in the deck
    /// frame).
    pub fn new(
        landmarks_in_deck_m: Vec<Vector3<f64>>,
        centroid_noise_bound: f64,
        flow_noise_bound_per_s: f64,
        rng: ChaCha8Rng,
    ) -> Self {
        Self {
            landmarks_in_deck_m,
            centroid_noise_bound,
            flow_noise_bound_per_s,
            rng,
        }
    }

    /// A sample uniform in the ball of radius `radius` (rejection from the cube: deterministic for
    /// a given generator, no extra distribution code).
    fn ball_noise(&mut self, radius: f64) -> Vector3<f64> {
        if radius == 0.0 {
            return Vector3::zeros();
        }
        loop {
            let v = Vector3::new(
                self.rng.random_range(-1.0..1.0),
                self.rng.random_range(-1.0..1.0),
                self.rng.random_range(-1.0..1.0),
            );
            if v.norm_squared() <= 1.0 {
                return v * radius;
            }
        }
    }
}

impl MeasurementSource for IdealMeasurement {
    fn measure(&mut self, truth: &TruthSnapshot) -> VisualMeasurement {
        let body_from_world = truth.body.world_from_body.inverse().to_rotation_matrix();
        let eta = UnitVector3::new_unchecked(body_from_world * Vector3::z());
        // q = (1/n) Σ p_i / (ηᵀp_i), p_i = P_i/‖P_i‖ the spherical image of landmark i (paper
        // section IV-E). The norm cancels, p_i/(ηᵀp_i) = P_i/(ηᵀP_i); for a level deck q = C/d.
        let deck_in_body =
            body_from_world * (truth.deck.position_in_world_m - truth.body.position_in_world_m);
        let mut q_sum = Vector3::zeros();
        for offset in &self.landmarks_in_deck_m {
            let p_in_body = deck_in_body + body_from_world * (truth.deck.world_from_deck * offset);
            q_sum += p_in_body / eta.dot(&p_in_body);
        }
        let height = truth.height_m();
        let centroid_q = q_sum / self.landmarks_in_deck_m.len() as f64;
        let flow_w_per_s = body_from_world * truth.relative_velocity_in_world_mps() / height;
        let q_noise = self.ball_noise(self.centroid_noise_bound);
        let w_noise = self.ball_noise(self.flow_noise_bound_per_s);
        VisualMeasurement {
            time_ns: truth.time_ns,
            centroid_q: centroid_q + q_noise,
            flow_w_per_s: flow_w_per_s + w_noise,
            deck_normal_in_body: eta,
            height_m: Some(height),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{RngStream, stream_rng};
    use approx::assert_relative_eq;
    use deckland_vehicle::EulerZyx;

    fn square(side: f64) -> Vec<Vector3<f64>> {
        let h = side / 2.0;
        vec![
            Vector3::new(h, h, 0.0),
            Vector3::new(-h, h, 0.0),
            Vector3::new(-h, -h, 0.0),
            Vector3::new(h, -h, 0.0),
        ]
    }

    fn truth() -> TruthSnapshot {
        let body = RigidBodyState {
            position_in_world_m: Vector3::new(3.0, -2.0, -5.0),
            velocity_in_world_mps: Vector3::new(0.4, 0.1, 0.3),
            world_from_body: EulerZyx {
                roll_rad: 0.2,
                pitch_rad: -0.15,
                yaw_rad: 0.8,
            }
            .world_from_body(),
            angular_velocity_in_body_radps: Vector3::zeros(),
        };
        let deck = DeckState {
            position_in_world_m: Vector3::new(0.5, 0.5, 0.2),
            velocity_in_world_mps: Vector3::new(-0.1, -0.1, 0.05),
            acceleration_in_world_mps2: Vector3::zeros(),
            world_from_deck: deckland_vessel::level_deck(0.4),
        };
        TruthSnapshot {
            time_ns: 7,
            body,
            deck,
        }
    }

    #[test]
    fn centroid_feature_equals_c_over_d_and_flow_equals_relative_velocity_over_d() {
        let truth = truth();
        let mut source = IdealMeasurement::new(
            square(1.0),
            0.0,
            0.0,
            stream_rng(1, RngStream::MeasurementNoise),
        );
        let m = source.measure(&truth);
        let r = truth.body.world_from_body;
        let c = r.inverse_transform_vector(
            &(truth.deck.position_in_world_m - truth.body.position_in_world_m),
        );
        let d = 5.2;
        assert_relative_eq!(truth.height_m(), d, epsilon = 1e-12);
        assert_relative_eq!(m.centroid_q, c / d, epsilon = 1e-12);
        let w = r.inverse_transform_vector(&Vector3::new(0.5, 0.2, 0.25)) / d;
        assert_relative_eq!(m.flow_w_per_s, w, epsilon = 1e-12);
        // η is the world down axis seen from the body, and ηᵀq = 1.
        assert_relative_eq!(
            m.deck_normal_in_body.into_inner(),
            r.inverse_transform_vector(&Vector3::z()),
            epsilon = 1e-15
        );
        assert_relative_eq!(
            m.deck_normal_in_body.dot(&m.centroid_q),
            1.0,
            epsilon = 1e-12
        );
        assert_eq!(m.height_m, Some(truth.height_m()));
        assert_eq!(m.time_ns, 7);
    }

    #[test]
    fn noise_stays_within_its_bounds_and_is_not_degenerate() {
        let truth = truth();
        let mut clean = IdealMeasurement::new(
            square(1.0),
            0.0,
            0.0,
            stream_rng(1, RngStream::MeasurementNoise),
        );
        let mut noisy = IdealMeasurement::new(
            square(1.0),
            0.05,
            0.02,
            stream_rng(1, RngStream::MeasurementNoise),
        );
        let reference = clean.measure(&truth);
        let mut largest_w: f64 = 0.0;
        for _ in 0..2000 {
            let m = noisy.measure(&truth);
            let q_err = (m.centroid_q - reference.centroid_q).norm();
            let w_err = (m.flow_w_per_s - reference.flow_w_per_s).norm();
            assert!(q_err <= 0.05 + 1e-12 && w_err <= 0.02 + 1e-12);
            largest_w = largest_w.max(w_err);
        }
        assert!(
            largest_w > 0.018,
            "noise should fill its ball, largest {largest_w}"
        );
    }
}
