//! Helpers shared by the binary's black-box tests.

// Each test file uses only some of them.
#![allow(dead_code, reason = "shared between test crates that each use a part")]

use std::path::Path;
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
