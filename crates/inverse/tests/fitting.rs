//! Fitting on synthetic traces of the dogfish rows of L&W Table 1.

use std::time::Instant;

use hillfit_data::Measured;
use hillfit_inverse::fit::{FitOptions, Loss, ModelParams, Param, Trial, fit, trial_cost};
use hillfit_model::Model;
use hillfit_model::ode::{self, Sampling};
use hillfit_model::params::Config;
use hillfit_model::simulate::protocol_drive;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A dogfish row of Table 1 at `freq` with a (duty, phase) condition.
pub fn dogfish(freq: f64, duty: f64, phase: f64) -> Config {
    let (k, n) = match freq {
        f if f < 1.0 => (0.16, 2.2),
        f if f < 2.0 => (0.19, 2.8),
        _ => (0.25, 6.0),
    };
    let mut c = Config::default();
    c.protocol.frequency = freq;
    c.protocol.duty = duty;
    c.protocol.phase = phase;
    c.activation.k = k;
    c.activation.n = n;
    c
}

/// The three (duty, phase) conditions per frequency.
pub const CONDITIONS: [(f64, f64); 3] = [(0.121, 5.0), (0.25, -5.0), (0.4, 0.0)];

/// A measured-looking trial as `hillfit synth` makes it: pulses on the sample grid,
/// sampled every 0.5 ms, Gaussian force noise of SD `noise` P0.
pub fn synth_trial(cfg: &Config, noise: f64, seed: u64, name: &str) -> Trial {
    let dt = cfg.output.dt;
    let mut drive = protocol_drive(cfg);
    for tr in &mut drive.trains {
        for p in &mut tr.pulses {
            *p = (*p / dt - 1e-9).ceil() * dt;
        }
        tr.onset = tr.pulses[0];
    }
    let model = Model::from_config(cfg);
    let mut rows = vec![];
    ode::run(&model, &drive, &cfg.solver, Sampling::Every(dt), &mut |r| rows.push(*r)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = Normal::new(0.0, noise.max(1e-300)).unwrap();
    let m = Measured {
        time_s: rows.iter().map(|r| r.t).collect(),
        length_l0: rows.iter().map(|r| r.l_mtu).collect(),
        force_p0: rows
            .iter()
            .map(|r| r.total_force + if noise > 0.0 { normal.sample(&mut rng) } else { 0.0 })
            .collect(),
        pulses: drive.trains.iter().flat_map(|t| t.pulses.clone()).collect(),
        trains: drive.trains,
    };
    Trial::new(name, &format!("{}", cfg.protocol.frequency), cfg.protocol.frequency, &m).unwrap()
}

pub fn params(cfg: &Config) -> ModelParams {
    ModelParams::of(cfg)
}

const FREE: [Param; 4] = [Param::Tau1, Param::Tau2, Param::K, Param::N];

/// Truth perturbed by ±30 % (alternating signs).
fn start_from(truth: &ModelParams) -> ModelParams {
    let mut p = truth.clone();
    for (i, q) in FREE.iter().enumerate() {
        let f = if i % 2 == 0 { 1.3 } else { 0.7 };
        q.set(&mut p, q.get(truth) * f);
    }
    p
}

fn opts(starts: usize) -> FitOptions {
    FitOptions { free: FREE.to_vec(), loss: Loss::Sse, starts, seed: 1, max_iters: 3000, spread: 0.3 }
}

#[test]
fn noise_free_traces_give_back_the_truth() {
    let truth_cfg = dogfish(1.25, 0.121, 5.0);
    let trials: Vec<Trial> = CONDITIONS
        .iter()
        .enumerate()
        .map(|(i, &(d, ph))| synth_trial(&dogfish(1.25, d, ph), 0.0, 0, &format!("c{i}")))
        .collect();
    let refs: Vec<&Trial> = trials.iter().collect();
    let truth = params(&truth_cfg);
    let t0 = Instant::now();
    let r = fit(&start_from(&truth), &opts(2), &refs, &|_| {}).unwrap();
    eprintln!("fit in {:?}: {:?} evals {} converged {}", t0.elapsed(), r.values, r.evaluations, r.converged);
    for (q, v) in FREE.iter().zip(&r.values) {
        let t = q.get(&truth);
        assert!(((v - t) / t).abs() < 1e-3, "{}: {v} vs truth {t}", q.name());
    }
    assert!(r.converged);
    assert!(r.cost < 1e-8, "cost {}", r.cost);
}

#[test]
fn noisy_traces_reach_the_least_squares_optimum_within_their_errors() {
    let truth_cfg = dogfish(1.25, 0.121, 5.0);
    let trials: Vec<Trial> = CONDITIONS
        .iter()
        .enumerate()
        .map(|(i, &(d, ph))| synth_trial(&dogfish(1.25, d, ph), 0.01, 10 + i as u64, &format!("c{i}")))
        .collect();
    let refs: Vec<&Trial> = trials.iter().collect();
    let truth = params(&truth_cfg);
    let r = fit(&start_from(&truth), &opts(2), &refs, &|_| {}).unwrap();
    let at_truth: f64 = refs.iter().map(|t| trial_cost(&truth, t, Loss::Sse)).sum();
    eprintln!("noisy: {:?} ± {:?}; cost {} vs truth {at_truth}; corr(k, n) {:?}", r.values, r.se, r.cost, r.corr_k_n);
    assert!(r.cost <= at_truth, "fitted cost {} above the cost at the truth {at_truth}", r.cost);
    for ((q, v), se) in FREE.iter().zip(&r.values).zip(&r.se) {
        let t = q.get(&truth);
        let se = se.expect("a standard error");
        assert!((v - t).abs() <= 3.0 * se, "{}: {v} ± {se} vs truth {t}", q.name());
    }
    // Noise of SD 0.01 P0: the residual RMS is the noise.
    assert!((r.rmse - 0.01).abs() < 1e-3, "rmse {}", r.rmse);
    assert!(r.corr_k_n.is_some_and(|c| c.abs() <= 1.0));
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let trials = [synth_trial(&dogfish(5.0, 0.25, -5.0), 0.01, 3, "t")];
    let refs: Vec<&Trial> = trials.iter().collect();
    let start = start_from(&params(&dogfish(5.0, 0.25, -5.0)));
    let o = FitOptions { max_iters: 400, ..opts(3) };
    let run = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| fit(&start, &o, &refs, &|_| {}).unwrap())
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.values, b.values);
    assert_eq!(a.cost, b.cost);
    assert_eq!(a.evaluations, b.evaluations);
    assert_eq!(
        a.starts.iter().map(|s| s.cost).collect::<Vec<_>>(),
        b.starts.iter().map(|s| s.cost).collect::<Vec<_>>()
    );
}

#[test]
fn failed_solves_cost_a_penalty_and_short_budgets_report_not_converged() {
    let trials = [synth_trial(&dogfish(5.0, 0.25, -5.0), 0.0, 0, "t")];
    let mut broken = params(&dogfish(5.0, 0.25, -5.0));
    broken.muscle.s_l = f64::NAN;
    assert_eq!(trial_cost(&broken, &trials[0], Loss::Sse), hillfit_inverse::fit::PENALTY);
    // A start outside the bounds is refused with its name.
    let mut out = params(&dogfish(5.0, 0.25, -5.0));
    out.activation.n = 100.0;
    let refs: Vec<&Trial> = trials.iter().collect();
    let e = fit(&out, &opts(1), &refs, &|_| {}).unwrap_err();
    assert!(e.to_string().contains('n'), "{e}");
    // Five iterations cannot converge, and say so.
    let r =
        fit(&start_from(&params(&dogfish(5.0, 0.25, -5.0))), &FitOptions { max_iters: 5, ..opts(1) }, &refs, &|_| {})
            .unwrap();
    assert!(!r.converged);
}

/// MODEL.md §9.5: the passive element's constants are fitted like the activation's, on
/// their own scales (`k_pe` linearly, `s_pe` in log space), from the measured total force.
#[test]
fn passive_element_constants_come_back_from_noise_free_traces() {
    let mut truth = dogfish(1.25, 0.25, -5.0);
    truth.passive = Some(hillfit_model::params::Passive { k_pe: 0.05, s_pe: 12.0, l_slack: -0.04, c_pe: 0.02 });
    let trials: Vec<Trial> = [(0.25, -5.0), (0.121, 5.0)]
        .iter()
        .enumerate()
        .map(|(i, &(d, ph))| {
            let mut c = truth.clone();
            (c.protocol.duty, c.protocol.phase) = (d, ph);
            synth_trial(&c, 0.0, 0, &format!("c{i}"))
        })
        .collect();
    let refs: Vec<&Trial> = trials.iter().collect();
    let free = vec![Param::KPe, Param::SPe, Param::CPe, Param::K];
    let exact = params(&truth);
    let mut start = exact.clone();
    for (q, f) in free.iter().zip([1.4, 0.8, 1.3, 1.15]) {
        q.set(&mut start, q.get(&exact) * f);
    }
    let o = FitOptions { free: free.clone(), loss: Loss::Sse, starts: 1, seed: 3, max_iters: 3000, spread: 0.0 };
    let r = fit(&start, &o, &refs, &|_| {}).unwrap();
    for (q, v) in free.iter().zip(&r.values) {
        let t = q.get(&exact);
        assert!(((v - t) / t).abs() < 1e-2, "{}: {v} vs truth {t}", q.name());
    }
    assert!(r.se.iter().all(Option::is_some), "every passive constant is pinned: {:?}", r.se);
}

/// MODEL.md §9.5: a parameter the data cannot pin gets no SE (`identifiable = false` in
/// fit.json) while the others keep theirs: the passive element's viscosity on an
/// isometric trace, where the MTU never moves.
#[test]
fn a_parameter_the_data_cannot_pin_gets_no_standard_error() {
    let mut c = dogfish(1.25, 0.25, -5.0);
    c.protocol.amplitude_pp = 0.0;
    c.passive = Some(hillfit_model::params::Passive { k_pe: 0.05, s_pe: 12.0, l_slack: -0.04, c_pe: 0.02 });
    let trial = synth_trial(&c, 0.002, 5, "isometric");
    let free = vec![Param::K, Param::CPe];
    let o = FitOptions { free: free.clone(), loss: Loss::Sse, starts: 1, seed: 1, max_iters: 400, spread: 0.0 };
    let r = fit(&params(&c), &o, &[&trial], &|_| {}).unwrap();
    assert!(r.se[0].is_some(), "K is pinned by the twitch: {:?}", r.se);
    assert!(r.se[1].is_none(), "c_pe does nothing without motion: {:?}", r.se);
}
