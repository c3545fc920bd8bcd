//! MODEL.md §8 on noise-free forward traces: the estimator must return the model's own
//! activation and energy.

use hillfit_data::Measured;
use hillfit_inverse::estimate;
use hillfit_inverse::{EstimateOptions, SeeExtension};
use hillfit_model::ode::{self, Sampling, TraceRow};
use hillfit_model::params::{Config, GateModel};
use hillfit_model::simulate::protocol_drive;
use hillfit_model::{Model, simulate_summary};

pub struct Case {
    name: String,
    cfg: Config,
}

pub fn cases() -> Vec<Case> {
    let mut out = vec![];
    for (f, k, n) in [(0.71, 0.16, 2.2), (1.25, 0.19, 2.8), (5.0, 0.25, 6.0)] {
        for (duty, phase) in [(0.15, 0.0), (0.3, -10.0), (0.5, 10.0)] {
            for model in [GateModel::Twitch, GateModel::Block] {
                let mut cfg = Config::default();
                cfg.protocol.frequency = f;
                cfg.protocol.duty = duty;
                cfg.protocol.phase = phase;
                cfg.activation.k = k;
                cfg.activation.n = n;
                cfg.activation.model = model;
                out.push(Case { name: format!("{f} Hz duty {duty} phase {phase} {model:?}"), cfg });
            }
        }
    }
    out
}

/// A forward trace sampled every `dt`, as the estimator would read it.
fn sampled(cfg: &Config, dt: f64) -> (Vec<TraceRow>, Measured) {
    let model = Model::from_config(cfg);
    let drive = protocol_drive(cfg);
    let mut rows = vec![];
    ode::run(&model, &drive, &cfg.solver, Sampling::Every(dt), &mut |r| rows.push(*r)).unwrap();
    let m = Measured {
        time_s: rows.iter().map(|r| r.t).collect(),
        length_l0: rows.iter().map(|r| r.l_mtu).collect(),
        // The measured force: with a passive element, F = P + P_PE (MODEL.md §9.2).
        force_p0: rows.iter().map(|r| r.total_force).collect(),
        pulses: drive.trains.iter().flat_map(|t| t.pulses.clone()).collect(),
        trains: drive.trains.clone(),
    };
    (rows, m)
}

struct Errors {
    /// |ΔAct| where the force exceeds 0.02 P0, sorted.
    act: Vec<f64>,
    p95: f64,
    max: f64,
    work: f64,
    energy: f64,
}

fn p95(sorted: &[f64]) -> f64 {
    sorted.get((sorted.len() * 95) / 100).copied().unwrap_or(0.0)
}

fn errors(cfg: &Config, dt: f64, see: SeeExtension) -> Errors {
    let (rows, m) = sampled(cfg, dt);
    let model = Model::from_config(cfg);
    let opts = EstimateOptions { see_extension: see, ..Default::default() };
    let (est, sum) = estimate(&model, &m, &opts).unwrap();
    let mut e: Vec<f64> =
        rows.iter().zip(&est).filter(|(r, _)| r.force > 0.02).map(|(r, s)| (r.act - s.act).abs()).collect();
    e.sort_by(f64::total_cmp);
    let truth = simulate_summary(cfg).unwrap();
    Errors {
        p95: p95(&e),
        max: e.last().copied().unwrap_or(0.0),
        act: e,
        work: ((sum.work - truth.work) / truth.work).abs(),
        energy: ((sum.energy - truth.energy) / truth.energy).abs(),
    }
}

#[test]
fn estimator_returns_the_models_activation_and_energy() {
    // 18 conditions: 3 frequencies × 3 (duty, phase) × 2 gate models, sampled at 2 kHz.
    let mut pooled = vec![];
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    for c in cases() {
        let e = errors(&c.cfg, 0.0005, SeeExtension::Exact);
        eprintln!(
            "{:40} n {:5} p95 {:.2e} max {:.2e} work {:.2e} energy {:.2e}",
            c.name,
            e.act.len(),
            e.p95,
            e.max,
            e.work,
            e.energy
        );
        worst = (worst.0.max(e.max), worst.1.max(e.work), worst.2.max(e.energy));
        // A weak single twitch at 5 Hz exceeds 0.02 P0 for only ~27 samples, a few of
        // them in the 1.6 ms stiff relaxation after the gate closes: too few for a
        // per-trace percentile, so it counts in the pooled one only.
        if e.act.len() >= 100 {
            assert!(e.p95 <= 1e-3, "{}: Act p95 error {:e}", c.name, e.p95);
        }
        assert!(e.work < 5e-3 && e.energy < 5e-3, "{}: work {:e}, energy {:e}", c.name, e.work, e.energy);
        pooled.extend(e.act);
    }
    pooled.sort_by(f64::total_cmp);
    let p = p95(&pooled);
    eprintln!(
        "pooled over {} samples: p95 {:.2e}; worst max {:.2e} work {:.2e} energy {:.2e}",
        pooled.len(),
        p,
        worst.0,
        worst.1,
        worst.2
    );
    assert!(p <= 1e-3, "pooled p95 {p:e}");
}

#[test]
fn estimator_errors_shrink_with_finer_sampling() {
    // Act errors shrink in every condition; energy errors, already ~1e-5 to 1e-4,
    // shrink over the set (individual ones sit at the level of the kinks' leftovers).
    let (mut e_coarse, mut e_fine) = (0.0, 0.0);
    for c in cases() {
        let coarse = errors(&c.cfg, 0.001, SeeExtension::Exact);
        let fine = errors(&c.cfg, 0.00025, SeeExtension::Exact);
        eprintln!(
            "{:40} p95 {:.2e} -> {:.2e}, energy {:.2e} -> {:.2e}",
            c.name, coarse.p95, fine.p95, coarse.energy, fine.energy
        );
        assert!(fine.p95 < coarse.p95, "{}", c.name);
        e_coarse += coarse.energy;
        e_fine += fine.energy;
    }
    assert!(e_fine < e_coarse, "summed energy error {e_fine:e} (0.25 ms) vs {e_coarse:e} (1 ms)");
}

#[test]
fn secant_extension_shows_how_far_lw_eq12_is_off() {
    let (mut exact_all, mut secant_all) = (vec![], vec![]);
    let mut worst_energy = 0.0f64;
    for c in cases() {
        let exact = errors(&c.cfg, 0.0005, SeeExtension::Exact);
        let secant = errors(&c.cfg, 0.0005, SeeExtension::Secant);
        eprintln!(
            "{:40} secant p95 {:.2e} max {:.2e} energy {:.2e} (exact: {:.2e}, {:.2e}, {:.2e})",
            c.name, secant.p95, secant.max, secant.energy, exact.p95, exact.max, exact.energy
        );
        worst_energy = worst_energy.max(secant.energy);
        exact_all.extend(exact.act);
        secant_all.extend(secant.act);
    }
    exact_all.sort_by(f64::total_cmp);
    secant_all.sort_by(f64::total_cmp);
    let (pe, ps) = (p95(&exact_all), p95(&secant_all));
    eprintln!("pooled p95: secant {ps:.2e}, exact {pe:.2e}; secant worst energy error {worst_energy:.2e}");
    assert!(ps > 10.0 * pe, "L&W's secant SEE extension should be visibly off: {ps:e} vs {pe:e}");
}

/// MODEL.md §9.2: with a passive element the estimator subtracts `P_PE` from the
/// measured force `F = P + P_PE` before §8, and returns the model's `Act`, energy and
/// passive work.
#[test]
fn estimator_subtracts_the_passive_force() {
    use hillfit_model::params::Passive;
    for c in cases().into_iter().step_by(3) {
        let mut cfg = c.cfg.clone();
        cfg.passive = Some(Passive { k_pe: 0.05, s_pe: 10.0, l_slack: -0.03, c_pe: 0.02 });
        let e = errors(&cfg, 0.0005, SeeExtension::Exact);
        if e.act.len() >= 100 {
            assert!(e.p95 <= 1e-3, "{}: Act p95 error {:e}", c.name, e.p95);
        }
        assert!(e.work < 5e-3 && e.energy < 5e-3, "{}: work {:e}, energy {:e}", c.name, e.work, e.energy);
        let (_, m) = sampled(&cfg, 0.0005);
        let (rows, sum) = estimate(&Model::from_config(&cfg), &m, &EstimateOptions::default()).unwrap();
        let truth = simulate_summary(&cfg).unwrap();
        let (pw, tw) = (sum.passive.map(|p| p.passive_work).unwrap(), sum.passive.map(|p| p.total_work).unwrap());
        // Trapezoid rule at 2 kHz: ~(ω·dt)²/12 relative.
        let e = (pw - truth.passive.map(|p| p.passive_work).unwrap()).abs()
            / truth.passive.map(|p| p.passive_work).unwrap().abs();
        assert!(e < 1e-4, "{}: passive work {e:e}", c.name);
        assert!(
            (tw - truth.passive.map(|p| p.total_work).unwrap()).abs()
                < 5e-3 * truth.passive.map(|p| p.total_work).unwrap().abs(),
            "{}",
            c.name
        );
        assert!(rows.iter().any(|r| r.passive_force > 0.01));
    }
}

/// MODEL.md §9.1 and §9.3 on forward traces: the estimator divides by `f_L` and
/// returns the model's `Act` (with §9.3 the velocity-dependent one) and energy.
#[test]
fn estimator_round_trips_with_force_length_and_velocity_dependent_k() {
    use hillfit_model::params::ForceLength;
    for (what, fl, kv) in [("force-length", Some(-0.1), 0.0), ("k_velocity", None, 2.0), ("both", Some(0.15), 1.0)] {
        for c in cases().into_iter().step_by(3) {
            let mut cfg = c.cfg.clone();
            if let Some(off) = fl {
                cfg.muscle.force_length = ForceLength::Gaussian;
                cfg.muscle.lce_offset = off;
            }
            cfg.activation.k_velocity = kv;
            let e = errors(&cfg, 0.0005, SeeExtension::Exact);
            eprintln!(
                "{what} {:40} n {} p95 {:.2e} work {:.2e} energy {:.2e}",
                c.name,
                e.act.len(),
                e.p95,
                e.work,
                e.energy
            );
            if e.act.len() >= 100 {
                assert!(e.p95 <= 1e-3, "{what} {}: Act p95 error {:e}", c.name, e.p95);
            }
            // A twitch that kv nearly suppresses (5 Hz, peak force 0.003 P0, E = 1.5e-4
            // P0·L0) spends much of its heat with Act under act_min, which the force does
            // not show (MODEL.md §3): there the error is ~2e-6 P0·L0, 1.4 % of E.
            let energy = simulate_summary(&cfg).unwrap().energy.abs();
            assert!(e.work < 5e-3, "{what} {}: work {:e}", c.name, e.work);
            assert!(
                e.energy < 5e-3 || e.energy * energy < 5e-6,
                "{what} {}: energy {:e} of {energy:e}",
                c.name,
                e.energy
            );
        }
    }
}
