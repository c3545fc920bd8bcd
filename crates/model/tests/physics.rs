//! Physics of whole runs: closed forms, an independent reference solver, conservation.

use hillfit_model::ode::{self, Drive, Model, Sampling, TraceRow};
use hillfit_model::params::{Config, GateModel, Protocol, StimulatedCycles};
use hillfit_model::protocol::Sinusoid;
use hillfit_model::see::See;
use hillfit_model::simulate::protocol_drive;
use hillfit_model::{simulate, simulate_summary};

use crate::reference::reference;
use crate::{bundled, rel};

fn model(cfg: &Config) -> Model {
    Model::new(cfg.muscle.clone(), cfg.activation.clone(), cfg.energetics.clone())
}

#[test]
fn unstimulated_isometric_muscle_rests_at_the_regularised_force() {
    // No length change, no pulse in the run: V_MTU = 0, so P settles where V_CE = 0,
    // p = 1, i.e. P = act_min. No work; with Act = 0 the only heat is thermoelastic,
    // −0.014·ΔP, because V_CE ≥ 0 all along (p rises from 0 to 1).
    let cfg = Config { protocol: Protocol { amplitude_pp: 0.0, ..Default::default() }, ..Default::default() };
    let drive = Drive { trains: vec![], ..protocol_drive(&cfg) };
    let out = ode::run(&model(&cfg), &drive, &cfg.solver, Sampling::None, &mut |_| {}).unwrap();
    assert!(rel(out.final_force, cfg.muscle.act_min) < 1e-9, "P = {}", out.final_force);
    assert_eq!(out.work, 0.0);
    assert!((out.heat + 0.014 * out.final_force).abs() < 1e-11, "H = {}", out.heat);
}

#[test]
fn isometric_twitch_matches_an_independent_tight_solve() {
    let mut cfg = bundled("dogfish_1.25");
    cfg.protocol.amplitude_pp = 0.0;
    let s = simulate_summary(&cfg).unwrap();
    let r = reference(&cfg, 1e-11);
    assert!(s.work.abs() < 1e-15 && r.work.abs() < 1e-15, "isometric: no work");
    // Isometric relaxation ends with V_CE → 0⁻ as Act falls below act_min, and the heat
    // rate jumps by hL at V_CE = 0 (§7): the reference picks the branch from the sign
    // of each evaluation, so rounding decides it in that tail, and it differs by ~6e-6
    // from hillfit, which keeps the lengthening branch there (README, limits).
    assert!(rel(s.heat, r.heat) < 1e-4, "heat {} vs {}", s.heat, r.heat);
    assert!(rel(s.peak_force, r.peak_force) < 1e-7, "peak {} vs {}", s.peak_force, r.peak_force);
    // A twitch of three pulses at 22 Hz reaches a substantial fraction of P0.
    assert!(s.peak_force > 0.2 && s.peak_force < 1.0, "peak {}", s.peak_force);
}

#[test]
fn work_loops_match_an_independent_tight_solve() {
    for (name, option) in [("dogfish_1.25", false), ("dogfish_1.25", true), ("fig2_block", false), ("dogfish_5", false)]
    {
        let mut cfg = bundled(name);
        cfg.energetics.lengthening_adds_labile_thermoelastic = option;
        let s = simulate_summary(&cfg).unwrap();
        let r = reference(&cfg, 1e-11);
        for (what, a, b) in [("work", s.work, r.work), ("heat", s.heat, r.heat), ("peak", s.peak_force, r.peak_force)] {
            assert!(rel(a, b) < 2e-7, "{name} (option {option}): {what} {a} vs reference {b}");
        }
        for (c, (a, b)) in s.cycles.iter().zip(&r.cycle_work).enumerate() {
            assert!((a.work - b).abs() < 1e-8 * s.work.abs().max(1e-3), "{name}: cycle {c} work {} vs {b}", a.work);
        }
    }
}

#[test]
fn option_c_adds_heat_while_lengthening() {
    let cfg = bundled("dogfish_1.25");
    let mut with = cfg.clone();
    with.energetics.lengthening_adds_labile_thermoelastic = true;
    let (a, b) = (simulate_summary(&cfg).unwrap(), simulate_summary(&with).unwrap());
    assert!(rel(a.work, b.work) < 1e-9, "the option changes heat, not mechanics");
    assert!(b.heat != a.heat);
}

#[test]
fn elastic_energy_is_stored_and_returned() {
    // W_CE − W = ∫P·(V_CE − V_MTU) dt = ∫P dx = U(P_end): what the CE did and did not
    // pass to the MTU is exactly the elastic energy left in the SEE.
    for name in ["dogfish_1.25", "fig2_block", "mouse_3"] {
        let mut cfg = bundled(name);
        cfg.solver.rtol = 1e-10;
        let out = ode::run(&model(&cfg), &protocol_drive(&cfg), &cfg.solver, Sampling::None, &mut |_| {}).unwrap();
        let u = See::from_muscle(&cfg.muscle).elastic_energy(out.final_force);
        let gap = out.ce_work - out.work - u;
        // W_CE is a diagnostic outside the error control: allow its quadrature error.
        assert!(gap.abs() < 1e-8 * out.ce_work.abs() + 1e-10, "{name}: W_CE − W − U = {gap:e}");
    }
    // Part way through a loaded run the SEE holds energy, and returns it later.
    let mut cfg = bundled("dogfish_1.25");
    cfg.protocol.cycles = 1;
    let p = &cfg.protocol;
    let drive = Drive { t_end: 0.5 / p.frequency + 0.12, ..protocol_drive(&cfg) };
    let out = ode::run(&model(&cfg), &drive, &cfg.solver, Sampling::None, &mut |_| {}).unwrap();
    let u = See::from_muscle(&cfg.muscle).elastic_energy(out.final_force);
    assert!(out.final_force > 0.2 && u > 1e-3, "loaded mid-run: P = {}, U = {u}", out.final_force);
    assert!((out.ce_work - out.work - u).abs() < 1e-9);
}

#[test]
fn trace_is_consistent_with_the_summary_and_the_definitions() {
    let cfg = bundled("dogfish_1.25");
    let mut rows: Vec<TraceRow> = vec![];
    let s = simulate(&cfg, true, &mut |r| rows.push(*r)).unwrap();
    let n = (cfg.protocol.cycles as f64 / cfg.protocol.frequency / cfg.output.dt).round() as usize;
    assert_eq!(rows.len(), n + 1, "samples from 0 to the end inclusive");
    assert_eq!(rows[0].t, 0.0);
    assert!((rows[n].t - 1.6).abs() < 1e-12);
    let last = rows[n];
    assert!((last.work - s.work).abs() < 1e-14 && (last.heat - s.heat).abs() < 1e-14);
    let see = See::from_muscle(&cfg.muscle);
    let len = Sinusoid { amplitude_pp: 0.12, frequency: 1.25 };
    use hillfit_model::protocol::LengthInput;
    let mut max_force = 0.0f64;
    for r in &rows {
        assert_eq!(r.energy, r.work + r.heat);
        assert!((r.x_see - see.extension(r.force)).abs() < 1e-15);
        assert!((r.l_ce - (r.l_mtu - r.x_see)).abs() < 1e-15);
        assert!((r.l_mtu - len.length(r.t)).abs() < 1e-15);
        assert!((r.work_rate - r.force * r.v_mtu).abs() < 1e-15);
        assert!((0.0..=1.0).contains(&r.act) && r.force >= 0.0);
        max_force = max_force.max(r.force);
    }
    assert!(max_force <= s.peak_force && max_force > 0.99 * s.peak_force);
    // The summary does not depend on taking a trace.
    assert_eq!(simulate_summary(&cfg).unwrap().work, s.work);
    // Trace work agrees with a trapezoid integral of its own work rate.
    let trap: f64 = rows.windows(2).map(|w| 0.5 * (w[0].work_rate + w[1].work_rate) * (w[1].t - w[0].t)).sum();
    assert!(rel(trap, s.work) < 1e-3, "trapezoid {trap} vs {}", s.work);
}

#[test]
fn gate_models_differ_as_expected() {
    // The block gate stays open for the whole train, so it activates more than
    // three short twitch gates: more force, more heat.
    let t = simulate_summary(&bundled("fig2_twitch")).unwrap();
    let b = simulate_summary(&bundled("fig2_block")).unwrap();
    assert!(b.peak_force > t.peak_force && b.heat > t.heat, "block {b:?} vs twitch {t:?}");
    let mut c = bundled("fig2_block");
    assert_eq!(c.activation.model, GateModel::Block);
    c.activation.model = GateModel::Twitch;
    assert_eq!(simulate_summary(&c).unwrap().work, t.work);
}

#[test]
fn steady_state_loops_repeat() {
    // Stimulating every cycle, the later cycles of a loop converge to a limit cycle.
    let mut cfg = bundled("mouse_3");
    cfg.protocol.cycles = 8;
    cfg.protocol.stimulated_cycles = StimulatedCycles::Keyword("all".into());
    let s = simulate_summary(&cfg).unwrap();
    let w: Vec<f64> = s.cycles.iter().map(|c| c.work).collect();
    assert!(rel(w[7], w[6]) < 1e-3, "cycle work {w:?}");
    assert!(rel(s.power, s.work * cfg.protocol.frequency / 8.0) < 1e-12);
}

/// After an isometric twitch `V_CE → 0⁻` while `Act` falls through `act_min` (a cut):
/// the branch carries on across the cut, so the heat of that tail is well defined and
/// converges with the tolerance like everything else (it used to depend on which side
/// rounding put `V_CE` at the start of the new piece, by ~1e-6).
#[test]
fn isometric_heat_converges_as_tolerances_tighten() {
    let mut cfg = bundled("dogfish_1.25");
    cfg.protocol.amplitude_pp = 0.0;
    let heat = |rtol: f64| {
        let mut c = cfg.clone();
        c.solver.rtol = rtol;
        c.solver.atol = rtol * 1e-2;
        simulate_summary(&c).unwrap().heat
    };
    let tight = heat(1e-12);
    for rtol in [1e-8, 1e-10] {
        let e = rel(heat(rtol), tight);
        assert!(e < 1e-8, "rtol {rtol}: isometric heat off by {e:e}");
    }
}
