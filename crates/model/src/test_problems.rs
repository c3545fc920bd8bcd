//! Test problems with analytic solutions, defined once and run by every integrator
//! (Radau IIA and Rodas5P of [`crate::solver`]).

use crate::real::{Dual1, Dual2, Real};
use crate::solver::{Radau, Rodas, Step, System};

/// Prothero–Robinson: `y' = λ(y − sin t) + cos t`, solution `y = sin t` from 0;
/// component 1 integrates `y` (exact `1 − cos t`). Stiff for large `−λ`, with a slowly
/// varying quasi-steady state: the situation of the muscle's force equation.
pub struct Prothero {
    pub lambda: f64,
}

impl System<2> for Prothero {
    type At<T: Real> = T;
    fn at<T: Real>(&self, t: T) -> T {
        t
    }
    fn value_of(at: &Dual2) -> f64 {
        at.v
    }
    fn lift(at: &f64) -> Dual1 {
        Dual1::cst(*at)
    }
    fn rates<T: Real>(&self, t: &T, y: T, _above: bool) -> [T; 2] {
        [(y - t.sin()) * self.lambda + t.cos(), y]
    }
}

/// One adaptive run over `[0, 10]` at rtol 1e-9, atol 1e-12: the end-point errors of
/// `y` and its quadrature, the worst dense-output error at step midpoints, and the steps.
fn adaptive(
    lambda: f64,
    integrate: impl FnOnce(&Prothero, &mut [f64; 2], &mut dyn FnMut(&Step<2>)) -> usize,
) -> ([f64; 2], f64, usize) {
    let sys = Prothero { lambda };
    let mut y = [0.0, 0.0];
    let mut worst_dense = 0.0f64;
    let steps = integrate(&sys, &mut y, &mut |s| {
        let tm = 0.5 * (s.t0 + s.t1);
        let at = s.at(tm);
        worst_dense = worst_dense.max((at[0] - tm.sin()).abs()).max((at[1] - (1.0 - tm.cos())).abs());
    });
    ([y[0] - 10f64.sin(), y[1] - (1.0 - 10f64.cos())], worst_dense, steps)
}

#[test]
fn every_method_meets_its_tolerance_on_prothero_robinson_stiff_or_not() {
    for lambda in [-1.0, -1e3, -1e7] {
        let radau = adaptive(lambda, |sys, y, obs| {
            let mut r = Radau::radau5(1e-9, 1e-12);
            r.integrate(sys, 0.0, 10.0, y, |s| obs(s)).unwrap();
            r.stats.steps
        });
        let rodas = adaptive(lambda, |sys, y, obs| {
            let mut r = Rodas::rodas5p(1e-9, 1e-12);
            r.integrate(sys, 0.0, 10.0, y, |s| obs(s)).unwrap();
            r.stats.steps
        });
        // (method, end-point limit, dense-output limit, most steps): order 9 takes a few
        // dozen steps over ten radians; Rodas5P's interpolant of the stiff quasi-steady
        // state between long steps is less exact.
        let dense_rodas = if lambda < -1e6 { 1e-6 } else { 1e-8 };
        for (name, (err, dense, steps), end, dense_limit, most) in
            [("radau5", radau, 1e-9, 1e-8, 80), ("rodas5p", rodas, 1e-8, dense_rodas, usize::MAX)]
        {
            assert!(err[0].abs() < end, "{name}, λ = {lambda}: y error {:e}", err[0]);
            assert!(err[1].abs() < end, "{name}, λ = {lambda}: quadrature error {:e}", err[1]);
            assert!(dense < dense_limit, "{name}, λ = {lambda}: dense output error {dense:e}");
            assert!(steps < most, "{name}, λ = {lambda}: {steps} steps");
        }
    }
}
