//! The landing with the camera in the loop: `paper-vision` whole (hover, then the IBVS landing on
//! q and W measured from 640×480 frames rendered at 30 fps, 300 flow points, the IMU model, 30 ms
//! latency compensated with the IMU), scenario set-up included, without file output. Issue 5's
//! target: at least 10× faster than real time on this 2-core machine; the one-core figure too.
//!
//! Run with `cargo bench -p deckland-sim --bench vision_loop`. Each case prints its simulated
//! time, frame count and the wall time split between rendering, perception and the rest
//! (dynamics, IMU, feature tracking, control) once.

#![allow(
    clippy::unwrap_used,
    clippy::print_stderr,
    reason = "benchmark harness"
)]

use std::time::Instant;

use deckland_sim::{Scenario, built_in_scenario, run};

fn main() {
    divan::main();
}

fn paper_vision() -> Scenario {
    Scenario::from_toml(
        built_in_scenario("paper-vision").unwrap(),
        "paper-vision",
        &[],
    )
    .unwrap()
}

fn bench_on(bencher: divan::Bencher, threads: usize) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let s = paper_vision();
    pool.install(|| {
        let started = Instant::now();
        let result = run(&s).unwrap();
        let wall = started.elapsed().as_secs_f64();
        assert!(result.landed() && result.within_limits);
        let t = result.pipeline_times;
        eprintln!(
            "paper-vision on {threads} thread(s): {:.2} s simulated, {} frames, {:.2} s wall \
             ({:.1}× real time): rendering {:.2} s, perception {:.2} s, the rest {:.2} s",
            result.simulated_time_s,
            result.frames.len(),
            wall,
            result.simulated_time_s / wall,
            t.render_s,
            t.perception_s,
            wall - t.render_s - t.perception_s,
        );
    });
    bencher.bench(|| pool.install(|| run(divan::black_box(&s)).unwrap()));
}

/// Both cores: rendering bands and perception stages run in parallel.
#[divan::bench(sample_count = 5, sample_size = 1)]
fn paper_vision_two_threads(bencher: divan::Bencher) {
    bench_on(bencher, 2);
}

/// One core.
#[divan::bench(sample_count = 3, sample_size = 1)]
fn paper_vision_one_thread(bencher: divan::Bencher) {
    bench_on(bencher, 1);
}
