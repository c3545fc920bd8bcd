//! Physics of whole runs: closed forms, an independent reference solver, conservation.

use hillfit_model::ode::{self, Drive, Model, Sampling, TraceRow};
use hillfit_model::params::{Config, Energetics, GateModel, Protocol, StimulatedCycles, Thermoelastic};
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
    // −0.014·ΔP (V_CE ≥ 0 all along: p rises from 0 to 1).
    let cfg = Config { protocol: Protocol { amplitude_pp: 0.0, ..Default::default() }, ..Default::default() };
    let drive = Drive { trains: vec![], ..protocol_drive(&cfg) };
    let out = ode::run(&model(&cfg), &drive, &cfg.solver, Sampling::None, &mut |_| {}).unwrap();
    assert!(rel(out.final_force, cfg.muscle.act_min) < 1e-9, "P = {}", out.final_force);
    assert_eq!(out.work, 0.0);
    assert!((out.heat + 0.014 * out.final_force).abs() < 1e-11, "H = {}", out.heat);
}

/// The energetics contracts the tests run: the default, the earlier reading of
/// Decision (c), and Decision (d)'s option.
fn contracts() -> [Energetics; 3] {
    [
        Energetics::default(),
        Energetics { thermoelastic: Thermoelastic::Shortening, ..Default::default() },
        Energetics { lengthening_adds_labile: true, ..Default::default() },
    ]
}

/// Isometric runs stay at the tie `V_CE = 0` (Decision f): after a twitch, as `Act`
/// falls below `act_min`, `V_CE → 0⁻` (lengthening); on a tetanus plateau `V_CE → 0⁺`
/// (shortening). The reference applies that rule at `|p − 1| ≤ 1e-12`; hillfit's
/// integrator holds the branch while the state sits on `p = 1`. They agree.
#[test]
fn isometric_twitch_and_tetanus_match_an_independent_tight_solve() {
    let twitch = {
        let mut c = bundled("dogfish_1.25");
        c.protocol.amplitude_pp = 0.0;
        c
    };
    let tetanus = {
        let mut c = bundled("fig2_block");
        c.protocol.amplitude_pp = 0.0;
        c.protocol.duty = 0.6;
        c
    };
    for (name, base) in [("twitch", twitch), ("tetanus", tetanus)] {
        for en in contracts() {
            let cfg = Config { energetics: en.clone(), ..base.clone() };
            let s = simulate_summary(&cfg).unwrap();
            let r = reference(&cfg, 1e-11);
            assert!(s.work.abs() < 1e-15 && r.work.abs() < 1e-15, "isometric: no work");
            let e = rel(s.heat, r.heat);
            assert!(e < 1e-7, "{name} {en:?}: heat {} vs {}: {e:e}", s.heat, r.heat);
            assert!(rel(s.peak_force, r.peak_force) < 1e-7, "{name}: peak {} vs {}", s.peak_force, r.peak_force);
        }
    }
    // A twitch of three pulses at 22 Hz reaches a substantial fraction of P0.
    let s = simulate_summary(&bundled("dogfish_1.25")).unwrap();
    assert!(s.peak_force > 0.2 && s.peak_force < 1.0, "peak {}", s.peak_force);
}

/// Decision (f) in the trace: on a tetanus plateau the heat rate is the shortening
/// branch's (it carries `hL`); in the tail of an isometric twitch, with `Act` under
/// `act_min`, it is Eq. 10's (no `hL`).
#[test]
fn the_tie_at_zero_ce_velocity_takes_the_branch_of_decision_f() {
    use hillfit_model::energetics::{HeatInputs, HeatModel};
    use hillfit_model::force_velocity::ForceVelocity;
    // The plateau approaches the tie slowly (P relaxes onto Act at ~14 s⁻¹), so the
    // tetanus lasts 1.8 s: a cycle of 4 s, the gate open from 2.015 s to 3.815 s.
    for (name, frequency, duty, t_check, shortening) in
        [("tetanus", 0.25, 0.45, 3.7, true), ("twitch", 1.25, 0.01, 1.5, false)]
    {
        let mut cfg = bundled("fig2_block");
        cfg.protocol.amplitude_pp = 0.0;
        cfg.protocol.frequency = frequency;
        cfg.protocol.duty = duty;
        let m = model(&cfg);
        let drive = protocol_drive(&cfg);
        let mut rows = vec![];
        ode::run(&m, &drive, &cfg.solver, Sampling::At(&[t_check]), &mut |r| rows.push(*r)).unwrap();
        let r = rows[0];
        let act_e = r.act.max(cfg.muscle.act_min);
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
        let h_l = heat.stable(r.act) * inputs.labile_factor;
        // V_CE and dP/dt are ~0 here: the branches differ by about hL.
        assert!((short - long).abs() > 0.5 * h_l, "{name}: the branches must differ");
        let expect = if shortening { short } else { long };
        assert!((r.heat_rate - expect).abs() <= 1e-12 * expect, "{name}: heat rate {} vs {expect}", r.heat_rate);
    }
}

/// Decision (c): `hT = −0.014·dP/dt` integrates to `−0.014·ΔP`. In an isometric run
/// `V_CE = (dP/dt)/S`, so the lengthening branch is exactly where `P` falls: for a
/// run with one rise and one fall, the heat `"always"` adds over `"shortening"` is
/// `−0.014·(P_end − P_peak)`.
#[test]
fn thermoelastic_heat_integrates_to_minus_0014_delta_p() {
    for (name, model_kind, duty) in [("block", GateModel::Block, 0.3), ("one twitch", GateModel::Twitch, 0.001)] {
        let mut cfg = bundled("fig2_block");
        cfg.protocol.amplitude_pp = 0.0;
        cfg.protocol.duty = duty;
        cfg.activation.model = model_kind;
        cfg.solver.rtol = 1e-11;
        cfg.solver.atol = 1e-13;
        let always = simulate_summary(&cfg).unwrap();
        cfg.energetics.thermoelastic = Thermoelastic::Shortening;
        let short = simulate_summary(&cfg).unwrap();
        let out = ode::run(&model(&cfg), &protocol_drive(&cfg), &cfg.solver, Sampling::None, &mut |_| {}).unwrap();
        let expect = -0.014 * (out.final_force - out.peak_force);
        let got = always.heat - short.heat;
        assert!((got - expect).abs() < 1e-9 * always.heat, "{name}: {got:e} vs {expect:e}");
        assert!(expect > 0.001 * always.heat, "{name}: the term must be visible");
    }
}

#[test]
fn work_loops_match_an_independent_tight_solve() {
    for name in ["dogfish_1.25", "fig2_block", "dogfish_5"] {
        for en in contracts() {
            let mut cfg = bundled(name);
            cfg.energetics = en.clone();
            let s = simulate_summary(&cfg).unwrap();
            let r = reference(&cfg, 1e-11);
            for (what, a, b) in
                [("work", s.work, r.work), ("heat", s.heat, r.heat), ("peak", s.peak_force, r.peak_force)]
            {
                assert!(rel(a, b) < 2e-7, "{name} ({en:?}): {what} {a} vs reference {b}");
            }
            for (c, (a, b)) in s.cycles.iter().zip(&r.cycle_work).enumerate() {
                assert!((a.work - b).abs() < 1e-8 * s.work.abs().max(1e-3), "{name}: cycle {c} work {} vs {b}", a.work);
            }
        }
    }
}

#[test]
fn energetics_options_change_heat_while_lengthening_only() {
    let cfg = bundled("dogfish_1.25");
    let base = simulate_summary(&cfg).unwrap();
    for en in contracts().into_iter().skip(1) {
        let other = simulate_summary(&Config { energetics: en.clone(), ..cfg.clone() }).unwrap();
        assert!(rel(base.work, other.work) < 1e-9, "{en:?} changes heat, not mechanics");
        assert!(base.heat != other.heat, "{en:?}");
    }
}

/// MODEL.md §7, Decision (c): with `hT` in both branches, a run that starts and ends at
/// rest spends no negative energy. The 5 Hz conditions of `configs/sweep_dogfish.toml`
/// (20 duties × 40 phases, one train in the first of two cycles): `E = W + H ≥ 0` in all
/// of them, where counting `hT` only while shortening gave `E < 0` in many.
#[test]
fn energy_is_not_negative_from_rest_to_rest() {
    let mut negative = [0usize; 2];
    for d in 0..20 {
        for p in 0..40 {
            let mut c = Config::default();
            c.protocol.frequency = 5.0;
            (c.activation.k, c.activation.n) = (0.25, 6.0);
            c.protocol.duty = 0.05 + 0.55 * d as f64 / 19.0;
            c.protocol.phase = -40.0 + 78.0 * p as f64 / 39.0;
            for (i, te) in [Thermoelastic::Always, Thermoelastic::Shortening].into_iter().enumerate() {
                c.energetics.thermoelastic = te;
                let s = simulate_summary(&c).unwrap();
                if s.energy < 0.0 {
                    negative[i] += 1;
                }
            }
        }
    }
    assert_eq!(negative[0], 0, "E < 0 with hT in both branches");
    assert!(negative[1] > 0, "the earlier reading gave E < 0 somewhere: {negative:?}");
}

/// Efficiency is undefined for an interval without a pulse (MODEL.md §7), and a pulse at
/// exactly `(c+1)·T` belongs to cycle `c + 1`.
#[test]
fn efficiency_is_null_without_a_pulse_and_pulses_belong_to_the_cycle_they_start() {
    let s = simulate_summary(&bundled("dogfish_1.25")).unwrap();
    assert!(s.cycles[0].efficiency.is_some());
    assert_eq!(s.cycles[1].efficiency, None, "the unstimulated cycle: {:?}", s.cycles[1]);
    assert!(s.efficiency.is_some());
    // φ = 0 at 1.25 Hz: onset T/2 = 0.4 s; at 10 Hz the fifth pulse is at 0.8 s = T.
    let mut cfg = bundled("dogfish_1.25");
    (cfg.protocol.phase, cfg.protocol.stim_frequency, cfg.protocol.duty) = (0.0, 10.0, 0.6);
    let drive = protocol_drive(&cfg);
    let t = 1.0 / cfg.protocol.frequency;
    assert_eq!(drive.trains[0].pulses.len(), 5);
    assert_eq!(drive.trains[0].pulses[4], t, "a pulse exactly on the boundary");
    let out = ode::run(&model(&cfg), &drive, &cfg.solver, Sampling::None, &mut |_| {}).unwrap();
    assert_eq!((out.intervals[0].n_pulses, out.intervals[1].n_pulses), (4, 1));
    assert_eq!(out.n_pulses, 5);
    let s = simulate_summary(&cfg).unwrap();
    assert!(s.cycles[1].efficiency.is_some(), "cycle 1 has its pulse");
    // A pulse at the end of the run is not delivered inside it.
    cfg.protocol.cycles = 1;
    let s = simulate_summary(&cfg).unwrap();
    assert_eq!(s.n_pulses, 4);
    // No pulse at all: a passive run has no efficiency.
    let drive = Drive { trains: vec![], ..protocol_drive(&cfg) };
    let out = ode::run(&model(&cfg), &drive, &cfg.solver, Sampling::None, &mut |_| {}).unwrap();
    let s = hillfit_model::simulate::summarise(&cfg, &out);
    assert_eq!((s.n_pulses, s.efficiency), (0, None));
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
        assert!((r.l_ce - (1.0 + r.l_mtu - r.x_see)).abs() < 1e-15);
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
    assert!(rel(s.power.unwrap(), s.work * cfg.protocol.frequency / 8.0) < 1e-12);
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
