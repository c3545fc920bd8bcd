//! The work-loop analysis against workloopR's own figures.

use hillfit_data::workloop::{CycleDef, analyze};
use hillfit_data::{Trace, read_ddf};

use crate::fixture;

#[test]
fn workloop_ddf_matches_workloopr_per_cycle_work() {
    // workloopR vignette "Analyzing work loops": read_ddf(workloop.ddf), fix_GR(2),
    // select_cycles("lo", 4:6), analyze_workloop(): work per cycle in J.
    let tr = read_ddf(&fixture("workloopR/workloop.ddf")).unwrap();
    let (l, f) = tr.si(2.0).unwrap();
    let fs = 1.0 / tr.uniform_dt().unwrap();
    let cyc = analyze(&tr.time_s, &l, &f, fs, tr.cycle_frequency().unwrap(), CycleDef::Lo);
    assert_eq!(cyc.len(), 6, "six L0-to-L0 cycles");
    let expect = [(4, 0.003007098, 0.09085517), (5, 0.003282334, 0.09870268), (6, 0.003601049, 0.09812219)];
    for (k, w, p) in expect {
        let c = &cyc[k - 1];
        // 0.5 % would do; the same filter, peak finder and rounding give the
        // printed digits exactly.
        assert!(((c.work_j - w) / w).abs() < 1e-6, "cycle {k}: work {} J vs workloopR {w} J", c.work_j);
        assert!(
            ((c.mean_fv_power_w - p) / p).abs() < 1e-6,
            "cycle {k}: mean F·v {} W vs workloopR {p} W",
            c.mean_fv_power_w
        );
        assert!((c.net_power_w - c.work_j * 28.0).abs() < 1e-15);
    }
}

#[test]
fn peak_and_trough_definitions_give_cycles_of_one_period() {
    let tr = read_ddf(&fixture("workloopR/workloop.ddf")).unwrap();
    let (l, f) = tr.si(2.0).unwrap();
    for def in [CycleDef::P2p, CycleDef::T2t] {
        let cyc = analyze(&tr.time_s, &l, &f, 10_000.0, 28.0, def);
        assert!(cyc.len() >= 5, "{def:?}: {} cycles", cyc.len());
        for c in &cyc[1..cyc.len() - 1] {
            let span = c.t_end - c.t_start + 1e-4;
            assert!((span - 1.0 / 28.0).abs() < 2e-3, "{def:?} cycle {}: {span} s", c.cycle);
            assert!(c.work_j > 0.0);
        }
    }
}

#[test]
fn invert_position_negates_position_only_as_workloopr_does() {
    // workloopR's test (test-transform-muscle-stim.R): positions 5, 6 become −5, −6.
    let mut tr =
        Trace { time_s: vec![0.0, 0.001], length: vec![5.0, 6.0], force: vec![3.0, 4.0], ..Default::default() };
    tr.stim = vec![true, false];
    tr.invert_position();
    assert_eq!(tr.length, [-5.0, -6.0]);
    assert_eq!((&tr.force[..], &tr.stim[..], &tr.time_s[..]), (&[3.0, 4.0][..], &[true, false][..], &[0.0, 0.001][..]));

    let raw = read_ddf(&fixture("workloopR/workloop.ddf")).unwrap();
    let mut inv = raw.clone();
    inv.invert_position();
    assert!(inv.length.iter().zip(&raw.length).all(|(a, b)| *a == -*b), "every sample × −1");
    assert_eq!(
        (&inv.force, &inv.stim, &inv.protocol, inv.length_unit),
        (&raw.force, &raw.stim, &raw.protocol, raw.length_unit)
    );
    let mut back = inv.clone();
    back.invert_position();
    assert_eq!(back, raw, "twice is the identity");
    // The loops of the inverted trace run the other way: the muscle now absorbs work
    // where it did work (cycles start at the inverted position's L0).
    let cycles = |t: &Trace| {
        let (l, f) = t.si(2.0).unwrap();
        analyze(&t.time_s, &l, &f, 10_000.0, 28.0, CycleDef::Lo)
    };
    let (a, b) = (cycles(&raw), cycles(&inv));
    assert!(b.len() >= 5, "{} cycles", b.len());
    for c in &b[1..b.len() - 1] {
        let orig = a.iter().map(|o| o.work_j).fold(0.0, f64::max);
        assert!(c.work_j < 0.0 && c.work_j > -2.0 * orig, "cycle {}: {} J", c.cycle, c.work_j);
    }
}
