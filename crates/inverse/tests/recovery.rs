//! The recovery study in small: muscle properties, activation and passive constants come back
//! from synthetic trials of a muscle with the force–length and passive elements on. The
//! full 8-parameter study (twitch, tetanus, three loops at 2 kHz) is
//! `scripts/recovery-8.sh`; its figures are in the guide (docs/guide/src/fitting.md).

use std::time::Instant;

use hillfit_inverse::fit::{FitOptions, Loss, Param, Trial, fit, trial_cost};
use hillfit_model::params::{Config, ForceLength, Passive};

use crate::fitting::{params, synth_trial};

/// Dogfish with the Gaussian force–length curve and a passive element whose slack length
/// lies below the mean, so the isometric trials carry passive force too.
fn truth(frequency: f64, amplitude_pp: f64, duty: f64, cycles: u32) -> Config {
    let mut c = Config::default();
    c.muscle.force_length = ForceLength::Gaussian;
    c.passive = Some(Passive { k_pe: 0.1, s_pe: 20.0, l_slack: -0.02, c_pe: 0.0 });
    c.protocol.frequency = frequency;
    c.protocol.amplitude_pp = amplitude_pp;
    c.protocol.duty = duty;
    c.protocol.phase = 0.0;
    c.protocol.cycles = cycles;
    c
}

/// A 0.6 s isometric twitch and a 5 Hz work loop (two cycles, the first stimulated).
fn trials(noise: f64) -> Vec<Trial> {
    vec![
        synth_trial(&truth(1.6667, 0.0, 0.02, 1), noise, 21, "twitch"),
        synth_trial(&truth(5.0, 0.12, 0.25, 2), noise, 22, "loop"),
    ]
}

const FREE: [Param; 6] = [Param::Vmax, Param::Tau1, Param::Tau2, Param::K, Param::KPe, Param::SPe];

fn start() -> hillfit_inverse::fit::ModelParams {
    let mut p = params(&truth(5.0, 0.12, 0.25, 2));
    for (q, f) in FREE.iter().zip([0.8, 1.25, 0.8, 1.2, 1.3, 0.8]) {
        let v = q.get(&p) * f;
        q.set(&mut p, v);
    }
    p
}

fn opts() -> FitOptions {
    FitOptions { free: FREE.to_vec(), loss: Loss::Sse, starts: 1, seed: 1, max_iters: 4000, spread: 0.0 }
}

#[test]
fn muscle_activation_and_passive_constants_come_back_within_1_percent() {
    let trials = trials(0.0);
    let refs: Vec<&Trial> = trials.iter().collect();
    let exact = params(&truth(5.0, 0.12, 0.25, 2));
    let t0 = Instant::now();
    let r = fit(&start(), &opts(), &refs, &|_| {}).unwrap();
    eprintln!("recovery: {:?} in {:?}, {} evaluations", r.values, t0.elapsed(), r.evaluations);
    for (q, v) in FREE.iter().zip(&r.values) {
        let t = q.get(&exact);
        assert!(((v - t) / t).abs() < 0.01, "{}: {v} vs truth {t}", q.name());
    }
    assert!(r.converged && r.at_bounds.is_empty());
}

#[test]
fn with_force_noise_every_value_is_within_3_se_and_the_cost_at_most_the_truths() {
    let trials = trials(0.005);
    let refs: Vec<&Trial> = trials.iter().collect();
    let exact = params(&truth(5.0, 0.12, 0.25, 2));
    let r = fit(&start(), &opts(), &refs, &|_| {}).unwrap();
    let at_truth: f64 = refs.iter().map(|t| trial_cost(&exact, t, Loss::Sse)).sum();
    eprintln!("noisy recovery: {:?} ± {:?}; cost {} vs truth {at_truth}", r.values, r.se, r.cost);
    assert!(r.cost <= at_truth, "cost {} above the truth's {at_truth}", r.cost);
    for ((q, v), se) in FREE.iter().zip(&r.values).zip(&r.se) {
        let (t, se) = (q.get(&exact), se.expect("every parameter is pinned"));
        assert!((v - t).abs() <= 3.0 * se, "{}: {v} ± {se} vs truth {t}", q.name());
    }
    let corr = r.corr.expect("a correlation matrix");
    assert_eq!(corr.len(), FREE.len());
    assert!(corr.iter().flatten().all(|c| c.abs() <= 1.0 + 1e-9));
}

/// MODEL.md §9.5: with force recorded in N (`p0_ref`), `p0` is a fittable force scale;
/// the residuals are in units of `p0_ref`.
#[test]
fn p0_is_fitted_from_force_in_newtons() {
    let true_p0 = 60.0;
    let mut trials = trials(0.0);
    // The recording in N, normalised with a wrong p0 of 50 N.
    for t in &mut trials {
        t.force_p0.iter_mut().for_each(|f| *f *= true_p0 / 50.0);
        t.p0_ref = Some(50.0);
    }
    let refs: Vec<&Trial> = trials.iter().collect();
    let mut p = params(&truth(5.0, 0.12, 0.25, 2));
    p.muscle.p0 = 50.0;
    p.activation.k *= 1.2;
    let free = vec![Param::P0, Param::K];
    let o = FitOptions { free: free.clone(), max_iters: 2000, ..opts() };
    let r = fit(&p, &o, &refs, &|_| {}).unwrap();
    assert!((r.values[0] / true_p0 - 1.0).abs() < 1e-3, "p0 {}", r.values[0]);
    assert!((r.values[1] / 0.19 - 1.0).abs() < 1e-3, "k {}", r.values[1]);
    assert!(r.se[0].is_some(), "p0 is pinned: {:?}", r.se);
}
