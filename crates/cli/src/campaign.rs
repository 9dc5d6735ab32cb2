//! `deckland campaign`: Monte-Carlo landing campaigns (see `deckland_sim::campaign`), run in
//! parallel into `runs.csv`, `stats.json` and `report.html`; `campaign replay` writes one run's
//! full outputs; `campaign merge` joins shards.
//!
//! The files are written through a temporary and a rename when the campaign starts, every 30 s
//! while it runs and at its end, so an interrupted (or killed) campaign leaves complete files
//! of what was done, marked incomplete in `stats.json`; `--resume` runs what is missing.

use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use clap::{Args, Subcommand};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use deckland_sim::RunSummary;
use deckland_sim::campaign::{
    Campaign, CampaignMeta, CampaignTable, RunCells, RunStop, campaign_stats,
};

use crate::input_error;
use crate::output::write_file;

/// How often the files are brought up to date while a campaign runs.
const CHECKPOINT_INTERVAL: Duration = Duration::from_secs(30);

#[derive(Debug, Args)]
#[command(
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true,
    after_help = "\
A campaign file names a base scenario, the number of runs, a seed, fixed overrides ([set]) and \
randomised inputs ([inputs]): each a scenario key with uniform(a, b), normal(mean, std), \
normal(mean, std, min, max), integer(a, b) or choice([v1, v2, ...]). Run i draws from \
generators keyed by the campaign seed and i alone, so `deckland campaign replay FILE --run i` \
reproduces it. Built-in campaigns: paper-robustness, sea-state-4 (files in campaigns/).

Writes DIR/runs.csv (a row per run: its index, the drawn values, its scenario seed, an error \
if it could not run, every summary field), DIR/stats.json (success rate with a 95 % Wilson \
interval, outcome counts, percentiles of the touchdown figures, split by each choice input) and \
DIR/report.html (one self-contained page). A run that fails is a row with outcome `error`.

Sharding: --shard I/N runs the runs whose index mod N is I-1. In a Slurm job array the shard \
comes from SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_MIN and SLURM_ARRAY_TASK_COUNT; in a \
Kubernetes indexed Job from JOB_COMPLETION_INDEX with --shards N. `deckland campaign merge \
DIR... --out DIR` joins the shards into exactly the files of the unsharded campaign.

Exit codes: 0 the campaign ran (whatever the landings did); 2 bad input (nothing run); \
130/143 interrupted (the files hold what was done; --resume continues); 1 other errors."
)]
pub struct CampaignArgs {
    #[command(subcommand)]
    action: Option<CampaignAction>,

    #[command(flatten)]
    run: RunArgs,
}

#[derive(Debug, Subcommand)]
enum CampaignAction {
    /// Run one run of a campaign again and write its full outputs (summary, trajectory,
    /// plots), as `deckland land` does.
    Replay(ReplayArgs),
    /// Join the outputs of a sharded campaign's shards into one runs.csv, stats.json and
    /// report.html, the same bytes as the campaign run unsharded.
    Merge(MergeArgs),
}

#[derive(Debug, Args)]
struct RunArgs {
    /// Campaign: a TOML file, or the name of a built-in campaign.
    #[arg(required = true)]
    campaign: Option<String>,

    /// Number of runs [default: the campaign's].
    #[arg(long, value_name = "N")]
    runs: Option<usize>,

    /// The campaign seed [default: the campaign's].
    #[arg(long, value_name = "S")]
    seed: Option<u64>,

    /// Runs in parallel [default: one per core; at most 4 per core].
    #[arg(long, short, value_name = "N")]
    jobs: Option<NonZeroUsize>,

    /// Run only shard I of N (the runs whose index mod N is I-1), e.g. `--shard 2/3`.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,

    /// The number of shards when the shard index comes from JOB_COMPLETION_INDEX (Kubernetes).
    #[arg(long, value_name = "N")]
    shards: Option<usize>,

    /// Output directory [default: out/<campaign name>, or out/<name>-shard-I-of-N].
    #[arg(long, short, value_name = "DIR")]
    out: Option<PathBuf>,

    /// Continue an interrupted campaign in DIR: run only the runs its runs.csv lacks.
    #[arg(long)]
    resume: bool,
}

#[derive(Debug, Args)]
struct ReplayArgs {
    /// Campaign: a TOML file, or the name of a built-in campaign.
    campaign: String,

    /// The run's index (as in runs.csv; any index, also beyond the file's run count).
    #[arg(long, value_name = "I")]
    run: usize,

    /// The campaign seed [default: the campaign's].
    #[arg(long, value_name = "S")]
    seed: Option<u64>,

    /// Output directory [default: out/<campaign name>-run-I].
    #[arg(long, short, value_name = "DIR")]
    out: Option<PathBuf>,

    /// Do not draw the plots.
    #[arg(long)]
    no_plots: bool,
}

#[derive(Debug, Args)]
struct MergeArgs {
    /// The shards' output directories.
    #[arg(required = true, value_name = "DIR")]
    shards: Vec<PathBuf>,

    /// Output directory for the merged files.
    #[arg(long, short, value_name = "DIR")]
    out: PathBuf,
}

/// A shard: `index` of `count`, 0-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    index: usize,
    count: usize,
}

impl Shard {
    fn label(self) -> String {
        format!("{}/{}", self.index + 1, self.count)
    }
    fn takes(self, run: usize) -> bool {
        run % self.count == self.index
    }
}

/// `I/N` with 1 ≤ I ≤ N.
fn parse_shard(text: &str) -> anyhow::Result<Shard> {
    let parsed = text.split_once('/').and_then(|(i, n)| {
        Some((
            i.trim().parse::<usize>().ok()?,
            n.trim().parse::<usize>().ok()?,
        ))
    });
    match parsed {
        Some((i, n)) if n >= 1 && (1..=n).contains(&i) => Ok(Shard {
            index: i - 1,
            count: n,
        }),
        Some((i, n)) => Err(input_error(anyhow!(
            "--shard {i}/{n}: the shard index must be from 1 to {n}{}",
            if n == 0 {
                " (and there must be at least one shard)"
            } else {
                ""
            }
        ))),
        None => Err(input_error(anyhow!(
            "--shard {text:?}: expected I/N, e.g. 2/3"
        ))),
    }
}

/// The shard from the flags, else from a batch scheduler's environment, else none.
fn resolve_shard(args: &RunArgs) -> anyhow::Result<Option<(Shard, &'static str)>> {
    if let Some(text) = &args.shard {
        return Ok(Some((parse_shard(text)?, "--shard")));
    }
    let var = |name: &str| std::env::var(name).ok().filter(|v| !v.is_empty());
    let number = |name: &str, text: String| {
        text.trim()
            .parse::<usize>()
            .map_err(|_| input_error(anyhow!("{name}={text:?} is not a whole number")))
    };
    if let Some(id) = var("SLURM_ARRAY_TASK_ID") {
        let id = number("SLURM_ARRAY_TASK_ID", id)?;
        let min = match var("SLURM_ARRAY_TASK_MIN") {
            Some(v) => number("SLURM_ARRAY_TASK_MIN", v)?,
            None => 0,
        };
        let count = match var("SLURM_ARRAY_TASK_COUNT") {
            Some(v) => number("SLURM_ARRAY_TASK_COUNT", v)?,
            None => bail!(input_error(anyhow!(
                "SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not"
            ))),
        };
        let step = match var("SLURM_ARRAY_TASK_STEP") {
            Some(v) => number("SLURM_ARRAY_TASK_STEP", v)?.max(1),
            None => 1,
        };
        let index = id
            .checked_sub(min)
            .filter(|offset| offset % step == 0)
            .map(|offset| offset / step)
            .filter(|i| *i < count)
            .ok_or_else(|| {
                input_error(anyhow!(
                    "SLURM_ARRAY_TASK_ID {id} is not in the array (min {min}, step {step}, count \
                     {count}): submit an evenly spaced array such as --array=1-{count}"
                ))
            })?;
        return Ok(Some((Shard { index, count }, "SLURM_ARRAY_TASK_ID")));
    }
    if let Some(index) = var("JOB_COMPLETION_INDEX") {
        let index = number("JOB_COMPLETION_INDEX", index)?;
        let count = args.shards.ok_or_else(|| {
            input_error(anyhow!(
                "JOB_COMPLETION_INDEX is set: give the number of shards with --shards N"
            ))
        })?;
        if index >= count {
            return Err(input_error(anyhow!(
                "JOB_COMPLETION_INDEX {index} is not below --shards {count}"
            )));
        }
        return Ok(Some((Shard { index, count }, "JOB_COMPLETION_INDEX")));
    }
    if args.shards.is_some() {
        return Err(input_error(anyhow!(
            "--shards is for JOB_COMPLETION_INDEX, which is not set; use --shard I/N"
        )));
    }
    Ok(None)
}

/// Writes runs.csv, stats.json and report.html of `runs` into `dir` (stats.json last: its
/// `complete` says whether the campaign is done).
fn write_campaign_files(
    dir: &Path,
    meta: &CampaignMeta,
    runs: Vec<RunCells>,
) -> anyhow::Result<CampaignTable> {
    let (table, csv, stats) = meta.files(runs).map_err(|e| anyhow!(e))?;
    write_file(&dir.join("runs.csv"), &csv)?;
    let report = crate::campaign_report::report_html(meta_view(meta), &table, &stats)?;
    write_file(&dir.join("report.html"), report.as_bytes())?;
    write_file(&dir.join("stats.json"), stats.as_bytes())?;
    Ok(table)
}

fn meta_view(meta: &CampaignMeta) -> crate::campaign_report::ReportMeta<'_> {
    crate::campaign_report::ReportMeta {
        campaign: &meta.campaign,
        description: &meta.description,
        scenario: &meta.scenario,
        seed: meta.seed,
        runs_planned: meta.runs_planned,
        shard: meta.shard.as_deref(),
        complete: meta.complete,
        inputs: meta
            .inputs
            .iter()
            .map(|i| (i.key.as_str(), i.distribution.as_str()))
            .collect(),
    }
}

/// Reads a campaign output directory's stats.json (its metadata) and runs.csv.
fn read_campaign_dir(dir: &Path) -> anyhow::Result<(CampaignMeta, CampaignTable)> {
    let stats_path = dir.join("stats.json");
    let text = deckland_recording::read_text_file(&stats_path, 64 * 1024 * 1024)
        .map_err(|e| input_error(anyhow!("cannot read {}: {e}", stats_path.display())))?;
    let meta: CampaignMeta = serde_json::from_str(&text).map_err(|e| {
        input_error(anyhow!(
            "{}: not a campaign's stats.json: {e}",
            stats_path.display()
        ))
    })?;
    let runs_path = dir.join("runs.csv");
    let csv = std::fs::read(&runs_path)
        .map_err(|e| input_error(anyhow!("cannot read {}: {e}", runs_path.display())))?;
    let table = CampaignTable::from_csv(&csv, &meta.leading_columns())
        .map_err(|e| input_error(anyhow!("{}: {e}", runs_path.display())))?;
    Ok((meta, table))
}

/// Runs the command.
pub fn run_campaign(args: &CampaignArgs) -> anyhow::Result<bool> {
    match &args.action {
        Some(CampaignAction::Replay(replay)) => run_replay(replay),
        Some(CampaignAction::Merge(merge)) => run_merge(merge),
        None => run_runs(&args.run),
    }
}

fn load_campaign(
    argument: &str,
    runs: Option<usize>,
    seed: Option<u64>,
) -> anyhow::Result<Campaign> {
    let mut campaign = Campaign::resolve(argument).map_err(input_error)?;
    if let Some(runs) = runs {
        campaign = campaign.with_runs(runs).map_err(input_error)?;
    }
    if let Some(seed) = seed {
        campaign = campaign.with_seed(seed).map_err(input_error)?;
    }
    campaign.check().map_err(input_error)?;
    Ok(campaign)
}

fn run_runs(args: &RunArgs) -> anyhow::Result<bool> {
    let Some(argument) = args.campaign.as_deref() else {
        return Err(input_error(anyhow!("give a campaign file or name")));
    };
    let campaign = load_campaign(argument, args.runs, args.seed)?;
    let shard = resolve_shard(args)?;
    let out_dir = args.out.clone().unwrap_or_else(|| {
        let name = match shard {
            Some((s, _)) => format!("{}-shard-{}-of-{}", campaign.name, s.index + 1, s.count),
            None => campaign.name.clone(),
        };
        Path::new("out").join(name)
    });
    let jobs = crate::check_thread_count(args.jobs.map(NonZeroUsize::get), "--jobs")?;
    let mut meta = CampaignMeta::new(&campaign, shard.map(|(s, _)| s.label()));

    // What is already done (--resume).
    let mut done: Vec<RunCells> = Vec::new();
    if args.resume {
        let (previous, table) = read_campaign_dir(&out_dir)?;
        if previous.fingerprint != meta.fingerprint || previous.shard != meta.shard {
            return Err(input_error(anyhow!(
                "--resume: {} holds campaign `{}` (fingerprint {}, shard {}), not this one \
                 (fingerprint {}, shard {}): same file, seed, runs and shard are needed",
                out_dir.display(),
                previous.campaign,
                previous.fingerprint,
                previous.shard.as_deref().unwrap_or("none"),
                meta.fingerprint,
                meta.shard.as_deref().unwrap_or("none"),
            )));
        }
        done = table.run_cells(meta.leading_columns().len());
    } else if out_dir.join("stats.json").exists() || out_dir.join("runs.csv").exists() {
        errln!(
            "note: replacing the campaign files in {} (use --resume to continue them instead)",
            out_dir.display()
        );
    }
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("cannot create output directory {}", out_dir.display()))
        .map_err(input_error)?;
    let done_runs: std::collections::BTreeSet<u64> = done
        .iter()
        .filter_map(|cells| cells.first().and_then(|(_, v)| v.parse().ok()))
        .collect();
    let todo: Vec<usize> = (0..campaign.runs)
        .filter(|&i| shard.is_none_or(|(s, _)| s.takes(i)))
        .filter(|&i| !done_runs.contains(&(i as u64)))
        .collect();
    let total = todo.len() + done.len();

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.unwrap_or(0).min(todo.len().max(1)))
        .build()
        .context("starting the worker threads")?;
    let threads = pool.current_num_threads();
    if let Some((s, from)) = shard {
        errln!(
            "deckland campaign: {}, shard {} (from {from}): {} of {} runs",
            campaign.name,
            s.label(),
            total,
            campaign.runs
        );
    }
    let landed_before = done
        .iter()
        .filter(|cells| cells.iter().any(|(c, v)| c == "landed" && v == "true"))
        .count();
    let landed = AtomicUsize::new(landed_before);
    let finished = AtomicUsize::new(done.len());
    let results = Mutex::new(done);
    let last_checkpoint = Mutex::new(Instant::now());
    let progress = indicatif::ProgressBar::new(total as u64);
    progress.set_style(
        indicatif::ProgressStyle::with_template(
            "campaign {bar:40} {pos}/{len} runs, {msg}, {eta} left",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    progress.set_position(finished.load(Ordering::Relaxed) as u64);
    let started = Instant::now();
    let checkpoint = |complete: bool| -> anyhow::Result<()> {
        let runs = results
            .lock()
            .map_err(|_| anyhow!("a worker failed while holding the results"))?
            .clone();
        let mut meta = meta.clone();
        meta.complete = complete;
        write_campaign_files(&out_dir, &meta, runs).map(|_| ())
    };
    // The directory holds this campaign from the start (what --resume brought, or nothing),
    // never an earlier campaign's files.
    checkpoint(false)?;
    let outcome: anyhow::Result<()> = pool.install(|| {
        todo.par_iter().try_for_each(|&run| {
            crate::interrupt::check()?;
            let draw = campaign.draw(run);
            let result = one_run(&campaign, &draw)?;
            let cells = campaign
                .run_cells(&draw, &result)
                .context("serialising a run summary")?;
            if result.as_ref().is_ok_and(|s| s.landed) {
                landed.fetch_add(1, Ordering::Relaxed);
            }
            let n = finished.fetch_add(1, Ordering::Relaxed) + 1;
            results
                .lock()
                .map_err(|_| anyhow!("a worker failed while holding the results"))?
                .push(cells);
            progress.inc(1);
            let l = landed.load(Ordering::Relaxed);
            progress.set_message(format!("{l} landed ({:.1} %)", 100.0 * l as f64 / n as f64));
            // Bring the files up to date now and then, so a killed campaign loses little.
            if let Ok(mut last) = last_checkpoint.try_lock()
                && last.elapsed() >= CHECKPOINT_INTERVAL
            {
                *last = Instant::now();
                checkpoint(false)?;
            }
            Ok(())
        })
    });
    progress.finish_and_clear();
    let elapsed_s = started.elapsed().as_secs_f64();
    match outcome {
        Ok(()) => {}
        Err(error) => {
            // Whatever stopped the campaign, what was done is kept, marked incomplete (and the
            // error that stopped it is the one reported).
            if let Err(write_error) = checkpoint(false) {
                errln!("error: {write_error:#}");
            }
            errln!(
                "deckland campaign: stopped after {} of {total} runs; the files in {} hold them \
                 (complete: false); `--resume` runs the rest",
                finished.load(Ordering::Relaxed),
                out_dir.display()
            );
            return Err(error);
        }
    }
    let runs = results
        .into_inner()
        .map_err(|_| anyhow!("a worker failed while holding the results"))?;
    meta.complete = true;
    let table = write_campaign_files(&out_dir, &meta, runs)?;
    print_stats(&meta, &table, threads, elapsed_s, &out_dir);
    Ok(true)
}

/// One run: its scenario built and run (see `Campaign::run_summary`); only an interrupt stops
/// the campaign.
fn one_run(
    campaign: &Campaign,
    draw: &deckland_sim::campaign::RunDraw,
) -> anyhow::Result<Result<RunSummary, String>> {
    campaign.run_summary(draw, |scenario| {
        crate::land::run_interruptibly(scenario).map_err(|e| {
            if e.is::<crate::interrupt::Interrupted>() {
                RunStop::Campaign(e)
            } else {
                RunStop::Failed(format!("{e:#}"))
            }
        })
    })
}

fn print_stats(
    meta: &CampaignMeta,
    table: &CampaignTable,
    threads: usize,
    elapsed_s: f64,
    out: &Path,
) {
    let stats = campaign_stats(table, &meta.choice_keys());
    let number = |v: &serde_json::Value| v.as_f64();
    let runs = table.rows.len();
    errln!(
        "deckland campaign: {}, {runs} runs on {threads} thread(s) in {elapsed_s:.1} s",
        meta.campaign
    );
    if let (Some(rate), Some(interval)) = (
        number(&stats["success_rate"]),
        stats["success_interval_95"].as_array(),
    ) {
        errln!(
            "  landed            {} of {runs}: {:.2} % (95 % interval {:.2}–{:.2} %)",
            stats["landed"],
            100.0 * rate,
            100.0
                * interval
                    .first()
                    .and_then(serde_json::Value::as_f64)
                    .unwrap_or(0.0),
            100.0
                * interval
                    .get(1)
                    .and_then(serde_json::Value::as_f64)
                    .unwrap_or(0.0)
        );
    }
    if let Some(outcomes) = stats["outcomes"].as_object() {
        let list: Vec<String> = outcomes.iter().map(|(k, v)| format!("{k} {v}")).collect();
        errln!("  outcomes          {}", list.join(", "));
    }
    for (name, label) in [
        ("vertical_speed_mps", "vertical speed"),
        ("horizontal_speed_mps", "horizontal speed"),
        ("lateral_error_m", "lateral error"),
        ("time_to_land_s", "time to land"),
    ] {
        let f = &stats["figures"][name];
        let v = |q: &str| number(&f[q]).map_or_else(|| "-".to_string(), |v| format!("{v:.3}"));
        errln!(
            "  {label:<17} p50 {}  p95 {}  p99 {}  max {}",
            v("p50"),
            v("p95"),
            v("p99"),
            v("max")
        );
    }
    errln!(
        "  wrote             {}/{{runs.csv, stats.json, report.html}}",
        out.display()
    );
}

fn run_replay(args: &ReplayArgs) -> anyhow::Result<bool> {
    let campaign = load_campaign(&args.campaign, None, args.seed)?;
    // A run's draws depend on the seed and its index only, so any index can be replayed (a
    // campaign run with --runs beyond the file's count included).
    let draw = campaign.draw(args.run);
    let scenario = campaign.scenario(&draw).map_err(|e| {
        input_error(anyhow!(
            "run {} ({}): {e}",
            args.run,
            campaign.describe(&draw)
        ))
    })?;
    errln!(
        "deckland campaign replay: {} run {}: {}",
        campaign.name,
        args.run,
        campaign.describe(&draw)
    );
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out").join(format!("{}-run-{}", campaign.name, args.run)));
    crate::land::land_scenario(&scenario, &out_dir, !args.no_plots, false, None)?;
    // The replay ran; whether the run landed is in its summary, as in the campaign.
    Ok(true)
}

fn run_merge(args: &MergeArgs) -> anyhow::Result<bool> {
    let mut shards = Vec::new();
    for dir in &args.shards {
        let (meta, table) = read_campaign_dir(dir)?;
        shards.push((dir, meta, table));
    }
    let Some((first_dir, first, _)) = shards.first() else {
        return Err(input_error(anyhow!("give the shards' directories")));
    };
    let mut meta = first.clone();
    meta.shard = None;
    let mut runs = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    for (dir, shard_meta, table) in &shards {
        if shard_meta.fingerprint != first.fingerprint
            || shard_meta.campaign != first.campaign
            || shard_meta.runs_planned != first.runs_planned
        {
            return Err(input_error(anyhow!(
                "{} holds campaign `{}` (fingerprint {}, {} runs) but {} holds `{}` \
                 (fingerprint {}, {} runs): shards of different campaigns",
                dir.display(),
                shard_meta.campaign,
                shard_meta.fingerprint,
                shard_meta.runs_planned,
                first_dir.display(),
                first.campaign,
                first.fingerprint,
                first.runs_planned
            )));
        }
        if !shard_meta.complete {
            errln!(
                "warning: {} is incomplete; the merge will be too",
                dir.display()
            );
        }
        for (i, run) in table.run_indices().into_iter().enumerate() {
            if !seen.insert(run) {
                return Err(input_error(anyhow!(
                    "run {run} is in more than one shard (again in {})",
                    dir.display()
                )));
            }
            let _ = i;
        }
        runs.extend(table.run_cells(meta.leading_columns().len()));
    }
    meta.complete =
        seen.len() == meta.runs_planned && seen.iter().copied().eq(0..meta.runs_planned as u64);
    if !meta.complete {
        errln!(
            "warning: the shards hold {} of the campaign's {} runs: the merged files are marked incomplete",
            seen.len(),
            meta.runs_planned
        );
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create output directory {}", args.out.display()))
        .map_err(input_error)?;
    let table = write_campaign_files(&args.out, &meta, runs)?;
    print_stats(&meta, &table, 0, 0.0, &args.out);
    Ok(true)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests fail loudly on purpose")]

    use super::*;

    #[test]
    fn shards_parse_from_one_and_take_every_nth_run() {
        let s = parse_shard("2/3").unwrap();
        assert_eq!(s, Shard { index: 1, count: 3 });
        let taken: Vec<usize> = (0..8).filter(|&i| s.takes(i)).collect();
        assert_eq!(taken, [1, 4, 7]);
        assert_eq!(s.label(), "2/3");
        for bad in ["0/3", "4/3", "1/0", "x/3", "3"] {
            let error = format!("{:#}", parse_shard(bad).unwrap_err());
            assert!(error.contains("--shard"), "{bad}: {error}");
        }
    }
}
