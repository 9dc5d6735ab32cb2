//! A campaign's cost per run: `paper-robustness` runs drawn, built, simulated and made into
//! table rows, on one core (the whole-process figure for 10 000 runs on two cores is in the
//! README). Run with `cargo bench -p deckland-sim --bench campaign`.

#![allow(clippy::unwrap_used, reason = "benchmark harness")]

use deckland_sim::campaign::Campaign;
use deckland_sim::{RunSummary, run};

fn main() {
    divan::main();
}

/// 100 runs of `paper-robustness`, one after the other.
#[divan::bench(sample_count = 10)]
fn paper_robustness_100_runs(bencher: divan::Bencher) {
    let campaign = Campaign::resolve("paper-robustness").unwrap();
    campaign.check().unwrap();
    bencher.bench(|| {
        (0..100)
            .map(|i| {
                let draw = campaign.draw(i);
                let scenario = campaign.scenario(&draw).unwrap();
                let result = run(&scenario).unwrap();
                let summary = RunSummary::new(&scenario, &result, 0.0);
                campaign.run_cells(&draw, &Ok(summary)).unwrap().len()
            })
            .sum::<usize>()
    });
}
