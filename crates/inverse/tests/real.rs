//! workloopR's recordings: the muscle fitted by configs/fit_workloopR.toml
//! (configs/workloopR_muscle.toml) predicts a held-out loop within the target and its
//! estimate does not clamp where the muscle carries force. The study itself, with every
//! figure, is scripts/real-recordings.sh.

use std::path::{Path, PathBuf};

use hillfit_data::{read_trace, workloop};
use hillfit_inverse::estimate;
use hillfit_inverse::fit::{ModelParams, Trial, goodness};
use hillfit_model::Model;

fn workspace(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(rel)
}

fn muscle() -> hillfit_config::Config {
    let text = std::fs::read_to_string(workspace("configs/workloopR_muscle.toml")).unwrap();
    hillfit_config::parse(&text).unwrap()
}

const LOOPS: [&str; 5] = [
    "wl_duration_trials/01_4pulse.ddf",
    "wl_duration_trials/02_2pulse.ddf",
    "wl_duration_trials/03_6pulse.ddf",
    "wl_duration_trials/04_4pulse.ddf",
    "workloop.ddf",
];

#[test]
fn the_fitted_muscle_predicts_the_held_out_4_pulse_loop_within_0_06_p0() {
    let cfg = muscle();
    let mut tr = read_trace(&workspace("fixtures/workloopR/wl_duration_trials/01_4pulse.ddf")).unwrap();
    // As the fit reads it: without the end-of-record row, the length low-passed
    // (smooth_length = 0.05).
    tr.drop_artefact();
    let mut m = tr.normalise(&cfg.data, &cfg.muscle, cfg.activation.gate_width).unwrap();
    m.length_l0 = workloop::smooth(&workloop::butter2(0.05), &m.length_l0);
    let trial = Trial::new("01_4pulse", "muscle", 28.0, &m).unwrap();
    let (rmse, _, _) = goodness(&ModelParams::of(&cfg), &[&trial]);
    eprintln!("01_4pulse predicted: RMSE {rmse} P0");
    assert!(rmse <= 0.06, "held-out RMSE {rmse} P0");
}

/// Where the CE carries more than 0.05 P0, `Act = P/P′` stays below 1 on the four loops
/// of wl_duration_trials (workloop.ddf, a preparation twice as strong as the fitted one,
/// clamps 524 of 2397 there; at rest every file's force lies below the passive element's
/// and the estimate clamps `Act` to 0 — the guide's "Real recordings").
#[test]
fn the_estimate_with_the_fitted_muscle_clamps_under_5_percent_where_force_exceeds_0_05_p0() {
    let cfg = muscle();
    let model = Model::from_config(&cfg);
    for f in &LOOPS[..4] {
        let mut tr = read_trace(&workspace(&format!("fixtures/workloopR/{f}"))).unwrap();
        tr.drop_artefact();
        let m = tr.normalise(&cfg.data, &cfg.muscle, cfg.activation.gate_width).unwrap();
        let (rows, s) = estimate(&model, &m, &cfg.estimate).unwrap();
        let active = rows.iter().filter(|r| r.force > 0.05).count();
        let clamped = rows.iter().filter(|r| r.force > 0.05 && r.act >= 1.0).count();
        eprintln!("{f}: {clamped} of {active} samples above 0.05 P0 at Act = 1; {} clamped in all", s.clamped_samples);
        assert!((clamped as f64) < 0.05 * active as f64, "{f}: {clamped} of {active}");
    }
}
