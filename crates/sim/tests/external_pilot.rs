//! A simulation flown from outside (the MAVLink vehicle, Python): the commands it is given are
//! the ones flown, whatever the in-process stack would have done.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail loudly on purpose"
)]

use deckland_flight::{Command, PositionReference};
use deckland_sim::{LandingOutcome, Scenario, SimError, Simulation, built_in_scenario};
use nalgebra::Vector3;

fn scenario(name: &str) -> Scenario {
    Scenario::from_toml(built_in_scenario(name).unwrap(), name, &[]).unwrap()
}

fn run_for(simulation: &mut Simulation, seconds: f64) {
    let end_ns = simulation.time_ns() + (seconds * 1e9) as u64;
    while simulation.time_ns() < end_ns && simulation.step() {}
}

#[test]
fn without_a_command_the_vehicle_holds_where_it_started() {
    let mut simulation = Simulation::externally_flown(&scenario("paper-oscillating")).unwrap();
    let start = simulation.truth().body.position_in_world_m;
    run_for(&mut simulation, 5.0);
    let drift = (simulation.truth().body.position_in_world_m - start).norm();
    // The in-process stack would have started its descent by now.
    assert!(drift < 0.05, "drifted {drift} m from the start");
    assert!(!simulation.finished());
}

#[test]
fn an_acceleration_command_is_flown() {
    let mut simulation = Simulation::externally_flown(&scenario("paper-oscillating")).unwrap();
    let start = simulation.truth().body;
    let acceleration = Vector3::new(0.4, -0.2, 0.0);
    simulation
        .set_external_command(Command::AccelerationInWorld {
            acceleration_in_world_mps2: acceleration,
        })
        .unwrap();
    let seconds = 3.0;
    run_for(&mut simulation, seconds);
    let body = simulation.truth().body;
    let expected = start.velocity_in_world_mps + acceleration * seconds;
    // The attitude loop takes a few tenths of a second to tilt: within 0.15 m/s of a·t.
    let error = (body.velocity_in_world_mps - expected).norm();
    assert!(
        error < 0.15,
        "velocity {:?}, expected {expected:?}",
        body.velocity_in_world_mps
    );
    assert!(
        (simulation.acceleration_setpoint_in_world_mps2() - acceleration).norm() < 1e-12,
        "the autopilot flew {:?}",
        simulation.acceleration_setpoint_in_world_mps2()
    );
}

#[test]
fn a_cut_drops_the_vehicle_and_stays_cut() {
    let mut scenario = scenario("paper-oscillating");
    scenario.duration_s = 30.0;
    let mut simulation = Simulation::externally_flown(&scenario).unwrap();
    // Over the target, then down onto the deck with a velocity reference, then cut.
    let deck = simulation.truth().deck.position_in_world_m;
    let start = simulation.truth().body.position_in_world_m;
    simulation
        .set_external_command(Command::Position(PositionReference {
            position_in_world_m: Vector3::new(deck.x, deck.y, start.z),
            velocity_in_world_mps: Vector3::zeros(),
            acceleration_in_world_mps2: Vector3::zeros(),
        }))
        .unwrap();
    run_for(&mut simulation, 8.0);
    simulation
        .set_external_command(Command::Velocity {
            velocity_in_world_mps: Vector3::new(0.0, 0.0, 0.5),
            acceleration_in_world_mps2: Vector3::zeros(),
        })
        .unwrap();
    while simulation.truth().height_m() > 0.3 {
        assert!(simulation.step(), "{:?}", simulation.outcome());
    }
    simulation.set_external_command(Command::CutMotors).unwrap();
    run_for(&mut simulation, 0.1);
    let cut = simulation.cut_ns().expect("the cut was flown");
    // A later command does not start the motors again.
    simulation
        .set_external_command(Command::AccelerationInWorld {
            acceleration_in_world_mps2: Vector3::new(0.0, 0.0, -5.0),
        })
        .unwrap();
    while simulation.step() {}
    assert_eq!(simulation.cut_ns(), Some(cut));
    assert!(simulation.touched_deck());
    assert_eq!(simulation.outcome(), Some(LandingOutcome::Landed));
}

#[test]
fn a_simulation_flown_by_its_stack_refuses_outside_commands() {
    let mut simulation = Simulation::new(&scenario("paper-oscillating")).unwrap();
    let error = simulation
        .set_external_command(Command::CutMotors)
        .unwrap_err();
    assert!(matches!(error, SimError::NotExternallyFlown), "{error}");
}

/// The paper's law flown from outside on each tick's inputs, cutting where the stack cuts:
/// what a Python re-implementation does.
fn outside_paper_law(
    law: &deckland_ibvs::LandingController,
    cut_height_m: f64,
) -> impl FnMut(&deckland_sim::ControlTickInputs) -> Option<Command> {
    move |inputs| {
        let m = inputs.measurement?;
        if inputs.phase != deckland_flight::Phase::Land {
            return None;
        }
        if m.height_m.is_some_and(|d| d <= cut_height_m) {
            return Some(Command::CutMotors);
        }
        let in_body = law.acceleration_command_in_body(&m);
        Some(Command::AccelerationInWorld {
            acceleration_in_world_mps2: inputs.estimate.world_from_body * in_body,
        })
    }
}

#[test]
fn an_outside_pilot_on_the_ticks_inputs_flies_the_stacks_landing_exactly() {
    let scenario = scenario("paper-oscillating");
    let law = deckland_ibvs::LandingController::new(scenario.gains).unwrap();
    let own = Simulation::new(&scenario).unwrap().run();
    let mut outside = Simulation::externally_flown(&scenario).unwrap();
    let mut pilot = outside_paper_law(&law, scenario.d_cut_m);
    let mut ticks = 0;
    let mut counting = |inputs: &deckland_sim::ControlTickInputs| {
        ticks += 1;
        pilot(inputs)
    };
    while outside.step_with(&mut counting) {}
    let outside = outside.into_result();
    assert_eq!(outside.outcome, own.outcome);
    assert_eq!(outside.outcome, LandingOutcome::Landed);
    assert_eq!(outside.records.len(), own.records.len());
    assert_eq!(ticks, own.records.len() - 1, "one call per control tick");
    // The same arithmetic in the same order: the same trajectory to the last bit.
    for (a, b) in outside.records.iter().zip(&own.records) {
        assert_eq!(a.time_s, b.time_s);
        assert_eq!(
            [a.north_m, a.east_m, a.down_m],
            [b.north_m, b.east_m, b.down_m],
            "at {} s",
            a.time_s
        );
    }
    assert_eq!(outside.touchdown, own.touchdown);
}

#[test]
fn a_pilot_that_returns_nothing_keeps_the_last_command() {
    let mut simulation = Simulation::externally_flown(&scenario("paper-oscillating")).unwrap();
    let start = simulation.truth().body.position_in_world_m;
    let end_ns = 3_000_000_000;
    let mut calls = 0;
    while simulation.time_ns() < end_ns
        && simulation.step_with(&mut |_| {
            calls += 1;
            None
        })
    {}
    assert!(calls > 100, "{calls} control ticks in 3 s");
    let drift = (simulation.truth().body.position_in_world_m - start).norm();
    assert!(drift < 0.05, "drifted {drift} m from the start");
}
