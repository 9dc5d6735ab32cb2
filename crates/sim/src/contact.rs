//! Touchdown as contact: what the landing gear meets, and how the run ends.
//!
//! The run goes on past the cut until the vehicle has settled on the deck or failed to. At the
//! first contact of any contact point (the feet, or the rotor hubs of a vehicle that came down
//! tilted) the figures of the touchdown are taken, relative to the deck point under the centre
//! of mass (the deck translates and turns): the speed into the deck along its normal, the slip
//! along it, the tilt of body z from the deck normal and the distance from the pad centre in the
//! deck plane. Then, each physics step:
//! - the centre of mass below the deck plane: `off-deck` (it went over the edge), or
//!   `collision` if it is over the deck (it came through);
//! - a rotor hub first to touch, or any contact before the cut when the cut is at a height:
//!   `collision` (the airframe, or the vehicle under power, hit the deck);
//! - once it has touched, body z more than [`TIP_OVER_DEG`] from the deck normal: `tip-over`;
//! - after the cut, all four feet on the deck with the vehicle at rest on it (centre of mass
//!   within [`SETTLED_SPEED_MPS`], body rates within [`SETTLED_RATE_RADPS`] of the deck's) for
//!   [`SETTLE_S`]: `landed`, or `hard-contact` if the first contact came faster than the
//!   scenario's `touchdown.hard_contact_mps`;
//! - [`SETTLE_TIMEOUT_S`] after the cut without settling: `sliding` if a foot is on the deck
//!   and the centre of mass moves along it, else `unsettled` (rocking, bouncing).

use nalgebra::{Vector2, Vector3};

use deckland_vehicle::{ContactSurface, FEET, LandingGear, PointContact, RigidBodyState};
use deckland_vessel::DeckState;

use crate::outcome::LandingOutcome;

/// Body z this far from the deck normal has tipped over (°).
pub const TIP_OVER_DEG: f64 = 60.0;
/// At rest on the deck: the centre of mass slower than this relative to the deck (m/s).
pub const SETTLED_SPEED_MPS: f64 = 0.05;
/// At rest on the deck: body rates within this of the deck's (rad/s).
pub const SETTLED_RATE_RADPS: f64 = 0.1;
/// Settled for this long (s).
pub const SETTLE_S: f64 = 0.5;
/// Time allowed to settle after the cut (s).
pub const SETTLE_TIMEOUT_S: f64 = 10.0;
/// The deck is handed to the contact model once a contact point is this close to it (m).
const CONTACT_RANGE_M: f64 = 0.05;

/// The vehicle relative to the deck at its first contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactReport {
    /// When (s).
    pub time_s: f64,
    /// Speed into the deck along its normal, relative to the deck (m/s).
    pub vertical_speed_mps: f64,
    /// Slip speed along the deck, relative to it (m/s).
    pub horizontal_speed_mps: f64,
    /// Angle of body z from the deck normal (°).
    pub tilt_deg: f64,
    /// Distance from the pad centre in the deck plane (m).
    pub lateral_error_m: f64,
    /// Whether the motors were still running.
    pub before_cut: bool,
}

/// The deck as the contact model sees it.
pub(crate) fn contact_surface(deck: &DeckState, half_size_m: Vector2<f64>) -> ContactSurface {
    ContactSurface {
        position_in_world_m: deck.position_in_world_m,
        velocity_in_world_mps: deck.velocity_in_world_mps,
        angular_velocity_in_world_radps: deck.angular_velocity_in_world_radps,
        world_from_surface: deck.world_from_deck,
        half_size_m,
    }
}

/// The deck, when some contact point is within reach of it (otherwise the contact model is
/// left out of the step).
pub(crate) fn surface_in_reach(
    gear: &LandingGear,
    body: &RigidBodyState,
    deck: &DeckState,
    half_size_m: Vector2<f64>,
) -> Option<ContactSurface> {
    let normal = deck.normal_in_world();
    let nearest_m = gear
        .contact_points_in_body_m
        .iter()
        .map(|p| {
            let point = body.position_in_world_m + body.world_from_body.transform_vector(p);
            normal.dot(&(deck.position_in_world_m - point))
        })
        .fold(f64::INFINITY, f64::min);
    (nearest_m < CONTACT_RANGE_M).then(|| contact_surface(deck, half_size_m))
}

/// The largest relative acceleration (m/s²) of a contact point along the deck's normal that
/// [`gear_may_reach`] allows for between two looks: full thrust, the attitude loop's angular
/// accelerations on a rotor hub's lever and the deck's own heave and turning, with room to
/// spare.
const MAX_CLOSING_ACCELERATION_MPS2: f64 = 100.0;

/// Whether some contact point may come within [`CONTACT_RANGE_M`] of the deck's plane in the
/// next `look_ahead_s`, from the vehicle's and the deck's state now: the nearest point's height
/// less the most it can close at the present relative speeds (of the body, its rotation on the
/// points' levers, and the deck's rotation) with [`MAX_CLOSING_ACCELERATION_MPS2`] on top. When
/// this is false, [`surface_in_reach`] stays `None` at every step until the next look, so the
/// deck need not be evaluated at each physics step.
pub(crate) fn gear_may_reach(
    gear: &LandingGear,
    body: &RigidBodyState,
    deck: &DeckState,
    look_ahead_s: f64,
) -> bool {
    let normal = deck.normal_in_world();
    let mut nearest_m = f64::INFINITY;
    let mut lever_m = 0.0f64;
    for p in &gear.contact_points_in_body_m {
        let point = body.position_in_world_m + body.world_from_body.transform_vector(p);
        nearest_m = nearest_m.min(normal.dot(&(deck.position_in_world_m - point)));
        lever_m = lever_m.max(p.norm());
    }
    let offset_m = (body.position_in_world_m - deck.position_in_world_m).norm();
    let closing_mps = (body.velocity_in_world_mps - deck.velocity_in_world_mps).norm()
        + body.angular_velocity_in_body_radps.norm() * lever_m
        + deck.angular_velocity_in_world_radps.norm() * (offset_m + lever_m)
        + MAX_CLOSING_ACCELERATION_MPS2 * look_ahead_s;
    // A centimetre of slack over the bound, and never trusted when the state is not finite.
    let clearance_m = nearest_m - closing_mps * look_ahead_s - (CONTACT_RANGE_M + 0.01);
    clearance_m.is_nan() || clearance_m < 0.0
}

/// Watches the contact and decides how the run ends.
#[derive(Debug, Clone)]
pub(crate) struct ContactMonitor {
    gear: LandingGear,
    half_size_m: Vector2<f64>,
    hard_contact_mps: f64,
    cut_at_height: bool,
    first: Option<ContactReport>,
    settled_since_ns: Option<u64>,
}

impl ContactMonitor {
    pub(crate) fn new(
        gear: LandingGear,
        half_size_m: Vector2<f64>,
        hard_contact_mps: f64,
        cut_at_height: bool,
    ) -> Self {
        Self {
            gear,
            half_size_m,
            hard_contact_mps,
            cut_at_height,
            first: None,
            settled_since_ns: None,
        }
    }

    /// The first contact, once there has been one.
    pub(crate) fn first_contact(&self) -> Option<ContactReport> {
        self.first
    }

    /// The contact points against the deck now.
    pub(crate) fn contacts(&self, body: &RigidBodyState, deck: &DeckState) -> [PointContact; 8] {
        self.gear
            .contacts(body, &contact_surface(deck, self.half_size_m))
    }

    /// How many feet are on the deck.
    pub(crate) fn feet_on_deck(contacts: &[PointContact; 8]) -> usize {
        contacts[..FEET].iter().filter(|c| c.touching()).count()
    }

    /// The verdict at `time_ns`, `cut_ns` the time of the cut if there has been one; `None`
    /// while the run goes on.
    pub(crate) fn observe(
        &mut self,
        time_ns: u64,
        body: &RigidBodyState,
        deck: &DeckState,
        cut_ns: Option<u64>,
    ) -> Option<LandingOutcome> {
        let normal = deck.normal_in_world();
        let offset = body.position_in_world_m - deck.position_in_world_m;
        let height_m = -normal.dot(&offset);
        let in_deck = deck.world_from_deck.inverse_transform_vector(&offset);
        let over_deck =
            in_deck.x.abs() <= self.half_size_m.x && in_deck.y.abs() <= self.half_size_m.y;
        if height_m < 0.0 {
            return Some(if over_deck {
                LandingOutcome::Collision
            } else {
                LandingOutcome::OffDeck
            });
        }
        let contacts = self.contacts(body, deck);
        let deck_point_velocity =
            deck.velocity_in_world_mps + deck.angular_velocity_in_world_radps.cross(&offset);
        let relative = body.velocity_in_world_mps - deck_point_velocity;
        let body_z = body.world_from_body.transform_vector(&Vector3::z());
        let tilt_deg = body_z.angle(&normal).to_degrees();
        if self.first.is_none() && contacts.iter().any(PointContact::touching) {
            let into_deck = normal.dot(&relative);
            let report = ContactReport {
                time_s: time_ns as f64 * 1e-9,
                vertical_speed_mps: into_deck,
                horizontal_speed_mps: (relative - normal * into_deck).norm(),
                tilt_deg,
                lateral_error_m: (offset - normal * normal.dot(&offset)).norm(),
                before_cut: cut_ns.is_none(),
            };
            self.first = Some(report);
            let airframe_first = !contacts[..FEET].iter().any(PointContact::touching);
            if airframe_first || (self.cut_at_height && cut_ns.is_none()) {
                return Some(LandingOutcome::Collision);
            }
        }
        // Tipping over is on the deck: a vehicle flipping in the air has not touched yet.
        if self.first.is_some() && tilt_deg > TIP_OVER_DEG {
            return Some(LandingOutcome::TipOver);
        }
        let cut_ns = cut_ns?;
        let deck_rate_in_body = body
            .world_from_body
            .inverse_transform_vector(&deck.angular_velocity_in_world_radps);
        let at_rest = Self::feet_on_deck(&contacts) == FEET
            && relative.norm() < SETTLED_SPEED_MPS
            && (body.angular_velocity_in_body_radps - deck_rate_in_body).norm()
                < SETTLED_RATE_RADPS;
        if !at_rest {
            self.settled_since_ns = None;
        } else if let Some(since) = self.settled_since_ns {
            if (time_ns - since) as f64 * 1e-9 >= SETTLE_S {
                let hard = self
                    .first
                    .is_some_and(|c| c.vertical_speed_mps > self.hard_contact_mps);
                return Some(if hard {
                    LandingOutcome::HardContact
                } else {
                    LandingOutcome::Landed
                });
            }
        } else {
            self.settled_since_ns = Some(time_ns);
        }
        if (time_ns - cut_ns) as f64 * 1e-9 >= SETTLE_TIMEOUT_S {
            // Slipping: a foot on the deck and the centre of mass moving along the deck.
            let along_deck = relative - normal * normal.dot(&relative);
            let slipping =
                Self::feet_on_deck(&contacts) > 0 && along_deck.norm() > SETTLED_SPEED_MPS;
            return Some(if slipping {
                LandingOutcome::Sliding
            } else {
                LandingOutcome::Unsettled
            });
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    fn monitor() -> ContactMonitor {
        ContactMonitor::new(LandingGear::IRIS, Vector2::new(5.0, 3.0), 2.5, false)
    }

    fn level_deck() -> DeckState {
        DeckState {
            position_in_world_m: Vector3::zeros(),
            velocity_in_world_mps: Vector3::zeros(),
            acceleration_in_world_mps2: Vector3::zeros(),
            world_from_deck: UnitQuaternion::identity(),
            angular_velocity_in_world_radps: Vector3::zeros(),
        }
    }

    /// Standing on its feet, 2 mm into the deck.
    fn standing() -> RigidBodyState {
        RigidBodyState::at_rest(Vector3::new(0.0, 0.0, -0.138))
    }

    /// The verdicts over `seconds` after a cut at 0, at 1 kHz, with the body given by `at`.
    fn watch(
        monitor: &mut ContactMonitor,
        seconds: f64,
        at: impl Fn(f64) -> RigidBodyState,
    ) -> Option<(f64, LandingOutcome)> {
        let deck = level_deck();
        (0..=(seconds * 1000.0) as u64).find_map(|ms| {
            let t = ms as f64 * 1e-3;
            monitor
                .observe(ms * 1_000_000, &at(t), &deck, Some(0))
                .map(|o| (t, o))
        })
    }

    #[test]
    fn at_rest_on_its_feet_for_half_a_second_is_landed() {
        let mut m = monitor();
        let (t, outcome) = watch(&mut m, 20.0, |_| standing()).unwrap();
        assert_eq!(outcome, LandingOutcome::Landed);
        assert!((t - SETTLE_S).abs() < 2e-3, "{t}");
    }

    #[test]
    fn settling_after_a_hard_first_contact_is_a_hard_contact() {
        let mut m = monitor();
        let mut first = standing();
        first.velocity_in_world_mps.z = 3.0;
        let deck = level_deck();
        assert_eq!(m.observe(0, &first, &deck, Some(0)), None);
        assert!(m.first_contact().unwrap().vertical_speed_mps > 2.5);
        let (_, outcome) = watch(&mut m, 20.0, |_| standing()).unwrap();
        assert_eq!(outcome, LandingOutcome::HardContact);
    }

    #[test]
    fn still_slipping_ten_seconds_after_the_cut_is_sliding() {
        let mut m = monitor();
        let (t, outcome) = watch(&mut m, 20.0, |t| {
            let mut body = standing();
            // Slipping forward at 0.2 m/s, staying on the deck.
            body.position_in_world_m.x = -1.0 + 0.2 * t;
            body.velocity_in_world_mps.x = 0.2;
            body
        })
        .unwrap();
        assert_eq!(outcome, LandingOutcome::Sliding);
        assert!((t - SETTLE_TIMEOUT_S).abs() < 2e-3);
    }

    #[test]
    fn rocking_on_the_deck_without_slipping_is_unsettled() {
        let mut m = monitor();
        let (_, outcome) = watch(&mut m, 20.0, |_| {
            let mut body = standing();
            body.angular_velocity_in_body_radps = Vector3::new(0.5, 0.0, 0.0);
            body
        })
        .unwrap();
        assert_eq!(outcome, LandingOutcome::Unsettled);
    }

    #[test]
    fn lying_on_its_side_is_a_tip_over_and_below_the_deck_beside_it_is_off_deck() {
        let mut m = monitor();
        let mut body = standing();
        body.world_from_body = UnitQuaternion::from_euler_angles(70f64.to_radians(), 0.0, 0.0);
        assert_eq!(
            m.observe(0, &body, &level_deck(), Some(0)),
            Some(LandingOutcome::TipOver)
        );
        let beside = RigidBodyState::at_rest(Vector3::new(6.0, 0.0, 0.3));
        assert_eq!(
            monitor().observe(0, &beside, &level_deck(), Some(0)),
            Some(LandingOutcome::OffDeck)
        );
    }

    #[test]
    fn touching_with_the_motors_on_is_a_collision_only_for_the_cut_at_a_height() {
        let deck = level_deck();
        let mut at_height =
            ContactMonitor::new(LandingGear::IRIS, Vector2::new(5.0, 3.0), 2.5, true);
        assert_eq!(
            at_height.observe(0, &standing(), &deck, None),
            Some(LandingOutcome::Collision)
        );
        assert_eq!(monitor().observe(0, &standing(), &deck, None), None);
        // On its side (rolled 85°), a rotor hub reaches lower than the feet and touches first:
        // the airframe hit the deck.
        let mut tilted = standing();
        tilted.position_in_world_m.z = -0.21;
        tilted.world_from_body = UnitQuaternion::from_euler_angles(85f64.to_radians(), 0.0, 0.0);
        assert_eq!(
            monitor().observe(0, &tilted, &deck, None),
            Some(LandingOutcome::Collision)
        );
    }

    #[test]
    fn the_gear_never_reaches_the_deck_between_looks_that_said_it_could_not() {
        // Vehicles tumbling and closing on a heaving, rolling deck at up to 6 m/s, 12 rad/s,
        // accelerating at up to 3 g linearly and 60 rad/s² in rotation (more than the autopilot
        // gives): whenever some step within a look-ahead has the gear in reach, the look at its
        // start said it might be.
        use rand::SeedableRng;
        use rand_distr::{Distribution, Uniform};
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(12);
        let unit = Uniform::new(-1.0, 1.0).unwrap();
        let gear = LandingGear::IRIS;
        let look_ahead_s = 0.0087;
        let (mut quiet, mut reached) = (0, 0);
        for _ in 0..4000 {
            let mut v = || {
                Vector3::new(
                    unit.sample(&mut rng),
                    unit.sample(&mut rng),
                    unit.sample(&mut rng),
                )
            };
            let velocity = v() * 6.0;
            let rate = v() * 12.0;
            let acceleration = v() * 30.0;
            let angular_acceleration = v() * 60.0;
            let deck_rate = v() * 0.3;
            let deck_velocity = v() * 2.0;
            let tilt = v() * 0.8;
            let height_m = 0.3 + 0.3 * v().x;
            let start = RigidBodyState {
                position_in_world_m: Vector3::new(0.0, 0.0, -height_m),
                velocity_in_world_mps: velocity,
                world_from_body: UnitQuaternion::from_scaled_axis(tilt),
                angular_velocity_in_body_radps: rate,
            };
            let deck_at = |t: f64| DeckState {
                position_in_world_m: deck_velocity * t,
                velocity_in_world_mps: deck_velocity,
                acceleration_in_world_mps2: Vector3::zeros(),
                world_from_deck: UnitQuaternion::from_scaled_axis(deck_rate * t),
                angular_velocity_in_world_radps: deck_rate,
            };
            let may = gear_may_reach(&gear, &start, &deck_at(0.0), look_ahead_s);
            let within = (0..=8).any(|ms| {
                let t = ms as f64 * 1e-3;
                let body = RigidBodyState {
                    position_in_world_m: start.position_in_world_m
                        + velocity * t
                        + acceleration * (0.5 * t * t),
                    velocity_in_world_mps: velocity + acceleration * t,
                    world_from_body: start.world_from_body
                        * UnitQuaternion::from_scaled_axis(
                            rate * t + angular_acceleration * (0.5 * t * t),
                        ),
                    angular_velocity_in_body_radps: rate + angular_acceleration * t,
                };
                surface_in_reach(&gear, &body, &deck_at(t), Vector2::new(5.0, 3.0)).is_some()
            });
            assert!(may || !within, "missed: {start:?}");
            if within {
                reached += 1;
            }
            if !may {
                quiet += 1;
            }
        }
        // The check is not vacuous: both kinds of case occur.
        assert!(
            reached > 100 && quiet > 100,
            "{reached} reached, {quiet} quiet"
        );
    }
}
