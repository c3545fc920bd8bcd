//! Forward-model speed: one simulation of a bundled config, summary only (no trace).
//! Run with `scripts/bench.sh`.

use hillfit_model::{Config, simulate_summary};

fn main() {
    divan::main();
}

fn load(name: &str) -> Config {
    let path = format!("{}/../../configs/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    // The model's own sections (the bundled configs loaded here have no `[data]` or
    // `[estimate]`), checked as `hillfit_config::parse` checks them.
    let cfg: Config = toml::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    cfg.validate().unwrap_or_else(|e| panic!("{path}: {e}"));
    cfg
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
/// buffer (`rho = 4`) and depletion (`release_use = 0.1`) of `calcium_train.toml`, and
/// `calcium_matched`: the calcium model with its rise and decay set to the twitch's
/// `τ1, τ2` (`tau_r = 0.035`, `tau_d = 0.1`), so that its transients are as fast as the
/// twitch's and the ratio to `twitch` is the calcium model's own overhead (at the default
/// `tau_r = 0.002`, `tau_d = 0.02` the force rises and falls 10–17 × faster and the
/// solver takes 1.7 × the steps). The contract: a calcium `simulate` costs at most
/// 1.3 × the twitch one (`scripts/bench.sh calcium-rounds` alternates them and prints
/// the ratio of medians).
#[divan::bench(args = ["twitch", "calcium", "calcium_buffer_depletion", "calcium_matched"])]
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
    if which == "calcium_matched" {
        (cfg.activation.tau_r, cfg.activation.tau_d) = (0.035, 0.1);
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

/// `dogfish_1.25`'s protocol with each extension of MODEL.md §9 on, one at a time and all
/// three together, beside the same run without them (`plain`, the bundled config as is),
/// so that each extension's cost is a ratio to `plain` measured in the same process (and
/// `scripts/bench.sh ab` pairs them by name across builds). The values are the bundled
/// configs': force–length as in `configs/recovery8/*.toml` (`force_length = "gaussian"`
/// at the default `fl_gamma = 0.45`, `lce_offset = 0`); the passive element of
/// `configs/recovery8/*.toml` (`k_pe = 0.1`, `s_pe = 20`, `l_slack = −0.02`) with the
/// viscous part of `configs/workloopR_muscle.toml` (`c_pe = 0.001035`), so that every
/// term of §9.2 is computed; `k_velocity = 2` (no bundled config sets it). The calcium
/// model's counterpart is [`simulate_calcium`].
#[divan::bench(args = ["plain", "force_length", "k_velocity", "passive", "all"])]
fn simulate_extension(bencher: divan::Bencher, which: &str) {
    let cfg = extension_variant(which);
    bencher.bench(|| simulate_summary(divan::black_box(&cfg)).map(|s| s.work));
}

/// `dogfish_1.25` with the extensions of [`simulate_extension`]'s `which`.
fn extension_variant(which: &str) -> Config {
    use hillfit_model::params::{ForceLength, Passive};
    let mut cfg = load("dogfish_1.25");
    let all = which == "all";
    if which == "force_length" || all {
        cfg.muscle.force_length = ForceLength::Gaussian;
    }
    if which == "k_velocity" || all {
        cfg.activation.k_velocity = 2.0;
    }
    if which == "passive" || all {
        cfg.passive = Some(Passive { k_pe: 0.1, s_pe: 20.0, l_slack: -0.02, c_pe: 0.001035 });
    }
    assert!(["plain", "force_length", "k_velocity", "passive", "all"].contains(&which), "{which}");
    cfg
}

/// The bundled configs under the earlier energetics reading (`thermoelastic =
/// "shortening"`), which reproduces the results of that reading bit for bit: against an
/// old build's `simulate`, the code's own cost, without the new contract's steps.
#[divan::bench(args = ["dogfish_0.71", "dogfish_1.25", "dogfish_5", "mouse_3", "fig2_twitch", "fig2_block"])]
fn simulate_earlier_contract(bencher: divan::Bencher, name: &str) {
    let mut cfg = load(name);
    cfg.energetics.thermoelastic = hillfit_model::params::Thermoelastic::Shortening;
    bencher.bench(|| simulate_summary(divan::black_box(&cfg)).map(|s| s.work));
}
