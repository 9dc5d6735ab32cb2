//! A campaign's table of runs (`runs.csv`): one row per run, in run order.
//!
//! The leading columns are fixed: `run`, each input's key (the drawn value as TOML text),
//! `seed` (the run's scenario seed) and `error` (why a run failed, empty otherwise). The rest are
//! the run summary's fields (as `deckland sweep` flattens them), each column present when some
//! run has a value in it. Their order depends only on the set of runs, not on the order they
//! finished in or on how they were split into shards: every run's own fields come in the
//! summary's order, and the columns are the topological merge of those sequences (ties by
//! name). A table read back from its CSV gives each row's sequence again (a row's non-empty
//! cells in header order), so shards merge into exactly the table of the unsharded campaign.

use std::collections::{BTreeMap, BTreeSet, HashMap};

/// One run's cells: `(column, value)`, the leading columns first, then the summary's non-empty
/// fields in the summary's order.
pub type RunCells = Vec<(String, String)>;

/// The table: a header and one row of cells per run, sorted by run index.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignTable {
    /// Column names.
    pub header: Vec<String>,
    /// One row per run, a cell per column (empty: no value).
    pub rows: Vec<Vec<String>>,
    index: HashMap<String, usize>,
}

impl CampaignTable {
    /// The table of `runs` (each with a `run` cell holding its index) under `leading` columns.
    pub fn new(leading: &[String], mut runs: Vec<RunCells>) -> Self {
        let run_index = |cells: &RunCells| {
            cells
                .iter()
                .find(|(c, _)| c == "run")
                .and_then(|(_, v)| v.parse::<u64>().ok())
                .unwrap_or(u64::MAX)
        };
        runs.sort_by_key(run_index);
        let leading_set: BTreeSet<&str> = leading.iter().map(String::as_str).collect();
        let sequences: Vec<Vec<&str>> = runs
            .iter()
            .map(|cells| {
                cells
                    .iter()
                    .filter(|(c, v)| !v.is_empty() && !leading_set.contains(c.as_str()))
                    .map(|(c, _)| c.as_str())
                    .collect()
            })
            .collect();
        let mut header: Vec<String> = leading.to_vec();
        header.extend(merge_sequences(&sequences).into_iter().map(str::to_string));
        let index: HashMap<String, usize> = header
            .iter()
            .enumerate()
            .map(|(i, c)| (c.clone(), i))
            .collect();
        let rows = runs
            .iter()
            .map(|cells| {
                let mut row = vec![String::new(); header.len()];
                for (column, value) in cells {
                    if let Some(&i) = index.get(column) {
                        row[i] = value.clone();
                    }
                }
                row
            })
            .collect();
        Self {
            header,
            rows,
            index,
        }
    }

    /// The non-empty cell of `column` in row `row`.
    pub fn cell(&self, row: usize, column: &str) -> Option<&str> {
        let i = *self.index.get(column)?;
        self.rows
            .get(row)
            .map(|r| r[i].as_str())
            .filter(|c| !c.is_empty())
    }

    /// The run index of each row.
    pub fn run_indices(&self) -> Vec<u64> {
        (0..self.rows.len())
            .filter_map(|r| self.cell(r, "run").and_then(|v| v.parse().ok()))
            .collect()
    }

    /// Each row's cells as [`RunCells`]: the leading columns, then the non-empty cells in header
    /// order (which is the row's own order).
    pub fn run_cells(&self, leading: usize) -> Vec<RunCells> {
        self.rows
            .iter()
            .map(|row| {
                self.header
                    .iter()
                    .zip(row)
                    .enumerate()
                    .filter(|(i, (_, v))| *i < leading || !v.is_empty())
                    .map(|(_, (c, v))| (c.clone(), v.clone()))
                    .collect()
            })
            .collect()
    }

    /// The CSV text.
    pub fn to_csv(&self) -> Result<Vec<u8>, csv::Error> {
        let mut writer = csv::Writer::from_writer(Vec::new());
        writer.write_record(&self.header)?;
        for row in &self.rows {
            writer.write_record(row)?;
        }
        writer.into_inner().map_err(|e| e.into_error().into())
    }

    /// Reads a table written by [`CampaignTable::to_csv`]; the error names the line.
    pub fn from_csv(text: &[u8], leading: &[String]) -> Result<Self, String> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .from_reader(text);
        let header: Vec<String> = reader
            .headers()
            .map_err(|e| format!("line 1: {e}"))?
            .iter()
            .map(str::to_string)
            .collect();
        if header.len() < leading.len() || header[..leading.len()] != *leading {
            return Err(format!(
                "line 1: the columns start {:?}, not this campaign's {:?}",
                &header[..leading.len().min(header.len())],
                leading
            ));
        }
        let mut runs = Vec::new();
        for (i, record) in reader.records().enumerate() {
            let record = record.map_err(|e| format!("line {}: {e}", i + 2))?;
            if record.len() != header.len() {
                return Err(format!(
                    "line {}: {} cells under {} columns",
                    i + 2,
                    record.len(),
                    header.len()
                ));
            }
            if record.get(0).and_then(|v| v.parse::<u64>().ok()).is_none() {
                return Err(format!("line {}: the run index is not a number", i + 2));
            }
            runs.push(
                header
                    .iter()
                    .zip(record.iter())
                    .enumerate()
                    .filter(|(j, (_, v))| *j < leading.len() || !v.is_empty())
                    .map(|(_, (c, v))| (c.clone(), v.to_string()))
                    .collect(),
            );
        }
        Ok(Self::new(leading, runs))
    }
}

/// The topological merge of `sequences` (each a subsequence of one unknown total order): every
/// name once, each sequence's order kept; among names free to come next, the smallest first.
fn merge_sequences<'a>(sequences: &[Vec<&'a str>]) -> Vec<&'a str> {
    let mut successors: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    let mut predecessors: BTreeMap<&str, usize> = BTreeMap::new();
    for sequence in sequences {
        for &name in sequence {
            predecessors.entry(name).or_insert(0);
            successors.entry(name).or_default();
        }
        for pair in sequence.windows(2) {
            if successors.entry(pair[0]).or_default().insert(pair[1]) {
                *predecessors.entry(pair[1]).or_insert(0) += 1;
            }
        }
    }
    let mut ready: BTreeSet<&str> = predecessors
        .iter()
        .filter(|(_, n)| **n == 0)
        .map(|(name, _)| *name)
        .collect();
    let mut order = Vec::with_capacity(predecessors.len());
    while let Some(name) = ready.pop_first() {
        order.push(name);
        for next in successors.get(name).into_iter().flatten() {
            if let Some(n) = predecessors.get_mut(next) {
                *n -= 1;
                if *n == 0 {
                    ready.insert(next);
                }
            }
        }
    }
    // Sequences that contradict each other (never from one summary type) keep the rest by name.
    for name in predecessors.keys() {
        if !order.contains(name) {
            order.push(name);
        }
    }
    order
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests fail loudly on purpose")]

    use super::*;

    fn run(index: u64, fields: &[(&str, &str)]) -> RunCells {
        let mut cells = vec![
            ("run".to_string(), index.to_string()),
            ("error".to_string(), String::new()),
        ];
        cells.extend(fields.iter().map(|(c, v)| (c.to_string(), v.to_string())));
        cells
    }

    #[test]
    fn columns_depend_on_the_runs_not_their_order_nor_on_shards() {
        let leading = ["run".to_string(), "error".to_string()];
        let runs = vec![
            run(
                2,
                &[
                    ("landed", "true"),
                    ("outcome", "landed"),
                    ("vision.frames", "9"),
                ],
            ),
            run(0, &[("landed", "false"), ("outcome", "timeout")]),
            run(
                1,
                &[
                    ("landed", "true"),
                    ("contact_time_s", "3.5"),
                    ("outcome", "landed"),
                ],
            ),
            run(
                3,
                &[
                    ("landed", "false"),
                    ("contact_time_s", "1"),
                    ("vision.frames", "4"),
                ],
            ),
        ];
        let whole = CampaignTable::new(&leading, runs.clone());
        assert_eq!(
            whole.header,
            [
                "run",
                "error",
                "landed",
                "contact_time_s",
                "outcome",
                "vision.frames"
            ]
        );
        assert_eq!(whole.run_indices(), [0, 1, 2, 3]);
        let mut reversed = runs.clone();
        reversed.reverse();
        assert_eq!(CampaignTable::new(&leading, reversed), whole);
        // Two shards written and read back, then merged.
        let shard = |keep: u64| {
            let rows: Vec<RunCells> = runs
                .iter()
                .filter(|r| r[0].1.parse::<u64>().unwrap() % 2 == keep)
                .cloned()
                .collect();
            let csv = CampaignTable::new(&leading, rows).to_csv().unwrap();
            CampaignTable::from_csv(&csv, &leading).unwrap()
        };
        let (even, odd) = (shard(0), shard(1));
        let mut cells = even.run_cells(leading.len());
        cells.extend(odd.run_cells(leading.len()));
        let merged = CampaignTable::new(&leading, cells);
        assert_eq!(merged.to_csv().unwrap(), whole.to_csv().unwrap());
    }

    #[test]
    fn a_table_of_another_campaign_or_with_ragged_rows_is_refused() {
        let leading = ["run".to_string(), "error".to_string()];
        let other = b"run,deck.sea_state,error\n0,4,\n";
        let error = CampaignTable::from_csv(other, &leading).unwrap_err();
        assert!(error.contains("line 1"), "{error}");
        let ragged = b"run,error,landed\n0,,true\n1,\n";
        let error = CampaignTable::from_csv(ragged, &leading).unwrap_err();
        assert!(error.contains("line 3"), "{error}");
    }
}
