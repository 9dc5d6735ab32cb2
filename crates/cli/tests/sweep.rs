//! Black-box tests of `deckland sweep`: the table's rows and columns, overrides applied per row,
//! and bad lists rejected before anything runs or is written.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail loudly on purpose"
)]

use std::collections::BTreeMap;
use std::path::Path;

mod common;
use common::*;

/// The header and the rows of a CSV file.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header = reader.headers().unwrap().iter().map(String::from).collect();
    let rows = reader
        .records()
        .map(|r| r.unwrap().iter().map(String::from).collect())
        .collect();
    (header, rows)
}

/// Every scalar of a JSON object by its dotted name, as the sweep's cells write it.
fn flatten(value: &serde_json::Value, prefix: &str, out: &mut BTreeMap<String, String>) {
    match value {
        serde_json::Value::Object(fields) => {
            for (name, field) in fields {
                let name = if prefix.is_empty() {
                    name.clone()
                } else {
                    format!("{prefix}.{name}")
                };
                flatten(field, &name, out);
            }
        }
        serde_json::Value::Null => {
            out.insert(prefix.to_string(), String::new());
        }
        serde_json::Value::String(s) => {
            out.insert(prefix.to_string(), s.clone());
        }
        other => {
            out.insert(prefix.to_string(), other.to_string());
        }
    }
}

/// Whether two cells hold the same value (numbers compared as numbers).
fn same_cell(a: &str, b: &str) -> bool {
    match (a.parse::<f64>(), b.parse::<f64>()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// Asserts that the directory holds no file at all (no table, no temporary file).
fn assert_empty(dir: &Path) {
    let left: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(left.is_empty(), "the sweep left {left:?}");
}

#[test]
fn a_two_axis_sweep_gives_every_combination_in_order_with_its_own_overrides() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("sweep.csv");
    let output = deckland(&[
        "sweep",
        "default",
        "--set",
        "seed=1,2",
        "--set",
        "controller.k1_mps2=1.0,1.2",
        "--set",
        "vehicle.actuators=ideal",
        "--jobs",
        "2",
        "--out",
        table.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    let report = stderr(&output);
    assert!(report.contains("landed 4 of 4"), "{report}");

    let (header, rows) = read_csv(&table);
    assert_eq!(header[..2], ["seed", "controller.k1_mps2"]);
    for column in [
        "landed",
        "touchdown_time_s",
        "touchdown_lateral_error_m",
        "limits.max_vertical_speed_mps",
        "wall_time_s",
    ] {
        assert!(
            header[2..].iter().any(|h| h == column),
            "no column {column}: {header:?}"
        );
    }
    let swept: Vec<(&str, &str)> = rows
        .iter()
        .map(|r| (r[0].as_str(), r[1].as_str()))
        .collect();
    assert_eq!(
        swept,
        [("1", "1.0"), ("1", "1.2"), ("2", "1.0"), ("2", "1.2")]
    );
    // The summary's own `seed` is the swept one: it is not repeated.
    assert_eq!(header.iter().filter(|h| *h == "seed").count(), 1);
    // Each row's cells by column name (the swept `seed` is the summary's).
    let cells: Vec<BTreeMap<&str, &str>> = rows
        .iter()
        .map(|r| {
            header
                .iter()
                .zip(r)
                .map(|(h, c)| (h.as_str(), c.as_str()))
                .collect()
        })
        .collect();
    for row in &cells {
        assert_eq!(row["landed"], "true");
        assert_eq!(row["actuators"], "ideal");
    }
    // The seed changes the sea and so the touchdown; k1 changes the lateral convergence.
    assert_ne!(cells[0]["touchdown_time_s"], cells[2]["touchdown_time_s"]);
    assert_ne!(
        cells[2]["touchdown_lateral_error_m"],
        cells[3]["touchdown_lateral_error_m"]
    );

    // The last row is the same run as `deckland land` with the same overrides.
    let land_dir = dir.path().join("land");
    let land = deckland(&[
        "land",
        "default",
        "--no-plots",
        "--out",
        land_dir.to_str().unwrap(),
        "--set",
        "seed=2",
        "--set",
        "controller.k1_mps2=1.2",
        "--set",
        "vehicle.actuators=ideal",
    ]);
    assert_eq!(land.status.code(), Some(0), "{}", stderr(&land));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(land_dir.join("summary.json")).unwrap())
            .unwrap();
    let touchdown = summary["touchdown_time_s"].as_f64().unwrap();
    assert_eq!(
        cells[3]["touchdown_time_s"].parse::<f64>().unwrap(),
        touchdown
    );
    let mut expected = BTreeMap::new();
    flatten(&summary, "", &mut expected);
    // One column per summary field, the seed among the swept ones.
    assert_eq!(
        expected.len(),
        header.len() - 1,
        "one column per summary field"
    );
    for (name, value) in &expected {
        if name == "wall_time_s" || name == "real_time_factor" {
            continue;
        }
        assert!(
            same_cell(cells[3][name.as_str()], value),
            "{name}: sweep {} vs land {value}",
            cells[3][name.as_str()]
        );
    }
}

#[test]
fn an_invalid_value_in_a_list_exits_2_naming_it_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("sweep.csv");
    let output = deckland(&[
        "sweep",
        "default",
        "--set",
        "controller.k1_mps2=1.0,-5",
        "--set",
        "vehicle.actuators=ideal",
        "--out",
        table.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2), "{}", stderr(&output));
    let error = stderr(&output);
    assert!(
        error.contains("controller.k1_mps2") && error.contains("-5"),
        "{error}"
    );
    assert!(!error.contains("landed"), "a run started: {error}");
    assert_empty(dir.path());
}

#[test]
fn an_empty_list_element_exits_2_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("sweep.csv");
    for list in ["seed=1,,2", "seed=1,2,"] {
        let output = deckland(&["sweep", "--set", list, "--out", table.to_str().unwrap()]);
        assert_eq!(output.status.code(), Some(2), "{}", stderr(&output));
        assert!(stderr(&output).contains("empty"), "{}", stderr(&output));
    }
    assert_empty(dir.path());
}

#[test]
fn an_output_directory_that_does_not_exist_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("missing").join("sweep.csv");
    let output = deckland(&[
        "sweep",
        "--set",
        "seed=1,2",
        "--out",
        table.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2), "{}", stderr(&output));
    assert!(
        stderr(&output).contains("does not exist"),
        "{}",
        stderr(&output)
    );
    assert_empty(dir.path());
}

#[test]
fn help_gives_an_example_and_the_exit_codes() {
    let help = String::from_utf8_lossy(&deckland(&["sweep", "--help"]).stdout).into_owned();
    for text in [
        "deckland sweep default --set seed=1,2,3,4",
        "--jobs",
        "--out",
        "Exit codes",
    ] {
        assert!(help.contains(text), "sweep --help lacks {text}: {help}");
    }
}
