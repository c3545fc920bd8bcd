//! Sensitivities against an independent finer computation, and the design selection on
//! problems with a known optimum.

use hillfit_inverse::design::{Criterion, DesignPlan, Kind, select};
use hillfit_inverse::fit::Param;
use hillfit_inverse::sensitivity::{SensOptions, column_rel_diff, log_jacobian};
use nalgebra::DMatrix;

const PLAN: &str = r#"
[muscle]
vmax = 3.8
[activation]
tau1 = 0.035
tau2 = 0.1
k = 0.19
n = 2.8
[protocol]
frequency = 1.25
amplitude_pp = 0.12
stim_frequency = 22.0
cycles = 2
[design]
free = ["tau1", "tau2", "k", "n", "vmax"]
sigma = 0.01
sample_rate = 1000.0
n_trials = 2
isometric = ["twitch", "tetanus"]
tetanus_duration = 0.3
[design.grid]
frequency = [1.25, 5.0]
duty = [0.121, 0.4]
phase = [5.0, -20.0]
"#;

fn plan() -> DesignPlan {
    DesignPlan::parse(PLAN).unwrap()
}

#[test]
fn sensitivities_agree_with_a_finer_computation_on_loops_and_isometric_trials() {
    let plan = plan();
    assert_eq!(plan.n_candidates(), 10);
    let fine = SensOptions::reference();
    for i in [0, 7, 8, 9] {
        let c = plan.candidate(i);
        let (drive, times) = plan.drive(&c);
        let j = log_jacobian(&plan.prior, &plan.free, &drive, &times, &SensOptions::default()).unwrap();
        let r = log_jacobian(&plan.prior, &plan.free, &drive, &times, &fine).unwrap();
        // And Richardson on other steps at the finer tolerance.
        let plain = SensOptions { richardson: true, step: 3e-5, ..fine };
        let q = log_jacobian(&plan.prior, &plan.free, &drive, &times, &plain).unwrap();
        for (name, other) in [("central 6e-6 at rtol 1e-13", &r), ("richardson 3e-5 at rtol 1e-13", &q)] {
            let d = column_rel_diff(&j, other);
            for (k, e) in d.iter().enumerate() {
                assert!(
                    *e <= 1e-5,
                    "{} {:?} column {}: ‖ΔJ‖/‖J‖ = {e:e} vs {name}",
                    c.label(),
                    c.kind,
                    plan.free[k].name()
                );
            }
        }
        let norms: Vec<f64> = j.iter().map(|c| c.iter().map(|v| v * v).sum::<f64>().sqrt()).collect();
        assert!(norms.iter().all(|n| *n > 1e-6), "{} has a dead column: {norms:?}", c.label());
    }
    assert_eq!(plan.candidate(8).kind, Kind::Twitch);
    assert_eq!(plan.candidate(9).kind, Kind::Tetanus);
}

fn rank1(v: &[f64]) -> DMatrix<f64> {
    let x = DMatrix::from_column_slice(v.len(), 1, v);
    &x * x.transpose()
}

#[test]
fn greedy_then_exchange_finds_the_known_optimum() {
    // Greedy takes the longest vector (1, 1) first, then ties between the axes (earlier
    // wins); the D-optimal pair is the two axes, det = 1.35⁴, which exchange finds.
    let infos = vec![rank1(&[1.0, 1.0]), rank1(&[1.35, 0.0]), rank1(&[0.0, 1.35]), rank1(&[0.1, 0.1])];
    let s = select(&infos, 2, Criterion::D).unwrap();
    assert_eq!(s.greedy, vec![0, 1]);
    assert_eq!(s.chosen, vec![2, 1]);
    assert_eq!(s.swaps, 1);
    assert!((s.score.value - 4.0 * 1.35f64.ln()).abs() < 1e-6, "{:?}", s.score);
    // A: the axes also minimise tr I⁻¹ (2/1.35² against 1/1.35²·… for other pairs).
    let a = select(&infos, 2, Criterion::A).unwrap();
    let mut set = a.chosen.clone();
    set.sort();
    assert_eq!(set, vec![1, 2]);
    // Without replacement: asking for every candidate returns each once.
    let all = select(&infos, 4, Criterion::D).unwrap();
    let mut set = all.chosen.clone();
    set.sort();
    assert_eq!(set, vec![0, 1, 2, 3]);
    assert!(select(&infos, 5, Criterion::D).is_err());
    assert!(select(&infos, 0, Criterion::D).is_err());
}

#[test]
fn a_singular_design_first_gains_rank_and_ties_go_to_the_earlier_candidate() {
    // Three parameters; candidate 0 is large but rank 1 along e1, like candidate 1;
    // after it, the step must add a new direction (rank 2) even though a
    // same-direction candidate has more information.
    let infos = vec![
        rank1(&[10.0, 0.0, 0.0]),
        rank1(&[20.0, 0.0, 0.0]),
        rank1(&[0.0, 0.1, 0.0]),
        rank1(&[0.0, 0.1, 0.0]),
        rank1(&[0.0, 0.0, 0.2]),
    ];
    let s = select(&infos, 3, Criterion::D).unwrap();
    assert_eq!(s.greedy, vec![1, 4, 2], "rank first, then the earlier of two equal candidates");
    let mut set = s.chosen.clone();
    set.sort();
    assert_eq!(set, vec![1, 2, 4]);
}

#[test]
fn bad_design_files_are_refused_with_the_key() {
    for (from, to, key) in [
        ("n_trials = 2", "n_trials = 0", "n_trials"),
        ("n_trials = 2", "n_trials = 11", "n_trials"),
        ("sigma = 0.01", "sigma = -1.0", "sigma"),
        ("sample_rate = 1000.0", "sample_rate = 0.0", "sample_rate"),
        ("\"vmax\"]", "\"vmax\", \"bogus\"]", "bogus"),
        ("phase = [5.0, -20.0]", "phase = { from = -50.0, to = 50.0, steps = 100000000 }", "candidates"),
        ("duty = [0.121, 0.4]", "duty = [0.121, 1.4]", "duty"),
        ("isometric = [\"twitch\", \"tetanus\"]", "isometric = [\"twitch\", \"twitch\"]", "twice"),
    ] {
        let text = PLAN.replace(from, to);
        let e = DesignPlan::parse(&text).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains(key), "{to}: {e}");
    }
    assert_eq!(plan().criterion, Criterion::D, "the default criterion");
    assert!(DesignPlan::parse(&PLAN.replace("n_trials = 2", "n_trials = 2\ncriterion = \"E\"")).is_err());
    assert_eq!(plan().free[0], Param::Tau1);
}

#[test]
fn polish_reaches_the_nelder_mead_optimum_and_profiles_bracket_it() {
    use hillfit_inverse::fit::{FitOptions, Loss, fit};
    use hillfit_inverse::polish::{polish, profile};
    use rand::SeedableRng;
    let plan = DesignPlan::parse(&PLAN.replace("\"n\", \"vmax\"]", "\"n\"]")).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let trials: Vec<_> =
        [0u64, 9].iter().map(|&i| plan.synth_trial(&plan.candidate(i), &format!("t{i}"), &mut rng).unwrap()).collect();
    let refs: Vec<_> = trials.iter().collect();
    let free = plan.free.clone();
    let truth: Vec<f64> = free.iter().map(|q| q.get(&plan.prior)).collect();
    let opts = FitOptions { free: free.clone(), loss: Loss::Sse, starts: 1, seed: 1, max_iters: 4000, spread: 0.0 };
    let nm = fit(&plan.prior, &opts, &refs, &|_| {}).unwrap();
    // From a start 10 % off, the polish alone reaches Nelder–Mead's cost.
    let start: Vec<f64> = truth.iter().enumerate().map(|(i, v)| v * if i % 2 == 0 { 1.1 } else { 0.9 }).collect();
    let p = polish(&plan.prior, &free, &refs, &start, 50).unwrap();
    assert!(p.converged, "{p:?}");
    assert!(p.cost <= nm.cost * (1.0 + 1e-6), "polish {} vs Nelder–Mead {}", p.cost, nm.cost);
    for (a, b) in p.values.iter().zip(&nm.values) {
        assert!((a / b - 1.0).abs() < 1e-2, "{:?} vs {:?}", p.values, nm.values);
    }
    // Polishing the Nelder–Mead optimum never raises its cost.
    let again = polish(&plan.prior, &free, &refs, &nm.values, 50).unwrap();
    assert!(again.cost <= nm.cost);
    // Profiles of k and tau1: the interval holds the optimum and is about ±1.96 SE wide.
    let pr = profile(&plan.prior, &free, &refs, &p.values, &nm.se, &[Param::K, Param::Tau1], 9).unwrap();
    for (q, r) in [(2usize, &pr[0]), (0, &pr[1])] {
        let (lo, hi) = (r.lower.unwrap(), r.upper.unwrap());
        assert!(lo < p.values[q] && p.values[q] < hi, "{r:?}");
        let se = nm.se[q].unwrap();
        let ratio = (hi - lo) / (2.0 * 1.96 * se);
        assert!((0.5..2.0).contains(&ratio), "{}: profile width / GN width = {ratio}", r.parameter);
    }
}

/// Data whose gate delay (0) lies below the fitted range (1e-4 to 0.1 s): the polish
/// started on that bound holds the delay there (its step points out of the range) and
/// converges in the others, at or below Nelder–Mead's cost on the same range. Clamping
/// the whole step instead shortened every component with the one that was cut.
#[test]
fn a_polish_on_a_bound_holds_that_parameter_and_converges_in_the_others() {
    use hillfit_inverse::fit::{FitOptions, Loss, fit};
    use hillfit_inverse::polish::polish;
    use rand::SeedableRng;
    let text = PLAN.replace("\"n\", \"vmax\"]", "\"n\"]").replace("n = 2.8\n", "n = 2.8\ndelay = 0.0\n");
    let plan = DesignPlan::parse(&text).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let trials: Vec<_> =
        [0u64, 9].iter().map(|&i| plan.synth_trial(&plan.candidate(i), &format!("t{i}"), &mut rng).unwrap()).collect();
    let refs: Vec<_> = trials.iter().collect();
    let mut free = plan.free.clone();
    free.push(Param::Delay);
    let d = free.len() - 1;
    let (lo, _) = Param::Delay.bounds();
    let mut prior = plan.prior.clone();
    prior.activation.delay = lo;
    let opts = FitOptions { free: free.clone(), loss: Loss::Sse, starts: 1, seed: 1, max_iters: 4000, spread: 0.0 };
    let nm = fit(&prior, &opts, &refs, &|_| {}).unwrap();
    let truth: Vec<f64> = free.iter().map(|q| q.get(&prior)).collect();
    let start: Vec<f64> = truth
        .iter()
        .enumerate()
        .map(|(i, v)| if i == d { *v } else { v * if i % 2 == 0 { 1.1 } else { 0.9 } })
        .collect();
    let p = polish(&prior, &free, &refs, &start, 50).unwrap();
    assert!(p.converged, "{p:?}");
    assert!((p.values[d] / lo - 1.0).abs() < 1e-12, "the delay stays on its bound: {}", p.values[d]);
    assert!(p.cost <= nm.cost * (1.0 + 1e-6), "polish {} vs Nelder–Mead {}", p.cost, nm.cost);
}

/// A calcium-model design (MODEL.md §11.1–11.2) with the buffer and depletion on, two
/// work loops and isometric trains.
const CALCIUM: &str = r#"
[muscle]
vmax = 3.8
[activation]
model = "calcium"
tau_r = 0.002
tau_d = 0.02
k = 0.5
n = 3.0
rho = 2.0
tau_on = 0.05
release_use = 0.3
[protocol]
frequency = 5.0
amplitude_pp = 0.12
stim_frequency = 100.0
cycles = 2
[design]
free = ["tau_r", "tau_d", "k", "n", "rho", "tau_on", "release_use"]
sigma = 0.01
sample_rate = 1000.0
n_trials = 2
isometric = ["train:4", "twitch", "train:1"]
tetanus_duration = 0.1
[design.grid]
frequency = [5.0]
duty = [0.2, 0.3]
phase = [-10.0]
"#;

#[test]
fn trains_of_n_pulses_are_candidates_after_the_grid_in_listed_order() {
    let plan = DesignPlan::parse(CALCIUM).unwrap();
    assert_eq!(plan.n_candidates(), 5);
    let kinds: Vec<Kind> = (0..5).map(|i| plan.candidate(i).kind).collect();
    assert_eq!(kinds, [Kind::WorkLoop, Kind::WorkLoop, Kind::Train(4), Kind::Twitch, Kind::Train(1)]);
    assert_eq!(plan.candidate(2).label(), "train:4");
    // N pulses at the base stimulus frequency from the isometric onset; the record lasts
    // as the tetanus's does (MODEL.md §12: "train:N" records tetanus_duration).
    let (drive, times) = plan.drive(&plan.candidate(2));
    let pulses = &drive.trains[0].pulses;
    assert_eq!(pulses.len(), 4);
    assert!((pulses[3] - pulses[0] - 0.03).abs() < 1e-12, "{pulses:?}");
    let tetanus = DesignPlan::parse(&CALCIUM.replace("\"train:1\"]", "\"train:1\", \"tetanus\"]")).unwrap();
    let (_, t_tet) = tetanus.drive(&tetanus.candidate(5));
    assert_eq!(times, t_tet);
    // One pulse is the twitch's drive.
    let (one, _) = plan.drive(&plan.candidate(4));
    let (tw, _) = plan.drive(&plan.candidate(3));
    assert_eq!(one.trains[0].pulses, tw.trains[0].pulses);
    // Bad N and duplicates are refused naming the key.
    for (to, needle) in [
        ("\"train:0\"", "train:0"),
        ("\"train:1001\"", "1..=1000"),
        ("\"train:x\"", "train:x"),
        ("\"train:-2\"", "train:-2"),
        ("\"pulses:4\"", "\"train:N\""),
        ("\"train:4\", \"train:4\"", "\"train:4\" appears twice"),
        // 70 pulses at 100 Hz from 0.02 s end past the 0.62 s record.
        ("\"train:70\"", "after the 0.62 s record"),
    ] {
        let text = CALCIUM.replace("\"train:4\"", to);
        let e = DesignPlan::parse(&text).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains("design.isometric") && e.contains(needle), "{to}: {e}");
    }
    // A baseline may hold isometric trials (what a lab has already recorded).
    let with = |b: &str| format!("{CALCIUM}\n[[design.baseline]]\n{b}\n");
    let plan = DesignPlan::parse(&with("isometric = \"train:6\"")).unwrap();
    assert_eq!(plan.baseline[0].kind, Kind::Train(6));
    for (b, needle) in [
        ("isometric = \"train:6\"\nphase = 5.0", "isometric takes no frequency"),
        ("isometric = \"train:0\"", "design.baseline 1: isometric: \"train:0\""),
        ("frequency = 5.0\nduty = 0.2", "needs frequency, duty and phase"),
    ] {
        let e = DesignPlan::parse(&with(b)).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains("design.baseline 1") && e.contains(needle), "{b}: {e}");
    }
}

#[test]
fn one_sided_columns_agree_with_central_ones_and_a_prior_at_a_bound_is_designed_for() {
    use hillfit_inverse::sensitivity::{Stencil, log_jacobian_stencils, stencil};
    let plan = DesignPlan::parse(CALCIUM).unwrap();
    let opts = SensOptions::default();
    let k = plan.free.len();
    // At an interior point every column is central; forced one-sided either way, each
    // column agrees with it to MODEL.md §10's 1e-5.
    for i in [1, 2] {
        let c = plan.candidate(i);
        let (drive, times) = plan.drive(&c);
        let central = log_jacobian(&plan.prior, &plan.free, &drive, &times, &opts).unwrap();
        let same = log_jacobian_stencils(&plan.prior, &plan.free, &drive, &times, &opts, &vec![Stencil::Central; k]);
        assert_eq!(central, same.unwrap());
        for side in [Stencil::Forward, Stencil::Backward] {
            let j = log_jacobian_stencils(&plan.prior, &plan.free, &drive, &times, &opts, &vec![side; k]).unwrap();
            for (q, e) in plan.free.iter().zip(column_rel_diff(&j, &central)) {
                assert!(e <= 1e-5, "{} {side:?} {}: ‖ΔJ‖/‖J‖ = {e:e}", c.label(), q.name());
            }
        }
    }
    // rho = 0 and release_use = 0 (linear scale, at their lower bound): one-sided.
    let text = CALCIUM
        .replace("rho = 2.0", "rho = 0.0")
        .replace("release_use = 0.3", "release_use = 0.0")
        .replace(", \"tau_on\"", "");
    let plan = DesignPlan::parse(&text).unwrap();
    assert_eq!(stencil(Param::Rho, 0.0, opts.step), Some(Stencil::Forward));
    assert_eq!(stencil(Param::ReleaseUse, 0.99, opts.step), Some(Stencil::Backward));
    assert_eq!(stencil(Param::TauR, 0.1, opts.step), Some(Stencil::Backward), "a log-scale upper bound");
    assert_eq!(stencil(Param::Rho, 1.0, opts.step), Some(Stencil::Central));
    let c = plan.candidate(2);
    let (drive, times) = plan.drive(&c);
    let j = log_jacobian(&plan.prior, &plan.free, &drive, &times, &opts).unwrap();
    // Against plain forward differences on a tighter solve with another step.
    let fine = SensOptions::reference();
    let r = log_jacobian_stencils(&plan.prior, &plan.free, &drive, &times, &fine, &vec![Stencil::Forward; k - 1]);
    for (q, e) in plan.free.iter().zip(column_rel_diff(&j, &r.unwrap())) {
        assert!(e <= 1e-5, "{}: ‖ΔJ‖/‖J‖ = {e:e}", q.name());
    }
    // Both switches carry information at 0 (a release used up, a buffer that fills).
    for name in ["rho", "release_use"] {
        let col = &j[plan.free.iter().position(|q| q.name() == name).unwrap()];
        assert!(col.iter().map(|v| v * v).sum::<f64>().sqrt() > 1e-3, "{name}: {col:?}");
    }
    // And the whole design runs there.
    let out = hillfit_inverse::outputs::design(&plan, &opts, &|| {}, &|| false).unwrap();
    assert!(out.chosen_se.iter().all(|s| s.is_some_and(|v| v > 0.0)), "{:?}", out.chosen_se);
}
