//! The extensions of MODEL.md §9: closed forms, bookkeeping, and "off is unchanged".

use hillfit_model::ode::{self, Drive, Model, Sampling, TraceRow};
use hillfit_model::params::{Config, Passive};
use hillfit_model::simulate::protocol_drive;
use hillfit_model::{simulate, simulate_summary};

use crate::{bundled, rel};

fn with_passive(name: &str, p: Passive) -> Config {
    let mut c = bundled(name);
    c.passive = Some(p);
    c
}

/// §9.2: the element is outside the ODE, so the active results do not move at all.
#[test]
fn a_passive_element_leaves_the_active_results_bit_for_bit() {
    for name in ["dogfish_1.25", "mouse_3"] {
        let off = simulate_summary(&bundled(name)).unwrap();
        let on = simulate_summary(&with_passive(name, Passive { k_pe: 0.05, s_pe: 10.0, l_slack: -0.02, c_pe: 0.01 }))
            .unwrap();
        assert_eq!(
            (off.work, off.heat, off.peak_force, off.efficiency),
            (on.work, on.heat, on.peak_force, on.efficiency)
        );
        assert_eq!(
            (
                off.passive.map(|p| p.passive_work),
                off.passive.map(|p| p.total_work),
                off.passive.and_then(|p| p.passive_heat),
                off.total_power
            ),
            (None, None, None, None)
        );
        assert!(
            on.passive.map(|p| p.passive_work).is_some()
                && on.passive.map(|p| p.total_work).is_some()
                && on.passive.and_then(|p| p.passive_heat).is_some()
        );
    }
}

/// At constant length the passive force is `k_pe·(exp(s_pe·(L − l_slack)) − 1)` in every
/// row, `F = P + P_PE`, and the element does no work and dissipates nothing.
#[test]
fn passive_force_at_constant_length_is_the_closed_form() {
    let pe = Passive { k_pe: 0.03, s_pe: 12.0, l_slack: -0.04, c_pe: 0.5 };
    let mut cfg = with_passive("dogfish_1.25", pe.clone());
    cfg.protocol.amplitude_pp = 0.0;
    let mut rows: Vec<TraceRow> = vec![];
    let s = simulate(&cfg, true, &mut |r| rows.push(*r)).unwrap();
    let expect = 0.03 * ((12.0f64 * 0.04).exp() - 1.0);
    for r in &rows {
        assert!((r.passive_force - expect).abs() < 1e-15, "{} vs {expect}", r.passive_force);
        assert_eq!(r.total_force, r.force + r.passive_force);
    }
    assert_eq!((s.passive.map(|p| p.passive_work), s.passive.and_then(|p| p.passive_heat)), (Some(0.0), Some(0.0)));
    // Below slack: no elastic force.
    let mut slack = cfg.clone();
    slack.passive = Some(Passive { l_slack: 0.01, ..pe });
    let mut rows: Vec<TraceRow> = vec![];
    simulate(&slack, true, &mut |r| rows.push(*r)).unwrap();
    assert!(rows.iter().all(|r| r.passive_force == 0.0 && r.total_force == r.force));
}

/// `total_work = work + passive_work`, per run and per cycle; over whole cycles the
/// elastic part returns what it stored, so `passive_work = −passive_heat`, and
/// `passive_heat = ∫c_pe·V_MTU² dt = c_pe·(Aω/2)²·T/2` per cycle of the sinusoid.
#[test]
fn passive_bookkeeping_matches_the_sinusoid() {
    let pe = Passive { k_pe: 0.04, s_pe: 15.0, l_slack: 0.01, c_pe: 0.02 };
    for name in ["dogfish_1.25", "mouse_3", "dogfish_5"] {
        let cfg = with_passive(name, pe.clone());
        let s = simulate_summary(&cfg).unwrap();
        let p = &cfg.protocol;
        let w = std::f64::consts::TAU * p.frequency;
        let per_cycle = 0.02 * (0.5 * p.amplitude_pp * w).powi(2) / p.frequency / 2.0;
        let (pw, ph, tw) = (
            s.passive.map(|p| p.passive_work).unwrap(),
            s.passive.and_then(|p| p.passive_heat).unwrap(),
            s.passive.map(|p| p.total_work).unwrap(),
        );
        assert_eq!(tw, s.work + pw);
        assert!(rel(ph, per_cycle * p.cycles as f64) < 1e-12, "{name}: heat {ph} vs {}", per_cycle * p.cycles as f64);
        assert!((pw + ph).abs() < 1e-12 * ph, "{name}: the elastic part returns its energy: {pw} vs {ph}");
        let n_stim = p.stimulated_cycles.indices(p.cycles).len() as f64;
        assert!(rel(s.total_power.unwrap(), tw * p.frequency / n_stim) < 1e-14);
        for c in &s.cycles {
            assert_eq!(c.passive.map(|p| p.total_work).unwrap(), c.work + c.passive.map(|p| p.passive_work).unwrap());
            assert!(rel(c.passive.and_then(|p| p.passive_heat).unwrap(), per_cycle) < 1e-12);
        }
    }
}

/// Within a cycle the elastic part's work is the potential difference, checked against
/// a quadrature of `P_PE·V_MTU` over half a cycle (lengthening: the element is stretched
/// past slack and absorbs work).
#[test]
fn passive_work_over_part_of_a_cycle_is_the_integral_of_force_times_velocity() {
    use hillfit_model::protocol::{LengthInput, Sinusoid};
    use hillfit_model::quad::simpson;
    let pe = Passive { k_pe: 0.04, s_pe: 15.0, l_slack: 0.01, c_pe: 0.02 };
    let len = Sinusoid { amplitude_pp: 0.12, frequency: 1.25 };
    let half = 0.4;
    let tot = pe.totals(&len, 0.0, half);
    // The slack crossing splits the integrand's kink off.
    let t_slack = (-(0.01f64) / 0.06).acos() / (std::f64::consts::TAU * 1.25);
    let f = |t: f64| pe.force(len.length(t), len.velocity(t)) * len.velocity(t);
    let q = simpson(f, 0.0, t_slack, 1e-15) + simpson(f, t_slack, half, 1e-15);
    assert!((tot.work - q).abs() < 1e-13, "{} vs {q}", tot.work);
    assert!(tot.work < 0.0);
    // With a general drive (a part cycle) too.
    let cfg = with_passive("dogfish_1.25", pe.clone());
    let model = Model::from_config(&cfg);
    let drive = Drive { t_end: half, boundaries: vec![], ..protocol_drive(&cfg) };
    let out = ode::run(&model, &drive, &cfg.solver, Sampling::None, &mut |_| {}).unwrap();
    assert!((out.passive.unwrap().work - q).abs() < 1e-13);
}

#[test]
fn passive_keys_are_validated_and_baseline_is_refused_with_them() {
    use hillfit_model::ConfigError;
    let c = hillfit_config::parse("[passive]\n").unwrap();
    assert_eq!(c.passive, Some(Passive::default()));
    assert_eq!(hillfit_config::parse("").unwrap().passive, None);
    for (text, key) in [
        ("[passive]\nk_pe = -1", "passive.k_pe"),
        ("[passive]\ns_pe = 0", "passive.s_pe"),
        ("[passive]\nl_slack = 2", "passive.l_slack"),
        ("[passive]\nc_pe = -0.1", "passive.c_pe"),
        ("[passive]\n[data]\nforce_offset = \"baseline\"", "data.force_offset"),
    ] {
        let e = hillfit_config::parse(text).unwrap_err();
        assert!(matches!(&e, ConfigError::Invalid { key: k, .. } if k == key), "{text}: {e}");
    }
    assert!(hillfit_config::parse("[data]\nforce_offset = \"baseline\"").is_ok());
    assert!(hillfit_config::parse("[passive]\nk_pe = 0.1\n[data]\nforce_offset = 0.2").is_ok());
}

fn with_fl(mut c: Config, offset: f64) -> Config {
    c.muscle.force_length = hillfit_model::params::ForceLength::Gaussian;
    c.muscle.lce_offset = offset;
    c
}

/// §9.1 on an isometric tetanus plateau (`V_CE → 0`): the force is `f_L(l_CE)` times the
/// force without force–length (`Act`), with `l_CE = 1 + lce_offset − x(P)` at the mean
/// length, the fixed point `P = Act·f_L(1 + lce_offset − x(P))`.
#[test]
fn force_length_scales_the_isometric_tetanus_force() {
    use hillfit_model::see::See;
    let mut base = bundled("fig2_block");
    base.protocol.amplitude_pp = 0.0;
    (base.protocol.frequency, base.protocol.duty) = (0.25, 0.45);
    let t = 3.7;
    let row = |c: &Config| {
        let mut rows = vec![];
        ode::run(&Model::from_config(c), &protocol_drive(c), &c.solver, Sampling::At(&[t]), &mut |r| rows.push(*r))
            .unwrap();
        rows[0]
    };
    let plain = row(&base);
    assert!(rel(plain.force, plain.act) < 1e-9, "plateau without f_L: P = Act");
    let see = See::from_muscle(&base.muscle);
    for offset in [0.3, -0.25, 0.0] {
        let c = with_fl(base.clone(), offset);
        let r = row(&c);
        // The closed form, by bisection: P = Act·f_L(1 + offset − x(P)).
        let fl = |p: f64| (-(offset - see.extension(p)).powi(2) / 0.45).exp();
        let (mut lo, mut hi) = (0.0, plain.act);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid - plain.act * fl(mid) > 0.0 { hi = mid } else { lo = mid }
        }
        let expect = 0.5 * (lo + hi);
        assert_eq!(r.act, plain.act, "Act does not depend on length");
        assert!(rel(r.force, expect) < 1e-8, "offset {offset}: P = {} vs f_L·Act = {expect}", r.force);
        assert!((r.l_ce - (1.0 + offset - see.extension(r.force))).abs() < 1e-15);
        assert!(rel(r.force, plain.force * fl(r.force)) < 1e-8);
        if offset != 0.0 {
            assert!(r.force < 0.9 * plain.force, "the length offset must matter: {} vs {}", r.force, plain.force);
        }
    }
}

/// Work loops and isometric runs with §9.1 and §9.3 against the independent reference
/// (force as the state, the `Act`–`V_CE` fixed point bisected at every evaluation).
#[test]
fn extensions_match_an_independent_tight_solve() {
    use crate::reference::reference;
    for name in ["dogfish_1.25", "dogfish_5"] {
        for (what, fl, kv) in [("force-length", Some(-0.1), 0.0), ("k_velocity", None, 2.0), ("both", Some(0.15), 1.0)]
        {
            for amplitude in [None, Some(0.0)] {
                let mut c = bundled(name);
                if let Some(off) = fl {
                    c = with_fl(c, off);
                }
                c.activation.k_velocity = kv;
                if let Some(a) = amplitude {
                    c.protocol.amplitude_pp = a;
                }
                let s = simulate_summary(&c).unwrap();
                let r = reference(&c, 1e-11);
                let turnover = r.work.abs() + r.heat.abs();
                for (q, a, b) in [("work", s.work, r.work), ("heat", s.heat, r.heat)] {
                    let e = (a - b).abs() / turnover;
                    assert!(e < 2e-7, "{name} {what} amplitude {amplitude:?}: {q} {a} vs {b}: {e:e}");
                }
                let e = rel(s.peak_force, r.peak_force);
                assert!(e < 2e-7, "{name} {what}: peak {} vs {}: {e:e}", s.peak_force, r.peak_force);
            }
        }
    }
}

/// §9.3 slows shortening muscle's activation: less force while shortening, less work.
#[test]
fn velocity_dependent_k_lowers_work_while_shortening() {
    let base = simulate_summary(&bundled("dogfish_1.25")).unwrap();
    let mut c = bundled("dogfish_1.25");
    let mut last = base.work;
    for kv in [0.5, 2.0, 8.0] {
        c.activation.k_velocity = kv;
        let s = simulate_summary(&c).unwrap();
        assert!(s.work < last, "kv {kv}: work {} vs {last}", s.work);
        last = s.work;
    }
}

#[test]
fn extension_keys_are_validated() {
    use hillfit_model::ConfigError;
    let c = hillfit_config::parse(
        "[muscle]\nforce_length = \"gaussian\"\nfl_gamma = 0.3\nlce_offset = -0.1\n[activation]\nk_velocity = 1.5",
    )
    .unwrap();
    assert_eq!(c.muscle.force_length, hillfit_model::params::ForceLength::Gaussian);
    assert_eq!((c.muscle.fl_gamma, c.muscle.lce_offset, c.activation.k_velocity), (0.3, -0.1, 1.5));
    assert!(hillfit_config::parse("[muscle]\nforce_length = \"linear\"").is_err());
    for (text, key) in [
        ("[muscle]\nfl_gamma = 0", "muscle.fl_gamma"),
        ("[muscle]\nlce_offset = 1.5", "muscle.lce_offset"),
        ("[activation]\nk_velocity = -1", "activation.k_velocity"),
    ] {
        let e = hillfit_config::parse(text).unwrap_err();
        assert!(matches!(&e, ConfigError::Invalid { key: k, .. } if k == key), "{text}: {e}");
    }
}
