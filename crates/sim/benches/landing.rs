//! Landing-run benchmarks: one whole ideal-measurement landing, scenario set-up included,
//! without file output. Issue 2's target: a 40-s landing at 1 kHz with the rotor model in
//! ≤ 5 ms on one core.
//!
//! Run with `cargo bench -p deckland-sim --bench landing`. Each case prints the simulated time
//! of its run once, so the per-step cost can be derived (time / (simulated s × 1000)).

#![allow(
    clippy::unwrap_used,
    clippy::print_stderr,
    reason = "benchmark harness"
)]

use deckland_sim::{Scenario, built_in_scenario, run};

fn main() {
    divan::main();
}

fn scenario(name: &str, overrides: &[&str]) -> Scenario {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scenario::from_toml(built_in_scenario(name).unwrap(), name, &overrides).unwrap()
}

fn bench_landing(bencher: divan::Bencher, s: Scenario) {
    let result = run(&s).unwrap();
    assert!(result.landed());
    eprintln!(
        "{}: {:?} after {:.3} s simulated ({} physics steps)",
        s.name,
        result.outcome,
        result.simulated_time_s,
        (result.simulated_time_s * s.rates.physics_hz as f64).round()
    );
    bencher.bench(|| run(divan::black_box(&s)).unwrap());
}

/// The paper's results A with rotors: the reference case (touchdown after ≈ 25.6 s).
#[divan::bench]
fn paper_oscillating_rotors(bencher: divan::Bencher) {
    bench_landing(bencher, scenario("paper-oscillating", &[]));
}

/// A 40-s landing: paper-oscillating from 21 m instead of 5 m, rotors on.
#[divan::bench]
fn paper_oscillating_rotors_40s(bencher: divan::Bencher) {
    bench_landing(
        bencher,
        scenario("paper-oscillating", &["initial.height_m=21"]),
    );
}

/// The same with ideal actuators (no attitude loop, no rotors).
#[divan::bench]
fn paper_oscillating_ideal(bencher: divan::Bencher) {
    bench_landing(
        bencher,
        scenario("paper-oscillating", &["vehicle.actuators=ideal"]),
    );
}

/// Irregular sea (64 wave components) with rotors.
#[divan::bench]
fn paper_stochastic_rotors(bencher: divan::Bencher) {
    bench_landing(bencher, scenario("paper-stochastic", &[]));
}
