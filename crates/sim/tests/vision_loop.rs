//! Issue 5: the landing with the sensors in the loop: rendered frames through the vision
//! pipeline (and GPS-like fixes), latency, the IMU, the flight's phases and what happens when the
//! target is lost.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::print_stderr,
    reason = "tests fail loudly on purpose and print their measured figures"
)]

use deckland_sim::{
    LandingOutcome, RunResult, RunSummary, Scenario, built_in_scenario, run, write_trajectory_csv,
};

fn scenario(name: &str, overrides: &[&str]) -> Scenario {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scenario::from_toml(built_in_scenario(name).unwrap(), name, &overrides).unwrap()
}

fn summary(s: &Scenario, result: &RunResult) -> RunSummary {
    RunSummary::new(s, result, 1.0)
}

/// The acceptance: the true height stays positive until the cut, the relative vertical
/// speed at the cut is at most 0.2 m/s and the lateral error at most 0.1 m.
fn assert_vision_landing(name: &str) {
    let s = scenario(name, &[]);
    let result = run(&s).unwrap();
    let touchdown = result.touchdown.expect("a touchdown");
    eprintln!(
        "{name}: cut at {:.2} s, v_z {:.3} m/s, lateral {:.3} m, min height {:.3} m",
        touchdown.time_s,
        touchdown.vertical_speed_mps,
        touchdown.lateral_error_m,
        result.min_height_before_touchdown_m
    );
    assert_eq!(result.outcome, LandingOutcome::Landed);
    assert!(result.within_limits);
    assert!(result.min_height_before_touchdown_m > 0.3);
    assert!(touchdown.vertical_speed_mps.abs() <= 0.2);
    assert!(touchdown.lateral_error_m <= 0.1);
    // The cut came from the measured height: the true height was close to d_cut.
    assert!(
        (touchdown.height_m - s.d_cut_m).abs() < 0.05,
        "{}",
        touchdown.height_m
    );
    // It hovered first, then landed on the camera's q and W.
    assert!(result.records.first().unwrap().phase == "hover");
    assert!(result.events.landing_started_s.is_some_and(|t| t < 1.0));
    let vision = summary(&s, &result).vision.unwrap();
    assert!(vision.frames_with_q > vision.frames / 2);
    assert!(vision.centroid_q.unwrap().rms_relative_to_peak < 0.005);
    assert!(vision.flow_w_per_s.unwrap().rms < 0.01);
    // Over the deck the flow gate never fires.
    assert_eq!(result.events.flow_rejected_count, 0);
}

#[test]
fn paper_vision_lands_on_images_at_30_fps_with_30_ms_latency() {
    assert_vision_landing("paper-vision");
}

#[test]
fn paper_vision_lands_on_the_raised_deck_too() {
    assert_vision_landing("paper-vision-raised");
}

#[test]
fn the_camera_loop_is_deterministic() {
    let overrides = ["duration_s=1.5", "measurement.latency_jitter_ms=20"];
    let a = run(&scenario("paper-vision", &overrides)).unwrap();
    let b = run(&scenario("paper-vision", &overrides)).unwrap();
    assert!(a.frames.len() >= 44);
    // Bit for bit (the CSV holds every value in round-trip form; NaN ≠ NaN rules out `==`).
    assert_eq!(csv_bytes(&a), csv_bytes(&b));
    assert_eq!(a.frames, b.frames);
    // Another seed draws other IMU noise and latencies: another trajectory.
    let mut other = overrides.to_vec();
    other.push("seed=2");
    let c = run(&scenario("paper-vision", &other)).unwrap();
    assert_ne!(csv_bytes(&a), csv_bytes(&c));
}

#[test]
fn the_camera_loses_the_frames_it_is_told_to_and_its_effects_stay_deterministic() {
    // 3 s at 30 frames/s: 90 frames taken, a third of them lost on average.
    let effects = [
        "duration_s=3",
        "camera.frame_drop_probability=0.33",
        "camera.readout_ms=20",
        "camera.auto_exposure=true",
        "render.exposure_ms=4",
        "render.noise_std=0.01",
        "render.glint=true",
    ];
    let a = run(&scenario("paper-vision", &effects)).unwrap();
    let b = run(&scenario("paper-vision", &effects)).unwrap();
    let measured = a.frames.len();
    eprintln!("{measured} of 90 frames measured with a third lost");
    // Binomial(90, 0.67): 60 ± 4.5; the bounds are 3.5 σ.
    assert!((44..=76).contains(&measured), "{measured} frames");
    assert_eq!(a.frames, b.frames);
    assert_eq!(csv_bytes(&a), csv_bytes(&b));
    // The frames still measure q: a rolling-shutter, blurred, noisy, glinting camera sees the
    // target from the hover 4 m up in every frame it delivers.
    assert!(a.frames.iter().all(|f| f.centroid_q.is_some()));
}

fn csv_bytes(result: &RunResult) -> Vec<u8> {
    let mut bytes = Vec::new();
    write_trajectory_csv(&result.records, &mut bytes).unwrap();
    bytes
}

#[test]
fn derotation_removes_the_rotation_from_the_measured_flow() {
    let s = scenario("paper-derotation", &["duration_s=8"]);
    let result = run(&s).unwrap();
    assert_eq!(result.outcome, LandingOutcome::Completed);
    let vision = summary(&s, &result).vision.unwrap();
    let with = vision.flow_w_per_s.unwrap();
    let without = vision.flow_w_without_derotation_per_s.unwrap();
    eprintln!(
        "W RMS error: {:.4} 1/s with derotation ({:.2} % of peak), {:.4} 1/s without",
        with.rms,
        100.0 * with.rms_relative_to_peak,
        without.rms
    );
    assert!(with.samples > 200);
    assert!(with.rms_relative_to_peak < 0.05);
    assert!(without.rms > 5.0 * with.rms);
    // It flew the sinusoid: 1 m north and back, at 4 m.
    let north: Vec<f64> = result.records.iter().map(|r| r.north_m).collect();
    let span = north.iter().cloned().fold(f64::MIN, f64::max)
        - north.iter().cloned().fold(f64::MAX, f64::min);
    assert!((span - 2.0).abs() < 0.3, "north span {span}");
    assert!(
        result
            .records
            .iter()
            .all(|r| (r.height_m - 4.0).abs() < 0.2)
    );
}

#[test]
fn paper_sensor_lands_on_gps_like_fixes() {
    let s = scenario("paper-sensor", &[]);
    let result = run(&s).unwrap();
    // The paper's figures at the cut are met...
    assert!(result.within_limits);
    // ...but the noisy height cut the motors with the true height above 0.5 m, and the drop
    // onto the legs is harder than the 2.5 m/s limit: the cost of cutting at a measured height.
    let cut = result.touchdown.unwrap();
    let contact = result.contact.unwrap();
    assert!(cut.height_m > 0.45, "{cut:?}");
    assert_eq!(result.outcome, LandingOutcome::HardContact);
    assert!(!result.landed());
    let drop_m = cut.height_m - 0.14;
    let free_fall = (cut.vertical_speed_mps.powi(2) + 2.0 * 9.80665 * drop_m).sqrt();
    assert!(
        contact.vertical_speed_mps > 2.5 && contact.vertical_speed_mps < free_fall + 0.05,
        "{contact:?}, free fall {free_fall}"
    );
    let errors = summary(&s, &result).feature_errors.unwrap();
    // 5 cm of GPS noise, divided by heights down to 0.4 m.
    let q = errors.centroid_q.unwrap();
    assert!(q.rms > 0.005 && q.rms < 0.15, "{q:?}");
}

#[test]
fn without_the_target_in_view_the_vehicle_hovers_and_never_lands() {
    // 12 m north of the target at 4 m: the target is far outside the view.
    let s = scenario("paper-vision", &["duration_s=3", "initial.north_m=12"]);
    let result = run(&s).unwrap();
    assert_eq!(result.outcome, LandingOutcome::Timeout);
    assert!(result.events.landing_started_s.is_none());
    assert!(result.records.iter().all(|r| r.phase == "hover"));
    // Hovering: it holds its start position (the deck heaves below it).
    let last = result.records.last().unwrap();
    assert!((last.north_m - 12.0).abs() < 0.05 && (last.down_m + 4.0).abs() < 0.05);
}

/// A deck that speeds away faster than the landing follows, so that the target leaves the view
/// for good; the hold keeps a world position (the target's last estimated place).
fn runaway(policy: &str) -> RunResult {
    run(&scenario(
        "paper-centroid",
        &[
            "duration_s=12",
            "deck.velocity_mps=[6.0, 0.0, 0.0]",
            &format!("mission.target_lost={policy}"),
            "mission.target_lost_after_s=0.5",
            "mission.hold_frame=world",
        ],
    ))
    .unwrap()
}

#[test]
fn losing_the_target_aborts_or_holds_as_the_scenario_says() {
    let aborted = runaway("abort");
    assert_eq!(aborted.outcome, LandingOutcome::Aborted);
    assert_eq!(aborted.events.target_lost_count, 1);

    let held = runaway("hold");
    assert_eq!(held.outcome, LandingOutcome::Timeout);
    assert!(held.events.target_lost_count >= 1);
    assert!(held.events.target_lost_s > 1.0);
    let first_lost = |result: &RunResult| {
        result
            .records
            .iter()
            .position(|r| r.phase == "target-lost")
            .unwrap()
    };
    // Holding: it goes to where the target was last seen (the deck was running north out of
    // the view, ahead of the vehicle), not where the vehicle lost it, and stays there.
    let k = first_lost(&held);
    let (at_loss, settled, later) = (
        &held.records[k],
        &held.records[k + 300],
        &held.records[k + 600],
    );
    assert_eq!(later.phase, "target-lost");
    // The deck's place half a second before the loss (target_lost_after_s), when q was last
    // measured.
    let last_seen = &held.records[k - 75];
    assert!(
        (settled.north_m - last_seen.deck_north_m).abs() < 0.5
            && settled.north_m > at_loss.north_m + 0.5,
        "held at {} m north: lost at {} m, the deck last seen at {} m",
        settled.north_m,
        at_loss.north_m,
        last_seen.deck_north_m
    );
    let moved = ((later.north_m - settled.north_m).powi(2)
        + (later.east_m - settled.east_m).powi(2)
        + (later.down_m - settled.down_m).powi(2))
    .sqrt();
    assert!(moved < 0.3, "moved {moved} m while holding");

    // Climbing: 2 m up at 0.5 m/s (150 ticks a second), then holding there.
    let climbed = runaway("climb");
    let k = first_lost(&climbed);
    let at = |ticks: usize| &climbed.records[k + ticks];
    let rate = (at(150).down_m - at(450).down_m) / 2.0;
    assert!((rate - 0.5).abs() < 0.08, "climbed at {rate} m/s");
    assert_eq!(at(900).phase, "target-lost");
    let climb = at(0).down_m - at(900).down_m;
    assert!((climb - 2.0).abs() < 0.15, "climbed {climb} m in 6 s");
}

#[test]
fn a_hold_that_moves_with_the_deck_finds_a_ship_under_way_again_and_lands() {
    // The deck steps to 2.5 m/s at the start: the target leaves the view before the landing
    // catches up. Held in the world, the vehicle falls behind for good; held moving with the
    // deck's estimated velocity (V − R W d at the loss), it finds the target again and lands.
    let with_hold = |frame: &str| {
        run(&scenario(
            "paper-centroid",
            &[
                "duration_s=35",
                "deck.velocity_mps=[2.5, 0.0, 0.0]",
                &format!("mission.hold_frame={frame}"),
            ],
        ))
        .unwrap()
    };
    let world = with_hold("world");
    assert_eq!(world.outcome, LandingOutcome::Timeout);
    assert!(world.events.target_lost_count >= 1);
    assert!(world.events.held_deck_velocity_mps.is_none());
    let deck = with_hold("deck");
    assert_eq!(deck.outcome, LandingOutcome::Landed, "{:?}", deck.events);
    assert!(deck.within_limits);
    assert!(deck.events.target_lost_count >= 1);
    assert!(deck.events.reacquired_count >= 1);
    let [north, east, down] = deck.events.held_deck_velocity_mps.unwrap();
    assert!(
        (north - 2.5).abs() < 0.1 && east.abs() < 0.1 && down == 0.0,
        "held at [{north}, {east}, {down}] m/s"
    );
}

#[test]
fn the_flow_gate_keeps_a_flow_that_lost_its_points_from_the_law() {
    // The deck steps to 4 m/s: it leaves the view, comes back at the edge while the vehicle
    // brakes hard and pitches, and leaves again. Tracks started where the points were (no
    // prediction) lose their points in the pitching, and the flow is off by several 1/s.
    // Taken as W, it reached the law and (when the hold kept the place of the loss) flipped
    // the vehicle into the water; the hold over the target's last place now catches the
    // vehicle before that, so the W the law receives is what is checked.
    let runaway = |gate: bool, predict: bool| {
        run(&scenario(
            "paper-centroid",
            &[
                "duration_s=4",
                "deck.velocity_mps=[4.0, 0.0, 0.0]",
                "mission.target_lost_after_s=0.5",
                "mission.hold_frame=world",
                &format!("measurement.flow_gate={gate}"),
                &format!("measurement.predict_tracks={predict}"),
            ],
        ))
        .unwrap()
    };
    // The worst error of the W the law flew on while landing (1/s).
    let law_w_error = |result: &RunResult| {
        result
            .records
            .iter()
            .filter(|r| r.phase == "land")
            .map(|r| {
                ((r.w_x_per_s - r.true_w_x_per_s).powi(2)
                    + (r.w_y_per_s - r.true_w_y_per_s).powi(2)
                    + (r.w_z_per_s - r.true_w_z_per_s).powi(2))
                .sqrt()
            })
            .filter(|e| e.is_finite())
            .fold(0.0, f64::max)
    };
    let ungated = runaway(false, false);
    assert_eq!(ungated.events.flow_rejected_count, 0);
    let ungated_error = law_w_error(&ungated);
    assert!(
        ungated_error > 2.0,
        "ungated, the law's W off by {ungated_error} 1/s"
    );
    let gated = runaway(true, false);
    assert_eq!(gated.outcome, LandingOutcome::Timeout);
    assert!(gated.events.flow_rejected_count > 0);
    let gated_error = law_w_error(&gated);
    assert!(
        gated_error < 1.0,
        "gated, the law's W off by {gated_error} 1/s"
    );
    assert!(gated.events.reacquired_count >= 1);
    assert!(
        gated.min_height_before_touchdown_m > 4.0,
        "{}",
        gated.min_height_before_touchdown_m
    );
    // Predicted tracks (the default) follow the pitching: the flow stays within the gate
    // (off only by the sea's drift once the deck is gone) and the vehicle holds, gate or not.
    let predicted = runaway(false, true);
    assert_eq!(predicted.outcome, LandingOutcome::Timeout);
    assert!(predicted.min_height_before_touchdown_m > 4.0);
    let worst_w_error = predicted
        .frames
        .iter()
        .filter_map(|f| Some((f.flow_w_per_s? - f.true_flow_w_per_s).norm()))
        .fold(0.0, f64::max);
    assert!(worst_w_error < 1.0, "W off by {worst_w_error} 1/s");
}

#[test]
fn an_imu_camera_time_offset_corrupts_the_derotation() {
    // The frames' timestamps 30 ms off the IMU's clock, either way: the gyro is averaged over
    // the wrong interval and the rotation leaks into W.
    let w_rms = |offset_ms: f64| {
        let s = scenario(
            "paper-derotation",
            &[
                "duration_s=4",
                "measurement.compare_without_derotation=false",
                &format!("measurement.imu_time_offset_ms={offset_ms}"),
            ],
        );
        let result = run(&s).unwrap();
        summary(&s, &result)
            .vision
            .unwrap()
            .flow_w_per_s
            .unwrap()
            .rms
    };
    let aligned = w_rms(0.0);
    let (late, early) = (w_rms(30.0), w_rms(-30.0));
    eprintln!("W RMS error: {aligned:.4} aligned, {late:.4} at +30 ms, {early:.4} at −30 ms");
    assert!(aligned < 0.01);
    assert!(late > 5.0 * aligned && early > 5.0 * aligned);
    assert!(late.is_finite() && early.is_finite());
}

#[test]
fn a_declared_rangefinder_gives_the_cut_its_height() {
    // On GPS-like fixes the cut comes at a noisy height; a 1 cm rangefinder cuts within a few
    // centimetres of d_cut (a little early: the cut latches on the first reading at d_cut).
    let on_gps = run(&scenario("paper-sensor", &[])).unwrap();
    let on_range = run(&scenario(
        "paper-sensor",
        &[
            "measurement.range_sensor=true",
            "measurement.range_noise_m=0.01",
        ],
    ))
    .unwrap();
    let (gps, range) = (
        on_gps.touchdown.unwrap().height_m,
        on_range.touchdown.unwrap().height_m,
    );
    eprintln!("true height at the cut: {gps:.3} m on GPS, {range:.3} m on the rangefinder");
    assert!((0.4..0.45).contains(&range), "{range}");
    assert!((gps - 0.4).abs() > (range - 0.4).abs());
}

/// Hovering 8 m over the patrol boat's target, the red square is ~40 px across and the red band
/// between its edge and its tags' white borders ~3 px: its sides must still be fitted in nearly
/// every frame, or the hover never sees the square whole and the landing never starts (it did
/// not, for this deck texture, before the side fit had a window short on the red side).
#[test]
fn the_square_is_seen_whole_from_the_hover_height_over_the_patrol_boat() {
    let s = scenario(
        "patrol-ss4",
        &[
            "duration_s=4",
            "seed=9",
            "deck.sea_state=0",
            "wind.speed_mps=0",
            "deck.speed_mps=5",
            "initial.velocity_mps=[5, 0, 0]",
        ],
    );
    let result = run(&s).unwrap();
    let vision = summary(&s, &result).vision.unwrap();
    eprintln!(
        "patrol boat from the hover: q in {} of {} frames",
        vision.frames_with_q, vision.frames
    );
    assert!(vision.frames_with_q * 10 >= vision.frames * 9);
    assert!(result.events.landing_started_s.is_some());
}
