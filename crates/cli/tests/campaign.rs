//! Black-box tests of `deckland campaign`: shards merged into the unsharded campaign's exact
//! files, a replay reproducing its row, resuming, failed runs as rows, and bad input.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail loudly on purpose"
)]

use std::path::Path;

mod common;
use common::*;

/// A small, quick campaign over the paper's oscillating deck with ideal actuators.
fn campaign_text(runs: usize, extra_inputs: &str) -> String {
    format!(
        r#"name = "small"
description = "a test campaign"
scenario = "paper-oscillating"
runs = {runs}
seed = 7

[set]
"vehicle.actuators" = "ideal"

[inputs]
"initial.north_m" = "uniform(-2, 2)"
"initial.height_m" = "normal(4, 0.5, 3, 5)"
"controller.k3_mps" = "choice([4.0, 6.0])"
{extra_inputs}
"#
    )
}

fn write_campaign(dir: &Path, text: &str) -> String {
    let path = dir.join("small.toml");
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

fn run_campaign(file: &str, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["campaign", file, "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    deckland(&args)
}

const FILES: [&str; 3] = ["runs.csv", "stats.json", "report.html"];

#[test]
fn three_shards_merge_into_the_unsharded_campaigns_exact_files() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_campaign(dir.path(), &campaign_text(13, ""));
    let whole = dir.path().join("whole");
    let output = run_campaign(&file, &whole, &[]);
    assert!(output.status.success(), "{}", stderr(&output));
    let mut shard_dirs = Vec::new();
    for i in 1..=3 {
        let out = dir.path().join(format!("shard{i}"));
        let shard = format!("{i}/3");
        let output = run_campaign(&file, &out, &["--shard", &shard, "--jobs", "1"]);
        assert!(output.status.success(), "{}", stderr(&output));
        shard_dirs.push(out);
    }
    // The shard index can come from Slurm's environment too.
    let from_slurm = dir.path().join("slurm2");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_deckland"))
        .args(["campaign", &file, "--out", from_slurm.to_str().unwrap()])
        .env("SLURM_ARRAY_TASK_ID", "2")
        .env("SLURM_ARRAY_TASK_MIN", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", stderr(&output));
    assert!(stderr(&output).contains("shard 2/3 (from SLURM_ARRAY_TASK_ID)"));
    assert_eq!(
        std::fs::read(from_slurm.join("runs.csv")).unwrap(),
        std::fs::read(shard_dirs[1].join("runs.csv")).unwrap()
    );
    // An array with a step (`--array=1-5:2`): task 3 is the second shard.
    let stepped = dir.path().join("slurm-step");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_deckland"))
        .args(["campaign", &file, "--out", stepped.to_str().unwrap()])
        .env("SLURM_ARRAY_TASK_ID", "3")
        .env("SLURM_ARRAY_TASK_MIN", "1")
        .env("SLURM_ARRAY_TASK_STEP", "2")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", stderr(&output));
    assert_eq!(
        std::fs::read(stepped.join("runs.csv")).unwrap(),
        std::fs::read(shard_dirs[1].join("runs.csv")).unwrap()
    );
    let merged = dir.path().join("merged");
    let mut args = vec!["campaign", "merge"];
    for d in &shard_dirs {
        args.push(d.to_str().unwrap());
    }
    args.extend(["--out", merged.to_str().unwrap()]);
    let output = deckland(&args);
    assert!(output.status.success(), "{}", stderr(&output));
    for name in FILES {
        assert_eq!(
            std::fs::read(merged.join(name)).unwrap(),
            std::fs::read(whole.join(name)).unwrap(),
            "{name} differs"
        );
    }
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(whole.join("stats.json")).unwrap()).unwrap();
    assert_eq!(stats["runs"], 13);
    assert_eq!(stats["complete"], true);
    // Split by the choice input, the groups add up.
    let groups = stats["by_input"]["controller.k3_mps"].as_object().unwrap();
    let sum: u64 = groups.values().map(|g| g["runs"].as_u64().unwrap()).sum();
    assert_eq!(sum, 13);
    let csv = std::fs::read_to_string(whole.join("runs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 14);
    assert!(csv.starts_with("run,controller.k3_mps,initial.height_m,initial.north_m,seed,error,"));

    // Merging a shard twice, or shards of another campaign, is refused.
    let output = deckland(&[
        "campaign",
        "merge",
        shard_dirs[0].to_str().unwrap(),
        shard_dirs[0].to_str().unwrap(),
        "--out",
        dir.path().join("twice").to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    assert!(
        stderr(&output).contains("more than one shard"),
        "{}",
        stderr(&output)
    );
    let other = dir.path().join("other");
    let output = run_campaign(&file, &other, &["--seed", "8", "--shard", "1/3"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let output = deckland(&[
        "campaign",
        "merge",
        other.to_str().unwrap(),
        shard_dirs[1].to_str().unwrap(),
        "--out",
        dir.path().join("mixed").to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    assert!(
        stderr(&output).contains("shards of different campaigns"),
        "{}",
        stderr(&output)
    );
}

#[test]
fn a_replayed_run_gives_its_row_and_resume_completes_a_partial_campaign() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_campaign(dir.path(), &campaign_text(6, ""));
    let whole = dir.path().join("whole");
    let output = run_campaign(&file, &whole, &[]);
    assert!(output.status.success(), "{}", stderr(&output));
    let csv = std::fs::read_to_string(whole.join("runs.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = csv.lines().nth(4).unwrap().split(',').collect();
    let column = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
    assert_eq!(column("run"), "3");

    let replay = dir.path().join("replay");
    let output = deckland(&[
        "campaign",
        "replay",
        &file,
        "--run",
        "3",
        "--no-plots",
        "--out",
        replay.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let summary = read_summary(&replay);
    assert_eq!(summary["seed"].to_string(), column("seed"));
    assert_eq!(
        summary["touchdown_time_s"].to_string(),
        column("touchdown_time_s")
    );
    assert_eq!(
        summary["contact_vertical_speed_mps"].to_string(),
        column("contact_vertical_speed_mps")
    );

    // A campaign cut short: two rows lost and stats.json marked incomplete. --resume runs the
    // missing ones and ends with the same files.
    let partial = dir.path().join("partial");
    std::fs::create_dir(&partial).unwrap();
    let kept: Vec<&str> = csv
        .lines()
        .enumerate()
        .filter(|(i, _)| *i != 2 && *i != 5)
        .map(|(_, l)| l)
        .collect();
    std::fs::write(partial.join("runs.csv"), kept.join("\n") + "\n").unwrap();
    let stats = std::fs::read_to_string(whole.join("stats.json")).unwrap();
    std::fs::write(
        partial.join("stats.json"),
        stats.replace("\"complete\": true", "\"complete\": false"),
    )
    .unwrap();
    let output = run_campaign(&file, &partial, &["--resume"]);
    assert!(output.status.success(), "{}", stderr(&output));
    for name in FILES {
        assert_eq!(
            std::fs::read(partial.join(name)).unwrap(),
            std::fs::read(whole.join(name)).unwrap(),
            "{name} differs after --resume"
        );
    }
    // Resuming with another seed is refused.
    let output = run_campaign(&file, &partial, &["--resume", "--seed", "99"]);
    assert_eq!(output.status.code(), Some(2));
    assert!(
        stderr(&output).contains("not this one"),
        "{}",
        stderr(&output)
    );
}

#[test]
fn a_run_whose_draw_is_invalid_is_a_row_not_a_crash() {
    // One value in eight is a negative start height: the first 16 draws are checked before the
    // campaign starts, so look for a seed whose first 16 pass and whose later runs do not.
    let dir = tempfile::tempdir().unwrap();
    let mut values = vec!["5.0"; 7];
    values.push("-1.0");
    let text = campaign_text(40, "").replace(
        "\"initial.height_m\" = \"normal(4, 0.5, 3, 5)\"",
        &format!("\"initial.height_m\" = \"choice([{}])\"", values.join(", ")),
    );
    let file = write_campaign(dir.path(), &text);
    let mut checked_first = false;
    for seed in 1..200 {
        let out = dir.path().join(format!("seed{seed}"));
        let output = run_campaign(&file, &out, &["--seed", &seed.to_string()]);
        if output.status.code() == Some(2) {
            // Caught before it started, naming the input.
            let message = stderr(&output);
            assert!(message.contains("input `initial.height_m`"), "{message}");
            checked_first = true;
            continue;
        }
        assert!(output.status.success(), "{}", stderr(&output));
        let stats: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("stats.json")).unwrap())
                .unwrap();
        let errors = stats["outcomes"]["error"].as_u64().unwrap_or(0);
        if errors == 0 {
            continue;
        }
        assert_eq!(stats["runs"], 40);
        let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
        assert!(csv.contains("invalid scenario"), "{csv}");
        assert!(checked_first, "no seed was caught by the first draws");
        return;
    }
    panic!("no seed gave a failed run");
}

#[test]
fn bad_campaigns_and_flags_are_errors_naming_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    for (extra, expected) in [
        (
            r#""wind.speed_mps" = "gamma(1, 2)""#,
            "unknown distribution \"gamma\"",
        ),
        (
            r#""controller.k9" = "uniform(1, 2)""#,
            "input `controller.k9`",
        ),
        (
            r#""initial.height_m_typo" = "uniform(1, 2)""#,
            "initial.height_m_typo",
        ),
        (
            r#""controller.w_d_per_s" = "uniform(-2, -1)""#,
            "input `controller.w_d_per_s`",
        ),
    ] {
        let file = write_campaign(dir.path(), &campaign_text(3, extra));
        let output = run_campaign(&file, &out, &[]);
        assert_eq!(
            output.status.code(),
            Some(2),
            "{extra}: {}",
            stderr(&output)
        );
        assert!(
            stderr(&output).contains(expected),
            "{extra}: {}",
            stderr(&output)
        );
        assert!(!out.exists(), "{extra}: something was written");
    }
    let file = write_campaign(dir.path(), &campaign_text(3, ""));
    for shard in ["0/3", "4/3", "1/0", "two/3"] {
        let output = run_campaign(&file, &out, &["--shard", shard]);
        assert_eq!(output.status.code(), Some(2), "{shard}");
        assert!(
            stderr(&output).contains("--shard"),
            "{shard}: {}",
            stderr(&output)
        );
    }
    let output = deckland(&["campaign", "no-such-campaign"]);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr(&output).contains("built-ins: paper-robustness, sea-state-4"));
}

#[test]
fn an_interrupted_campaign_keeps_what_it_did_and_resume_finishes_it() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_campaign(dir.path(), &campaign_text(1500, ""));
    let whole = dir.path().join("whole");
    let output = run_campaign(&file, &whole, &[]);
    assert!(output.status.success(), "{}", stderr(&output));

    let cut = dir.path().join("cut");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_deckland"))
        .args(["campaign", &file, "--out", cut.to_str().unwrap()])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(700));
    let _ = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "the campaign was not interrupted");
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cut.join("stats.json")).unwrap()).unwrap();
    assert_eq!(stats["complete"], false);
    let done = stats["runs"].as_u64().unwrap();
    assert!(done < 1500, "{done} runs");
    let csv = std::fs::read_to_string(cut.join("runs.csv")).unwrap();
    assert!(csv.ends_with('\n'));
    assert_eq!(csv.lines().count() as u64, done + 1);
    for entry in std::fs::read_dir(&cut).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".partial-"), "{name} left behind");
    }

    let output = run_campaign(&file, &cut, &["--resume"]);
    assert!(output.status.success(), "{}", stderr(&output));
    for name in FILES {
        assert_eq!(
            std::fs::read(cut.join(name)).unwrap(),
            std::fs::read(whole.join(name)).unwrap(),
            "{name} differs after the interrupted campaign was resumed"
        );
    }
}
