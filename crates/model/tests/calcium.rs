//! The calcium model (MODEL.md §11) against the independent reference solve of
//! `reference.rs`, and Decision (f) of §7 as §11.3 reads it for this model.

use hillfit_model::params::{Config, GateModel, Method};
use hillfit_model::simulate_summary;

use crate::reference::{reference, reference_with_tie};
use crate::rel;

/// The calcium model on the bundled muscle and the default protocol (a 22 Hz train in
/// the first of two 1.25 Hz work-loop cycles), without buffer or depletion.
fn calcium() -> Config {
    let mut c = Config::default();
    c.activation.model = GateModel::Calcium;
    c
}

/// Heavy depletion and a weak, fast activator: after the first pulses `Act` stays under
/// `act_min`, isometric, so the stiff state sits on the tie while each release's short
/// transient of `Act` carries the heat.
fn depleted_isometric() -> Config {
    let mut c = calcium();
    (c.activation.release_use, c.activation.release_recovery) = (0.72, 1.55);
    (c.activation.k, c.activation.n, c.activation.tau_r, c.activation.tau_d) = (2.69, 2.8, 1e-4, 0.003);
    (c.protocol.amplitude_pp, c.protocol.frequency, c.protocol.duty) = (0.0, 0.3, 0.5437);
    c.protocol.cycles = 1;
    c
}

/// A workloopR-like tetanic train: 275 Hz, the slow buffer on, depletion on.
fn tetanic(amplitude_pp: f64) -> Config {
    let mut c = calcium();
    (c.activation.rho, c.activation.tau_on, c.activation.tau_off) = (4.0, 0.03, 0.5);
    (c.activation.release_use, c.activation.release_recovery) = (0.3, 0.2);
    (c.protocol.stim_frequency, c.protocol.duty, c.protocol.amplitude_pp) = (275.0, 0.2, amplitude_pp);
    c
}

/// The cases of [`the_calcium_model_matches_an_independent_tight_solve`].
fn cases() -> Vec<(&'static str, Config)> {
    let mut buffer_only = calcium();
    (buffer_only.activation.rho, buffer_only.activation.tau_on, buffer_only.activation.tau_off) = (8.0, 0.05, 2.0);
    buffer_only.protocol.stim_frequency = 100.0;
    buffer_only.protocol.duty = 0.3;
    buffer_only.protocol.stimulated_cycles = hillfit_model::params::StimulatedCycles::Keyword("all".into());
    let mut depletion_only = calcium();
    (depletion_only.activation.release_use, depletion_only.activation.release_recovery) = (0.5, 0.1);
    depletion_only.protocol.stim_frequency = 50.0;
    depletion_only.protocol.duty = 0.4;
    depletion_only.activation.act_scale = 0.8;
    let mut isometric = calcium();
    isometric.protocol.amplitude_pp = 0.0;
    vec![
        ("22 Hz work loop", calcium()),
        ("22 Hz isometric", isometric),
        ("100 Hz, buffer, every cycle", buffer_only),
        ("50 Hz, depletion, act_scale 0.8", depletion_only),
        ("275 Hz work loop, buffer and depletion", tetanic(0.12)),
        ("275 Hz isometric, buffer and depletion", tetanic(0.0)),
        ("22 Hz isometric, heavy depletion", depleted_isometric()),
    ]
}

/// MODEL.md §11.3: work, heat and peak force at the default tolerances within 1e-6 of
/// an independent tight solve (work and heat of the run's turnover `|W| + |H|`, peak
/// force of itself), per-cycle work likewise, for both integrators; `peak_act` is the
/// continuous maximum of `Act`. The heavily depleted isometric run is the one where a
/// solver step used to jump a release's whole transient of `Act` (2e-5 of the heat).
#[test]
fn the_calcium_model_matches_an_independent_tight_solve() {
    let mut all = cases();
    // The slow buffer of the workloopR fits (τ_on 0.05 s, τ_off 2 s) at 275 Hz: V_CE dips
    // across 0 and back inside single steps in the relaxation. Radau IIA lands on those
    // excursions (it checks its stages), Rodas5P too (it samples its dense output; judged
    // by the end state alone its heat was 6e-5 of the turnover off here).
    let mut slow = tetanic(0.12);
    (slow.activation.tau_on, slow.activation.tau_off, slow.activation.release_recovery) = (0.05, 2.0, 0.5);
    all.push(("275 Hz work loop, slow buffer", slow));
    for (name, cfg) in all {
        let r = reference(&cfg, 1e-11);
        let turnover = r.work.abs() + r.heat.abs();
        assert!(turnover > 1e-5 && r.peak_act > 0.0, "{name}: a visible run");
        for method in [Method::Radau5, Method::Rodas5p] {
            let c =
                Config { solver: hillfit_model::params::SolverOptions { method, ..cfg.solver.clone() }, ..cfg.clone() };
            let s = simulate_summary(&c).unwrap();
            let m = method.name();
            for (what, a, b, scale) in [
                ("work", s.work, r.work, turnover),
                ("heat", s.heat, r.heat, turnover),
                ("peak force", s.peak_force, r.peak_force, r.peak_force),
            ] {
                assert!((a - b).abs() <= 1e-6 * scale, "{name}, {m}: {what} {a} vs reference {b} (scale {scale:e})");
            }
            assert_eq!(s.cycles.len(), r.cycle_work.len(), "{name}: one work per cycle");
            for (i, (cy, b)) in s.cycles.iter().zip(&r.cycle_work).enumerate() {
                assert!((cy.work - b).abs() <= 1e-6 * turnover, "{name}, {m}: cycle {i} work {} vs {b}", cy.work);
            }
            assert!(rel(s.peak_act, r.peak_act) < 1e-9, "{name}, {m}: peak Act {} vs {}", s.peak_act, r.peak_act);
        }
    }
}

/// The reference itself: the tie's width (Decision f) and its tolerance move its heat
/// by far less than the contract, on the isometric runs where `P` sits on the tie.
#[test]
fn the_reference_does_not_depend_on_its_tie_or_tolerance() {
    for (name, cfg) in cases().into_iter().filter(|(_, c)| c.protocol.amplitude_pp == 0.0) {
        let a = reference(&cfg, 1e-11);
        let b = reference_with_tie(&cfg, 1e-10, 1e-8);
        let turnover = a.work.abs() + a.heat.abs();
        assert!((a.heat - b.heat).abs() < 1e-7 * turnover, "{name}: heat {} vs {}", a.heat, b.heat);
        assert!(rel(a.peak_force, b.peak_force) < 1e-8, "{name}: peak {} vs {}", a.peak_force, b.peak_force);
    }
}

/// Decision (f) of MODEL.md §7 with §11.3's reading for this model: in an isometric run
/// at the tie `V_CE = 0` the branch is shortening where `dc/dt > 0` and `Act > act_min`,
/// lengthening elsewhere. Two runs put the force on the tie: a slow activator driven onto
/// a saturating `Act` (rising, then falling, both with `Act ≈ 1`), and the heavily
/// depleted train whose late releases leave `Act` under `act_min` (rising or not).
#[test]
fn the_tie_at_zero_ce_velocity_follows_dc_dt() {
    use hillfit_model::energetics::{HeatInputs, HeatModel};
    use hillfit_model::force_velocity::ForceVelocity;
    use hillfit_model::ode::{self, Model, Sampling};
    use hillfit_model::see::See;
    use hillfit_model::simulate::protocol_drive;
    // A 50 Hz train of 2 s onto a slow activator (τ_r 0.1 s, τ_d 1 s) that saturates Act
    // (K = 0.01, n = 6): c rises through the whole train (q/τ_r ≈ 45–55 s⁻¹ against
    // c/τ_d ≤ 43 s⁻¹) while Act ≈ 1, and P relaxes onto it (at ~14 s⁻¹); after the train
    // c falls with Act still ≈ 1. Onset 1/0.3 s·0.55, first release 15 ms later.
    let mut slow = calcium();
    (slow.activation.tau_r, slow.activation.tau_d, slow.activation.k, slow.activation.n) = (0.1, 1.0, 0.01, 6.0);
    (slow.protocol.amplitude_pp, slow.protocol.frequency, slow.protocol.duty) = (0.0, 0.15, 0.3);
    slow.protocol.stim_frequency = 50.0;
    slow.protocol.cycles = 1;
    let first = 0.55 / 0.15 + 0.015;
    let depleted = depleted_isometric();
    // The corner's pulses: onset 0.55/0.3 s, every 1/22 s; the 30th is released at
    // 0.55/0.3 + 29/22 + 0.015 s.
    let late = 0.55 / 0.3 + 29.0 / 22.0 + 0.015;
    for (name, cfg, t, shortening) in [
        ("rising onto saturation", &slow, first + 1.8, true),
        ("falling from saturation", &slow, first + 2.6, false),
        ("rising under act_min", &depleted, late + 2e-4, false),
        ("falling under act_min", &depleted, late + 0.02, false),
    ] {
        let m = Model::from_config(cfg);
        let drive = protocol_drive(cfg);
        let dt = 1e-6;
        let ts = [t - dt, t, t + dt];
        let mut rows = vec![];
        ode::run(&m, &drive, &cfg.solver, Sampling::At(&ts), &mut |r| rows.push(*r)).unwrap();
        let r = rows[1];
        let rising = rows[2].a > rows[0].a;
        let act_min = cfg.muscle.act_min;
        assert_eq!(rising && r.act > act_min, shortening, "{name}: the case is as named (Act {:e})", r.act);
        let act_e = r.act.max(act_min);
        assert!(rel(r.force, act_e) < 1e-9, "{name}: on the tie, P = Act_e ({} vs {act_e})", r.force);
        let onset = drive.trains[0].onset;
        let heat = HeatModel::new(&cfg.muscle, &cfg.energetics);
        let inputs = HeatInputs {
            act: r.act,
            v_ce: r.v_ce,
            force: r.force,
            dforce: See::from_muscle(&cfg.muscle).stiffness(r.force) * (r.v_ce - r.v_mtu),
            labile_factor: HeatModel::labile_factor(Some(r.t - onset)),
        };
        let fv = ForceVelocity::from_muscle(&cfg.muscle);
        let (short, long) = (heat.rate_on(&fv, inputs, false), heat.rate_on(&fv, inputs, true));
        // V_CE and dP/dt are ~0 here: the branches differ by about hL.
        let h_l = heat.stable(r.act) * inputs.labile_factor;
        assert!((short - long).abs() > 0.5 * h_l && h_l > 0.0, "{name}: the branches must differ");
        let expect = if shortening { short } else { long };
        assert!((r.heat_rate - expect).abs() <= 1e-12 * expect, "{name}: heat rate {} vs {expect}", r.heat_rate);
    }
}

/// An isometric tetanus whose activation is near saturation (`K = 0.05`, `n = 6`): `Act`
/// ripples with every pulse by 1e-5 to 1e-7 of itself, so `V_CE` changes sign twice a
/// pulse (Decision f: it follows `d(Act_e·f_L)/dt`) by excursions far beyond the
/// tolerance but inside single steps, and the heat rate steps between the branches at
/// each. Radau IIA must land on them: when it ignored interior excursions under 2e-5 its
/// heat was 3.7e-3 (L&W's twitch gate) and 6e-4 (calcium) off the independent reference,
/// and tightening the tolerances did not help. (Rodas5P, which sees only its order-4
/// dense output, is 6e-5 and 8e-6 off here at the default tolerances and converges as
/// they tighten.)
#[test]
fn a_saturated_isometric_tetanus_lands_on_its_ripple() {
    let lw = {
        let mut c = Config::default();
        (c.activation.k, c.activation.n) = (0.05, 6.0);
        c
    };
    let ca = {
        let mut c = calcium();
        (c.activation.k, c.activation.n, c.activation.tau_r, c.activation.tau_d) = (0.05, 6.0, 0.0122, 0.0167);
        c
    };
    for (name, mut cfg) in [("twitch gate", lw), ("calcium", ca)] {
        (cfg.protocol.amplitude_pp, cfg.protocol.frequency, cfg.protocol.duty) = (0.0, 0.3, 0.872);
        cfg.protocol.cycles = 1;
        let r = reference(&cfg, 1e-11);
        let s = simulate_summary(&cfg).unwrap();
        assert!(r.heat > 0.5, "{name}: a 2.9 s tetanus");
        assert!((s.heat - r.heat).abs() <= 1e-6 * r.heat, "{name}: heat {} vs reference {}", s.heat, r.heat);
        assert!(rel(s.peak_force, r.peak_force) < 1e-6, "{name}: peak {} vs {}", s.peak_force, r.peak_force);
    }
}
