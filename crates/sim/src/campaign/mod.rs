//! Monte-Carlo landing campaigns: one base scenario run many times with inputs drawn from
//! distributions, and the statistics of how the landings went. `files` is what every runner
//! (the CLI's thread pool, Python, Ray) shares: one run from its draw to its row, and the
//! metadata and statistics of `stats.json`, so they all write the same bytes.
//!
//! A campaign file (TOML):
//!
//! ```toml
//! name = "sea-state-4"
//! description = "..."
//! scenario = "patrol-ss4"      # a built-in scenario, or a file relative to this one
//! runs = 1000
//! seed = 1                     # the campaign's seed: every run's draws derive from it
//!
//! [set]                        # fixed overrides for every run, as `--set KEY=VALUE`
//! "measurement.latency_jitter_ms" = 5.0
//!
//! [inputs]                     # a distribution per scenario key
//! "deck.sea_state" = "choice([3, 4])"
//! "deck.waves_from_deg" = "uniform(0, 360)"
//! "initial.north_m" = "normal(2, 0.5, 1, 3)"
//! "measurement.latency_ms" = "integer(20, 60)"
//! ```
//!
//! Run `i` draws each input from its own ChaCha8 stream keyed by the campaign seed, `i` and the
//! input's key, so a run is reproducible on its own, and adding or removing an input leaves the
//! others' draws as they were. Each run also gets its own scenario seed (the sea's phases, the
//! sensors' noise) from the campaign seed and `i`, unless `seed` is itself an input or in
//! `[set]`. Inputs are listed, and drawn, in key order.

mod distribution;
mod files;
mod stats;
mod table;

use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use serde::Deserialize;

pub use distribution::Distribution;
pub use files::{CampaignMeta, InputMeta, RunStop};
pub use stats::{campaign_stats, percentile, wilson_interval};
pub use table::{CampaignTable, RunCells};

use crate::scenario::{Scenario, ScenarioError, built_in_names, built_in_scenario};

/// The campaigns shipped in `campaigns/`, by name.
pub const BUILT_IN_CAMPAIGNS: &[(&str, &str)] = &[
    (
        "paper-robustness",
        include_str!("../../../../campaigns/paper-robustness.toml"),
    ),
    (
        "sea-state-4",
        include_str!("../../../../campaigns/sea-state-4.toml"),
    ),
];

/// Most runs a campaign may have.
pub const MAX_CAMPAIGN_RUNS: usize = 1_000_000;

/// How many runs' draws are checked against the scenario before a campaign starts.
pub const CHECKED_DRAWS: usize = 16;

/// Why a campaign could not be read or started.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CampaignError {
    /// The campaign file is not valid, or a value in it is.
    #[error("{origin}: {message}")]
    File {
        /// The file (or "built-in campaign …").
        origin: String,
        /// What is wrong.
        message: String,
    },
    /// An input's distribution, or what it gives a key, is wrong.
    #[error("{origin}: input `{key}`: {message}")]
    Input {
        /// The file.
        origin: String,
        /// The scenario key.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A run's drawn values make an invalid scenario.
    #[error("{origin}: run {run} ({drawn}): {source}")]
    Draw {
        /// The file.
        origin: String,
        /// The run index.
        run: usize,
        /// Its drawn values, `key=value, …`.
        drawn: String,
        /// The scenario's error.
        source: Box<ScenarioError>,
    },
    /// No built-in campaign of that name and no such file.
    #[error("no campaign file or built-in campaign `{name}`; built-ins: {built_ins}")]
    Unknown {
        /// The name as given.
        name: String,
        /// The built-in names.
        built_ins: String,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCampaign {
    name: String,
    #[serde(default)]
    description: String,
    scenario: String,
    runs: i64,
    #[serde(default = "default_seed")]
    seed: i64,
    #[serde(default)]
    set: toml::Table,
    #[serde(default)]
    inputs: toml::Table,
}

fn default_seed() -> i64 {
    1
}

/// One randomised input.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignInput {
    /// The scenario key (dotted, as for `--set`).
    pub key: String,
    /// The distribution as written.
    pub text: String,
    /// The distribution.
    pub distribution: Distribution,
}

/// A campaign, read and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Campaign {
    /// Its name (the default output directory).
    pub name: String,
    /// One line on what it measures.
    pub description: String,
    /// Where it came from (a path, or "built-in campaign …").
    pub origin: String,
    /// The base scenario as written in the file (a built-in name or a path).
    pub scenario_label: String,
    scenario_text: String,
    scenario_origin: String,
    scenario_dir: Option<PathBuf>,
    /// Number of runs.
    pub runs: usize,
    /// The campaign seed.
    pub seed: u64,
    /// Fixed overrides, `key=value`, in key order.
    pub fixed: Vec<String>,
    /// The randomised inputs, in key order.
    pub inputs: Vec<CampaignInput>,
    /// The keys of `fixed`.
    fixed_keys: Vec<String>,
    /// The seed of every run when `[set]` fixes it.
    fixed_seed: Option<String>,
    /// Whether each run gets its own scenario seed (`seed` is neither an input nor fixed).
    seeds_per_run: bool,
}

/// What one run draws: its index, each input's value (TOML text, in input order) and its
/// scenario seed.
#[derive(Debug, Clone, PartialEq)]
pub struct RunDraw {
    /// The run index.
    pub run: usize,
    /// Each input's value.
    pub values: Vec<String>,
    /// The scenario seed (`None` when `seed` is an input or fixed).
    pub seed: Option<u64>,
}

impl Campaign {
    /// A campaign file, or a built-in campaign by name (a path that exists is a file).
    pub fn resolve(argument: &str) -> Result<Self, CampaignError> {
        let path = Path::new(argument);
        if path.is_file() {
            let text = deckland_recording::read_text_file(path, 256 * 1024).map_err(|e| {
                CampaignError::File {
                    origin: path.display().to_string(),
                    message: e.to_string(),
                }
            })?;
            return Self::from_toml(&text, &path.display().to_string(), path.parent());
        }
        BUILT_IN_CAMPAIGNS
            .iter()
            .find(|(name, _)| *name == argument)
            .ok_or_else(|| CampaignError::Unknown {
                name: argument.to_string(),
                built_ins: built_in_campaign_names(),
            })
            .and_then(|(name, text)| {
                Self::from_toml(text, &format!("built-in campaign `{name}`"), None)
            })
    }

    /// Reads a campaign from `text` (`origin` names it in errors; a scenario path is relative to
    /// `dir`). [`Campaign::check`] then checks its first runs' scenarios (after any change of
    /// seed or run count).
    pub fn from_toml(text: &str, origin: &str, dir: Option<&Path>) -> Result<Self, CampaignError> {
        let file_error = |message: String| CampaignError::File {
            origin: origin.to_string(),
            message,
        };
        let raw: RawCampaign = toml::from_str(text).map_err(|e| {
            let at = e
                .span()
                .map(|span| {
                    let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
                    format!(" at line {line}")
                })
                .unwrap_or_default();
            file_error(format!("{}{at}", e.message().trim()))
        })?;
        let name_ok = !raw.name.is_empty()
            && raw.name.len() <= 100
            && !raw.name.starts_with('.')
            && raw
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c));
        if !name_ok {
            return Err(file_error(format!(
                "`name` = {:?} is invalid: it names the output directory, so 1 to 100 letters, \
                 digits, '-', '_' or '.', not starting with '.'",
                raw.name
            )));
        }
        if raw.runs < 1 || raw.runs as u64 > MAX_CAMPAIGN_RUNS as u64 {
            return Err(file_error(format!(
                "`runs` = {} is invalid: 1 to {MAX_CAMPAIGN_RUNS}",
                raw.runs
            )));
        }
        if raw.seed < 0 {
            return Err(file_error(format!(
                "`seed` = {} is invalid: 0 or more",
                raw.seed
            )));
        }
        let (scenario_text, scenario_origin, scenario_dir) = if looks_like_path(&raw.scenario) {
            let path = match dir {
                Some(dir) => dir.join(&raw.scenario),
                None => PathBuf::from(&raw.scenario),
            };
            let text = deckland_recording::read_text_file(&path, 1024 * 1024)
                .map_err(|e| file_error(format!("`scenario` = {:?}: {e}", raw.scenario)))?;
            let scenario_dir = path.parent().map(Path::to_path_buf);
            // Named as in the campaign file, whatever the working directory: a run's error
            // message is part of the table, which must not depend on where it ran.
            (text, raw.scenario.clone(), scenario_dir)
        } else {
            let text = built_in_scenario(&raw.scenario).ok_or_else(|| {
                file_error(format!(
                    "`scenario` = {:?}: no built-in scenario of that name ({}); a file needs a \
                     path with `/` or a `.toml` name",
                    raw.scenario,
                    built_in_names()
                ))
            })?;
            (
                text.to_string(),
                format!("built-in scenario `{}`", raw.scenario),
                None,
            )
        };
        // `a.b = 1` without quotes is a nested table in TOML: each leaf is one dotted key.
        let set = flatten_table(&raw.set);
        let inputs_table = flatten_table(&raw.inputs);
        let mut fixed = Vec::new();
        let mut fixed_seed = None;
        for (key, value) in &set {
            if key == "seed" {
                fixed_seed = Some(inline_value(value));
            }
            if inputs_table.iter().any(|(k, _)| k == key) {
                return Err(file_error(format!(
                    "`{key}` is both in [set] and in [inputs]"
                )));
            }
            fixed.push(format!("{key}={}", inline_value(value)));
        }
        let mut inputs = Vec::new();
        for (key, value) in &inputs_table {
            let input_error = |message: String| CampaignError::Input {
                origin: origin.to_string(),
                key: key.clone(),
                message,
            };
            let toml::Value::String(text) = value else {
                return Err(input_error(format!(
                    "the distribution must be a string such as \"uniform(0, 1)\", not {value}"
                )));
            };
            let distribution = Distribution::parse(text).map_err(input_error)?;
            inputs.push(CampaignInput {
                key: key.clone(),
                text: text.clone(),
                distribution,
            });
        }
        let seeds_per_run = fixed_seed.is_none() && !inputs_table.iter().any(|(k, _)| k == "seed");
        let campaign = Self {
            name: raw.name,
            description: raw.description,
            origin: origin.to_string(),
            scenario_label: raw.scenario,
            scenario_text,
            scenario_origin,
            scenario_dir,
            runs: raw.runs as usize,
            seed: raw.seed as u64,
            fixed,
            fixed_keys: set.iter().map(|(k, _)| k.clone()).collect(),
            fixed_seed,
            inputs,
            seeds_per_run,
        };
        Ok(campaign)
    }

    /// The same campaign with `runs` runs.
    pub fn with_runs(mut self, runs: usize) -> Result<Self, CampaignError> {
        if !(1..=MAX_CAMPAIGN_RUNS).contains(&runs) {
            return Err(CampaignError::File {
                origin: "--runs".to_string(),
                message: format!("{runs} is invalid: 1 to {MAX_CAMPAIGN_RUNS}"),
            });
        }
        self.runs = runs;
        Ok(self)
    }

    /// The same campaign with seed `seed`.
    pub fn with_seed(mut self, seed: u64) -> Result<Self, CampaignError> {
        self.seed = seed;
        Ok(self)
    }

    /// Builds the scenarios of the first [`CHECKED_DRAWS`] runs: a key the scenario does not
    /// have, or bounds that give an invalid value, stop the campaign before it starts (a later
    /// run's invalid draw is that run's error).
    pub fn check(&self) -> Result<(), CampaignError> {
        for run in 0..self.runs.min(CHECKED_DRAWS) {
            let draw = self.draw(run);
            self.scenario(&draw).map_err(|source| {
                // An unknown key or a bad value of an input names the input.
                let key = match &source {
                    ScenarioError::Field { key, .. } | ScenarioError::Invalid { key, .. } => {
                        Some(key.clone())
                    }
                    _ => None,
                };
                let key = key.or_else(|| match &source {
                    // An override's own error: `key=value` as we built it.
                    ScenarioError::Override { assignment, .. } => {
                        assignment.split_once('=').map(|(k, _)| k.to_string())
                    }
                    _ => None,
                });
                if let Some(k) = &key
                    && self.fixed_keys.iter().any(|f| f == k)
                {
                    let message = match &source {
                        ScenarioError::Override { message, .. } => message.clone(),
                        other => other.to_string(),
                    };
                    return CampaignError::File {
                        origin: self.origin.clone(),
                        message: format!("[set] `{k}`: {message}"),
                    };
                }
                match key.and_then(|k| self.inputs.iter().find(|i| i.key == k)) {
                    Some(input) => CampaignError::Input {
                        origin: self.origin.clone(),
                        key: input.key.clone(),
                        message: format!(
                            "{} (drawn {} in run {run}): {}",
                            input.text,
                            draw.values[self
                                .inputs
                                .iter()
                                .position(|i| i.key == input.key)
                                .unwrap_or(0)],
                            match &source {
                                ScenarioError::Override { message, .. } => message.clone(),
                                other => other.to_string(),
                            }
                        ),
                    },
                    None => CampaignError::Draw {
                        origin: self.origin.clone(),
                        run,
                        drawn: self.describe(&draw),
                        source: Box::new(source),
                    },
                }
            })?;
        }
        Ok(())
    }

    /// What run `run` draws.
    pub fn draw(&self, run: usize) -> RunDraw {
        let values = self
            .inputs
            .iter()
            .map(|input| {
                let mut rng = input_rng(self.seed, run as u64, &input.key);
                input.distribution.draw(&mut rng)
            })
            .collect();
        RunDraw {
            run,
            values,
            seed: self.seeds_per_run.then(|| run_seed(self.seed, run as u64)),
        }
    }

    /// The overrides of a run: the fixed ones, its seed, its drawn values.
    pub fn overrides(&self, draw: &RunDraw) -> Vec<String> {
        let mut overrides = self.fixed.clone();
        if let Some(seed) = draw.seed {
            overrides.push(format!("seed={seed}"));
        }
        overrides.extend(
            self.inputs
                .iter()
                .zip(&draw.values)
                .map(|(input, value)| format!("{}={value}", input.key)),
        );
        overrides
    }

    /// A run's scenario.
    pub fn scenario(&self, draw: &RunDraw) -> Result<Scenario, ScenarioError> {
        self.scenario_with(draw, &[])
    }

    /// A run's scenario with `extra` overrides applied after the run's own.
    pub fn scenario_with(
        &self,
        draw: &RunDraw,
        extra: &[String],
    ) -> Result<Scenario, ScenarioError> {
        let mut overrides = self.overrides(draw);
        overrides.extend_from_slice(extra);
        Scenario::from_toml_in(
            &self.scenario_text,
            &self.scenario_origin,
            self.scenario_dir.as_deref(),
            &overrides,
        )
    }

    /// `key=value, …` of a run's draws.
    pub fn describe(&self, draw: &RunDraw) -> String {
        let mut parts: Vec<String> = self
            .inputs
            .iter()
            .zip(&draw.values)
            .map(|(input, value)| format!("{}={value}", input.key))
            .collect();
        if let Some(seed) = draw.seed {
            parts.push(format!("seed={seed}"));
        }
        parts.join(", ")
    }

    /// The table's leading columns: `run`, each input's key, `seed` (unless it is an input),
    /// `error`.
    pub fn leading_columns(&self) -> Vec<String> {
        leading_columns(self.inputs.iter().map(|i| i.key.as_str()))
    }

    /// The keys of the `choice` inputs (the statistics are split by their values).
    pub fn choice_keys(&self) -> Vec<&str> {
        self.inputs
            .iter()
            .filter(|i| i.distribution.is_choice())
            .map(|i| i.key.as_str())
            .collect()
    }

    /// A fingerprint of everything that decides the runs (the base scenario's text, the fixed
    /// overrides, the inputs, the seed and the run count): shards and resumed campaigns must
    /// share it.
    pub fn fingerprint(&self) -> String {
        let mut hash = Fnv::new();
        hash.write(self.scenario_text.as_bytes());
        for part in &self.fixed {
            hash.write(part.as_bytes());
        }
        for input in &self.inputs {
            hash.write(input.key.as_bytes());
            hash.write(input.text.as_bytes());
        }
        hash.write(&self.seed.to_le_bytes());
        hash.write(&(self.runs as u64).to_le_bytes());
        format!("{:016x}", hash.finish())
    }

    /// The cells of one run: the leading columns, then the summary's fields (or, for a run that
    /// could not be built or run, `landed` false, `outcome` "error" and the message).
    pub fn run_cells(
        &self,
        draw: &RunDraw,
        result: &Result<crate::RunSummary, String>,
    ) -> Result<RunCells, serde_json::Error> {
        let mut cells: RunCells = vec![("run".to_string(), draw.run.to_string())];
        for (input, value) in self.inputs.iter().zip(&draw.values) {
            cells.push((input.key.clone(), value.clone()));
        }
        if !self.inputs.iter().any(|i| i.key == "seed") {
            let seed = match &result {
                Ok(summary) => summary.seed.to_string(),
                Err(_) => draw
                    .seed
                    .map(|s| s.to_string())
                    .or_else(|| self.fixed_seed.clone())
                    .unwrap_or_default(),
            };
            cells.push(("seed".to_string(), seed));
        }
        match result {
            Ok(summary) => {
                cells.push(("error".to_string(), String::new()));
                for (column, value) in crate::summary::summary_cells(summary)? {
                    // The wall time differs from one machine (and run) to the next: the table
                    // holds what the simulation decided, so shards merge exactly.
                    if matches!(
                        column.as_str(),
                        "seed"
                            | "wall_time_s"
                            | "real_time_factor"
                            | "vision.render_wall_s"
                            | "vision.perception_wall_s"
                    ) || column.ends_with("_wall_s")
                    {
                        continue;
                    }
                    cells.push((column, value));
                }
            }
            Err(message) => {
                cells.push(("error".to_string(), message.clone()));
                cells.push(("landed".to_string(), "false".to_string()));
                cells.push(("outcome".to_string(), "error".to_string()));
            }
        }
        Ok(cells)
    }
}

/// The leading columns of a campaign with inputs `keys`: `run`, the keys, `seed` (unless it is
/// one of them), `error`.
pub fn leading_columns<'a>(keys: impl Iterator<Item = &'a str>) -> Vec<String> {
    let mut columns = vec!["run".to_string()];
    columns.extend(keys.map(str::to_string));
    if !columns.iter().any(|c| c == "seed") {
        columns.push("seed".to_string());
    }
    columns.push("error".to_string());
    columns
}

/// Every leaf of `table` as `(dotted key, value)`: a quoted `"a.b" = 1` and a bare `a.b = 1`
/// (a nested table) alike.
fn flatten_table(table: &toml::Table) -> Vec<(String, toml::Value)> {
    fn walk(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
        for (key, value) in table {
            let dotted = if prefix.is_empty() {
                key.clone()
            } else {
                format!("{prefix}.{key}")
            };
            match value {
                toml::Value::Table(inner) => walk(&dotted, inner, out),
                other => out.push((dotted, other.clone())),
            }
        }
    }
    let mut out = Vec::new();
    walk("", table, &mut out);
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// The built-in campaigns' names, comma-separated.
pub fn built_in_campaign_names() -> String {
    BUILT_IN_CAMPAIGNS
        .iter()
        .map(|(n, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

/// A scenario name that names a file rather than a built-in (it has a separator or `.toml`).
fn looks_like_path(name: &str) -> bool {
    name.contains('/') || name.ends_with(".toml")
}

/// A TOML value as inline text for an override.
fn inline_value(value: &toml::Value) -> String {
    value.to_string()
}

/// The stream of run `run`'s draws of the input `key`.
fn input_rng(seed: u64, run: u64, key: &str) -> ChaCha8Rng {
    let mut bytes = [0u8; 32];
    bytes[..8].copy_from_slice(&seed.to_le_bytes());
    bytes[8..16].copy_from_slice(&run.to_le_bytes());
    let mut hash = Fnv::new();
    hash.write(key.as_bytes());
    bytes[16..24].copy_from_slice(&hash.finish().to_le_bytes());
    bytes[24..].copy_from_slice(b"campaign");
    ChaCha8Rng::from_seed(bytes)
}

/// Run `run`'s scenario seed: a SplitMix64 mix of the campaign seed and the index, to 53 bits
/// (a TOML integer, exact as a float).
fn run_seed(seed: u64, run: u64) -> u64 {
    let mut z = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(run)
        .wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (z ^ (z >> 31)) >> 11
}

/// FNV-1a, 64 bits: a stable hash for keys and fingerprints (not for security).
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
        // A separator, so ("ab", "c") and ("a", "bc") differ.
        self.0 ^= 0xff;
        self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests fail loudly on purpose")]

    use super::*;

    fn campaign(body: &str) -> Result<Campaign, CampaignError> {
        let text =
            format!("name = \"t\"\nscenario = \"paper-oscillating\"\nruns = 20\nseed = 4\n{body}");
        let c = Campaign::from_toml(&text, "t.toml", None)?;
        c.check()?;
        Ok(c)
    }

    #[test]
    fn bare_and_quoted_dotted_keys_are_the_same_key() {
        let quoted = campaign(
            "[set]\n\"measurement.latency_ms\" = 40.0\n[inputs]\n\"initial.north_m\" = \"uniform(0, 1)\"",
        )
        .unwrap();
        let bare = campaign(
            "[set]\nmeasurement.latency_ms = 40.0\n[inputs]\ninitial.north_m = \"uniform(0, 1)\"",
        )
        .unwrap();
        assert_eq!(quoted.fixed, ["measurement.latency_ms=40.0"]);
        assert_eq!(bare.fixed, quoted.fixed);
        assert_eq!(bare.inputs, quoted.inputs);
        assert_eq!(bare.fingerprint(), quoted.fingerprint());
        // The override sets the one key; the rest of [measurement] stays.
        let s = bare.scenario(&bare.draw(0)).unwrap();
        assert_eq!(s.name, "paper-oscillating");
    }

    #[test]
    fn draws_depend_on_the_seed_the_run_and_the_key_only() {
        let one = campaign("[inputs]\n\"initial.north_m\" = \"uniform(0, 1)\"").unwrap();
        let two = campaign(
            "[inputs]\n\"initial.north_m\" = \"uniform(0, 1)\"\n\"initial.east_m\" = \"uniform(0, 1)\"",
        )
        .unwrap();
        for run in [0, 7, 19] {
            let (a, b) = (one.draw(run), two.draw(run));
            assert_eq!(a.values[0], b.values[1], "another input changed the draw");
            assert_eq!(a.seed, b.seed);
        }
        assert_ne!(one.draw(0).values, one.draw(1).values);
        assert_ne!(one.draw(0).seed, one.draw(1).seed);
        let reseeded = one.clone().with_seed(5).unwrap();
        assert_ne!(reseeded.draw(0).values, one.draw(0).values);
    }

    #[test]
    fn a_seed_input_is_the_seed_column() {
        let c = campaign("[inputs]\nseed = \"integer(1, 1000)\"").unwrap();
        assert_eq!(c.leading_columns(), ["run", "seed", "error"]);
        let draw = c.draw(3);
        assert_eq!(draw.seed, None);
        let cells = c.run_cells(&draw, &Err("broken".to_string())).unwrap();
        let seeds: Vec<&str> = cells
            .iter()
            .filter(|(k, _)| k == "seed")
            .map(|(_, v)| v.as_str())
            .collect();
        assert_eq!(seeds, [draw.values[0].as_str()]);
        let fixed = campaign("[set]\nseed = 9").unwrap();
        let cells = fixed
            .run_cells(&fixed.draw(0), &Err("broken".to_string()))
            .unwrap();
        assert!(cells.contains(&("seed".to_string(), "9".to_string())));
    }

    #[test]
    fn a_bad_fixed_override_or_name_is_an_error_naming_it() {
        let error = campaign("[set]\n\"controller.k9\" = 1.0")
            .unwrap_err()
            .to_string();
        assert!(error.contains("[set] `controller.k9`"), "{error}");
        let error = campaign("[set]\n\"controller.k3_mps\" = -1.0")
            .unwrap_err()
            .to_string();
        assert!(error.contains("[set] `controller.k3_mps`"), "{error}");
        let text = "name = \"../up\"\nscenario = \"paper-oscillating\"\nruns = 2\n";
        let error = Campaign::from_toml(text, "t.toml", None)
            .unwrap_err()
            .to_string();
        assert!(error.contains("`name`"), "{error}");
        let text = "name = \"t\"\nscenario = \"paper-oscillating\"\nruns = 2\nrunz = 3\n";
        let error = Campaign::from_toml(text, "t.toml", None)
            .unwrap_err()
            .to_string();
        assert!(error.contains("line 4"), "{error}");
    }
}
