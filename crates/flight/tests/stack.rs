//! The flight stack alone, with no renderer and no simulator: a point-mass vehicle that flies
//! exactly the acceleration it is commanded, level, over a static level deck; features computed
//! exactly from the relative pose, taken at 30 fps and delivered 30 ms late; a perfect IMU at
//! 1 kHz. The stack must hover until the target is seen, land, cut at `d_cut`, and handle losing
//! the target as its policy says.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::print_stderr,
    reason = "tests fail loudly on purpose"
)]

use nalgebra::{UnitQuaternion, Vector3};

use deckland_core::GRAVITY_MPS2;
use deckland_flight::{
    Command, FlightConfig, FlightStack, MissionMode, Phase, TargetLostPolicy, VehicleEstimate,
};
use deckland_ibvs::{FrameFeatures, InertialSample, RelativePose, VisualMeasurement};

const STEP_NS: u64 = 1_000_000;
const CONTROL_HZ: u64 = 150;
const CAMERA_HZ: u64 = 30;
const LATENCY_NS: u64 = 30_000_000;

fn landmarks() -> Vec<Vector3<f64>> {
    [(0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5), (0.5, -0.5)]
        .iter()
        .map(|&(x, y)| Vector3::new(x, y, 0.0))
        .collect()
}

/// What the flight looked like, tick by tick.
#[derive(Debug, Default)]
struct Flight {
    /// (time s, phase name, true height m) at every tick.
    ticks: Vec<(f64, &'static str, f64)>,
    /// The first tick that commanded a cut: (time s, true height, vertical speed toward the
    /// deck).
    cut: Option<(f64, f64, f64)>,
    /// Commands after the first cut or abort.
    after_end: Vec<Command>,
    /// The first abort's time (s).
    aborted_s: Option<f64>,
    /// A position reference of a target-lost hold: (time s, reference).
    hold_references: Vec<(f64, Vector3<f64>)>,
    final_position_m: Vector3<f64>,
}

/// Flies `stack` from `start_m` for `duration_s`; frames whose exposure `hidden` says are out of
/// view measure no `q` (and no height).
fn fly(
    mut stack: FlightStack,
    start_m: Vector3<f64>,
    duration_s: f64,
    hidden: impl Fn(f64) -> bool,
) -> Flight {
    let level = UnitQuaternion::identity();
    let deck = Vector3::zeros();
    let (mut position, mut velocity) = (start_m, Vector3::zeros());
    let mut acceleration: Vector3<f64> = Vector3::zeros();
    let mut pending: Vec<(u64, FrameFeatures)> = Vec::new();
    let (mut next_frame, mut next_tick) = (0u64, 0u64);
    let mut flight = Flight::default();
    let mut ended = false;
    stack.on_attitude(0, level);
    let steps = (duration_s * 1e3) as u64;
    for step in 0..=steps {
        let now_ns = step * STEP_NS;
        let t = now_ns as f64 * 1e-9;
        if step > 0 {
            // The acceleration was held over the step just taken.
            stack.on_imu(&InertialSample {
                time_ns: now_ns,
                gyro_in_body_radps: Vector3::zeros(),
                specific_force_in_body_mps2: acceleration - GRAVITY_MPS2 * Vector3::z(),
            });
            stack.on_attitude(now_ns, level);
        }
        if now_ns >= next_frame * 1_000_000_000 / CAMERA_HZ {
            next_frame += 1;
            let pose = RelativePose {
                time_ns: now_ns,
                world_from_body: level,
                vehicle_position_in_world_m: position,
                vehicle_velocity_in_world_mps: velocity,
                deck_position_in_world_m: deck,
                deck_velocity_in_world_mps: Vector3::zeros(),
                world_from_deck: level,
            };
            if let Some(m) = VisualMeasurement::from_relative_pose(&pose, &landmarks()) {
                let seen = !hidden(t);
                pending.push((
                    now_ns + LATENCY_NS,
                    FrameFeatures {
                        time_ns: now_ns,
                        world_from_body: level,
                        centroid_q: seen.then_some(m.centroid_q),
                        flow_w_per_s: Some(m.flow_w_per_s),
                        height_m: if seen { m.height_m } else { None },
                        deck_normal_in_body: None,
                    },
                ));
            }
        }
        while pending
            .first()
            .is_some_and(|(arrival, _)| *arrival <= now_ns)
        {
            let (arrival, features) = pending.remove(0);
            stack.on_frame(arrival, &features);
        }
        if now_ns >= next_tick * 1_000_000_000 / CONTROL_HZ {
            next_tick += 1;
            let estimate = VehicleEstimate {
                world_from_body: level,
                position_in_world_m: Some(position),
                velocity_in_world_mps: Some(velocity),
            };
            let command = stack.tick(now_ns, &estimate);
            let height = -position.z;
            flight.ticks.push((t, stack.phase().name(), height));
            if ended {
                flight.after_end.push(command);
                continue;
            }
            acceleration = match command {
                Command::AccelerationInWorld {
                    acceleration_in_world_mps2,
                } => acceleration_in_world_mps2,
                Command::Position(reference) => {
                    if matches!(stack.phase(), Phase::TargetLost(_)) {
                        flight
                            .hold_references
                            .push((t, reference.position_in_world_m));
                    }
                    // The autopilot's position loop: ω = 2 rad/s, ζ = 0.8.
                    (reference.position_in_world_m - position) * 4.0
                        + (reference.velocity_in_world_mps - velocity) * 3.2
                        + reference.acceleration_in_world_mps2
                }
                Command::Velocity {
                    velocity_in_world_mps,
                    acceleration_in_world_mps2,
                } => (velocity_in_world_mps - velocity) * 3.2 + acceleration_in_world_mps2,
                Command::CutMotors => {
                    flight.cut = Some((t, height, velocity.z));
                    ended = true;
                    Vector3::zeros()
                }
                Command::Abort => {
                    flight.aborted_s = Some(t);
                    ended = true;
                    Vector3::zeros()
                }
            };
        }
        if !ended {
            position += velocity * 1e-3 + acceleration * 0.5e-6;
            velocity += acceleration * 1e-3;
        }
    }
    flight.final_position_m = position;
    flight
}

fn stack(mode: MissionMode, policy: TargetLostPolicy) -> FlightStack {
    let mut config = FlightConfig::new(landmarks());
    config.mission.mode = mode;
    config.mission.target_lost = policy;
    config.control_hz = CONTROL_HZ;
    FlightStack::new(config).unwrap()
}

/// The phases in the order they first appear.
fn phase_sequence(flight: &Flight) -> Vec<&'static str> {
    let mut sequence: Vec<&'static str> = Vec::new();
    for &(_, phase, _) in &flight.ticks {
        if sequence.last() != Some(&phase) {
            sequence.push(phase);
        }
    }
    sequence
}

#[test]
fn it_hovers_until_the_target_is_seen_then_lands_and_cuts_at_d_cut() {
    let start = Vector3::new(0.6, -0.4, -4.0);
    // The target is out of view for the first half second.
    let stack = stack(MissionMode::HoverThenLand, TargetLostPolicy::Hold);
    let flight = fly(stack, start, 40.0, |t| t < 0.5);

    assert_eq!(phase_sequence(&flight), ["hover", "land"]);
    // The landing starts once five frames in a row have seen it and arrived: the first frame
    // after 0.5 s is at 0.5 s, the fifth at 0.633 s, arriving at 0.663 s.
    let started = flight
        .ticks
        .iter()
        .find(|(_, phase, _)| *phase == "land")
        .unwrap()
        .0;
    assert!(
        (0.66..0.68).contains(&started),
        "landing started at {started} s"
    );
    // While hovering it held the start (to within the hover's small drift).
    for &(t, _, height) in flight.ticks.iter().filter(|(_, p, _)| *p == "hover") {
        assert!((height - 4.0).abs() < 1e-6, "height {height} at {t} s");
    }
    // The cut on the measured (carried) height: the true height is d_cut, the touch soft.
    let (t, height, closing) = flight.cut.expect("a cut");
    assert!(
        (height - 0.4).abs() < 0.01,
        "cut at a true height of {height} m"
    );
    assert!(closing > 0.0 && closing < 0.1, "closing at {closing} m/s");
    // ln(4/0.4)/w_d ≈ 23 s of descent after the start.
    assert!((20.0..30.0).contains(&t), "cut at {t} s");
    // Centred over the target, and the heights stayed positive throughout.
    assert!(flight.final_position_m.xy().norm() < 0.01);
    assert!(flight.ticks.iter().all(|&(_, _, h)| h > 0.39));
    // The cut latches.
    assert!(!flight.after_end.is_empty());
    assert!(flight.after_end.iter().all(|c| *c == Command::CutMotors));
}

#[test]
fn a_lost_target_is_held_and_the_landing_resumes_once_it_is_seen_again() {
    let start = Vector3::new(0.3, 0.2, -4.0);
    // Out of view from 3 s to 6 s (at about 3 m, above the commit height).
    let hidden = |t: f64| (3.0..6.0).contains(&t);
    let flight = fly(
        stack(MissionMode::Land, TargetLostPolicy::Hold),
        start,
        45.0,
        hidden,
    );
    assert_eq!(phase_sequence(&flight), ["land", "target-lost", "land"]);
    // Lost a second after the last frame with the target arrived (2.967 s + 30 ms + 1 s).
    let lost = flight
        .ticks
        .iter()
        .find(|(_, p, _)| *p == "target-lost")
        .unwrap()
        .0;
    assert!((3.99..4.02).contains(&lost), "lost at {lost} s");
    // Held where it was lost: one reference, the position at the loss (a static deck: the
    // deck velocity it moves with is about zero).
    let (_, first) = flight.hold_references[0];
    for (t, reference) in &flight.hold_references {
        assert!(
            (reference - first).norm() < 1e-3,
            "hold moved to {reference} at {t}"
        );
    }
    // Found again after five frames in view, then landed.
    let resumed = flight
        .ticks
        .iter()
        .filter(|(t, p, _)| *t > lost && *p == "land")
        .map(|(t, _, _)| *t)
        .next()
        .unwrap();
    assert!((6.15..6.2).contains(&resumed), "resumed at {resumed} s");
    let (_, height, closing) = flight.cut.expect("a cut after the reacquisition");
    assert!((height - 0.4).abs() < 0.01 && closing < 0.1);
}

#[test]
fn the_climb_policy_climbs_from_the_loss_and_the_abort_policy_gives_up_for_good() {
    let start = Vector3::new(0.0, 0.0, -4.0);
    let hidden = |t: f64| t > 3.0;
    let climb = fly(
        stack(MissionMode::Land, TargetLostPolicy::Climb),
        start,
        12.0,
        hidden,
    );
    let (lost_at, first) = climb.hold_references[0];
    let (end_at, last) = *climb.hold_references.last().unwrap();
    // Lost at about 3.3 m: 2 m up is higher than the 4 m start, so the reference climbs the
    // 2 m at 0.5 m/s and stays there.
    assert!(end_at - lost_at > 5.0);
    assert!(
        ((first.z - last.z) - 2.0).abs() < 1e-9,
        "climbed {} m",
        first.z - last.z
    );
    let final_height = -climb.final_position_m.z;
    assert!((final_height - (-last.z)).abs() < 0.05, "{final_height}");

    let abort = fly(
        stack(MissionMode::Land, TargetLostPolicy::Abort),
        start,
        8.0,
        hidden,
    );
    // The last frame with the target is at 3.0 s and arrives at 3.03 s: lost after 4.03 s.
    let aborted = abort.aborted_s.expect("an abort");
    assert!((4.03..4.04).contains(&aborted), "aborted at {aborted} s");
    assert!(!abort.after_end.is_empty());
    assert!(abort.after_end.iter().all(|c| *c == Command::Abort));
    assert_eq!(abort.ticks.last().unwrap().1, "aborted");
}

#[test]
fn below_the_commit_height_a_target_out_of_view_is_not_lost() {
    // The target leaves the view for good at 17 s, below 1 m: the landing goes on, on the
    // carried features, to the cut.
    let flight = fly(
        stack(MissionMode::Land, TargetLostPolicy::Abort),
        Vector3::new(0.0, 0.0, -4.0),
        40.0,
        |t| t > 17.0,
    );
    let height_at_loss = flight.ticks.iter().find(|(t, _, _)| *t > 17.0).unwrap().2;
    assert!(height_at_loss < 1.0, "{height_at_loss}");
    assert_eq!(phase_sequence(&flight), ["land"]);
    let (_, height, _) = flight.cut.expect("a cut on the carried features");
    assert!((height - 0.4).abs() < 0.02, "{height}");
}

#[test]
fn fixes_become_features_with_the_attitude_estimate_at_their_time() {
    use deckland_flight::DeckFix;
    let mut stack = stack(MissionMode::HoverThenLand, TargetLostPolicy::Hold);
    let yawed = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5);
    stack.on_attitude(0, yawed);
    // Five fixes 0.1 s apart of a vehicle 3 m above the target and 1 m north of it, at rest.
    for k in 0..5u64 {
        stack.on_fix(
            k * 100_000_000,
            &DeckFix {
                time_ns: k * 100_000_000,
                vehicle_position_in_world_m: Vector3::new(1.0, 0.0, -3.0),
                vehicle_velocity_in_world_mps: Vector3::zeros(),
                deck_position_in_world_m: Vector3::zeros(),
                deck_velocity_in_world_mps: Vector3::zeros(),
                world_from_deck: UnitQuaternion::identity(),
            },
        );
    }
    let estimate = VehicleEstimate {
        world_from_body: yawed,
        position_in_world_m: None,
        velocity_in_world_mps: None,
    };
    let command = stack.tick(400_000_000, &estimate);
    assert_eq!(stack.phase(), Phase::Land);
    let m = stack.measurement().copied().unwrap();
    // q = C/d in body axes: the target 1 m south and 3 m down, seen from a body yawed 0.5 rad.
    let expected = yawed.inverse_transform_vector(&Vector3::new(-1.0, 0.0, 3.0)) / 3.0;
    assert!((m.centroid_q - expected).norm() < 1e-12, "{}", m.centroid_q);
    assert_eq!(m.height_m, Some(3.0));
    // The law pulls toward the target (south) and descends.
    let Command::AccelerationInWorld {
        acceleration_in_world_mps2: a,
    } = command
    else {
        panic!("the law's acceleration, not {command:?}")
    };
    assert!(a.x < 0.0 && a.z > 0.0, "{a}");
}

#[test]
fn without_a_position_estimate_the_hover_is_a_velocity_hold() {
    let mut stack = stack(MissionMode::HoverThenLand, TargetLostPolicy::Hold);
    stack.on_attitude(0, UnitQuaternion::identity());
    let estimate = VehicleEstimate {
        world_from_body: UnitQuaternion::identity(),
        position_in_world_m: None,
        velocity_in_world_mps: Some(Vector3::new(0.2, 0.0, 0.0)),
    };
    let command = stack.tick(0, &estimate);
    assert_eq!(stack.phase(), Phase::Hover);
    // It holds the velocity it started with.
    assert_eq!(
        command,
        Command::Velocity {
            velocity_in_world_mps: Vector3::new(0.2, 0.0, 0.0),
            acceleration_in_world_mps2: Vector3::zeros(),
        }
    );
    assert!(stack.measurement().is_none());
}

#[test]
fn a_lost_target_is_held_over_where_it_was_last_seen_not_where_the_vehicle_was() {
    // Off the target by 2.5 m when it leaves the view at 0.5 s: the vehicle is still on its way
    // when it finds the target lost, but the hold is over the target (at the deck's origin).
    let start = Vector3::new(2.0, -1.5, -6.0);
    let flight = fly(
        stack(MissionMode::Land, TargetLostPolicy::Hold),
        start,
        8.0,
        |t| t > 0.5,
    );
    let (lost_s, reference) = flight.hold_references[0];
    assert!(
        reference.xy().norm() < 0.02,
        "the hold at {lost_s:.2} s is over {:?}, not over the target",
        reference.xy()
    );
    assert!((reference.z - flight.final_position_m.z).abs() < 0.05);
    // It flew there: at the end it is over the target.
    assert!(
        flight.final_position_m.xy().norm() < 0.05,
        "{:?}",
        flight.final_position_m
    );
}
