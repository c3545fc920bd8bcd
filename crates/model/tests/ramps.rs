//! Isovelocity ramps (MODEL.md §12): the tetanic plateau, the force–velocity limit of
//! long ramps, the passive element's closed forms, a tight solve, and the config keys.

use hillfit_model::ode::{self, Model, Sampling, TraceRow};
use hillfit_model::params::{Config, GateModel, Passive, Protocol};
use hillfit_model::simulate::ramp_drive;
use hillfit_model::{simulate, simulate_summary};

use crate::rel;

/// A ramp config on the default muscle.
fn ramp(edit: impl FnOnce(&mut Protocol)) -> Config {
    let mut c = Config { protocol: Protocol::isovelocity(), ..Config::default() };
    edit(&mut c.protocol);
    c.validate().unwrap();
    c
}

/// The rows the run takes at the ramp's two corners.
fn corners(c: &Config) -> Vec<TraceRow> {
    let out = ode::run(&Model::from_config(c), &ramp_drive(c), &c.solver, Sampling::None, &mut |_| {}).unwrap();
    assert_eq!(out.corners.len(), 2);
    out.corners
}

/// L&W's steady tetanic activation `1/(1 + Kⁿ)` (the activator at 1).
fn plateau(c: &Config) -> f64 {
    1.0 / (1.0 + c.activation.k.powf(c.activation.n))
}

/// A block-gated tetanus held long enough reaches the isometric plateau before the ramp:
/// `Act = 1/(1 + Kⁿ)`, `V_CE → 0`, so `P → Act·f(0) = Act`.
#[test]
fn a_block_gated_tetanus_reaches_the_tetanic_plateau_before_the_ramp() {
    let mut c = ramp(|p| {
        (p.ramp.start, p.ramp.duration, p.ramp.stim_duration, p.ramp.run_duration) = (2.0, 0.05, 2.1, 2.1);
    });
    c.activation.model = GateModel::Block;
    let at = corners(&c);
    let want = plateau(&c);
    assert!(rel(at[0].act, want) < 1e-12, "Act {} vs {want}", at[0].act);
    assert!(rel(at[0].force, want) < 1e-7, "P {} vs {want}", at[0].force);
    assert!(at[0].v_ce.abs() < 1e-6, "V_CE {}", at[0].v_ce);
}

/// A 100 Hz twitch-gated tetanus (the default) fuses near the same plateau: the gate
/// closes for a few ms between pulses, so `Act` ripples just under it (0.3 % at the
/// default constants); at 1 kHz the gate stays open and the plateau is L&W's.
#[test]
fn a_100_hz_tetanus_fuses_near_the_plateau() {
    let at = |f: f64| {
        let c = ramp(|p| {
            (p.ramp.start, p.ramp.stim_duration, p.ramp.run_duration) = (2.0, 2.1, 2.1);
            p.stim_frequency = f;
        });
        (corners(&c)[0], plateau(&c))
    };
    let (row, want) = at(100.0);
    assert!(rel(row.act, want) < 5e-3 && row.act < want, "Act {} vs {want}", row.act);
    assert!(rel(row.force, want) < 1e-2, "P {} vs {want}", row.force);
    let (row, want) = at(1000.0);
    assert!(rel(row.act, want) < 1e-12, "Act {} vs {want}", row.act);
    assert!(rel(row.force, want) < 1e-7, "P {} vs {want}", row.force);
}

/// As the ramp lengthens, the force at its end tends to the steady `Act·f(v_r/Vmax)` and
/// `V_CE` to `v_r` (the SEE transient dies out), for a release and for a stretch.
#[test]
fn long_ramps_tend_to_the_force_velocity_relation() {
    for v in [0.5, 1.5, -0.5] {
        let err = |t_r: f64| {
            let mut c = ramp(|p| {
                p.ramp.velocity = v;
                (p.ramp.start, p.ramp.duration) = (1.0, t_r);
                (p.ramp.stim_duration, p.ramp.run_duration) = (1.0 + t_r, 1.0 + t_r);
            });
            c.activation.model = GateModel::Block;
            let s = simulate_summary(&c).unwrap();
            let m = Model::from_config(&c);
            let steady = plateau(&c) * m.fv.force(v / c.muscle.vmax);
            ((s.ramp_force.unwrap() - steady).abs(), (s.ramp_ce_velocity.unwrap() - v).abs())
        };
        let long = 0.3 / v.abs();
        let (short_f, short_v) = err(0.02);
        let (long_f, long_v) = err(long);
        assert!(long_f < 1e-4 && long_v < 1e-3, "v_r {v}: force error {long_f:e}, V_CE error {long_v:e}");
        assert!(long_f < 0.1 * short_f && long_v < 0.1 * short_v, "v_r {v}: {short_f:e} → {long_f:e}");
    }
}

/// The passive element on a ramp: elastic work is the potential difference and the
/// viscous heat `c_pe·v_r²·T_r`, exactly, though the velocity jumps at the corners.
#[test]
fn the_passive_element_on_a_ramp_is_its_closed_form() {
    let pe = Passive { k_pe: 0.02, s_pe: 15.0, l_slack: -0.05, c_pe: 0.3 };
    let mut c = ramp(|p| p.ramp.velocity = 2.0);
    c.passive = Some(pe.clone());
    let s = simulate_summary(&c).unwrap();
    let (v, t) = (c.protocol.ramp.velocity, c.protocol.ramp.duration);
    let heat = pe.c_pe * v * v * t;
    let l0 = c.protocol.ramp.length_start();
    let elastic = pe.elastic_energy(l0) - pe.elastic_energy(l0 - v * t);
    assert!(
        rel(s.passive.and_then(|p| p.passive_heat).unwrap(), heat) < 1e-12,
        "{} vs {heat}",
        s.passive.and_then(|p| p.passive_heat).unwrap()
    );
    assert!(rel(s.passive.map(|p| p.passive_work).unwrap(), elastic - heat) < 1e-12);
    assert_eq!(s.passive.map(|p| p.total_work), Some(s.work + s.passive.map(|p| p.passive_work).unwrap()));
    assert_eq!((s.power, s.total_power), (None, None));
}

/// The trace: the length follows `L_start − v_r·clamp(t − t_r, 0, T_r)`, `V_MTU` is `v_r`
/// on `[t_r, t_r + T_r)` and 0 elsewhere, and the summary has no cycles.
#[test]
fn the_trace_follows_the_ramp() {
    let c = ramp(|p| p.ramp.velocity = -2.0);
    let mut rows = vec![];
    let s = simulate(&c, true, &mut |r| rows.push(*r)).unwrap();
    let r = &c.protocol.ramp;
    for row in &rows {
        let want = r.length_start() - r.velocity * (row.t - r.start).clamp(0.0, r.duration);
        assert!((row.l_mtu - want).abs() < 1e-15, "t {}", row.t);
        let on = row.t >= r.start && row.t < r.end();
        assert_eq!(row.v_mtu, if on { r.velocity } else { 0.0 }, "t {}", row.t);
    }
    assert!(s.cycles.is_empty());
    assert_eq!(s.n_pulses, 40);
    assert_eq!(rows.len(), 1201);
    // The ramp's end lies on a sample: the row there has the summary's force.
    let end = rows.iter().find(|row| (row.t - r.end()).abs() < 1e-12).unwrap();
    assert!(rel(end.force, s.ramp_force.unwrap()) < 1e-9);
}

/// At the default tolerances the ramp's results are within 1e-6 of a tight solve
/// (MODEL.md §6), with and without the extensions.
#[test]
fn a_ramp_is_solved_to_the_contract() {
    for (v, ext) in [(1.0, false), (-3.0, false), (4.0, true)] {
        let mut c = ramp(|p| p.ramp.velocity = v);
        if ext {
            c.muscle.force_length = hillfit_model::params::ForceLength::Gaussian;
            c.activation.k_velocity = 0.5;
            c.passive = Some(Passive { k_pe: 0.02, s_pe: 10.0, l_slack: 0.0, c_pe: 0.01 });
        }
        let a = simulate_summary(&c).unwrap();
        let mut tight = c.clone();
        (tight.solver.rtol, tight.solver.atol) = (1e-12, 1e-14);
        let b = simulate_summary(&tight).unwrap();
        for (what, x, y) in [
            ("work", a.work, b.work),
            ("heat", a.heat, b.heat),
            ("peak_force", a.peak_force, b.peak_force),
            ("ramp_force", a.ramp_force.unwrap(), b.ramp_force.unwrap()),
            ("ramp_ce_velocity", a.ramp_ce_velocity.unwrap(), b.ramp_ce_velocity.unwrap()),
        ] {
            assert!((x - y).abs() < 1e-6, "v_r {v} ext {ext}: {what} {x} vs {y}");
        }
    }
}

/// The keys: each kind refuses the other's, the ramp defaults (100 Hz) apply, and a
/// written config reads back with only its own kind's keys.
#[test]
fn the_protocol_keys_belong_to_their_kind() {
    let parse = |s: &str| hillfit_config::parse(s).map(|c| c.model);
    let c = parse("[protocol]\nkind = \"isovelocity\"\nramp_velocity = -2.0\n").unwrap();
    assert!(c.protocol.is_ramp());
    assert_eq!((c.protocol.stim_frequency, c.protocol.ramp.velocity), (100.0, -2.0));
    for (text, key) in [
        ("[protocol]\nkind = \"isovelocity\"\nfrequency = 2.0\n", "protocol.frequency"),
        ("[protocol]\nkind = \"isovelocity\"\ncycles = 3\n", "protocol.cycles"),
        ("[protocol]\nramp_velocity = 1.0\n", "protocol.ramp_velocity"),
        ("[protocol]\nkind = \"sine\"\nduration = 1.0\n", "protocol.duration"),
    ] {
        let e = parse(text).unwrap_err().to_string();
        assert!(e.contains(key) && e.contains("refused"), "{text}: {e}");
    }
    let e = parse("[protocol]\nkind = \"isovelocity\"\nramp_velocity = 0.0\n").unwrap_err().to_string();
    assert!(e.contains("protocol.ramp_velocity = 0"), "{e}");
    let e = parse("[protocol]\nkind = \"ramp\"\n").unwrap_err().to_string();
    assert!(e.contains("kind"), "{e}");
    let cfg = hillfit_config::parse("[protocol]\nkind = \"isovelocity\"\nlength_start = 0.05\n").unwrap();
    let text = cfg.to_toml().unwrap();
    assert!(!text.contains("frequency = 1.25") && !text.contains("cycles"), "{text}");
    assert_eq!(hillfit_config::parse(&text).unwrap(), cfg);
    // A sine config writes what it always wrote: no kind, no ramp keys.
    let sine = hillfit_config::Config::default().to_toml().unwrap();
    assert!(!sine.contains("kind") && !sine.contains("ramp") && sine.contains("frequency = 1.25"), "{sine}");
}
