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

/// The sea and the air (issue 12): the same 30-s flight over a moving deck with ideal
/// measurements and the rotor model, tracking a sinusoid so that every case flies the same
/// number of steps whatever the wind does. The baseline is the default scenario's heaving
/// irregular sea in still air; the others add the 6-DOF ship, then the mean wind, Dryden
/// turbulence and the air wake. Issue 12's target: wind, wake and ship together under 5 % of
/// the baseline.
fn sea_and_air(deck: &str, wind: &str) -> Scenario {
    let text = format!(
        "name = \"sea-and-air\"\nduration_s = 30.0\n\
         [initial]\nheight_m = 8.0\nvelocity_mps = [5.0, 0.0, 0.0]\n\
         [mission]\nmode = \"track-sinusoid\"\nsinusoid_amplitude_m = [1.0, 0.5]\nsinusoid_period_s = 8.0\n\
         [deck]\n{deck}\n{wind}"
    );
    Scenario::from_toml(&text, "bench", &[]).unwrap()
}

const HEAVING_SEA: &str = "motion = \"irregular-sea\"\nvelocity_mps = [5.0, 0.0, 0.0]\n\
     significant_wave_height_m = 1.875\npeak_period_s = 8.8\ncomponents = 64";
const SHIP: &str = "motion = \"ship\"\nship = \"patrol-boat\"\nspeed_mps = 5.0\nsea_state = 4\nwaves_from_deg = 30.0";

fn bench_flight(bencher: divan::Bencher, s: Scenario) {
    let result = run(&s).unwrap();
    eprintln!(
        "{}: {:?} after {:.3} s simulated",
        s.name, result.outcome, result.simulated_time_s
    );
    bencher.bench(|| run(divan::black_box(&s)).unwrap());
}

/// Baseline: a heaving sea, still air.
#[divan::bench]
fn flight_heaving_sea_still_air(bencher: divan::Bencher) {
    bench_flight(bencher, sea_and_air(HEAVING_SEA, ""));
}

/// The 6-DOF patrol boat at sea state 4, still air.
#[divan::bench]
fn flight_ship_still_air(bencher: divan::Bencher) {
    bench_flight(bencher, sea_and_air(SHIP, ""));
}

/// The ship with an 8 m/s mean wind.
#[divan::bench]
fn flight_ship_mean_wind(bencher: divan::Bencher) {
    bench_flight(
        bencher,
        sea_and_air(
            SHIP,
            "[wind]\nspeed_mps = 8.0\nfrom_deg = 30.0\nair_wake = false",
        ),
    );
}

/// The ship with the mean wind, Dryden turbulence and the air wake: everything.
#[divan::bench]
fn flight_ship_wind_dryden_wake(bencher: divan::Bencher) {
    bench_flight(
        bencher,
        sea_and_air(
            SHIP,
            "[wind]\nspeed_mps = 8.0\nfrom_deg = 30.0\nturbulence = \"dryden\"\nair_wake = true",
        ),
    );
}
