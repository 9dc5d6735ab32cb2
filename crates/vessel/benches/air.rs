//! The air models' cost per physics step: Dryden gusts stepped with precomputed coefficients
//! (what the simulator does every step), the coefficients themselves (every 10 ms), and the
//! wake. Run with `cargo bench -p deckland-vessel --bench air`.

#![allow(clippy::unwrap_used, reason = "benchmark harness")]

use deckland_vessel::wind::{AirWake, DrydenStep, DrydenTurbulence, dryden_intensities};
use nalgebra::{Vector2, Vector3};
use rand::SeedableRng;
use rand::rngs::{ChaCha8Rng, Xoshiro256PlusPlus};

fn main() {
    divan::main();
}

const STEPS: usize = 1000;

/// 1000 physics steps of gusts drawn from `rng`.
fn gusts_1000_steps(bencher: divan::Bencher, mut rng: impl rand::Rng) {
    let i = dryden_intensities(8.0, 8.0);
    let step = DrydenStep::new(1e-3, 12.0, &i.scale_m);
    let mut t = DrydenTurbulence::new(&mut rng);
    bencher.bench_local(|| {
        for _ in 0..STEPS {
            t.step_with(divan::black_box(&step), &mut rng);
        }
        divan::black_box(t.gusts_mps(&i.sigma_mps))
    });
}

/// 1000 physics steps of gusts with xoshiro256++ (the simulator's generator).
#[divan::bench]
fn gusts_1000_steps_xoshiro(bencher: divan::Bencher) {
    gusts_1000_steps(bencher, Xoshiro256PlusPlus::seed_from_u64(1));
}

/// The same with ChaCha8.
#[divan::bench]
fn gusts_1000_steps_chacha8(bencher: divan::Bencher) {
    gusts_1000_steps(bencher, ChaCha8Rng::seed_from_u64(1));
}

/// The coefficients and intensities of one slow update.
#[divan::bench]
fn coefficients(bencher: divan::Bencher) {
    bencher.bench(|| {
        let i = dryden_intensities(divan::black_box(8.0), 8.0);
        DrydenStep::new(1e-3, divan::black_box(12.0), &i.scale_m)
    });
}

/// The wake at a point.
#[divan::bench]
fn wake(bencher: divan::Bencher) {
    bencher.bench(|| {
        AirWake::PATROL_BOAT.effect(
            divan::black_box(&Vector3::new(1.0, 0.5, -3.0)),
            divan::black_box(&Vector2::new(-10.0, -3.0)),
        )
    });
}
