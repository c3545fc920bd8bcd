//! Test problems with analytic solutions, defined once and run by every integrator
//! (Radau IIA and Rodas5P of [`crate::solver`]).

use crate::real::{Dual1, Dual2, Real};
use crate::solver::{Radau, Rodas, Step, System};

/// The [`System`] items of a problem whose time part is the time itself.
macro_rules! time_is_the_time_part {
    () => {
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
    };
}

/// Prothero–Robinson: `y' = λ(y − sin t) + cos t`, solution `y = sin t` from 0;
/// component 1 integrates `y` (exact `1 − cos t`). Stiff for large `−λ`, with a slowly
/// varying quasi-steady state: the situation of the muscle's force equation.
pub struct Prothero {
    pub lambda: f64,
}

impl System<2> for Prothero {
    time_is_the_time_part!();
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

/// A kink at a known level: `y' = 1` below `y = 1` and `2` above, from `y(0) = 0`, so the
/// solution crosses the level at `t = 1` exactly and is `1 + 2(t − 1)` after it;
/// component 1 integrates `y` (`t²/2`, then `1/2 + (t − 1) + (t − 1)²`). A step that
/// straddled the kink instead of landing on it would carry an O(h²) error.
pub struct Kink;

impl System<2> for Kink {
    time_is_the_time_part!();
    fn rates<T: Real>(&self, _t: &T, y: T, above: bool) -> [T; 2] {
        [T::cst(if above { 2.0 } else { 1.0 }), y]
    }
    fn switch_level(&self) -> Option<f64> {
        Some(1.0)
    }
}

/// A floor: `y' = −sin t` from `y(0) = 1/2` with `y ≥ 0`. Unbounded, `y` would be
/// `cos t − 1/2`; held, it reaches the floor at `t = π/3` with its rate pointing down,
/// stays there until the rate turns at `t = π`, then rises as `cos t + 1`. Component 1
/// integrates `y` (`sin(π/3) − π/6` over the descent, 0 on the floor, `sin t + t − π`
/// after it).
pub struct Floor;

impl System<2> for Floor {
    time_is_the_time_part!();
    fn rates<T: Real>(&self, t: &T, y: T, _above: bool) -> [T; 2] {
        [-t.sin(), y]
    }
    fn floor0(&self) -> Option<f64> {
        Some(0.0)
    }
}

/// One run of `sys` over `[0, t1]` from `y` by `driver`: the end state, the step
/// statistics and the end of every accepted step.
fn solve<M: crate::solver::Method<2, Y>, Y: System<2>>(
    mut driver: crate::solver::Driver<M>,
    sys: &Y,
    t1: f64,
    mut y: [f64; 2],
) -> ([f64; 2], crate::solver::Stats, Vec<f64>) {
    let mut ends = Vec::new();
    driver.integrate(sys, 0.0, t1, &mut y, |s| ends.push(s.t1)).unwrap();
    (y, driver.stats, ends)
}

/// Every problem through one check for every method: the end state against the analytic
/// one, the landing points where the problem has them, and the step statistics as
/// snapshotted (a change in the controller shows here first, on problems whose answer is
/// known, before it shows in the muscle model's goldens).
#[test]
fn every_method_lands_on_kinks_and_floors_and_its_step_counts_hold() {
    use crate::solver::Stats;
    // (problem, method) -> (steps, rejected, evaluations).
    let snapshot: [(&str, &str, (usize, usize, usize)); 6] = [
        ("kink", "radau5", (11, 1, 106)),
        ("kink", "rodas5p", (9, 1, 79)),
        ("floor", "radau5", (24, 4, 322)),
        ("floor", "rodas5p", (43, 5, 428)),
        ("prothero", "radau5", (59, 8, 699)),
        ("prothero", "rodas5p", (166, 2, 1342)),
    ];
    let (rtol, atol) = (1e-9, 1e-12);
    let mut seen: Vec<(&str, &str, (usize, usize, usize))> = Vec::new();
    let mut check = |problem: &'static str, method: &'static str, (y, stats, ends): ([f64; 2], Stats, Vec<f64>)| {
        let near = |t: f64| ends.iter().any(|e| (e - t).abs() < 1e-9);
        match problem {
            "kink" => {
                assert!((y[0] - 5.0).abs() < 1e-9 && (y[1] - 6.5).abs() < 1e-9, "{method}: {y:?}");
                assert!(near(1.0), "{method}: no step lands on the crossing at t = 1: {ends:?}");
            }
            "floor" => {
                let pi = std::f64::consts::PI;
                let want = [4f64.cos() + 1.0, (pi / 3.0).sin() - pi / 6.0 + 4f64.sin() + 4.0 - pi];
                assert!((y[0] - want[0]).abs() < 1e-8 && (y[1] - want[1]).abs() < 1e-8, "{method}: {y:?}");
                assert!(near(pi / 3.0), "{method}: no step lands on the floor at t = π/3: {ends:?}");
            }
            _ => {
                let want = [10f64.sin(), 1.0 - 10f64.cos()];
                assert!((y[0] - want[0]).abs() < 1e-8 && (y[1] - want[1]).abs() < 1e-8, "{method}: {y:?}");
            }
        }
        seen.push((problem, method, (stats.steps, stats.rejected, stats.evaluations)));
    };
    check("kink", "radau5", solve(crate::solver::Radau::radau5(rtol, atol), &Kink, 3.0, [0.0, 0.0]));
    check("kink", "rodas5p", solve(crate::solver::Rodas::rodas5p(rtol, atol), &Kink, 3.0, [0.0, 0.0]));
    check("floor", "radau5", solve(crate::solver::Radau::radau5(rtol, atol), &Floor, 4.0, [0.5, 0.0]));
    check("floor", "rodas5p", solve(crate::solver::Rodas::rodas5p(rtol, atol), &Floor, 4.0, [0.5, 0.0]));
    let pr = Prothero { lambda: -1e4 };
    check("prothero", "radau5", solve(crate::solver::Radau::radau5(rtol, atol), &pr, 10.0, [0.0, 0.0]));
    check("prothero", "rodas5p", solve(crate::solver::Rodas::rodas5p(rtol, atol), &pr, 10.0, [0.0, 0.0]));
    assert_eq!(seen, snapshot, "step statistics (steps, rejected, evaluations) moved");
}
