//! The Rust side of `bench/bench_simulate.py`: µs per `simulate_summary` call on a
//! config, the best of REPEATS rounds of N calls (the same measure as the Python side's
//! `min(timeit.repeat(...)) / N`), built with the wheel's release profile.
//!   cargo run --release --example bench_simulate -- CONFIG.toml N REPEATS

use std::time::Instant;

use hillfit_model::simulate_summary;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).map_or("../configs/dogfish_1.25.toml", String::as_str);
    let n: u32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(200);
    let repeats: u32 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(7);
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let cfg = hillfit_config::parse(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut best = f64::INFINITY;
    let mut sink = 0.0;
    for _ in 0..repeats {
        let t = Instant::now();
        for _ in 0..n {
            sink += simulate_summary(std::hint::black_box(&cfg)).map(|s| s.work).unwrap_or(f64::NAN);
        }
        best = best.min(t.elapsed().as_secs_f64() / n as f64);
    }
    println!("{:.3} {sink}", best * 1e6);
}
