//! The law at sea against what breaks the paper's law: a steady horizontal push, an updraft,
//! and a heaving, rolling deck in wind; its estimators against the truth.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail loudly on purpose"
)]

use deckland_sim::{LandingOutcome, RunResult, Scenario, built_in_scenario, run};

/// A deck under way at 1.5 m/s on a flat sea, no wind: only the push acts. Ideal features,
/// rotors, the cut on contact, the default limits.
const CALM_DECK: &str = r#"
name = "calm-deck"
description = "A deck under way on a flat sea; the vehicle starts 6 m up, offset 2 m north and west"
seed = 1
duration_s = 90.0
[initial]
north_m = 2.0
east_m = -2.0
height_m = 6.0
velocity_mps = [1.5, 0.0, 0.0]
[deck]
motion = "velocity-profile"
position_m = [0.0, 0.0, 0.0]
velocity_mps = [1.5, 0.0, 0.0]
[controller]
k3_mps = 7.0
[touchdown]
cut = "contact"
[measurement]
source = "ideal"
[vehicle]
actuators = "rotors"
"#;

fn calm_deck(law: &str, force_in_world_n: [f64; 3]) -> RunResult {
    let overrides = vec![
        format!("controller.law=\"{law}\""),
        format!("disturbance.force_in_world_n={force_in_world_n:?}"),
    ];
    run(&Scenario::from_toml(CALM_DECK, "calm-deck", &overrides).unwrap()).unwrap()
}

fn assert_within_limits(label: &str, result: &RunResult) {
    assert_eq!(result.outcome, LandingOutcome::Landed, "{label}");
    assert!(result.within_limits, "{label}: {:?}", result.touchdown);
    assert!(result.records.iter().all(|r| r.height_m > 0.0), "{label}");
}

#[test]
fn a_steady_3_n_push_sideways_is_rejected_where_the_paper_law_is_pushed_off_the_limits() {
    let sea = calm_deck("sea", [3.0, 0.0, 0.0]);
    assert_within_limits("sea, 3 N north", &sea);
    // The observer learnt the push: 3 N on 1.5 kg, and the deck's motion is nothing.
    let errors = deckland_sim::EstimatorErrors::of_run(&sea).unwrap();
    assert!(
        errors.disturbance_rms_mps2.unwrap() < 0.3,
        "{errors:?} against a 2 m/s² push"
    );
    let paper = calm_deck("paper", [3.0, 0.0, 0.0]);
    // The paper's law balances the push with an offset q = μ/k1: 2 m/s² of it.
    let lateral = paper.touchdown.unwrap().lateral_error_m;
    assert!(!paper.within_limits && lateral > 0.1, "paper: {lateral} m");
}

#[test]
fn a_2_n_updraft_does_not_stop_the_descent() {
    // Upward (NED: negative down) 2 N: 1.33 m/s², more than k3·w_d = 0.7 m/s².
    let sea = calm_deck("sea", [0.0, 0.0, -2.0]);
    assert_within_limits("sea, 2 N up", &sea);
    let paper = calm_deck("paper", [0.0, 0.0, -2.0]);
    assert_eq!(paper.outcome, LandingOutcome::Timeout);
    assert!(!paper.convergence.holds());
}

#[test]
fn at_sea_state_4_in_wind_the_law_at_sea_lands_on_ideal_features_and_the_paper_law_does_not() {
    let overrides = |law: &str| {
        vec![
            "measurement.source=\"ideal\"".to_string(),
            format!("controller.law=\"{law}\""),
        ]
    };
    let toml = built_in_scenario("patrol-ss4").unwrap();
    let sea = run(&Scenario::from_toml(toml, "patrol-ss4", &overrides("sea")).unwrap()).unwrap();
    assert_eq!(sea.outcome, LandingOutcome::Landed);
    assert!(sea.within_limits, "{:?}", sea.touchdown);
    let events = sea.events;
    // It waited at a commit height above the heave for a calm deck.
    assert!(events.commit_height_m.unwrap() > 1.0, "{events:?}");
    assert!(events.final_descent_s.unwrap() > events.commit_wait_started_s.unwrap());
    let errors = deckland_sim::EstimatorErrors::of_run(&sea).unwrap();
    // The deck one second ahead: within a third of its heave.
    let prediction = errors.deck_prediction_1s_rms_m.unwrap();
    assert!(
        prediction < errors.deck_heave_rms_m.unwrap() / 3.0,
        "{errors:?}"
    );
    let paper =
        run(&Scenario::from_toml(toml, "patrol-ss4", &overrides("paper")).unwrap()).unwrap();
    assert!(
        !(paper.landed() && paper.within_limits),
        "{:?}",
        paper.outcome
    );
}
