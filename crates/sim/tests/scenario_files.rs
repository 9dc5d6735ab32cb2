//! Scenario files: the shipped ones load, overrides reach every kind of value, and each kind of
//! bad input gives one error that names the key (and the line, for syntax errors).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail loudly on purpose"
)]

use deckland_sim::{BUILT_IN_SCENARIOS, DeckSpec, Scenario, ScenarioError, built_in_scenario};
use deckland_vehicle::Actuation;

fn load(text: &str, overrides: &[&str]) -> Result<Scenario, ScenarioError> {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scenario::from_toml(text, "test.toml", &overrides)
}

#[test]
fn every_file_in_scenarios_is_built_in_under_its_own_name_and_loads() {
    let dir = format!("{}/../../scenarios", env!("CARGO_MANIFEST_DIR"));
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.extension().is_some_and(|e| e == "toml"))
        .map(|path| path.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    on_disk.sort();
    let mut built_in: Vec<String> = BUILT_IN_SCENARIOS
        .iter()
        .map(|(n, _)| n.to_string())
        .collect();
    built_in.sort();
    assert_eq!(
        on_disk, built_in,
        "scenarios/ and BUILT_IN_SCENARIOS must list the same scenarios"
    );
    for (name, text) in BUILT_IN_SCENARIOS {
        let scenario = load(text, &[]).unwrap();
        assert_eq!(
            &scenario.name, name,
            "a built-in scenario's name must match its file name"
        );
    }
}

#[test]
fn paper_oscillating_encodes_the_papers_setup() {
    let s = load(built_in_scenario("paper-oscillating").unwrap(), &[]).unwrap();
    assert_eq!(
        (s.initial.north_m, s.initial.east_m, s.initial.height_m),
        (3.0, 3.0, 5.0)
    );
    assert_eq!(s.d_cut_m, 0.4);
    let DeckSpec::VelocityProfile {
        velocity_in_world_mps,
        sinusoids,
        ..
    } = &s.deck
    else {
        panic!("profile expected")
    };
    assert_eq!(velocity_in_world_mps.as_slice(), &[-0.1, -0.1, 0.0]);
    assert_eq!(sinusoids.len(), 1);
    assert_eq!(
        (sinusoids[0].amplitude_mps, sinusoids[0].period_s),
        (0.1, 3.0)
    );
}

#[test]
fn a_minimal_file_takes_the_defaults() {
    let s = load("name = \"minimal\"\n", &[]).unwrap();
    assert_eq!(s.gains, deckland_ibvs::LandingGains::default());
    assert_eq!(s.actuation, Actuation::Rotors);
    assert_eq!(s.rates.physics_hz, 1000);
    assert_eq!(s.rates.control_hz, 150);
}

#[test]
fn overrides_reach_numbers_strings_arrays_and_array_tables() {
    let text = built_in_scenario("paper-oscillating").unwrap();
    let s = load(
        text,
        &[
            "controller.k3_mps=5",
            "vehicle.actuators=ideal",
            "initial.velocity_mps=[0.5, 0.0, 0.0]",
            "deck.sinusoid.0.period_s=6",
            "seed=42",
        ],
    )
    .unwrap();
    assert_eq!(s.gains.k3_mps, 5.0);
    assert_eq!(s.actuation, Actuation::IdealForce);
    assert_eq!(s.initial.velocity_in_world_mps.x, 0.5);
    assert_eq!(s.seed, 42);
    let DeckSpec::VelocityProfile { sinusoids, .. } = &s.deck else {
        panic!("profile expected")
    };
    assert_eq!(sinusoids[0].period_s, 6.0);
}

fn error_text(text: &str, overrides: &[&str]) -> String {
    load(text, overrides)
        .expect_err("this input must be rejected")
        .to_string()
}

#[test]
fn unknown_key_is_named() {
    let e = error_text("name = \"x\"\n[controller]\nk3_mpss = 4.0\n", &[]);
    assert!(
        e.contains("`controller.k3_mpss`") && e.contains("unknown field"),
        "{e}"
    );
    assert!(e.contains("k3_mps"), "the error lists the valid keys: {e}");
}

#[test]
fn wrong_type_is_named() {
    let e = error_text("name = \"x\"\n[initial]\nheight_m = \"high\"\n", &[]);
    assert!(
        e.contains("`initial.height_m`") && e.contains("invalid type"),
        "{e}"
    );
}

#[test]
fn syntax_error_gives_line_and_column() {
    let e = error_text("name = \"x\"\n\n[initial\nheight_m = 3\n", &[]);
    assert!(e.contains("line 3"), "{e}");
    assert!(e.starts_with("test.toml: TOML syntax error"), "{e}");
}

#[test]
fn negative_gain_is_named_with_its_value() {
    let e = error_text("name = \"x\"\n[controller]\nk1_mps2 = -1.0\n", &[]);
    assert!(
        e.contains("`controller.k1_mps2` = -1") && e.contains("positive"),
        "{e}"
    );
}

#[test]
fn non_positive_desired_flow_is_rejected() {
    for value in ["0.0", "-0.1"] {
        let e = error_text(
            "name = \"x\"\n",
            &[&format!("controller.w_d_per_s={value}")],
        );
        assert!(e.contains("`controller.w_d_per_s`"), "{e}");
    }
}

#[test]
fn cut_height_above_the_start_is_rejected() {
    let e = error_text(
        "name = \"x\"\n[initial]\nheight_m = 3.0\n[touchdown]\ncut = \"height\"\nd_cut_m = 4.0\n",
        &[],
    );
    assert!(
        e.contains("`touchdown.d_cut_m` = 4") && e.contains("initial.height_m = 3"),
        "{e}"
    );
}

#[test]
fn a_cut_height_with_the_cut_on_contact_is_rejected_and_so_are_contact_keys_with_a_height_cut() {
    let e = error_text("name = \"x\"\n[touchdown]\nd_cut_m = 0.4\n", &[]);
    assert!(
        e.contains("`touchdown.d_cut_m`") && e.contains("touchdown.cut = \"height\""),
        "{e}"
    );
    let e = error_text(
        "name = \"x\"\n[touchdown]\ncut = \"height\"\ncontact_jolt_mps2 = 5.0\n",
        &[],
    );
    assert!(e.contains("`touchdown.contact_jolt_mps2`"), "{e}");
    let e = error_text("name = \"x\"\n[touchdown]\ncontact_window_s = 0.0\n", &[]);
    assert!(e.contains("`touchdown.contact_window_s`"), "{e}");
}

#[test]
fn other_bad_values_name_their_keys() {
    let cases: &[(&str, &[&str], &str)] = &[
        ("", &[], "`name`"),
        ("name = \"x\"\n", &["deck.motion=tsunami"], "`deck.motion`"),
        (
            "name = \"x\"\n",
            &["controller.law=\"pid\""],
            "`controller.law`",
        ),
        (
            "name = \"x\"\n",
            &["controller.final_w_d_per_s=0"],
            "`controller.final_w_d_per_s`",
        ),
        (
            "name = \"x\"\n",
            &["controller.max_vertical_gain_per_s=0"],
            "`controller.max_vertical_gain_per_s`",
        ),
        (
            "name = \"x\"\n",
            &["controller.vertical_disturbance_time_constant_s=0"],
            "`controller.vertical_disturbance_time_constant_s`",
        ),
        (
            "name = \"x\"\n",
            &["touchdown.spool_down_s=-1"],
            "`touchdown.spool_down_s`",
        ),
        ("name = \"x\"\n", &["initial.trim=1"], "initial.trim"),
        (
            "name = \"x\"\n",
            &[
                "measurement.source=\"camera\"",
                "measurement.estimator=\"annulus\"",
                "measurement.flow_region=\"deck\"",
            ],
            "`measurement.flow_region`",
        ),
        (
            "name = \"x\"\n",
            &["rates.physics_hz=3000"],
            "`rates.physics_hz`",
        ),
        (
            "name = \"x\"\n",
            &["rates.control_hz=2000"],
            "`rates.control_hz`",
        ),
        (
            "name = \"x\"\n",
            &["vehicle.mass_kg=6"],
            "`vehicle.mass_kg`",
        ),
        (
            "name = \"x\"\n",
            &["deck.significant_wave_height_m=1"],
            "`deck.significant_wave_height_m`",
        ),
        (
            "name = \"x\"\n",
            &["deck.motion=irregular-sea", "deck.peak_period_s=0.1"],
            "`deck.peak_period_s`",
        ),
        (
            "name = \"x\"\n",
            &["deck.sinusoid.0.axis=up"],
            "`deck.sinusoid.0.axis`",
        ),
        (
            "name = \"x\"\n",
            &["deck.sinusoid.0.axis=down"],
            "`deck.sinusoid.0.amplitude_mps`",
        ),
        ("name = \"x\"\n", &["duration_s=0"], "`duration_s`"),
        ("name = \"a/b\"\n", &[], "`name`"),
        ("name = \"..\"\n", &[], "`name`"),
        (
            "name = \"x\"\n",
            &["rates.physics_hz=50"],
            "`rates.physics_hz`",
        ),
        (
            "name = \"x\"\n",
            &[
                "duration_s=7200",
                "rates.physics_hz=100000",
                "rates.control_hz=100000",
            ],
            "`duration_s`",
        ),
        (
            "name = \"x\"\n",
            &["autopilot.min_thrust_fraction=0"],
            "`autopilot.min_thrust_fraction`",
        ),
        (
            "name = \"x\"\n",
            &["vehicle.mass_kg=2.8"],
            "`autopilot.max_thrust_fraction`",
        ),
        ("name = \"x\"\n", &["k1_mps2=2"], "`k1_mps2`"),
        (
            "name = \"x\"\n",
            &["initial.velocity_mps=[1, 2]"],
            "`initial.velocity_mps`",
        ),
    ];
    for (text, overrides, key) in cases {
        let e = error_text(text, overrides);
        assert!(e.contains(key), "expected {key} in: {e}");
    }
}

#[test]
fn malformed_override_is_reported_as_such() {
    let e = error_text("name = \"x\"\n", &["controller.k3_mps"]);
    assert!(e.starts_with("--set controller.k3_mps:"), "{e}");
}

#[test]
fn camera_sections_are_validated_with_their_keys() {
    let cases: &[(&[&str], &str)] = &[
        (
            &["camera.calibration_file=no/such/file.yaml"],
            "`camera.calibration_file`",
        ),
        (&["camera.fx_px=400"], "`camera.fx_px`"),
        (
            &["camera.horizontal_fov_deg=200"],
            "`camera.horizontal_fov_deg`",
        ),
        (&["camera.width_px=1"], "`camera.width_px`"),
        (
            &["camera.distortion=[0.1, 0.0, 0.0]"],
            "`camera.distortion`",
        ),
        (&["camera.rate_hz=0"], "`camera.rate_hz`"),
        (&["render.exposure_ms=-1"], "`render.exposure_ms`"),
        (&["camera.readout_ms=40"], "`camera.readout_ms`"),
        (
            &["camera.frame_drop_probability=1"],
            "`camera.frame_drop_probability`",
        ),
        (
            &["camera.auto_exposure=true", "camera.auto_exposure_target=0"],
            "`camera.auto_exposure_target`",
        ),
        (
            &["camera.auto_exposure=true", "camera.auto_exposure_rate=2"],
            "`camera.auto_exposure_rate`",
        ),
        (
            &["render.glint=true", "render.sun_elevation_deg=-5"],
            "`render.sun_elevation_deg`",
        ),
        (
            &["render.glint=true", "render.glint_strength=3"],
            "`render.glint_strength`",
        ),
        (&["render.noise_std=-1"], "`render.noise_std`"),
        (&["camera.lens=fisheye"], "`camera.lens`"),
    ];
    for (overrides, key) in cases {
        let e = error_text("name = \"x\"\n", overrides);
        assert!(e.contains(key), "expected {key} in: {e}");
    }
}

#[test]
fn a_calibration_file_sets_the_camera_relative_to_the_scenario_file() {
    let dir = format!("{}/../vision/tests/data", env!("CARGO_MANIFEST_DIR"));
    let text = "name = \"x\"\n[camera]\ncalibration_file = \"ros_camera_info.yaml\"\n";
    let s = Scenario::from_toml_in(text, "x.toml", Some(std::path::Path::new(&dir)), &[]).unwrap();
    assert_eq!(s.camera.model.intrinsics().fx_px, 520.5);
    assert_eq!(s.camera.model.distortion().k1, -0.28);
    // The intrinsics keys cannot also be given.
    let both =
        "name = \"x\"\n[camera]\ncalibration_file = \"ros_camera_info.yaml\"\nwidth_px = 320\n";
    let e = Scenario::from_toml_in(both, "x.toml", Some(std::path::Path::new(&dir)), &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("`camera.width_px`"), "{e}");
}

#[test]
fn mount_rotation_pitch_tilts_the_optical_axis_toward_the_nose() {
    let s = load(
        "name = \"x\"\n",
        &["camera.mount_rotation_deg=[0.0, 30.0, 0.0]"],
    )
    .unwrap();
    let axis = s.camera.mount.direction_in_body(&nalgebra::Vector3::z());
    assert!(
        (axis - nalgebra::Vector3::new(0.5, 0.0, 3f64.sqrt() / 2.0)).norm() < 1e-12,
        "{axis:?}"
    );
}

#[test]
fn camera_and_render_limits_name_the_key_the_user_wrote() {
    let cases: &[(&[&str], &str)] = &[
        (&["render.deck_texel_m=0.0001"], "`render.deck_texel_m`"),
        (
            &["camera.distortion=[2000.0, 0.0, 0.0, 0.0, 0.0]"],
            "`camera.distortion`",
        ),
        (&["camera.width_px=9000"], "`camera.width_px`"),
        (
            &["camera.width_px=2", "camera.horizontal_fov_deg=170"],
            "`camera.horizontal_fov_deg`",
        ),
    ];
    for (overrides, key) in cases {
        let e = error_text("name = \"x\"\n", overrides);
        assert!(e.contains(key), "expected {key} in: {e}");
    }
    // Explicit intrinsics without coefficients: no distortion, like a calibration file.
    let s = load(
        "name = \"x\"\n",
        &[
            "camera.fx_px=400",
            "camera.fy_px=400",
            "camera.cx_px=319.5",
            "camera.cy_px=239.5",
        ],
    )
    .unwrap();
    assert!(s.camera.model.distortion().is_none());
    assert_eq!(
        load("name = \"x\"\n", &[])
            .unwrap()
            .camera
            .model
            .distortion()
            .k1,
        -0.05
    );
}

#[test]
fn measurement_imu_and_mission_settings_are_checked_and_named() {
    let vision = built_in_scenario("paper-vision").unwrap();
    for (set, key) in [
        ("measurement.latency_ms=-5", "measurement.latency_ms"),
        ("camera.rate_hz=29.97", "camera.rate_hz"),
        ("measurement.points=3", "measurement.points"),
        ("measurement.pyramid_levels=0", "measurement.pyramid_levels"),
        ("imu.gyro_noise_density=-1e-4", "imu.gyro_noise_density"),
        ("mission.detect_frames=0", "mission.detect_frames"),
        ("mission.climb_speed_mps=0", "mission.climb_speed_mps"),
        ("vehicle.actuators=ideal", "vehicle.actuators"),
    ] {
        let e = error_text(vision, &[set]);
        assert!(e.contains(key), "{set}: {e}");
    }
    for (set, word) in [
        ("measurement.compensation=\"fast\"", "compensation"),
        ("measurement.source=\"lidar\"", "source"),
        ("mission.target_lost=\"panic\"", "target_lost"),
    ] {
        let e = error_text(vision, &[set]);
        assert!(
            e.contains(word) && e.contains("unknown variant"),
            "{set}: {e}"
        );
    }
    let e = error_text(
        built_in_scenario("paper-derotation").unwrap(),
        &["mission.sinusoid_period_s=0.1"],
    );
    assert!(e.contains("mission.sinusoid_period_s"), "{e}");
    // The shipped experiments read as the issue describes them.
    let s = load(vision, &[]).unwrap();
    let deckland_sim::MeasurementSpec::Camera {
        pipeline,
        timing,
        tracking,
    } = s.measurement
    else {
        panic!("paper-vision measures with the camera")
    };
    assert_eq!((pipeline.camera_hz, pipeline.perception.points), (30, 300));
    assert_eq!(timing.latency_ns, 30_000_000);
    assert_eq!(tracking.compensation, deckland_flight::Compensation::Imu);
    assert_eq!(s.mission.mode, deckland_flight::MissionMode::HoverThenLand);
    let raised = load(built_in_scenario("paper-vision-raised").unwrap(), &[]).unwrap();
    let (
        DeckSpec::VelocityProfile {
            position_in_world_m: low,
            ..
        },
        DeckSpec::VelocityProfile {
            position_in_world_m: high,
            ..
        },
    ) = (&s.deck, &raised.deck)
    else {
        panic!("velocity profiles expected")
    };
    assert_eq!(low.z - high.z, 0.1);
    assert_eq!(s.imu, deckland_sim::ImuSpec::ADIS16448);
}
