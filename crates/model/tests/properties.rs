//! Property tests (seeded): random configs never panic the parser; random parameters
//! across their documented ranges give finite, physical outputs.

use hillfit_model::params::{Config, GateModel, StimulatedCycles, Thermoelastic};
use hillfit_model::{TraceRow, simulate};
use proptest::prelude::*;
use proptest::test_runner::{Config as PtConfig, RngSeed};

fn seeded(cases: u32) -> PtConfig {
    PtConfig { cases, rng_seed: RngSeed::Fixed(20051), ..PtConfig::default() }
}

const KEYS: [&str; 13] = [
    "[muscle]\nvmax = ",
    "[muscle]\ns_h = ",
    "[muscle]\nx0 = ",
    "[activation]\ntau1 = ",
    "[activation]\nn = ",
    "[protocol]\nduty = ",
    "[protocol]\nphase = ",
    "[protocol]\ncycles = ",
    "[protocol]\nstimulated_cycles = ",
    "[solver]\nrtol = ",
    "[output]\ndt = ",
    "[energetics]\nlengthening_adds_labile = ",
    "[energetics]\nthermoelastic = ",
];

proptest! {
    #![proptest_config(seeded(256))]

    #[test]
    fn arbitrary_text_never_panics_the_config_parser(text in "\\PC{0,200}") {
        let _ = hillfit_config::parse(&text);
    }

    #[test]
    fn mutated_configs_are_accepted_or_rejected_cleanly(key in 0..KEYS.len(), value in "[-+0-9.eE\\[\\]\"a-z, ]{0,12}") {
        let text = format!("{}{}\n", KEYS[key], value);
        if let Ok(cfg) = hillfit_config::parse(&text) {
            prop_assert!(cfg.validate().is_ok());
        }
    }
}

fn physical_config() -> impl Strategy<Value = Config> {
    (
        (0.5f64..20.0, 1.0f64..10.0, 5.0f64..50.0, 1.0f64..3.0, 0.0f64..0.5),
        (0.005f64..0.3, 0.005f64..0.3, 0.05f64..0.8, 0.5f64..8.0, any::<bool>()),
        (0.3f64..8.0, 0.0f64..0.3, -50.0f64..50.0, 0.02f64..1.0, 5.0f64..100.0),
        (1u32..4, any::<bool>(), any::<bool>()),
    )
        .prop_map(
            |((vmax, g, s_l, ratio, x0), (tau1, tau2, k, n, block), (f, amp, phase, duty, fs), (cycles, all, opt))| {
                let mut c = Config::default();
                (c.muscle.vmax, c.muscle.g, c.muscle.s_l, c.muscle.s_h, c.muscle.x0) = (vmax, g, s_l, s_l * ratio, x0);
                (c.activation.tau1, c.activation.tau2, c.activation.k, c.activation.n) = (tau1, tau2, k, n);
                c.activation.model = if block { GateModel::Block } else { GateModel::Twitch };
                (c.protocol.frequency, c.protocol.amplitude_pp, c.protocol.phase, c.protocol.duty) =
                    (f, amp, phase, duty);
                c.protocol.stim_frequency = fs;
                c.protocol.cycles = cycles;
                if all {
                    c.protocol.stimulated_cycles = StimulatedCycles::Keyword("all".into());
                }
                c.energetics.lengthening_adds_labile = opt;
                if opt {
                    c.energetics.thermoelastic = Thermoelastic::Shortening;
                }
                c.output.dt = 0.002 / f;
                c
            },
        )
}

proptest! {
    #![proptest_config(seeded(48))]

    #[test]
    fn random_physical_parameters_give_finite_physical_results(cfg in physical_config()) {
        prop_assert!(cfg.validate().is_ok());
        let mut rows: Vec<TraceRow> = Vec::new();
        let s = simulate(&cfg, true, &mut |r| rows.push(*r)).expect("a solve within the documented ranges");
        for v in [s.work, s.heat, s.energy, s.power.unwrap(), s.peak_force] {
            prop_assert!(v.is_finite());
        }
        prop_assert_eq!(s.energy, s.work + s.heat);
        if let Some(e) = s.efficiency {
            prop_assert!(e.is_finite() && e <= 1.0, "efficiency {}", e);
        }
        prop_assert!(s.peak_force >= 0.0 && s.peak_force < cfg.muscle.ecc_force_max + 0.5);
        for r in &rows {
            prop_assert!((0.0..=1.0).contains(&r.act), "Act {} at {}", r.act, r.t);
            prop_assert!(r.force >= 0.0, "force {} at {}", r.force, r.t);
            prop_assert_eq!(r.energy, r.work + r.heat);
            prop_assert!(r.work.is_finite() && r.heat_rate.is_finite() && r.v_ce.is_finite());
        }
    }
}

/// Protocols across their ranges, with the bundled muscle and one of the Table 1
/// activations: the default tolerances agree with a tight solve to the 1e-6 of the
/// contract (heat and work relative to the run's total energy
/// turnover, `|W| + |H|`, since either may nearly vanish; heat is negative when a run ends
/// while force still rises, by the thermoelastic term).
fn protocol_config() -> impl Strategy<Value = Config> {
    (0.3f64..8.0, 0.0f64..0.2, -50.0f64..50.0, 0.02f64..1.0, 0usize..4, 1u32..4, any::<bool>(), any::<bool>()).prop_map(
        |(f, amp, phase, duty, row, cycles, all, block)| {
            let mut c = Config::default();
            (c.activation.k, c.activation.n) = [(0.16, 2.2), (0.19, 2.8), (0.25, 6.0), (0.22, 2.69)][row];
            c.activation.model = if block { GateModel::Block } else { GateModel::Twitch };
            (c.protocol.frequency, c.protocol.amplitude_pp, c.protocol.phase, c.protocol.duty) = (f, amp, phase, duty);
            c.protocol.cycles = cycles;
            if all {
                c.protocol.stimulated_cycles = StimulatedCycles::Keyword("all".into());
            }
            c
        },
    )
}

/// The extensions of MODEL.md §9 drawn on top (each on in about half the cases):
/// force–length with an offset and width, velocity-dependent `K`, a passive element.
/// Neither the slack kink of the passive element (outside the ODE, exact closed form)
/// nor the `max(V_CE, 0)` of `K_eff` (at the landed level `V_CE = 0`) needs an event;
/// the `act_min` kink that §9.3 moves into a piece is not landed on, and this test is
/// the evidence that the contract holds without.
fn with_extensions() -> impl Strategy<Value = Config> {
    (
        protocol_config(),
        (any::<bool>(), -0.3f64..0.3, 0.2f64..1.0),
        (any::<bool>(), 0.0f64..5.0),
        (any::<bool>(), 0.0f64..0.2, 1.0f64..30.0, -0.1f64..0.1, 0.0f64..0.1),
    )
        .prop_map(|(mut c, (fl, off, gamma), (kv_on, kv), (pe, k_pe, s_pe, l_slack, c_pe))| {
            if fl {
                c.muscle.force_length = hillfit_model::params::ForceLength::Gaussian;
                (c.muscle.lce_offset, c.muscle.fl_gamma) = (off, gamma);
            }
            if kv_on {
                c.activation.k_velocity = kv;
            }
            if pe {
                c.passive = Some(hillfit_model::params::Passive { k_pe, s_pe, l_slack, c_pe });
            }
            c
        })
}

proptest! {
    #![proptest_config(seeded(200))]

    #[test]
    fn default_tolerances_meet_the_contract_on_random_protocols(cfg in with_extensions()) {
        use hillfit_model::params::Method;
        use hillfit_model::simulate_summary;
        // Both integrators run under the same controller (landings on V_CE = 0 and on a
        // slack SEE, branch holding, the hold on the floor), so both meet the contract.
        let mut c = cfg.clone();
        c.solver.method = Method::Radau5;
        let radau = simulate_summary(&c).expect("default tolerances, radau5");
        c.solver.method = Method::Rodas5p;
        let rodas = simulate_summary(&c).expect("default tolerances, rodas5p");
        c.solver.method = Method::Radau5;
        // With §9.3 the act_min kink inside a piece is not landed on; at rtol = 1e-12 the
        // step can collapse on it (seen with force–length and kv together), so those
        // cases are checked against rtol = 1e-11 (where they converge to ~1e-12).
        let kv = c.activation.k_velocity > 0.0;
        c.solver.rtol = if kv { 1e-11 } else { 1e-12 };
        c.solver.atol = if kv { 1e-13 } else { 1e-14 };
        let r = simulate_summary(&c).unwrap_or_else(|e| panic!("tight tolerances: {e:?} {:?} {:?} {} {} kv {}", c.protocol, c.muscle.force_length, c.muscle.lce_offset, c.muscle.fl_gamma, c.activation.k_velocity));
        let turnover = r.work.abs() + r.heat.abs();
        for (method, s) in [("radau5", &radau), ("rodas5p", &rodas)] {
            for (what, a, b, scale) in [
                ("work", s.work, r.work, turnover),
                ("heat", s.heat, r.heat, turnover),
                ("peak force", s.peak_force, r.peak_force, r.peak_force),
            ] {
                prop_assert!(
                    // Peak forces near act_min (a twitch that §9.3 nearly suppresses) meet
                    // the solver's absolute tolerance (atol = 1e-10 P0) instead, and so do
                    // work and heat of runs whose turnover is so small (below ~1e-4 P0·L0)
                    // that 1e-6 of it lies below the absolute tolerance each step holds
                    // those quadratures to (seen: Rodas5P's heat 1.6e-10 off in a run of
                    // turnover 1.8e-5; Radau IIA's 2.6e-11 in one of 1.8e-5).
                    (a - b).abs() <= 1e-6 * scale + if what == "peak force" { 10.0 } else { 2.0 } * cfg.solver.atol,
                    "{method}: {what} {a} vs {b} (scale {scale}, {:?} {:?} {:?} kv {})",
                    c.protocol, c.muscle.force_length, c.muscle.lce_offset, c.activation.k_velocity
                );
            }
            // The passive element's totals do not depend on the solve.
            prop_assert_eq!(s.passive.map(|p| p.passive_work), r.passive.map(|p| p.passive_work));
        }
    }
}

/// The calcium model (MODEL.md §11) on random protocols, with the buffer, depletion and
/// the §9 extensions drawn (each on in about half the cases).
fn calcium_config() -> impl Strategy<Value = Config> {
    (
        with_extensions(),
        (1e-4f64..0.02, 0.003f64..0.2, 0.05f64..3.0),
        (any::<bool>(), 0.0f64..20.0, 0.005f64..1.0, 0.05f64..5.0),
        (any::<bool>(), 0.0f64..0.8, 0.01f64..2.0),
        (100.0f64..300.0, 0.3f64..1.5),
    )
        .prop_map(|(mut c, (tau_r, tau_d, k), (buffer, rho, tau_on, tau_off), (dep, u, rec), (fs, scale))| {
            c.activation.model = GateModel::Calcium;
            (c.activation.tau_r, c.activation.tau_d, c.activation.k) = (tau_r, tau_d, k);
            if buffer {
                (c.activation.rho, c.activation.tau_on, c.activation.tau_off) = (rho, tau_on, tau_off);
            }
            if dep {
                (c.activation.release_use, c.activation.release_recovery) = (u, rec);
            }
            // Half the cases at a tetanic rate (the workloopR trains), with a rundown scale.
            if buffer {
                c.protocol.stim_frequency = fs;
                c.activation.act_scale = scale;
            }
            c
        })
}

proptest! {
    #![proptest_config(seeded(64))]

    #[test]
    fn the_calcium_model_meets_the_contract_on_random_protocols(cfg in calcium_config()) {
        use hillfit_model::params::Method;
        use hillfit_model::simulate_summary;
        let mut c = cfg.clone();
        let mut runs = Vec::new();
        for m in [Method::Radau5, Method::Rodas5p] {
            c.solver.method = m;
            runs.push((m.name(), simulate_summary(&c).expect("default tolerances")));
        }
        c.solver.method = Method::Radau5;
        let kv = c.activation.k_velocity > 0.0;
        c.solver.rtol = if kv { 1e-11 } else { 1e-12 };
        c.solver.atol = if kv { 1e-13 } else { 1e-14 };
        let r = simulate_summary(&c).expect("tight tolerances");
        let turnover = r.work.abs() + r.heat.abs();
        prop_assert!(r.peak_act.is_finite() && r.peak_act >= 0.0);
        for (method, s) in &runs {
            // As in the test above, runs of small turnover meet the absolute tolerance
            // instead. A weak activation (K up to 3) crosses act_min at every pulse, and each
            // crossing starts a piece whose steps are held to atol: Rodas5P's heat is seen
            // 2.7e-10 off in runs of turnover 2e-5 (Radau IIA's stays under 1e-10).
            let quadrature = if *method == "rodas5p" { 4.0 } else { 2.0 };
            for (what, a, b, scale) in [
                ("work", s.work, r.work, turnover),
                ("heat", s.heat, r.heat, turnover),
                ("peak force", s.peak_force, r.peak_force, r.peak_force),
            ] {
                prop_assert!(
                    (a - b).abs() <= 1e-6 * scale + if what == "peak force" { 10.0 } else { quadrature } * cfg.solver.atol,
                    "{method}: {what} {a} vs {b} (scale {scale}, {:?} {:?})", c.activation, c.protocol
                );
            }
            // Act is a function of time alone without §9.3: the same peak to rounding.
            if !kv {
                prop_assert!((s.peak_act - r.peak_act).abs() <= 1e-12, "{} vs {}", s.peak_act, r.peak_act);
            }
        }
    }
}
