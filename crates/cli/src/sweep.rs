//! `deckland sweep`: run one scenario over a grid of `--set` values, in parallel, into one CSV
//! table with a row per run.
//!
//! Every scenario of the grid is built (and so validated) before the first run starts; the table
//! is written to a temporary file next to the destination and renamed into place only once every
//! run has finished, so a failed sweep leaves nothing behind.

use std::fmt::Write as _;
use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, anyhow};
use clap::Args;
use rayon::prelude::*;

use deckland_sim::{RunSummary, ScenarioSource, SweepGrid, SweepPoint, describe_point};

use crate::input_error;
use crate::output::{check_output_file, write_file};

/// Most runs a sweep makes unless `--force` is given: 10 000 runs of a 60 s scenario are about
/// 30 s of work per core for ideal measurements, hours with the camera.
const MAX_RUNS: usize = 10_000;
/// Most runs even with `--force`: every run's summary (about 2 kB) is kept for the table.
const MAX_FORCED_RUNS: usize = 1_000_000;

/// The grid's run count, refused above the limits.
fn check_run_count(runs: Option<usize>, force: bool) -> anyhow::Result<usize> {
    let limit = if force { MAX_FORCED_RUNS } else { MAX_RUNS };
    match runs {
        Some(n) if n <= limit => Ok(n),
        n => Err(input_error(anyhow!(
            "the sweep has {} runs, more than {limit}{}",
            n.map_or_else(|| "more than 2^64".to_string(), |n| n.to_string()),
            if force {
                " (the most a sweep can keep in memory)"
            } else {
                "; pass --force to run up to 1000000"
            }
        ))),
    }
}

#[derive(Debug, Args)]
#[command(after_help = "\
Each --set whose value is a comma-separated list is a swept axis; several axes give every \
combination, in the order given, the last axis changing fastest. A --set without a comma is \
applied to every run. Commas inside [...], {...} or quotes do not split, so \
`--set initial.velocity_mps=[1,0,0]` is a fixed array and `--set initial.velocity_mps=[1,0,0],[2,0,0]` \
sweeps two.

Every combination is validated before the first run starts: an invalid value stops the sweep \
with an error naming the key and the value, and nothing is written.

The table has one row per run in sweep order: one column per swept key (the value as given), \
then every other field of summary.json (nested ones as `limits.max_vertical_speed_mps`; empty \
where the summary has null).

Examples:
  deckland sweep default --set seed=1,2,3,4
  deckland sweep paper-oscillating --set controller.k3_mps=3,4,6 --set seed=1,2 --out k3.csv
  deckland sweep my-deck.toml --set controller.w_d_per_s=0.05,0.1,0.2 --set vehicle.actuators=ideal

Exit codes: 0 the sweep ran (even if some runs did not land); 2 bad input (nothing written); \
1 other errors.")]
pub struct SweepArgs {
    /// Scenario: a TOML file, or the name of a built-in scenario (`deckland scenarios` lists
    /// them). Without it, the built-in `default` scenario is swept.
    scenario: Option<String>,

    /// A swept axis `KEY=V1,V2,...` or a fixed override `KEY=VALUE` (dotted key and TOML
    /// values, as in `deckland land --set`). Repeatable.
    #[arg(long = "set", value_name = "KEY=V1,V2,...")]
    sets: Vec<String>,

    /// Output CSV file; its directory must exist. An existing file is replaced.
    #[arg(long, short, value_name = "FILE.csv", default_value = "sweep.csv")]
    out: PathBuf,

    /// Number of runs in parallel [default: one per core; at most 4 per core, and no more than
    /// the runs].
    #[arg(long, short, value_name = "N")]
    jobs: Option<NonZeroUsize>,

    /// Run a sweep of more than 10 000 runs (up to 1 000 000).
    #[arg(long)]
    force: bool,
}

/// Runs the command; `Ok(true)` whenever the sweep ran, whatever the landings did.
pub fn run_sweep(args: &SweepArgs) -> anyhow::Result<bool> {
    let grid = SweepGrid::new(&args.sets).map_err(input_error)?;
    let source = ScenarioSource::resolve(args.scenario.as_deref()).map_err(input_error)?;
    let inputs: Vec<&Path> = match &source {
        ScenarioSource::File(path) => vec![path.as_path()],
        _ => Vec::new(),
    };
    check_output_file(&args.out, "--out", &inputs)?;
    let runs = check_run_count(grid.len(), args.force)?;
    let jobs = crate::check_thread_count(args.jobs.map(NonZeroUsize::get), "--jobs")?;
    let keys = grid.swept_keys();
    let points = grid.points(&source).map_err(input_error)?;

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.unwrap_or(0).min(runs))
        .build()
        .context("starting the worker threads")?;
    let threads = pool.current_num_threads();
    let started = Instant::now();
    let progress = indicatif::ProgressBar::new(points.len() as u64);
    progress.set_style(
        indicatif::ProgressStyle::with_template("sweep {bar:40} {pos}/{len} runs, {eta} left")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let outcomes: Vec<anyhow::Result<RunSummary>> = pool.install(|| {
        points
            .par_iter()
            .map(|point| {
                let run_started = Instant::now();
                crate::interrupt::check()?;
                let result = crate::land::run_interruptibly(&point.scenario);
                let wall_time_s = run_started.elapsed().as_secs_f64();
                progress.inc(1);
                let result = result.map_err(|e| {
                    if e.is::<crate::interrupt::Interrupted>() {
                        e
                    } else {
                        e.context(format!("the run {}", describe_point(&keys, &point.values)))
                    }
                })?;
                Ok(RunSummary::new(&point.scenario, &result, wall_time_s))
            })
            .collect()
    });
    progress.finish_and_clear();
    // The first failure in sweep order, whichever thread hit it first.
    let summaries = outcomes.into_iter().collect::<anyhow::Result<Vec<_>>>()?;
    let elapsed_s = started.elapsed().as_secs_f64();

    let table = summary_table(&keys, &points, &summaries)?;
    crate::interrupt::check()?;
    write_file(&args.out, &table)?;
    print_report(
        args.scenario.as_deref().unwrap_or("default"),
        &keys,
        &points,
        &summaries,
        threads,
        elapsed_s,
        &args.out,
    );
    Ok(true)
}

/// The CSV text: swept columns, then the summaries' flattened fields in their serialised order.
fn summary_table(
    keys: &[&str],
    points: &[SweepPoint],
    summaries: &[RunSummary],
) -> anyhow::Result<Vec<u8>> {
    let flat_rows = summaries
        .iter()
        .map(flatten_summary)
        .collect::<anyhow::Result<Vec<_>>>()?;
    // Columns in first-seen order over every row, in case some summary leaves a field out. A
    // summary field that is also a swept key (`seed`) is the same value: it is not repeated.
    let mut columns: Vec<String> = Vec::new();
    for cells in &flat_rows {
        for (name, _) in cells {
            if !columns.contains(name) && !keys.contains(&name.as_str()) {
                columns.push(name.clone());
            }
        }
    }

    let mut writer = csv::Writer::from_writer(Vec::new());
    writer
        .write_record(
            keys.iter()
                .copied()
                .chain(columns.iter().map(String::as_str)),
        )
        .context("writing the CSV header")?;
    for (point, cells) in points.iter().zip(&flat_rows) {
        let summary_cells = columns.iter().map(|column| {
            cells
                .iter()
                .find(|(name, _)| name == column)
                .map_or("", |(_, cell)| cell.as_str())
        });
        writer
            .write_record(point.values.iter().map(String::as_str).chain(summary_cells))
            .context("writing a CSV row")?;
    }
    writer
        .into_inner()
        .map_err(|error| anyhow!("writing the CSV table: {error}"))
}

fn print_report(
    scenario: &str,
    keys: &[&str],
    points: &[SweepPoint],
    summaries: &[RunSummary],
    threads: usize,
    elapsed_s: f64,
    out: &Path,
) {
    let number = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.3}"));
    let mut header: Vec<String> = keys.iter().map(|k| k.to_string()).collect();
    header.extend(["landed", "vertical m/s", "lateral m"].map(String::from));
    let rows: Vec<Vec<String>> = points
        .iter()
        .zip(summaries)
        .map(|(point, s)| {
            let mut row = point.values.clone();
            row.push(if s.landed {
                "yes".to_string()
            } else {
                format!("no ({})", s.outcome.as_str())
            });
            row.push(number(s.touchdown_vertical_speed_mps));
            row.push(number(s.touchdown_lateral_error_m));
            row
        })
        .collect();
    let widths: Vec<usize> = (0..header.len())
        .map(|c| {
            rows.iter()
                .map(|r| r[c].chars().count())
                .chain([header[c].chars().count()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let line = |cells: &[String]| {
        let mut text = String::from(" ");
        for (cell, width) in cells.iter().zip(&widths) {
            let _ = write!(text, " {cell:<width$} ");
        }
        text.trim_end().to_string()
    };

    let landed = summaries.iter().filter(|s| s.landed).count();
    let within = summaries
        .iter()
        .filter(|s| s.landed && s.within_limits)
        .count();
    let violated = summaries
        .iter()
        .filter(|s| !s.theorem.holds_for_counted_terms)
        .count();
    let plural = |n: usize, word: &str| format!("{n} {word}{}", if n == 1 { "" } else { "s" });
    errln!(
        "deckland sweep: {scenario}, {} on {} in {elapsed_s:.2} s",
        plural(summaries.len(), "run"),
        plural(threads, "thread")
    );
    errln!("{}", line(&header));
    for row in &rows {
        errln!("{}", line(row));
    }
    errln!(
        "  landed {landed} of {} ({within} within limits)",
        summaries.len()
    );
    if violated > 0 {
        errln!(
            "  warning: the convergence condition k3·w_d > max|ηᵀμ| does not hold in {}",
            plural(violated, "run")
        );
    }
    errln!("  wrote {}", out.display());
}

/// A summary's fields as `(dotted name, cell)` in the order they are serialised.
fn flatten_summary(summary: &RunSummary) -> anyhow::Result<Vec<(String, String)>> {
    deckland_sim::summary_cells(summary).context("serialising a run summary")
}
