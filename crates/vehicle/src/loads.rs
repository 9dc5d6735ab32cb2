//! The loads that depend on the vehicle's state within a step: aerodynamic drag, and the
//! landing gear's contact with a moving, tilted deck.
//!
//! **Drag.** Linear plus quadratic in the air-relative velocity `v_a = Rᵀ(v − w)` (body axes,
//! `w` the air's velocity): `F_b = −D₁ v_a − D₂ |v_a| ⊙ v_a` per axis. `D₁` is the rotor drag
//! (blade flapping and induced drag of the spinning rotors, linear in the in-plane speed, the
//! dominant term at a small multirotor's speeds), `D₂` the parasitic drag `½ρ C_D A` of the
//! airframe. [`AirDrag::IRIS`]: `D₁ = (0.30, 0.30, 0.10)` N·s/m — rotor-drag identifications of
//! 1–2 kg quadrotors give 0.2–0.5 s⁻¹ per unit mass in the rotor plane, much less along the
//! thrust axis — and `D₂ = (0.020, 0.020, 0.061)` N·s²/m² from ρ = 1.225 kg/m³, `C_D` = 1 and
//! areas of 0.033 m² (side) and 0.10 m² (plan) for the Iris's body, arms and legs. At 8 m/s the
//! drag is about 3.7 N, a quarter of the weight: the vehicle leans about 14° into the wind.
//!
//! **Contact.** Eight contact points, body axes: the four feet, then the four rotor hubs (which
//! touch only once the vehicle has tipped). The deck is the plane through its reference point
//! with normal `n` (deck z, down through the deck), limited to its rectangle. A point at depth
//! `δ = n·(p − p_deck) > 0` inside the rectangle pushes back along `−n` with a spring–damper,
//! `F_n = max(0, k δ + c δ̇)`, and slides with Coulomb friction regularised over a small slip
//! speed, `F_t = −μ F_n v_t / √(|v_t|² + ε²)`, `v_t` its velocity along the deck relative to the
//! deck's own (the deck translates and turns). The deck's pose is held over a physics step and
//! its reference point moved with its velocity.

use nalgebra::{UnitQuaternion, Vector2, Vector3};

use crate::rigid_body::{RigidBodyState, StateLoads};

/// Linear-plus-quadratic drag in body axes (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirDrag {
    /// `D₁` per body axis (N per m/s).
    pub linear_n_per_mps: Vector3<f64>,
    /// `D₂` per body axis (N per (m/s)²).
    pub quadratic_n_per_mps2: Vector3<f64>,
}

impl AirDrag {
    /// No drag: the paper's model.
    pub const NONE: Self = Self {
        linear_n_per_mps: Vector3::new(0.0, 0.0, 0.0),
        quadratic_n_per_mps2: Vector3::new(0.0, 0.0, 0.0),
    };

    /// The 3DR Iris class (module docs).
    pub const IRIS: Self = Self {
        linear_n_per_mps: Vector3::new(0.30, 0.30, 0.10),
        quadratic_n_per_mps2: Vector3::new(0.020, 0.020, 0.061),
    };

    /// Whether every coefficient is zero.
    pub fn is_none(&self) -> bool {
        *self == Self::NONE
    }

    /// The drag (body axes, N) at the air-relative velocity `air_relative_in_body_mps`.
    pub fn force_in_body_n(&self, air_relative_in_body_mps: &Vector3<f64>) -> Vector3<f64> {
        let v = air_relative_in_body_mps;
        -self.linear_n_per_mps.component_mul(v)
            - self
                .quadratic_n_per_mps2
                .component_mul(&v.map(|c| c.abs() * c))
    }
}

/// The points that touch the deck and how stiffly (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandingGear {
    /// The four feet, then the four rotor hubs (body FRD, m from the centre of mass).
    pub contact_points_in_body_m: [Vector3<f64>; 8],
    /// `k` per point (N/m).
    pub stiffness_n_per_m: f64,
    /// `c` per point (N per m/s).
    pub damping_n_per_mps: f64,
    /// `μ`, deck against foot.
    pub friction_coefficient: f64,
    /// `ε` (m/s): below it friction fades linearly, so a foot at rest on a tilted deck creeps
    /// at `ε tan θ / μ` (3 mm/s at 10° for the Iris).
    pub slip_regularisation_mps: f64,
}

/// Feet of the Iris class: four legs under the arms.
pub const FEET: usize = 4;

impl LandingGear {
    /// The 3DR Iris's legs: feet 0.14 m below the centre of mass, 0.22 m apart fore and aft and
    /// 0.36 m across (a stance that tips over past about 52° across and 38° fore–aft), rotor
    /// hubs at the mixer's arm positions. Stiffness 2 kN/m per leg (the vehicle sinks 1.8 mm at
    /// rest), damping 25 N·s/m (about a third of critical), rubber feet on a painted steel
    /// deck, μ = 0.6.
    pub const IRIS: Self = Self {
        contact_points_in_body_m: [
            Vector3::new(0.11, 0.18, 0.14),
            Vector3::new(-0.11, -0.18, 0.14),
            Vector3::new(0.11, -0.18, 0.14),
            Vector3::new(-0.11, 0.18, 0.14),
            Vector3::new(0.13, 0.22, -0.02),
            Vector3::new(-0.13, -0.22, -0.02),
            Vector3::new(0.13, -0.22, -0.02),
            Vector3::new(-0.13, 0.22, -0.02),
        ],
        stiffness_n_per_m: 2000.0,
        damping_n_per_mps: 25.0,
        friction_coefficient: 0.6,
        slip_regularisation_mps: 0.01,
    };

    /// How far the feet reach below the centre of mass, along body z (m).
    pub fn foot_depth_m(&self) -> f64 {
        self.contact_points_in_body_m[..FEET]
            .iter()
            .map(|p| p.z)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Each contact point against `surface` (without its forces).
    pub fn contacts(&self, state: &RigidBodyState, surface: &ContactSurface) -> [PointContact; 8] {
        self.contact_points_in_body_m
            .map(|point| point_contact(state, surface, 0.0, &point).0)
    }

    /// The total force (world, N) and torque (body, N·m) of the contacts.
    fn loads(
        &self,
        state: &RigidBodyState,
        surface: &ContactSurface,
        elapsed_s: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let (mut force, mut torque) = (Vector3::zeros(), Vector3::zeros());
        for point in &self.contact_points_in_body_m {
            // Most points are above the deck most of the time: their velocities are not needed.
            if !touching_at(state, surface, elapsed_s, point) {
                continue;
            }
            let (contact, geometry) = point_contact(state, surface, elapsed_s, point);
            let normal_force = (self.stiffness_n_per_m * contact.depth_m
                + self.damping_n_per_mps * contact.normal_speed_mps)
                .max(0.0);
            let slip = &geometry.slip_velocity_in_world_mps;
            let epsilon = self.slip_regularisation_mps;
            let friction = -slip
                * (self.friction_coefficient * normal_force
                    / (slip.norm_squared() + epsilon * epsilon).sqrt());
            let f = -geometry.normal_in_world * normal_force + friction;
            force += f;
            torque += point.cross(&state.world_from_body.inverse_transform_vector(&f));
        }
        (force, torque)
    }
}

/// The deck as the landing gear meets it over one physics step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactSurface {
    /// The deck's reference point at the step's start (world NED, m).
    pub position_in_world_m: Vector3<f64>,
    /// Its velocity (world, m/s).
    pub velocity_in_world_mps: Vector3<f64>,
    /// The deck's angular velocity (world axes, rad/s).
    pub angular_velocity_in_world_radps: Vector3<f64>,
    /// The deck frame (z down through the deck).
    pub world_from_surface: UnitQuaternion<f64>,
    /// Half its length (deck x) and width (deck y) (m).
    pub half_size_m: Vector2<f64>,
}

/// One contact point against the deck.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointContact {
    /// How far below the deck plane it is (m; negative above).
    pub depth_m: f64,
    /// Its speed into the deck along the normal, relative to the deck (m/s).
    pub normal_speed_mps: f64,
    /// Its speed along the deck relative to the deck (m/s).
    pub slip_speed_mps: f64,
    /// Whether it is over the deck's rectangle.
    pub over_deck: bool,
}

impl PointContact {
    /// Below the plane and over the deck.
    pub fn touching(&self) -> bool {
        self.depth_m > 0.0 && self.over_deck
    }
}

struct ContactGeometry {
    normal_in_world: Vector3<f64>,
    slip_velocity_in_world_mps: Vector3<f64>,
}

/// Where a contact point is: in the world, the deck's reference point now, and the point in
/// deck axes (z its depth below the deck plane).
struct PointPlace {
    point: Vector3<f64>,
    deck_point: Vector3<f64>,
    in_deck: Vector3<f64>,
}

fn place_of(
    state: &RigidBodyState,
    surface: &ContactSurface,
    elapsed_s: f64,
    point_in_body_m: &Vector3<f64>,
) -> PointPlace {
    let lever_in_world = state.world_from_body.transform_vector(point_in_body_m);
    let point = state.position_in_world_m + lever_in_world;
    let deck_point = surface.position_in_world_m + surface.velocity_in_world_mps * elapsed_s;
    let in_deck = surface
        .world_from_surface
        .inverse_transform_vector(&(point - deck_point));
    PointPlace {
        point,
        deck_point,
        in_deck,
    }
}

impl PointPlace {
    fn over_deck(&self, surface: &ContactSurface) -> bool {
        self.in_deck.x.abs() <= surface.half_size_m.x
            && self.in_deck.y.abs() <= surface.half_size_m.y
    }
}

/// Whether the point touches, from the same place [`point_contact`] computes (so the skipped
/// points are exactly the ones it would report not touching).
fn touching_at(
    state: &RigidBodyState,
    surface: &ContactSurface,
    elapsed_s: f64,
    point_in_body_m: &Vector3<f64>,
) -> bool {
    let place = place_of(state, surface, elapsed_s, point_in_body_m);
    place.in_deck.z > 0.0 && place.over_deck(surface)
}

fn point_contact(
    state: &RigidBodyState,
    surface: &ContactSurface,
    elapsed_s: f64,
    point_in_body_m: &Vector3<f64>,
) -> (PointContact, ContactGeometry) {
    let place = place_of(state, surface, elapsed_s, point_in_body_m);
    let PointPlace {
        point,
        deck_point,
        in_deck,
    } = place;
    let normal = surface.world_from_surface.transform_vector(&Vector3::z());
    let point_velocity = state.velocity_in_world_mps
        + state
            .world_from_body
            .transform_vector(&state.angular_velocity_in_body_radps.cross(point_in_body_m));
    let deck_velocity = surface.velocity_in_world_mps
        + surface
            .angular_velocity_in_world_radps
            .cross(&(point - deck_point));
    let relative = point_velocity - deck_velocity;
    let normal_speed = normal.dot(&relative);
    let slip = relative - normal * normal_speed;
    (
        PointContact {
            depth_m: in_deck.z,
            normal_speed_mps: normal_speed,
            slip_speed_mps: slip.norm(),
            over_deck: place.over_deck(surface),
        },
        ContactGeometry {
            normal_in_world: normal,
            slip_velocity_in_world_mps: slip,
        },
    )
}

/// What surrounds the vehicle over one step: the air's velocity at it and, near the deck, the
/// deck.
#[derive(Debug, Clone, Copy)]
pub struct Surroundings<'a> {
    /// The air's velocity at the vehicle (world, m/s), held over the step.
    pub air_velocity_in_world_mps: Vector3<f64>,
    /// The airframe's drag.
    pub drag: &'a AirDrag,
    /// The landing gear and the deck it may touch.
    pub contact: Option<(&'a LandingGear, &'a ContactSurface)>,
}

impl StateLoads for Surroundings<'_> {
    fn loads(&self, elapsed_s: f64, state: &RigidBodyState) -> (Vector3<f64>, Vector3<f64>) {
        let mut force = Vector3::zeros();
        if !self.drag.is_none() {
            let air_relative = state.world_from_body.inverse_transform_vector(
                &(state.velocity_in_world_mps - self.air_velocity_in_world_mps),
            );
            force += state
                .world_from_body
                .transform_vector(&self.drag.force_in_body_n(&air_relative));
        }
        let mut torque = Vector3::zeros();
        if let Some((gear, surface)) = self.contact {
            let (f, t) = gear.loads(state, surface, elapsed_s);
            force += f;
            torque += t;
        }
        (force, torque)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn drag_opposes_the_air_relative_velocity() {
        let f = AirDrag::IRIS.force_in_body_n(&Vector3::new(8.0, 0.0, 0.0));
        assert_relative_eq!(f.x, -(0.30 * 8.0 + 0.020 * 64.0), epsilon = 1e-12);
        assert_eq!((f.y, f.z), (0.0, 0.0));
        let back = AirDrag::IRIS.force_in_body_n(&Vector3::new(-8.0, 0.0, 0.0));
        assert_relative_eq!(back.x, -f.x, epsilon = 1e-12);
        // A vehicle at rest in an 8 m/s wind from the north is pushed south.
        let surroundings = Surroundings {
            air_velocity_in_world_mps: Vector3::new(-8.0, 0.0, 0.0),
            drag: &AirDrag::IRIS,
            contact: None,
        };
        let (force, torque) =
            surroundings.loads(0.0, &RigidBodyState::at_rest(Vector3::new(0.0, 0.0, -5.0)));
        assert!(force.x < -3.5 && force.y.abs() < 1e-12 && torque == Vector3::zeros());
    }

    fn deck(roll_rad: f64) -> ContactSurface {
        ContactSurface {
            position_in_world_m: Vector3::zeros(),
            velocity_in_world_mps: Vector3::zeros(),
            angular_velocity_in_world_radps: Vector3::zeros(),
            world_from_surface: UnitQuaternion::from_euler_angles(roll_rad, 0.0, 0.0),
            half_size_m: Vector2::new(5.0, 3.0),
        }
    }

    #[test]
    fn feet_pressed_into_the_deck_push_back_and_nothing_touches_above_it() {
        let gear = LandingGear::IRIS;
        let mut state = RigidBodyState::at_rest(Vector3::new(0.0, 0.0, -0.14 + 0.001));
        let (force, torque) = gear.loads(&state, &deck(0.0), 0.0);
        // 1 mm deep on four feet: 4 × 2 N up, no torque (symmetric).
        assert_relative_eq!(force, Vector3::new(0.0, 0.0, -8.0), epsilon = 1e-9);
        assert!(torque.norm() < 1e-12);
        state.position_in_world_m.z = -0.5;
        assert_eq!(gear.loads(&state, &deck(0.0), 0.0).0, Vector3::zeros());
        // Off the deck's rectangle, nothing holds it up.
        state.position_in_world_m = Vector3::new(6.0, 0.0, -0.139);
        assert_eq!(gear.loads(&state, &deck(0.0), 0.0).0, Vector3::zeros());
    }

    #[test]
    fn friction_opposes_slip_and_is_bounded_by_mu_times_the_normal_force() {
        let gear = LandingGear::IRIS;
        let mut state = RigidBodyState::at_rest(Vector3::new(0.0, 0.0, -0.14 + 0.002));
        state.velocity_in_world_mps = Vector3::new(1.0, 0.0, 0.0);
        let (force, _) = gear.loads(&state, &deck(0.0), 0.0);
        assert!(force.x < 0.0);
        assert!(-force.x <= 0.6 * -force.z + 1e-9);
        assert_relative_eq!(-force.x, 0.6 * -force.z, max_relative = 1e-4);
    }

    #[test]
    fn a_tilted_deck_pushes_along_its_normal() {
        let gear = LandingGear::IRIS;
        let surface = deck(0.2);
        // The body rolled with the deck, feet 1 mm into it.
        let attitude = surface.world_from_surface;
        let state = RigidBodyState {
            position_in_world_m: attitude.transform_vector(&Vector3::new(0.0, 0.0, -0.139)),
            world_from_body: attitude,
            ..RigidBodyState::at_rest(Vector3::zeros())
        };
        let (force, _) = gear.loads(&state, &surface, 0.0);
        let normal = attitude.transform_vector(&Vector3::z());
        assert_relative_eq!(force.normalize(), -normal, epsilon = 1e-9);
    }
}
