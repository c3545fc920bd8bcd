//! Every bundled config: default tolerances agree with a tight-tolerance solve.

use hillfit_model::simulate_summary;

use crate::{bundled, rel};

const ALL: [&str; 7] =
    ["dogfish_0.71", "dogfish_1.25", "dogfish_5", "mouse_3", "fig2_twitch", "fig2_block", "calcium_train"];

/// To 1e-7: the contract is 1e-6, and the default tolerances hold a tenfold margin on it
/// (for conditions no test has seen).
#[test]
fn every_bundled_config_agrees_with_a_tight_reference_to_1e7() {
    for name in ALL {
        let cfg = bundled(name);
        let s = simulate_summary(&cfg).unwrap();
        let mut tight = cfg.clone();
        tight.solver.rtol = 1e-12;
        tight.solver.atol = 1e-14;
        let r = simulate_summary(&tight).unwrap();
        for (what, a, b) in [
            ("work", s.work, r.work),
            ("heat", s.heat, r.heat),
            ("energy", s.energy, r.energy),
            ("peak_force", s.peak_force, r.peak_force),
        ] {
            let e = rel(a, b);
            assert!(e < 1e-7, "{name}: {what} {a} vs reference {b}: relative error {e:e}");
        }
        assert!(s.work.is_finite() && s.heat > 0.0 && s.peak_force > 0.0, "{name}: {s:?}");
    }
}

#[test]
fn results_converge_as_tolerances_tighten() {
    let cfg = bundled("dogfish_1.25");
    let mut tight = cfg.clone();
    tight.solver.rtol = 1e-12;
    tight.solver.atol = 1e-14;
    let r = simulate_summary(&tight).unwrap();
    let mut last = f64::INFINITY;
    for rtol in [1e-4, 1e-6, 1e-8, 1e-10] {
        let mut c = cfg.clone();
        c.solver.rtol = rtol;
        c.solver.atol = rtol * 1e-2;
        let s = simulate_summary(&c).unwrap();
        let e = rel(s.work, r.work).max(rel(s.heat, r.heat)).max(rel(s.peak_force, r.peak_force));
        assert!(e < last, "rtol {rtol}: error {e:e} did not shrink (previous {last:e})");
        assert!(e < 100.0 * rtol, "rtol {rtol}: error {e:e}");
        last = e;
    }
}

/// The two integrators are independent implementations of the same model (collocation
/// against Rosenbrock, different step control and Jacobians): at tight tolerances they
/// agree far below the 1e-6 contract, and at the default tolerances each stays within
/// it of the other's tight solve.
#[test]
fn radau5_and_rodas5p_agree_on_every_bundled_config() {
    use hillfit_model::params::Method;
    for name in ALL {
        let solve = |method: Method, rtol: f64, atol: f64| {
            let mut c = bundled(name);
            c.solver.method = method;
            c.solver.rtol = rtol;
            c.solver.atol = atol;
            let s = simulate_summary(&c).unwrap();
            assert_eq!(s.solver.method, method.name());
            s
        };
        let radau = solve(Method::Radau5, 1e-12, 1e-14);
        let rodas = solve(Method::Rodas5p, 1e-12, 1e-14);
        for (what, a, b) in [
            ("work", radau.work, rodas.work),
            ("heat", radau.heat, rodas.heat),
            ("peak_force", radau.peak_force, rodas.peak_force),
        ] {
            assert!(rel(a, b) < 1e-10, "{name}: {what} radau5 {a} vs rodas5p {b}: {:e}", rel(a, b));
        }
        for (method, tight) in [(Method::Radau5, &rodas), (Method::Rodas5p, &radau)] {
            let s = solve(method, 1e-8, 1e-10);
            let e = rel(s.work, tight.work).max(rel(s.heat, tight.heat)).max(rel(s.peak_force, tight.peak_force));
            assert!(e < 1e-6, "{name}: {} at default tolerances vs the other's tight solve: {e:e}", method.name());
        }
    }
}
