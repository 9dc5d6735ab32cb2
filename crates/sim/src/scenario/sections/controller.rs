//! `[controller]`: the landing law and its gains (their defaults and reasons are in
//! `deckland-ibvs` and `deckland-flight`).
//!
//! `law = "sea"` (the default) flies the law at sea: the disturbance observer and the deck's
//! estimated acceleration fed forward, holds over the estimated deck, and the final descent
//! committed in a calm window. `law = "paper"` flies the paper's law as it stands.

use serde::Deserialize;

use deckland_flight::{Commit, DisturbanceObserverConfig, Law, SeaLaw};
use deckland_ibvs::LandingGains;

use crate::scenario::error::{IntoScenarioError, ScenarioError, invalid, out_of_range};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct RawController {
    law: String,
    k1_mps2: f64,
    k2_s: f64,
    k3_mps: f64,
    w_d_per_s: f64,
    disturbance_time_constant_s: f64,
    vertical_disturbance_time_constant_s: f64,
    autopilot_lag_s: f64,
    max_disturbance_mps2: f64,
    deck_feedforward: bool,
    calm_window: bool,
    commit_heave_factor: f64,
    calm_deck_speed_mps: f64,
    calm_horizon_s: f64,
    calm_timeout_s: f64,
    final_w_d_per_s: f64,
    w_d_ramp_s: f64,
    max_vertical_gain_per_s: f64,
}

impl Default for RawController {
    fn default() -> Self {
        let g = LandingGains::default();
        let sea = SeaLaw::default();
        let (o, c) = (sea.observer, sea.commit);
        Self {
            law: "sea".into(),
            k1_mps2: g.k1_mps2,
            k2_s: g.k2_s,
            k3_mps: g.k3_mps,
            w_d_per_s: g.w_d_per_s,
            disturbance_time_constant_s: o.time_constant_s,
            vertical_disturbance_time_constant_s: o.vertical_time_constant_s,
            autopilot_lag_s: o.autopilot_lag_s,
            max_disturbance_mps2: o.max_mps2,
            deck_feedforward: sea.deck_feedforward,
            calm_window: c.calm_window,
            commit_heave_factor: c.heave_factor,
            calm_deck_speed_mps: c.calm_deck_speed_mps,
            calm_horizon_s: c.horizon_s,
            calm_timeout_s: c.timeout_s,
            final_w_d_per_s: c.final_w_d_per_s,
            w_d_ramp_s: c.ramp_s,
            max_vertical_gain_per_s: sea.max_vertical_gain_per_s,
        }
    }
}

pub(crate) fn validate(
    c: &RawController,
    origin: &str,
) -> Result<(LandingGains, Law), ScenarioError> {
    let gains = LandingGains {
        k1_mps2: c.k1_mps2,
        k2_s: c.k2_s,
        k3_mps: c.k3_mps,
        w_d_per_s: c.w_d_per_s,
    };
    gains.validate().in_scenario(origin)?;
    let law = match c.law.as_str() {
        "paper" => Law::Paper,
        "sea" => {
            let sea = SeaLaw {
                observer: DisturbanceObserverConfig {
                    time_constant_s: c.disturbance_time_constant_s,
                    vertical_time_constant_s: c.vertical_disturbance_time_constant_s,
                    autopilot_lag_s: c.autopilot_lag_s,
                    max_mps2: c.max_disturbance_mps2,
                },
                deck: Default::default(),
                deck_feedforward: c.deck_feedforward,
                commit: Commit {
                    calm_window: c.calm_window,
                    heave_factor: c.commit_heave_factor,
                    calm_deck_speed_mps: c.calm_deck_speed_mps,
                    horizon_s: c.calm_horizon_s,
                    timeout_s: c.calm_timeout_s,
                    final_w_d_per_s: c.final_w_d_per_s,
                    ramp_s: c.w_d_ramp_s,
                },
                max_vertical_gain_per_s: c.max_vertical_gain_per_s,
            };
            sea.observer
                .validate()
                .map_err(|e| out_of_range(origin, e))?;
            sea.commit.validate().map_err(|e| out_of_range(origin, e))?;
            sea.validate_gain_cap()
                .map_err(|e| out_of_range(origin, e))?;
            Law::Sea(sea)
        }
        other => {
            return Err(invalid(
                origin,
                "controller.law",
                format!("{other:?}"),
                "\"sea\" or \"paper\"",
            ));
        }
    };
    Ok((gains, law))
}
