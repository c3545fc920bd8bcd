//! What the energetics contract of MODEL.md §7 (Decisions c, d) changes: runs every
//! bundled config and the 5 Hz grid of `configs/sweep_dogfish.toml` under the earlier
//! reading (`thermoelastic = "shortening"`) and the current default (`"always"`).
//!
//!     cargo run --release -p hillfit-model --example energetics_contract

use hillfit_model::params::{Config, Thermoelastic};
use hillfit_model::simulate_summary;

fn load(name: &str) -> Config {
    let path = format!("{}/../../configs/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    // The model's own sections (the bundled configs loaded here have no `[data]` or
    // `[estimate]`), checked as `hillfit_config::parse` checks them.
    let cfg: Config = toml::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    cfg.validate().unwrap_or_else(|e| panic!("{path}: {e}"));
    cfg
}

fn fmt(e: Option<f64>) -> String {
    e.map_or("null".into(), |e| format!("{e:.5}"))
}

fn main() {
    println!(
        "| config | work | heat (shortening) | heat (always) | Δheat | efficiency (shortening) | efficiency (always) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for name in ["dogfish_0.71", "dogfish_1.25", "dogfish_5", "mouse_3", "fig2_twitch", "fig2_block"] {
        let mut c = load(name);
        let new = simulate_summary(&c).unwrap();
        c.energetics.thermoelastic = Thermoelastic::Shortening;
        let old = simulate_summary(&c).unwrap();
        assert!((old.work - new.work).abs() <= 1e-9 * new.work.abs(), "mechanics unchanged");
        println!(
            "| {name} | {:.6} | {:.6} | {:.6} | {:+.2} % | {} | {} |",
            new.work,
            old.heat,
            new.heat,
            100.0 * (new.heat - old.heat) / old.heat,
            fmt(old.efficiency),
            fmt(new.efficiency)
        );
    }
    // The sweep grid (configs/sweep_dogfish.toml), per frequency.
    for (f, k, n) in [(0.71, 0.16, 2.2), (1.25, 0.19, 2.8), (5.0, 0.25, 6.0)] {
        let mut negative = [0usize; 2];
        let mut worst = [0.0f64; 2];
        for d in 0..20 {
            for p in 0..40 {
                let mut c = Config::default();
                (c.protocol.frequency, c.activation.k, c.activation.n) = (f, k, n);
                c.protocol.duty = 0.05 + 0.55 * d as f64 / 19.0;
                c.protocol.phase = -40.0 + 78.0 * p as f64 / 39.0;
                for (i, te) in [Thermoelastic::Shortening, Thermoelastic::Always].into_iter().enumerate() {
                    c.energetics.thermoelastic = te;
                    let s = simulate_summary(&c).unwrap();
                    if s.energy < 0.0 {
                        negative[i] += 1;
                        worst[i] = worst[i].min(s.energy);
                    }
                }
            }
        }
        println!(
            "{f} Hz, 800 conditions: E < 0 in {} (shortening; most negative {:.3e}) vs {} (always; {:.3e})",
            negative[0], worst[0], negative[1], worst[1]
        );
    }
}
