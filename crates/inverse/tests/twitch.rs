//! `[fit] start_from_twitch` derives τ1, τ2 starts from a twitch's time to
//! peak and half-relaxation time through the model's own twitch.

use hillfit_inverse::fit::Trial;
use hillfit_inverse::plan::FitPlan;
use hillfit_inverse::twitch::{kinetics, start_from_twitch};
use hillfit_model::params::Config;

use crate::fitting::{params, synth_trial};

/// A dogfish twitch (L&W's Fig. 2 set: τ1 0.035, τ2 0.1, K 0.19, n 2.8): one pulse,
/// isometric, 0.6 s at 2 kHz.
fn twitch_config() -> Config {
    let mut c = Config::default();
    c.protocol.frequency = 1.6667;
    c.protocol.amplitude_pp = 0.0;
    c.protocol.duty = 0.02;
    c.protocol.cycles = 1;
    c
}

#[test]
fn the_start_derived_from_a_synthetic_twitch_is_close_to_the_truth() {
    let c = twitch_config();
    let trial: Trial = synth_trial(&c, 0.0, 0, "twitch");
    let truth = params(&c);
    let k = kinetics(&trial, &trial.force_p0).unwrap();
    assert!(k.time_to_peak > 0.0 && k.half_relaxation > 0.0, "{k:?}");
    // Started far off in both directions, the other constants at their truth.
    let mut start = truth.clone();
    (start.activation.tau1, start.activation.tau2) = (0.08, 0.04);
    let s = start_from_twitch(&start, &trial).unwrap();
    eprintln!("twitch start: {s:?}");
    assert!((s.tau1 / 0.035 - 1.0).abs() < 0.02, "tau1 {}", s.tau1);
    assert!((s.tau2 / 0.1 - 1.0).abs() < 0.02, "tau2 {}", s.tau2);
    assert!((s.model.time_to_peak / k.time_to_peak - 1.0).abs() < 1e-3, "{s:?}");
    // With force noise (SD 0.005 P0) it stays close.
    let noisy = synth_trial(&c, 0.005, 7, "twitch");
    let s = start_from_twitch(&start, &noisy).unwrap();
    eprintln!("noisy twitch start: {s:?}");
    assert!((s.tau1 / 0.035 - 1.0).abs() < 0.15 && (s.tau2 / 0.1 - 1.0).abs() < 0.1, "{s:?}");
}

#[test]
fn a_train_is_not_a_twitch() {
    let mut c = twitch_config();
    c.protocol.duty = 0.3;
    let trial = synth_trial(&c, 0.0, 0, "train");
    let e = start_from_twitch(&params(&c), &trial).unwrap_err();
    let pulses =
        matches!(&e, hillfit_inverse::twitch::TwitchError::Pulses { trial, pulses } if trial == "train" && *pulses > 1);
    assert!(pulses && e.to_string().contains("a twitch has one"), "{e}");
}

#[test]
fn the_fit_file_key_sets_every_groups_start() {
    let dir = std::env::temp_dir().join(format!("hillfit-twitch-start-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let trial = synth_trial(&twitch_config(), 0.0, 0, "twitch");
    let mut csv = String::from("time,length,force,stim\n");
    let pulse = trial.trains[0].pulses[0];
    let mut marked = false;
    for (t, f) in trial.time_s.iter().zip(&trial.force_p0) {
        let on = !marked && *t >= pulse - 1e-12;
        marked |= on;
        csv += &format!("{t},0,{f},{}\n", on as u8);
    }
    std::fs::write(dir.join("twitch.csv"), csv).unwrap();
    let text = "[activation]\ntau1 = 0.08\ntau2 = 0.04\n\n[fit]\nfree = [\"tau1\", \"tau2\"]\nstart_from_twitch = \"tw\"\n\n\
                [[trial]]\nname = \"tw\"\ndata = \"twitch.csv\"\nfrequency = 1.6667\n";
    let path = dir.join("fit.toml");
    let plan = FitPlan::from_file(&path, text).unwrap();
    let (group, s) = &plan.twitch_starts[0];
    let start = &plan.starts[group];
    assert_eq!((start.activation.tau1, start.activation.tau2), (s.tau1, s.tau2));
    assert!((s.tau1 / 0.035 - 1.0).abs() < 0.02 && (s.tau2 / 0.1 - 1.0).abs() < 0.02, "{s:?}");
    let bad = text.replace("start_from_twitch = \"tw\"", "start_from_twitch = \"nope\"");
    let e = FitPlan::from_file(&path, &bad).unwrap_err();
    let key = matches!(&e, hillfit_inverse::plan::PlanError::Key { key, value, rule, .. }
        if key == "fit.start_from_twitch" && value == "\"nope\"" && rule == "no such trial (tw)");
    assert!(key && e.is_input(), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
