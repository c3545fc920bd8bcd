//! Rundown across a day's trials and per-trial parameters (MODEL.md §11.4–11.5), and a
//! calcium-model fit (§11.1), on synthetic trials made by the forward model.

use hillfit_inverse::fit::{FitOptions, Loss, ModelParams, Param, Trial, TrialExtra, fit, fit_with};
use hillfit_model::params::{Config, GateModel, Passive};

use crate::fitting::{dogfish, params, synth_trial};

/// An isometric dogfish twitch (one pulse at 1.67 Hz, 0.6 s).
fn twitch() -> Config {
    let mut c = dogfish(1.6667, 0.02, 0.0);
    c.protocol.amplitude_pp = 0.0;
    c
}

fn opts(free: &[Param]) -> FitOptions {
    FitOptions { free: free.to_vec(), loss: Loss::Sse, starts: 1, seed: 1, max_iters: 3000, spread: 0.0 }
}

#[test]
fn a_known_rundown_comes_back_within_two_standard_errors() {
    // Three twitches recorded at 0, 600 and 1200 s losing force at δ = −0.6 per hour.
    let delta: f64 = -0.6;
    let times: [f64; 3] = [0.0, 600.0, 1200.0];
    let trials: Vec<Trial> = times
        .iter()
        .enumerate()
        .map(|(i, &s)| {
            let mut c = twitch();
            c.activation.act_scale = (delta * s / 3600.0).exp();
            synth_trial(&c, 0.002, 40 + i as u64, &format!("t{i}"))
        })
        .collect();
    let refs: Vec<&Trial> = trials.iter().collect();
    let extras: Vec<TrialExtra> =
        times.iter().map(|s| TrialExtra { rundown_hours: Some(s / 3600.0), per_trial: vec![] }).collect();
    let mut start = params(&twitch());
    start.activation.k *= 1.2;
    let free = [Param::K, Param::Tau2];
    let r = fit_with(&start, &opts(&free), &refs, &extras, None, &|_| {}).unwrap();
    let (d, se) = (r.extra_values[0], r.extra_se[0].expect("δ is pinned"));
    eprintln!("rundown: δ = {d} ± {se} (truth {delta}); k = {:?}", r.values);
    assert!((d - delta).abs() <= 2.0 * se, "δ {d} ± {se} vs truth {delta}");
    assert!(se < 0.05, "three trials 20 minutes apart pin δ: se {se}");
    // Without rundown the same fit is worse: the drift is in the data.
    let plain = fit(&start, &opts(&free), &refs, &|_| {}).unwrap();
    assert!(plain.cost > 2.0 * r.cost, "rundown explains the drift: {} vs {}", plain.cost, r.cost);
}

/// A 5 Hz dogfish work loop (two cycles, the first stimulated) with a passive element.
fn looped() -> Config {
    let mut c = dogfish(5.0, 0.25, 0.0);
    c.protocol.amplitude_pp = 0.12;
    c.protocol.cycles = 2;
    c.passive = Some(Passive { k_pe: 0.1, s_pe: 20.0, l_slack: -0.02, c_pe: 0.0 });
    c
}

#[test]
fn known_per_trial_scales_and_passive_constants_come_back_within_two_standard_errors() {
    let scales = [1.0, 0.8, 1.15];
    let k_pe = [0.1, 0.16, 0.06];
    let trials: Vec<Trial> = (0..3)
        .map(|i| {
            let mut c = looped();
            c.activation.act_scale = scales[i];
            c.passive.as_mut().unwrap().k_pe = k_pe[i];
            synth_trial(&c, 0.002, 50 + i as u64, &format!("loop{i}"))
        })
        .collect();
    let refs: Vec<&Trial> = trials.iter().collect();
    // The first trial's act_scale is held at 1 (it trades off against K).
    let extras: Vec<TrialExtra> = (0..3)
        .map(|i| TrialExtra {
            rundown_hours: None,
            per_trial: if i == 0 { vec![Param::KPe] } else { vec![Param::ActScale, Param::KPe] },
        })
        .collect();
    let mut start: ModelParams = params(&looped());
    start.activation.k *= 1.15;
    let r = fit_with(&start, &opts(&[Param::K]), &refs, &extras, None, &|_| {}).unwrap();
    eprintln!("per trial: {:?} ± {:?}, k {:?}", r.extra_values, r.extra_se, r.values);
    let truth = [k_pe[0], scales[1], k_pe[1], scales[2], k_pe[2]];
    assert_eq!(r.extra_values.len(), truth.len());
    for ((v, se), t) in r.extra_values.iter().zip(&r.extra_se).zip(truth) {
        let se = se.expect("every per-trial value is pinned");
        assert!((v - t).abs() <= 2.0 * se, "{v} ± {se} vs truth {t}");
    }
    let k = dogfish(5.0, 0.25, 0.0).activation.k;
    assert!((r.values[0] - k).abs() <= 2.0 * r.se[0].unwrap(), "shared k {} vs {k}", r.values[0]);
}

/// The calcium model (MODEL.md §11.1) with a slow buffer, isometric: `duty` sets the
/// train (100 Hz).
fn calcium(duty: f64) -> Config {
    let mut c = twitch();
    c.activation.model = GateModel::Calcium;
    c.activation.k = 0.3;
    c.activation.n = 3.0;
    c.activation.rho = 1.0;
    c.protocol.stim_frequency = 100.0;
    c.protocol.duty = duty;
    c
}

#[test]
fn a_calcium_twitch_and_train_give_back_tau_r_tau_d_k_and_n() {
    let trials = [synth_trial(&calcium(0.006), 0.0, 1, "twitch"), synth_trial(&calcium(0.0667), 0.0, 2, "train")];
    let refs: Vec<&Trial> = trials.iter().collect();
    let free = [Param::TauR, Param::TauD, Param::K, Param::N];
    let truth = params(&calcium(0.006));
    let mut start = truth.clone();
    for (q, f) in free.iter().zip([1.25, 0.8, 1.2, 0.85]) {
        q.set(&mut start, q.get(&truth) * f);
    }
    let r = fit(&start, &opts(&free), &refs, &|_| {}).unwrap();
    eprintln!("calcium: {:?} in {} evaluations", r.values, r.evaluations);
    for (q, v) in free.iter().zip(&r.values) {
        let t = q.get(&truth);
        assert!(((v - t) / t).abs() < 0.01, "{}: {v} vs truth {t}", q.name());
    }
}

#[test]
fn a_predicted_trial_runs_down_at_its_own_time_and_takes_the_mean_per_trial_value() {
    use hillfit_inverse::plan::FitPlan;
    let fix = |c: u32| {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        root.join(format!("fixtures/synth/fit_dogfish_clean/dogfish_5_c{c}.csv")).display().to_string()
    };
    let text = format!(
        "[fit]\nfree = [\"k\"]\nrundown = true\nstarts = 1\nmax_iters = 5\n\
         \n[[trial]]\nfrequency = 5\ndata = {:?}\nrecorded_at = 100\n\
         \n[[trial]]\nfrequency = 5\ndata = {:?}\nrecorded_at = 700\n\
         \n[[predict]]\nfrequency = 5\ndata = {:?}\nrecorded_at = 1900\n",
        fix(1),
        fix(2),
        fix(3)
    );
    let plan = FitPlan::from_file(std::path::Path::new("fit.toml"), &text).unwrap();
    let hours: Vec<Option<f64>> = plan.extras.iter().map(|e| e.rundown_hours).collect();
    assert_eq!(hours, [Some(0.0), Some(600.0 / 3600.0)]);
    assert_eq!(plan.predicted_extras[0].rundown_hours, Some(0.5));
    let mut out = plan.run(&|_| {}).unwrap();
    // A fitted trial's parameters carry its own scale.
    let fitted = out[0].rundown.unwrap().value;
    let s = out[0].params_for("dogfish_5_c2").activation.act_scale;
    assert_eq!(s, (fitted * 600.0 / 3600.0).exp());
    assert_eq!(out[0].params_for("dogfish_5_c1").activation.act_scale, 1.0);
    let d = -0.8;
    out[0].rundown.as_mut().unwrap().value = d;
    let (pred, p) = &plan.predict(&out)[0];
    assert!((p.activation.act_scale - (d * 0.5f64).exp()).abs() < 1e-15, "{}", p.activation.act_scale);
    assert!(pred.per_trial_from.is_none());
}

#[test]
fn a_trial_may_have_its_own_value_of_a_shared_parameter_but_per_trial_names_are_not_shared() {
    use hillfit_inverse::plan::FitPlan;
    let fix = |c: u32| {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        root.join(format!("fixtures/synth/fit_dogfish_clean/dogfish_5_c{c}.csv")).display().to_string()
    };
    let text = |fit: &str| {
        format!(
            "[fit]\n{fit}\n\n[[trial]]\nfrequency = 5\ndata = {:?}\n\n[[trial]]\nfrequency = 5\ndata = {:?}\nown = [\"k\"]\n",
            fix(1),
            fix(2)
        )
    };
    let plan = FitPlan::from_file(std::path::Path::new("fit.toml"), &text("free = [\"k\", \"n\"]")).unwrap();
    let own: Vec<Vec<Param>> = plan.extras.iter().map(|e| e.per_trial.clone()).collect();
    assert_eq!(own, [vec![], vec![Param::K]]);
    let e = FitPlan::from_file(std::path::Path::new("fit.toml"), &text("free = [\"k\"]\nper_trial = [\"n\", \"k\"]"))
        .unwrap_err();
    let rule = matches!(&e, hillfit_inverse::plan::PlanError::Rule { message, .. }
        if message.contains("fit.per_trial: k is also free"));
    assert!(rule && e.is_input(), "{e}");
}

#[test]
fn a_trials_own_value_of_a_shared_parameter_is_as_certain_as_that_trial_alone_makes_it() {
    // Trial 1 has its own K; the shared K is trial 0's. Its column on trial 1 is zero, so
    // trial 1's own K has the SE a fit of trial 1 alone gives (not inflated by trial 0's).
    let ks = [0.25, 0.32];
    let trials: Vec<Trial> = (0..2)
        .map(|i| {
            let mut c = twitch();
            c.activation.k = ks[i];
            synth_trial(&c, 0.002, 60 + i as u64, &format!("t{i}"))
        })
        .collect();
    let refs: Vec<&Trial> = trials.iter().collect();
    let extras = [TrialExtra::default(), TrialExtra { rundown_hours: None, per_trial: vec![Param::K] }];
    let start = params(&twitch());
    let r = fit_with(&start, &opts(&[Param::K]), &refs, &extras, None, &|_| {}).unwrap();
    let alone = fit(&start, &opts(&[Param::K]), &refs[1..], &|_| {}).unwrap();
    let (own, own_se) = (r.extra_values[0], r.extra_se[0].unwrap());
    let ratio = own_se / alone.se[0].unwrap();
    eprintln!("own k {own} ± {own_se}, alone {:?} ± {:?}, shared {:?}", alone.values, alone.se, r.values);
    assert!((own - ks[1]).abs() <= 2.0 * own_se && (r.values[0] - ks[0]).abs() <= 2.0 * r.se[0].unwrap());
    // 0.995 here; counting trial 0 in the own column would make it 1.115.
    assert!((0.95..1.05).contains(&ratio), "own SE / alone SE = {ratio}");
}
