#![allow(missing_docs, clippy::print_stdout, clippy::unwrap_used)]
use deckland_sim::*;
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = &args[0];
    let text = std::fs::read_to_string(path).unwrap();
    let scenario = Scenario::from_toml(&text, path, &args[1..]).unwrap();
    let t0 = std::time::Instant::now();
    let result = run(&scenario).unwrap();
    let wall = t0.elapsed().as_secs_f64();
    println!(
        "{:?} within={} {:?}",
        result.outcome, result.within_limits, result.touchdown
    );
    println!(
        "min height {} conv {:?} sim {} wall {}",
        result.min_height_before_touchdown_m, result.convergence, result.simulated_time_s, wall
    );
    let max_tilt = result
        .records
        .iter()
        .map(|r| r.roll_rad.abs().max(r.pitch_rad.abs()))
        .fold(0.0, f64::max);
    println!("max tilt deg {}", max_tilt.to_degrees());
}
