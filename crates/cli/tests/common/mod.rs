//! Helpers shared by the binary's black-box tests.

// Each test file uses only some of them.
#![allow(dead_code, reason = "shared between test crates that each use a part")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the `deckland` binary with `args`.
pub fn deckland(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_deckland"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// The run's standard error, as text.
pub fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// The run's standard output, as text.
pub fn stdout(output: &Output) -> String {
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// `OUT/summary.json`, parsed.
pub fn read_summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// Asserts that the run did not panic.
pub fn assert_no_panic(output: &Output) {
    let text = stderr(output);
    assert!(
        !text.contains("panicked") && output.status.code() != Some(101),
        "panicked: {text}"
    );
}

/// Asserts that `output` is a refusal of bad input (exit 2, no panic) whose message holds each
/// of `expected`.
pub fn assert_bad_input(output: &Output, expected: &[&str]) {
    assert_no_panic(output);
    assert_eq!(output.status.code(), Some(2), "{}", stderr(output));
    for e in expected {
        assert!(
            stderr(output).contains(e),
            "`{e}` not in: {}",
            stderr(output)
        );
    }
}

/// A 0.5 s recording of the default scenario at 320 × 240, in `dir/rec`.
pub fn recording(dir: &Path) -> PathBuf {
    let out = dir.join("rec");
    let output = deckland(&[
        "land",
        "default",
        "--no-plots",
        "--frames",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "duration_s=0.5",
        "--set",
        "camera.width_px=320",
        "--set",
        "camera.height_px=240",
        "--set",
        "initial.height_m=3",
    ]);
    assert_eq!(output.status.code(), Some(3), "{}", stderr(&output));
    out
}
