//! Bad input for the sea and the air: each error names the key (and, for an RAO table, the
//! file and the line).

#![allow(clippy::unwrap_used, reason = "tests fail loudly on purpose")]

use deckland_sim::Scenario;

fn error(text: &str) -> String {
    Scenario::from_toml(text, "test.toml", &[])
        .unwrap_err()
        .to_string()
}

const SHIP: &str = "name = \"x\"\n[deck]\nmotion = \"ship\"\nship = \"patrol-boat\"\n";

#[test]
fn a_malformed_rao_file_names_the_file_and_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let header = deckland_vessel::rao::RAO_COLUMNS.join(",");
    let good = "0.5,0,1,0,0,0,1,0,0,0,0,0,0,0";
    // Line 3 has a word where a number belongs.
    let text = format!("{header}\n{good}\n0.6,zero,1,0,0,0,1,0,0,0,0,0,0,0\n");
    std::fs::write(dir.path().join("rao.csv"), text).unwrap();
    let scenario = format!("{SHIP}rao_file = \"rao.csv\"\n");
    let e = Scenario::from_toml_in(&scenario, "test.toml", Some(dir.path()), &[])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("deck.rao_file") && e.contains("rao.csv") && e.contains("line 3"),
        "{e}"
    );
    // A missing file names its path too.
    let e = Scenario::from_toml_in(
        &format!("{SHIP}rao_file = \"nowhere.csv\"\n"),
        "test.toml",
        Some(dir.path()),
        &[],
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("deck.rao_file") && e.contains("nowhere.csv"),
        "{e}"
    );
}

#[test]
fn a_sea_state_outside_the_wmo_table_is_an_error() {
    for code in ["7", "-1"] {
        let e = error(&format!("{SHIP}sea_state = {code}\n"));
        assert!(
            e.contains("`deck.sea_state`") && e.contains("0 to 6"),
            "{e}"
        );
    }
    let e = error(&format!(
        "{SHIP}sea_state = 4\nsignificant_wave_height_m = 2.0\n"
    ));
    assert!(e.contains("`deck.sea_state`"), "{e}");
}

#[test]
fn a_pad_outside_the_ship_is_an_error() {
    // The patrol boat is 30 m long: 20 m aft of its centre is in the water.
    let e = error(&format!("{SHIP}pad_position_m = [-20.0, 0.0, -2.0]\n"));
    assert!(
        e.contains("`deck.pad_position_m`") && e.contains("on the ship"),
        "{e}"
    );
    let e = error(&format!("{SHIP}pad_position_m = [-9.0, 0.0, 1.0]\n"));
    assert!(e.contains("`deck.pad_position_m`"), "{e}");
}

#[test]
fn wind_errors_name_their_keys() {
    let cases = [
        ("[wind]\nspeed_mps = -1.0\n", "`wind.speed_mps`"),
        ("[wind]\nfrom_deg = 30.0\n", "`wind.speed_mps`"),
        (
            "[wind]\nspeed_mps = 5.0\nseverity = \"light\"\n",
            "`wind.severity`",
        ),
        ("[wind]\nseverity = \"gale\"\n", "wind.severity"),
        (
            "[wind]\nspeed_mps = 5.0\nturbulence = \"karman\"\n",
            "wind.turbulence",
        ),
        (
            "[wind]\nspeed_mps = 5.0\nprofile = \"power\"\nroughness_length_m = 0.001\n",
            "`wind.roughness_length_m`",
        ),
        (
            "[wind]\nspeed_mps = 5.0\npower_exponent = 0.9\nprofile = \"power\"\n",
            "`wind.power_exponent`",
        ),
        // Only a ship has a superstructure to leave a wake.
        (
            "[wind]\nspeed_mps = 5.0\nair_wake = true\n",
            "`wind.air_wake`",
        ),
        // Wind acts through drag.
        (
            "[wind]\nspeed_mps = 5.0\n[vehicle]\ndrag = \"none\"\n",
            "`vehicle.drag`",
        ),
    ];
    for (text, key) in cases {
        let e = error(&format!("name = \"x\"\n{text}"));
        assert!(e.contains(key), "{text}: {e}");
    }
}

#[test]
fn a_severity_sets_the_mil_wind_speed() {
    let s = Scenario::from_toml(
        "name = \"x\"\n[wind]\nseverity = \"moderate\"\nturbulence = \"dryden\"\n",
        "test.toml",
        &[],
    )
    .unwrap();
    let wind = s.wind.unwrap();
    assert!((wind.mean.speed_at_20_ft_mps - 30.0 * 1852.0 / 3600.0).abs() < 1e-9);
    assert!(wind.dryden && !wind.air_wake);
}
