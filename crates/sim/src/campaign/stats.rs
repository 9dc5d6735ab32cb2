//! A campaign's statistics from its table of runs: the success rate with a 95 % Wilson score
//! interval, the count of each outcome, and the 50th, 95th and 99th percentiles and the maximum
//! of the touchdown figures, over all runs and split by each `choice` input's value.
//!
//! Percentiles interpolate linearly between the closest ranks (NumPy's default, Hyndman and
//! Fan's type 7): for `n` sorted values and `p` in [0, 1], `h = (n − 1) p`, and the percentile
//! is `x[⌊h⌋] + (h − ⌊h⌋)(x[⌊h⌋ + 1] − x[⌊h⌋])`.
//!
//! Each figure is taken over the runs that have it: the vertical speed, the horizontal speed and
//! the lateral error at the first contact of the landing gear (`contact_*`), or at the cut
//! (`touchdown_*`) for a run with no contact; the time to land is the cut's time
//! (`touchdown_time_s`).

use serde_json::{Map, Value, json};

use super::table::CampaignTable;

/// z for a two-sided 95 % interval: Φ⁻¹(0.975).
const Z_95: f64 = 1.959_963_984_540_054;

/// The Wilson score interval for `successes` of `trials` at the normal quantile `z`; `None`
/// without trials.
pub fn wilson_interval(successes: usize, trials: usize, z: f64) -> Option<(f64, f64)> {
    if trials == 0 || successes > trials {
        return None;
    }
    let (k, n) = (successes as f64, trials as f64);
    let z2 = z * z;
    let centre = (k + z2 / 2.0) / (n + z2);
    let half = z / (n + z2) * (k * (n - k) / n + z2 / 4.0).sqrt();
    Some(((centre - half).max(0.0), (centre + half).min(1.0)))
}

/// The `p`-quantile (`p` in [0, 1]) of `sorted` (ascending, finite), interpolated linearly
/// between the closest ranks; `None` when empty.
pub fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let h = last as f64 * p.clamp(0.0, 1.0);
    let below = h.floor() as usize;
    let above = (below + 1).min(last);
    Some(sorted[below] + (h - below as f64) * (sorted[above] - sorted[below]))
}

/// The figures whose distributions the statistics give: (name, the columns to take it from,
/// the first that has a value).
const FIGURES: [(&str, [&str; 2]); 4] = [
    (
        "vertical_speed_mps",
        ["contact_vertical_speed_mps", "touchdown_vertical_speed_mps"],
    ),
    (
        "horizontal_speed_mps",
        [
            "contact_horizontal_speed_mps",
            "touchdown_horizontal_speed_mps",
        ],
    ),
    (
        "lateral_error_m",
        ["contact_lateral_error_m", "touchdown_lateral_error_m"],
    ),
    ("time_to_land_s", ["touchdown_time_s", "touchdown_time_s"]),
];

/// The statistics of the runs `rows` (indices into `table`) as a JSON object.
fn group_stats(table: &CampaignTable, rows: &[usize]) -> Value {
    let landed = rows
        .iter()
        .filter(|&&r| table.cell(r, "landed") == Some("true"))
        .count();
    let mut outcomes: Vec<(String, usize)> = Vec::new();
    for &r in rows {
        let outcome = table.cell(r, "outcome").unwrap_or("unknown").to_string();
        match outcomes.iter_mut().find(|(name, _)| *name == outcome) {
            Some((_, count)) => *count += 1,
            None => outcomes.push((outcome, 1)),
        }
    }
    outcomes.sort();
    let mut figures = Map::new();
    for (name, columns) in FIGURES {
        let mut values: Vec<f64> = rows
            .iter()
            .filter_map(|&r| {
                columns
                    .iter()
                    .find_map(|c| table.cell(r, c))
                    .and_then(|cell| cell.parse::<f64>().ok())
                    .filter(|v| v.is_finite())
            })
            .collect();
        values.sort_by(f64::total_cmp);
        let q = |p: f64| percentile(&values, p).map_or(Value::Null, |v| json!(v));
        figures.insert(
            name.to_string(),
            json!({
                "samples": values.len(),
                "p50": q(0.5),
                "p95": q(0.95),
                "p99": q(0.99),
                "max": q(1.0),
            }),
        );
    }
    let interval = wilson_interval(landed, rows.len(), Z_95)
        .map_or(Value::Null, |(low, high)| json!([low, high]));
    json!({
        "runs": rows.len(),
        "landed": landed,
        "success_rate": if rows.is_empty() { Value::Null } else { json!(landed as f64 / rows.len() as f64) },
        "success_interval_95": interval,
        "outcomes": Value::Object(outcomes.into_iter().map(|(name, count)| (name, json!(count))).collect()),
        "figures": Value::Object(figures),
    })
}

/// The statistics of every run in `table`, and of the runs of each value of each key in
/// `choice_keys` (values in order of first appearance by run index).
pub fn campaign_stats(table: &CampaignTable, choice_keys: &[&str]) -> Value {
    let all: Vec<usize> = (0..table.rows.len()).collect();
    let mut by_input = Map::new();
    for key in choice_keys {
        let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
        for &r in &all {
            let value = table.cell(r, key).unwrap_or("").to_string();
            match groups.iter_mut().find(|(v, _)| *v == value) {
                Some((_, rows)) => rows.push(r),
                None => groups.push((value, vec![r])),
            }
        }
        let split: Map<String, Value> = groups
            .into_iter()
            .map(|(value, rows)| (value, group_stats(table, &rows)))
            .collect();
        by_input.insert((*key).to_string(), Value::Object(split));
    }
    let mut stats = match group_stats(table, &all) {
        Value::Object(map) => map,
        _ => Map::new(),
    };
    stats.insert("by_input".to_string(), Value::Object(by_input));
    Value::Object(stats)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests fail loudly on purpose")]

    use super::*;

    // Reference values from SciPy 1.17.1 (PyPI): `scipy.stats.binomtest(k, n).proportion_ci(0.95,
    // method="wilson")` and `numpy.percentile(x, q)` (linear).
    #[test]
    fn the_wilson_interval_matches_scipy() {
        for (k, n, low, high) in [
            (0, 10, 0.0, 0.277_532_799_862_889_26),
            (7, 10, 0.396_778_147_461_145_26, 0.892_208_732_593_699),
            (10, 10, 0.722_467_200_137_110_9, 1.0),
            (990, 1000, 0.981_690_531_129_685_2, 0.994_559_245_554_470_6),
            (1, 3, 0.061_491_944_720_396_26, 0.792_340_399_197_952_3),
        ] {
            let (l, h) = wilson_interval(k, n, Z_95).unwrap();
            assert!(
                (l - low).abs() < 1e-12 && (h - high).abs() < 1e-12,
                "{k}/{n}: {l} {h}"
            );
        }
        assert_eq!(wilson_interval(0, 0, Z_95), None);
    }

    #[test]
    fn percentiles_interpolate_as_numpy_does() {
        let sorted = [0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0];
        for (p, expected) in [
            (0.5, 4.0),
            (0.95, 27.2),
            (0.99, 31.04),
            (1.0, 32.0),
            (0.0, 0.5),
            (0.1, 0.8),
        ] {
            let v = percentile(&sorted, p).unwrap();
            assert!((v - expected).abs() < 1e-12, "{p}: {v}");
        }
        assert_eq!(percentile(&[3.0], 0.95), Some(3.0));
        assert_eq!(percentile(&[], 0.5), None);
    }
}
