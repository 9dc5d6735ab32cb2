//! What every runner of a campaign (the command line's thread pool, a Python loop, a Ray
//! cluster) shares, so they all write the same `runs.csv` and `stats.json` bytes: one run from
//! its draw to its cells, and the campaign's metadata with the statistics of its table.

use std::panic::AssertUnwindSafe;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::{Campaign, CampaignTable, Distribution, RunCells, RunDraw, campaign_stats};
use crate::{RunResult, RunSummary, Scenario, Simulation};

/// What `stats.json` says of the campaign besides its statistics: enough to check shards and
/// resumed campaigns against each other and to merge them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignMeta {
    /// The campaign's name.
    pub campaign: String,
    /// Its description.
    pub description: String,
    /// The base scenario as the campaign file names it.
    pub scenario: String,
    /// The campaign seed.
    pub seed: u64,
    /// [`Campaign::fingerprint`].
    pub fingerprint: String,
    /// How many runs the campaign has.
    pub runs_planned: usize,
    /// The shard these files hold (`I/N`, 1-based), if sharded.
    pub shard: Option<String>,
    /// Whether every run planned (for the shard) is in the table.
    pub complete: bool,
    /// The randomised inputs.
    pub inputs: Vec<InputMeta>,
}

/// A randomised input as `stats.json` lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputMeta {
    /// The scenario key.
    pub key: String,
    /// Its distribution as the campaign file writes it.
    pub distribution: String,
}

impl CampaignMeta {
    /// The metadata of `campaign` (or of its shard `shard`, e.g. `2/3`), not yet complete.
    pub fn new(campaign: &Campaign, shard: Option<String>) -> Self {
        Self {
            campaign: campaign.name.clone(),
            description: campaign.description.clone(),
            scenario: campaign.scenario_label.clone(),
            seed: campaign.seed,
            fingerprint: campaign.fingerprint(),
            runs_planned: campaign.runs,
            shard,
            complete: false,
            inputs: campaign
                .inputs
                .iter()
                .map(|i| InputMeta {
                    key: i.key.clone(),
                    distribution: i.text.clone(),
                })
                .collect(),
        }
    }

    /// The table's leading columns (see [`super::leading_columns`]).
    pub fn leading_columns(&self) -> Vec<String> {
        super::leading_columns(self.inputs.iter().map(|i| i.key.as_str()))
    }

    /// The keys of the `choice` inputs, which the statistics are split by.
    pub fn choice_keys(&self) -> Vec<&str> {
        self.inputs
            .iter()
            .filter(|i| Distribution::parse(&i.distribution).is_ok_and(|d| d.is_choice()))
            .map(|i| i.key.as_str())
            .collect()
    }

    /// `stats.json`: this metadata, then the statistics of `table`.
    pub fn stats_json(&self, table: &CampaignTable) -> Result<String, serde_json::Error> {
        let mut value = serde_json::to_value(self)?;
        let stats = campaign_stats(table, &self.choice_keys());
        if let (Some(object), serde_json::Value::Object(stats)) = (value.as_object_mut(), stats) {
            object.extend(stats);
        }
        Ok(serde_json::to_string_pretty(&value)? + "\n")
    }

    /// `runs.csv` and `stats.json` of `runs` (any order: the table sorts them by index).
    pub fn files(&self, runs: Vec<RunCells>) -> Result<(CampaignTable, Vec<u8>, String), String> {
        let table = CampaignTable::new(&self.leading_columns(), runs);
        let csv = table
            .to_csv()
            .map_err(|e| format!("writing the runs table: {e}"))?;
        let stats = self
            .stats_json(&table)
            .map_err(|e| format!("serialising the statistics: {e}"))?;
        Ok((table, csv, stats))
    }
}

/// Why one run did not give a summary: a failure of that run (its row's error message), or
/// something that stops the whole campaign (an interrupt).
#[derive(Debug)]
pub enum RunStop<E> {
    /// The run failed; the message goes into its row.
    Failed(String),
    /// The campaign stops.
    Campaign(E),
}

impl Campaign {
    /// Runs `draw`'s scenario with `simulate` and summarises it: an invalid scenario, a failed
    /// simulation or a panic is the run's error message; only [`RunStop::Campaign`] is an
    /// error. [`Campaign::simulate`] is the plain `simulate`.
    pub fn run_summary<E>(
        &self,
        draw: &RunDraw,
        simulate: impl FnOnce(&Scenario) -> Result<RunResult, RunStop<E>>,
    ) -> Result<Result<RunSummary, String>, E> {
        let attempt = std::panic::catch_unwind(AssertUnwindSafe(|| {
            let scenario = match self.scenario(draw) {
                Ok(s) => s,
                Err(e) => return Ok(Err(format!("invalid scenario: {e}"))),
            };
            let started = Instant::now();
            match simulate(&scenario) {
                Ok(result) => Ok(Ok(RunSummary::new(
                    &scenario,
                    &result,
                    started.elapsed().as_secs_f64(),
                ))),
                Err(RunStop::Failed(message)) => Ok(Err(message)),
                Err(RunStop::Campaign(stop)) => Err(stop),
            }
        }));
        attempt.unwrap_or_else(|panic| {
            let message = panic
                .downcast_ref::<&str>()
                .map(|s| (*s).to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Ok(Err(format!("the simulation panicked: {message}")))
        })
    }

    /// A scenario run to its end, its setup error as a campaign row says it.
    pub fn simulate(scenario: &Scenario) -> Result<RunResult, RunStop<std::convert::Infallible>> {
        Simulation::new(scenario)
            .map(Simulation::run)
            .map_err(|e| RunStop::Failed(format!("setting up the simulation: {e}")))
    }

    /// Run `run` from its draw to its row's cells, uninterruptibly.
    pub fn run_one(&self, run: usize) -> Result<RunCells, serde_json::Error> {
        let draw = self.draw(run);
        let result = match self.run_summary(&draw, Self::simulate) {
            Ok(result) => result,
            Err(never) => match never {},
        };
        self.run_cells(&draw, &result)
    }
}
