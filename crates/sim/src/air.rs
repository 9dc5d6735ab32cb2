//! The air at the vehicle, one physics step at a time: the mean wind at its height above the
//! sea, the ship's air wake where it flies through it, and Dryden gusts carried past it at its
//! airspeed (scaled up inside the wake).
//!
//! Frames: world NED; the wake is worked in the deck frame. Heights are above the mean sea
//! level: a ship's waterline, or the deck's own mean level for the paper's decks.

use nalgebra::{Vector2, Vector3};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{Rng, SeedableRng};

use deckland_vehicle::RigidBodyState;
use deckland_vessel::DeckState;
use deckland_vessel::wind::{
    AirWake, DrydenStep, DrydenTurbulence, MeanWind, WakeEffect, dryden_intensities,
};

use crate::rng::{RngStream, stream_rng};
use crate::scenario::{DeckSpec, Scenario};

/// The wind model of a run.
#[derive(Debug)]
pub(crate) struct Air {
    mean: MeanWind,
    /// The gust filters and their generator: xoshiro256++ seeded from the run's turbulence
    /// stream (five normal draws every physics step; ChaCha8 would double the air's cost).
    gusts: Option<(DrydenTurbulence, Xoshiro256PlusPlus)>,
    wake: Option<AirWake>,
    sea_level_down_m: f64,
    /// The air's velocity at the vehicle over the current step (world, m/s).
    wind_in_world_mps: Vector3<f64>,
    /// The slow part, once worked out.
    slow: Option<SlowAir>,
}

/// The wake's block for a scenario's ship: the preset's, or for custom hulls and RAO tables a
/// block 0.8 B wide and 0.5 B high whose aft face is 0.15 L forward of the pad.
fn ship_wake(scenario: &Scenario) -> Option<AirWake> {
    let DeckSpec::Ship(ship) = &scenario.deck else {
        return None;
    };
    Some(match ship.name {
        "patrol-boat" => AirWake::PATROL_BOAT,
        "frigate" => AirWake::FRIGATE,
        _ => AirWake::behind_block(
            0.15 * ship.hull.length_m,
            0.5 * ship.hull.beam_m,
            0.8 * ship.hull.beam_m,
        ),
    })
}

impl Air {
    /// The scenario's air.
    pub(crate) fn new(scenario: &Scenario) -> Self {
        let sea_level_down_m = match &scenario.deck {
            DeckSpec::Ship(ship) => ship.position_in_world_m.z,
            DeckSpec::VelocityProfile {
                position_in_world_m,
                ..
            }
            | DeckSpec::IrregularSea {
                position_in_world_m,
                ..
            } => position_in_world_m.z,
        };
        let (mean, gusts, wake) = match &scenario.wind {
            None => (MeanWind::CALM, None, None),
            Some(wind) => {
                let gusts = wind.dryden.then(|| {
                    let mut seed = [0u8; 32];
                    stream_rng(scenario.seed, RngStream::Turbulence).fill_bytes(&mut seed);
                    let mut rng = Xoshiro256PlusPlus::from_seed(seed);
                    (DrydenTurbulence::new(&mut rng), rng)
                });
                let wake = if wind.air_wake {
                    ship_wake(scenario)
                } else {
                    None
                };
                (wind.mean, gusts, wake)
            }
        };
        Self {
            mean,
            gusts,
            wake,
            sea_level_down_m,
            wind_in_world_mps: Vector3::zeros(),
            slow: None,
        }
    }

    /// The air's velocity at the vehicle over the current step (world, m/s).
    pub(crate) fn wind_in_world_mps(&self) -> Vector3<f64> {
        self.wind_in_world_mps
    }

    /// Moves the air on by `step_s` to the vehicle in `body`, the deck (asked for only when
    /// the slow part is brought up to date) given by `deck` (a `step_s` of 0: the air as it is,
    /// the gusts not moved on); returns its velocity there for the coming step (world, m/s).
    ///
    /// The slow part — the mean wind at the vehicle's height, the wake where it is, the gusts'
    /// intensities, scales, airspeed and their filters' exact one-step coefficients — is worked
    /// out every [`SLOW_UPDATE_S`] (at 20 Hz the vehicle moves a decimetre at most in between,
    /// against length scales of metres); the gusts step every physics step with those
    /// coefficients, so their spectrum is the discretised Dryden spectrum at the physics step.
    pub(crate) fn advance(
        &mut self,
        step_s: f64,
        body: &RigidBodyState,
        deck: impl FnOnce() -> DeckState,
    ) -> Vector3<f64> {
        let due = match self.slow.as_ref() {
            None => true,
            Some(slow) => slow.steps_left == 0 || slow.step_s != step_s,
        };
        if due {
            self.slow = Some(self.slow_part(step_s, body, &deck()));
        }
        let Some(slow) = self.slow.as_mut() else {
            return self.wind_in_world_mps;
        };
        slow.steps_left = slow.steps_left.saturating_sub(1);
        let mut wind = slow.steady_in_world_mps;
        if let (Some((turbulence, rng)), Some(step)) =
            (self.gusts.as_mut(), slow.gust_step.as_ref())
        {
            if step_s > 0.0 {
                turbulence.step_with(step, rng);
            }
            let g = turbulence.normalised().component_mul(&slow.gust_sigma_mps);
            wind += slow.downwind * g.x + slow.crosswind * g.y + Vector3::z() * g.z;
        }
        self.wind_in_world_mps = wind;
        wind
    }

    /// The slow part of the air at the vehicle now.
    fn slow_part(&self, step_s: f64, body: &RigidBodyState, deck: &DeckState) -> SlowAir {
        let height_m = self.sea_level_down_m - body.position_in_world_m.z;
        let mean = self.mean.velocity_at_mps(height_m);
        let wake = match &self.wake {
            Some(wake) => {
                // The air over the deck relative to the ship: the mean wind at the pad's
                // height less the deck's velocity, in deck axes.
                let pad_height_m = self.sea_level_down_m - deck.position_in_world_m.z;
                let relative = deck.world_from_deck.inverse_transform_vector(
                    &(self.mean.velocity_at_mps(pad_height_m) - deck.velocity_in_world_mps),
                );
                let point = deck.world_from_deck.inverse_transform_vector(
                    &(body.position_in_world_m - deck.position_in_world_m),
                );
                wake.effect(&point, &Vector2::new(relative.x, relative.y))
            }
            None => WakeEffect::NONE,
        };
        let steady = mean + deck.world_from_deck * wake.velocity_in_deck_mps;
        let intensities = dryden_intensities(height_m, self.mean.speed_at_20_ft_mps);
        let airspeed = (steady - body.velocity_in_world_mps).norm();
        // Wind axes: u downwind, v to its right (e_z × u), w down.
        let downwind = self.mean.downwind_in_world();
        let steps = ((SLOW_UPDATE_S / step_s.max(1e-9)).round() as u32).max(1);
        SlowAir {
            steady_in_world_mps: steady,
            gust_sigma_mps: intensities.sigma_mps * wake.turbulence_factor,
            gust_step: (self.gusts.is_some() && step_s > 0.0)
                .then(|| DrydenStep::new(step_s, airspeed, &intensities.scale_m)),
            downwind,
            crosswind: Vector3::z().cross(&downwind),
            step_s,
            steps_left: steps,
        }
    }
}

/// How often the slow part of the air is brought up to date (s).
pub(crate) const SLOW_UPDATE_S: f64 = 0.05;

/// The slow part of the air at the vehicle, held for [`SLOW_UPDATE_S`].
#[derive(Debug, Clone)]
struct SlowAir {
    /// Mean wind and wake (world, m/s).
    steady_in_world_mps: Vector3<f64>,
    /// The gusts' deviations, the wake's extra turbulence included (m/s).
    gust_sigma_mps: Vector3<f64>,
    /// The gust filters' coefficients for this step and airspeed.
    gust_step: Option<DrydenStep>,
    downwind: Vector3<f64>,
    crosswind: Vector3<f64>,
    /// The step the coefficients are for (s).
    step_s: f64,
    /// Physics steps before the next update.
    steps_left: u32,
}
