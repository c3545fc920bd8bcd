//! Forward-model speed: one simulation of a bundled config, summary only (no trace).
//! Run with `scripts/bench.sh`.

use hillfit_model::{Config, simulate_summary};

fn main() {
    divan::main();
}

fn load(name: &str) -> Config {
    let path = format!("{}/../../configs/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    hillfit_config::parse(&text).unwrap_or_else(|e| panic!("{path}: {e}")).model
}

#[divan::bench(
    args = ["dogfish_0.71", "dogfish_1.25", "dogfish_5", "mouse_3", "fig2_twitch", "fig2_block", "calcium_train"]
)]
fn simulate(bencher: divan::Bencher, name: &str) {
    let cfg = load(name);
    bencher.bench(|| simulate_summary(divan::black_box(&cfg)).map(|s| s.work));
}

/// The same runs with the second integrator, `[solver] method = "rodas5p"`, for
/// comparison in the same process.
#[divan::bench(args = ["dogfish_1.25", "mouse_3"])]
fn simulate_rodas5p(bencher: divan::Bencher, name: &str) {
    let mut cfg = load(name);
    cfg.solver.method = hillfit_model::params::Method::Rodas5p;
    bencher.bench(|| simulate_summary(divan::black_box(&cfg)).map(|s| s.work));
}

/// The calcium activation model (MODEL.md §11.1–11.2) against L&W's twitch gate on one
/// protocol, `dogfish_1.25`'s: `twitch` as bundled, `calcium` with the calcium model's
/// default constants (no buffer, no depletion), `calcium_buffer_depletion` with the
/// buffer (`rho = 4`) and depletion (`release_use = 0.1`) of `calcium_train.toml`. The
/// contract: a calcium `simulate` costs at most 1.3 × the twitch one (`scripts/bench.sh
/// calcium-rounds` alternates them and prints the ratio of medians).
#[divan::bench(args = ["twitch", "calcium", "calcium_buffer_depletion"])]
fn simulate_calcium(bencher: divan::Bencher, which: &str) {
    let cfg = calcium_variant(which);
    bencher.bench(|| simulate_summary(divan::black_box(&cfg)).map(|s| s.work));
}

/// `dogfish_1.25` with the activation model of [`simulate_calcium`]'s `which`.
fn calcium_variant(which: &str) -> Config {
    use hillfit_model::params::GateModel;
    let mut cfg = load("dogfish_1.25");
    if which != "twitch" {
        cfg.activation.model = GateModel::Calcium;
    }
    if which == "calcium_buffer_depletion" {
        cfg.activation.rho = 4.0;
        cfg.activation.release_use = 0.1;
        cfg.activation.release_recovery = 0.3;
    }
    cfg
}

/// The grid of `configs/sweep_dogfish.toml`: 3 frequencies × 20 duties × 40 phases,
/// each frequency with its own K and n, run in parallel on all cores as `hillfit sweep`
/// does (without writing files).
#[divan::bench(sample_count = 10)]
fn sweep_3x20x40(bencher: divan::Bencher) {
    use rayon::prelude::*;
    let mut configs = Vec::new();
    for (f, k, n) in [(0.71, 0.16, 2.2), (1.25, 0.19, 2.8), (5.0, 0.25, 6.0)] {
        for d in 0..20 {
            for p in 0..40 {
                let mut c = Config::default();
                c.protocol.frequency = f;
                c.activation.k = k;
                c.activation.n = n;
                c.protocol.duty = 0.05 + 0.55 * d as f64 / 19.0;
                c.protocol.phase = -40.0 + 78.0 * p as f64 / 39.0;
                configs.push(c);
            }
        }
    }
    bencher.bench(|| configs.par_iter().map(|c| simulate_summary(c).map_or(0.0, |s| s.work)).sum::<f64>());
}

/// `dogfish_1.25` with each extension of MODEL.md §9 on (and all of them): force–length
/// (`lce_offset = −0.1`), `k_velocity = 2`, a passive element, all three.
#[divan::bench(args = ["force_length", "k_velocity", "passive", "all"])]
fn simulate_extension(bencher: divan::Bencher, which: &str) {
    use hillfit_model::params::{ForceLength, Passive};
    let mut cfg = load("dogfish_1.25");
    if which == "force_length" || which == "all" {
        cfg.muscle.force_length = ForceLength::Gaussian;
        cfg.muscle.lce_offset = -0.1;
    }
    if which == "k_velocity" || which == "all" {
        cfg.activation.k_velocity = 2.0;
    }
    if which == "passive" || which == "all" {
        cfg.passive = Some(Passive { k_pe: 0.05, s_pe: 10.0, l_slack: -0.03, c_pe: 0.02 });
    }
    bencher.bench(|| simulate_summary(divan::black_box(&cfg)).map(|s| s.work));
}

/// The bundled configs under the earlier energetics reading (`thermoelastic =
/// "shortening"`), which reproduces the first round's results bit for bit: against an
/// old build's `simulate`, the code's own cost, without the new contract's steps.
#[divan::bench(args = ["dogfish_0.71", "dogfish_1.25", "dogfish_5", "mouse_3", "fig2_twitch", "fig2_block"])]
fn simulate_earlier_contract(bencher: divan::Bencher, name: &str) {
    let mut cfg = load(name);
    cfg.energetics.thermoelastic = hillfit_model::params::Thermoelastic::Shortening;
    bencher.bench(|| simulate_summary(divan::black_box(&cfg)).map(|s| s.work));
}
