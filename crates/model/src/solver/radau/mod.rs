//! Radau IIA collocation for the model's structure (MODEL.md §6): one stiff state `y₀`
//! and quadratures whose rates depend on `(t, y₀)`.
//!
//! An `S`-stage Radau IIA method has order `2S − 1` and is L-stable and stiffly accurate.
//! Its stage equations `Zᵢ = h·Σ aᵢⱼ·f₀(t + cⱼh, y₀ + Zⱼ)` are solved for the stiff
//! component by Newton with stage-wise Jacobians `Jᵢ = ∂f₀/∂y₀` taken once per attempt
//! at the predicted stages (the stiffness follows `Act_e` and the state, which may both
//! change severalfold over a step), so each iteration is `S` independent right-hand-side
//! evaluations and a product with the inverse of `I − h·A·diag(J)`. The time part of the
//! right-hand side (activation, MTU velocity, labile heat) is computed once per stage
//! for all iterations. The quadratures follow from the stage rates by the collocation
//! weights (the Radau quadrature, order `2S − 1`); an accepted step whose last Newton
//! correction was not negligible re-evaluates those rates at the converged stages. The
//! error estimate is Hairer & Wanner's embedded formula of order `S`, filtered by
//! `(I − hγ₀J)⁻¹` so that stiff components do not inflate it (Hairer & Wanner, *Solving
//! ODEs II*, §IV.8; Hairer & Wanner 1999, *J. Comput. Appl. Math.* 111:93). The
//! collocation polynomial is the dense output and predicts the next step's stages.
//!
//! It runs under the shared controller ([`super::Driver`]), which holds the branch of a
//! switching level over a step, lands on the first crossing any stage shows (a step may
//! cross and come back; [`Method::off_side`] finds it on the collocation polynomial) and
//! on the floor of the stiff component (a slack SEE). On the floor, while its rate does
//! not leave it, the state stays there without Newton iterations.

// The small dense linear algebra below reads as the matrix formulas it implements.
#![allow(clippy::needless_range_loop)]

use super::{
    Attempted, Crossing, EXCURSION, LANDED, MAX_COEFFS, Method, Span, StartRates, Stats, Step, System, crossing_between,
};
use crate::real::Dual1;

mod linalg;
#[cfg(test)]
mod tests;

use linalg::*;
pub use linalg::{Tableau, tableau5};

/// Newton stops when its predicted remaining error is below this fraction of the
/// tolerance.
const KAPPA: f64 = 1e-4;
/// The previous step's polynomial predicts the stages of a step at most this much
/// longer (extrapolated further it is worse than no prediction).
const PREDICT_RATIO: f64 = 8.0;
/// Last Newton corrections (in units of the tolerance) above which an accepted step's
/// quadratures are re-evaluated at the converged stages rather than linearised.
const FINISH_ABOVE: f64 = 1e-3;
/// Largest step growth after an accepted step.
const MAX_GROWTH: f64 = 4.0;
/// Newton iterations allowed per attempt.
const MAX_NEWTON: usize = 7;

/// Radau IIA with `S` stages as a [`Method`] of the [`super::Driver`].
#[derive(Clone, Debug)]
pub struct RadauIia<const S: usize> {
    tab: &'static Tableau<S>,
    /// Newton contraction estimate carried between steps.
    eta: f64,
    /// The last accepted step's stiff interpolant and length, to predict stages.
    prev: Option<Prediction>,
}

impl<const S: usize> RadauIia<S> {
    pub fn new(tab: &'static Tableau<S>) -> Self {
        Self { tab, eta: 1.0, prev: None }
    }
}

/// The last accepted step's interpolant of component 0, to predict the next stages.
#[derive(Clone, Debug)]
struct Prediction {
    t0: f64,
    h: f64,
    poly: [f64; MAX_COEFFS],
}

/// What one attempted step produced.
pub struct Attempt<const N: usize, const S: usize, A> {
    y: [f64; N],
    err: f64,
    /// Stage values of every component.
    stage: [[f64; N]; S],
    /// Time part at the end.
    end: A,
    /// Time parts at the stages, the step, and the stiff stage increments.
    ats: [A; S],
    h: f64,
    z: [f64; S],
    /// Size of the last Newton correction, in units of the tolerance.
    last_norm: f64,
}

impl<const N: usize, const S: usize, A: Copy> Attempted<N, A> for Attempt<N, S, A> {
    #[inline(always)]
    fn end_state(&self) -> [f64; N] {
        self.y
    }
    #[inline(always)]
    fn err(&self) -> f64 {
        self.err
    }
    #[inline(always)]
    fn end_at(&self) -> A {
        self.end
    }
}

/// Stage values of every component: the stiff one from its increments, the
/// quadratures by the collocation weights on their stage rates.
#[inline(always)]
fn quadrature_stages<const N: usize, const S: usize>(
    tab: &Tableau<S>,
    h: f64,
    y: &[f64; N],
    z: &[f64; S],
    f: &[[f64; N]; S],
) -> [[f64; N]; S] {
    let mut stage = [[0.0; N]; S];
    for i in 0..S {
        stage[i][0] = y[0] + z[i];
        for q in 1..N {
            let mut v = 0.0;
            for j in 0..S {
                v += tab.a[i][j] * f[j][q];
            }
            stage[i][q] = y[q] + h * v;
        }
    }
    stage
}

impl<const N: usize, const S: usize, Y: System<N>> Method<N, Y> for RadauIia<S> {
    type At = Y::At<f64>;
    type Attempt = Attempt<N, S, Y::At<f64>>;
    const MAX_GROWTH: f64 = MAX_GROWTH;

    /// `0.9·err^(−1/(S+1))`: the estimate is of order `S`.
    #[inline(always)]
    fn factor(err: f64) -> f64 {
        0.9 * (-err.ln() / (S as f64 + 1.0)).exp()
    }

    #[inline(always)]
    fn at(sys: &Y, t: f64) -> Y::At<f64> {
        sys.at(t)
    }

    #[inline(always)]
    fn value(at: &Y::At<f64>) -> Y::At<f64> {
        *at
    }

    #[inline(always)]
    fn start_rates(sys: &Y, at: &Y::At<f64>, y0: f64, above: bool) -> StartRates<N> {
        let fd = sys.rates(&Y::lift(at), Dual1::variable(y0, 0), above);
        StartRates { f0: std::array::from_fn(|i| fd[i].v), jac: std::array::from_fn(|i| fd[i].d[0]), ft: [0.0; N] }
    }

    fn begin(&mut self) {
        self.prev = None;
    }

    /// One collocation step from `t` to `t_new`; `None` when Newton fails or a value is
    /// not finite.
    #[inline(always)]
    fn attempt(&mut self, sys: &Y, span: Span<'_, N>, tol: (f64, f64), stats: &mut Stats) -> Option<Self::Attempt> {
        let Span { t, t_new, y, f, above } = span;
        let tab = self.tab;
        let h = span.h();
        let ats: [Y::At<f64>; S] =
            std::array::from_fn(|i| if i == S - 1 { sys.at(t_new) } else { sys.at(t + tab.c[i] * h) });
        let mut z = self.predict(t, h, y[0], f.f0[0]);
        // Newton on the stiff component, in units of the tolerance on P.
        let w: [f64; S] = std::array::from_fn(|i| sys.scale0(&ats[i]));
        let (rtol, atol) = tol;
        let sc: [f64; S] = std::array::from_fn(|i| (atol + rtol * w[i] * y[0].abs()) / w[i]);
        let mut rates = [[0.0; N]; S];
        let newton = self.newton(stats, sys, &ats, h, y, f.f0[0], above, &sc, &mut z, &mut rates)?;
        // Quadrature rates at the converged stages, linearised in the last correction,
        // for the estimate; an accepted step re-evaluates them (`Method::finish`).
        for i in 0..S {
            for q in 1..N {
                rates[i][q] += f.jac[q] * newton.dz[i];
            }
        }
        let stage = quadrature_stages(tab, h, y, &z, &rates);
        let ynew = stage[S - 1];
        let err = estimate::<N, S, Y>(tab, tol, h, (y, &ynew), (&z, newton.held), &rates, f, w[S - 1]);
        if !err.is_finite() || ynew.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let end = ats[S - 1];
        Some(Attempt { y: ynew, err, stage, end, ats, h, z, last_norm: newton.last_norm })
    }

    /// Whether the step left its branch's side (its end beyond the landing tolerance, or
    /// a stage inside by more than `EXCURSION`, 1e-5 relative), and then the crossing
    /// before the first stage on the other side (beyond the landing tolerance). Where the
    /// step ends across, the stages before the end may already be across by less than
    /// `EXCURSION`, and the branch is wrong from the first of them (a near-saturated
    /// isometric tetanus, whose `Act` ripples by 1e-5 to 1e-7 with every pulse, lost
    /// 4e-3 of its heat to crossings placed after the last such stage).
    #[inline(always)]
    fn off_side(&self, level: f64, a: &Self::Attempt, span: Span<'_, N>) -> Option<Crossing> {
        let above = span.above;
        let tol = LANDED * (1.0 + level.abs());
        // Inside the step only an excursion that matters: a brush with the level costs
        // less than landing on it (noisy measured lengths make many).
        let inside = EXCURSION * (1.0 + level.abs());
        let across = |i: usize, by: f64| (a.stage[i][0] > level) != above && (a.stage[i][0] - level).abs() > by;
        let k = (0..S).find(|&i| across(i, if i == S - 1 { tol } else { inside }))?;
        let first = (0..k).find(|&i| across(i, tol)).unwrap_or(k);
        Some(self.crossing_before(level, first, span, &a.stage))
    }

    #[inline(always)]
    fn step(&self, a: &Self::Attempt, span: Span<'_, N>, y1: &[f64; N], all: bool) -> Step<N> {
        self.interpolant(span.t, span.t_new, span.y, &a.stage, y1, all)
    }

    /// The quadratures of an accepted step from their rates at the converged stages
    /// when the last Newton correction was not negligible: they depend on the stiff
    /// state through `P`, `V_CE` and `dP/dt`, so the linearised rates of the estimate
    /// are not accurate enough to keep (their error is the Newton correction times a
    /// stiff derivative).
    #[inline(always)]
    fn finish(&mut self, sys: &Y, a: &mut Self::Attempt, span: Span<'_, N>, stats: &mut Stats) {
        if a.last_norm <= FINISH_ABOVE {
            return;
        }
        let (y, above) = (span.y, span.above);
        let f: [[f64; N]; S] = std::array::from_fn(|i| sys.rates(&a.ats[i], y[0] + a.z[i], above));
        stats.evaluations += S;
        a.stage = quadrature_stages(self.tab, a.h, y, &a.z, &f);
        a.y = a.stage[S - 1];
    }

    #[inline(always)]
    fn accepted(&mut self, t: f64, h: f64, step: &Step<N>) {
        self.prev = Some(Prediction { t0: t, h, poly: step.poly0() });
    }
}

/// What Newton's iteration ended with.
struct Newton<const S: usize> {
    /// The last correction, and its size in units of the tolerance.
    dz: [f64; S],
    last_norm: f64,
    /// Whether the stiff component is held on the floor over the step.
    held: bool,
}

impl<const S: usize> RadauIia<S> {
    /// The stiff stage increments predicted from the previous step's interpolant, or
    /// from the rate at the start.
    #[inline(always)]
    fn predict(&self, t: f64, h: f64, y0: f64, f0: f64) -> [f64; S] {
        let c = &self.tab.c;
        match &self.prev {
            Some(p) if h <= PREDICT_RATIO * p.h => std::array::from_fn(|i| {
                // Extrapolate the polynomial in θ beyond 1.
                let th = (t + c[i] * h - p.t0) / p.h;
                p.poly.iter().rev().fold(0.0, |acc, &c| acc * th + c) - y0
            }),
            _ => std::array::from_fn(|i| c[i] * h * f0),
        }
    }

    /// Newton's iteration on the stiff stage increments `z` (in units of the tolerance
    /// scales `sc`), leaving the stage rates in `f`; `None` when it diverges or is too
    /// slow.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn newton<const N: usize, Y: System<N>>(
        &mut self,
        stats: &mut Stats,
        sys: &Y,
        ats: &[Y::At<f64>; S],
        h: f64,
        y: &[f64; N],
        f0: f64,
        above: bool,
        sc: &[f64; S],
        z: &mut [f64; S],
        f: &mut [[f64; N]; S],
    ) -> Option<Newton<S>> {
        let tab = self.tab;
        let mut eta = (0.8 * self.eta.max(f64::EPSILON).ln()).exp();
        let mut norm_prev = f64::INFINITY;
        let mut dz = [0.0; S];
        let held = hold_on_floor(stats, sys, ats, y, f0, above, z, f);
        let mut converged = held;
        let mut last_norm = 0.0;
        let mut lu = None;
        for it in 0..if converged { 0 } else { MAX_NEWTON } {
            // The first pass also takes the stage-wise Jacobians at the predicted stages:
            // the stiffness follows the activation and the state, both of which may
            // change severalfold over a step.
            if it == 0 {
                let mut js = [0.0; S];
                for i in 0..S {
                    (f[i], js[i]) = sys.rates_jac0(&ats[i], y[0] + z[i], above);
                }
                lu = Some(inverse(&factor_m(tab, h, &js)?));
            } else {
                for i in 0..S {
                    f[i] = sys.rates(&ats[i], y[0] + z[i], above);
                }
            }
            stats.evaluations += S;
            let r: [f64; S] = std::array::from_fn(|i| {
                let mut v = -z[i];
                for j in 0..S {
                    v += h * tab.a[i][j] * f[j][0];
                }
                v
            });
            if r.iter().any(|v| !v.is_finite()) {
                return None;
            }
            let minv = lu.as_ref()?;
            dz = std::array::from_fn(|i| (0..S).map(|j| minv[i][j] * r[j]).sum::<f64>());
            let norm = apply(z, &dz, sc);
            last_norm = norm;
            if norm_prev.is_finite() {
                let theta = norm / norm_prev;
                if theta >= 0.99 {
                    return None;
                }
                eta = theta / (1.0 - theta);
                if eta * ipow(theta, MAX_NEWTON - 1 - it) * norm > KAPPA {
                    return None;
                }
            }
            if eta * norm <= KAPPA || norm == 0.0 {
                converged = true;
                break;
            }
            norm_prev = norm;
        }
        if !converged {
            return None;
        }
        self.eta = eta;
        Some(Newton { dz, last_norm, held })
    }

    /// The step's interpolant through `y` at `t` and the stage values (`y1` replacing the
    /// last stage, e.g. after projection); of component 0 only unless `all`.
    #[inline(always)]
    fn interpolant<const N: usize>(
        &self,
        t: f64,
        t_new: f64,
        y: &[f64; N],
        stage: &[[f64; N]; S],
        y1: &[f64; N],
        all: bool,
    ) -> Step<N> {
        let b = &self.tab.basis;
        let mut poly = [[0.0; MAX_COEFFS]; N];
        for (i, pi) in poly.iter_mut().enumerate().take(if all { N } else { 1 }) {
            for (k, pk) in pi.iter_mut().enumerate().take(S + 1) {
                let mut v = b[k][0] * y[i];
                for m in 0..S {
                    let val = if m == S - 1 { y1[i] } else { stage[m][i] };
                    v += b[k][m + 1] * val;
                }
                *pk = v;
            }
            // The interpolant starts exactly at the step's start.
            pi[0] = y[i];
        }
        Step::bare(t, t_new, *y, *y1, poly, S + 1)
    }

    /// The crossing of the switching level between the node before stage `k` (the
    /// start, or stage `k − 1`) and stage `k`, on the step's polynomial; `AtStart` when
    /// the step starts on the other side of its branch already.
    fn crossing_before<const N: usize>(
        &self,
        level: f64,
        k: usize,
        span: Span<'_, N>,
        stage: &[[f64; N]; S],
    ) -> Crossing {
        let Span { t, t_new, y, above, .. } = span;
        let h = t_new - t;
        let tol = LANDED * (1.0 + level.abs());
        if (y[0] > level) != above && (y[0] - level).abs() > tol {
            return Crossing::AtStart;
        }
        let (ta, va) = if k == 0 { (t, y[0]) } else { (t + self.tab.c[k - 1] * h, stage[k - 1][0]) };
        let tb = if k == S - 1 { t_new } else { t + self.tab.c[k] * h };
        let (ga, gb) = (va - level, stage[k][0] - level);
        if ga.abs() <= tol || (ga > 0.0) == (gb > 0.0) {
            // The node before is on the level (within the tolerance): the crossing is there.
            return if ta - t <= 1e-6 * h { Crossing::AtStart } else { Crossing::At(ta) };
        }
        let step = self.interpolant(t, t_new, y, stage, &stage[S - 1], false);
        crossing_between(&step, level, (ta, ga), (tb, gb))
    }
}

/// On the floor with a rate that does not leave it (a slack SEE), the stiff component
/// stays there if it does so at every stage: no Newton iteration (`true`). Else the
/// iteration starts from the floor, or from the prediction when the state is above it.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn hold_on_floor<const N: usize, const S: usize, Y: System<N>>(
    stats: &mut Stats,
    sys: &Y,
    ats: &[Y::At<f64>; S],
    y: &[f64; N],
    f0: f64,
    above: bool,
    z: &mut [f64; S],
    f: &mut [[f64; N]; S],
) -> bool {
    let Some(floor) = sys.floor0() else { return false };
    if !(y[0] <= floor && f0 <= 0.0) {
        return false;
    }
    *z = [floor - y[0]; S];
    for i in 0..S {
        f[i] = sys.rates(&ats[i], floor, above);
    }
    stats.evaluations += S;
    f.iter().all(|fi| fi[0] <= 0.0)
}

/// Add the Newton correction `dz` to `z`; its RMS size in units of the scales `sc`.
#[inline(always)]
fn apply<const S: usize>(z: &mut [f64; S], dz: &[f64; S], sc: &[f64; S]) -> f64 {
    let mut sum = 0.0;
    for i in 0..S {
        z[i] += dz[i];
        sum += (dz[i] / sc[i]).powi(2);
    }
    (sum / S as f64).sqrt()
}

/// The filtered embedded error estimate (scaled RMS) of a collocation step from the
/// rates `f` at its start, the stage increments `z` and stage rates `rates`; `w_end` is
/// the tolerance scale of component 0 at the end. A stiff component held on the floor
/// over the step is exact there (it is the floor by construction, whatever its rate), so
/// only the quadratures' errors count.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn estimate<const N: usize, const S: usize, Y: System<N>>(
    tab: &Tableau<S>,
    (rtol, atol): (f64, f64),
    h: f64,
    (y, ynew): (&[f64; N], &[f64; N]),
    (z, held): (&[f64; S], bool),
    rates: &[[f64; N]; S],
    f: &StartRates<N>,
    w_end: f64,
) -> f64 {
    let (fs, jac) = (&f.f0, &f.jac);
    let x0 = if held {
        0.0
    } else {
        let mut raw0 = tab.gamma0 * h * fs[0];
        for i in 0..S {
            raw0 += tab.e[i] * z[i];
        }
        raw0 / (1.0 - h * tab.gamma0 * jac[0])
    };
    let sc = atol + rtol * w_end * y[0].abs().max(ynew[0].abs());
    let mut sum = (w_end * x0 / sc).powi(2);
    for q in 1..Y::CONTROLLED {
        let mut v = tab.gamma0 * fs[q];
        for i in 0..S {
            v += tab.d[i] * rates[i][q];
        }
        let xq = h * v + h * tab.gamma0 * jac[q] * x0;
        let sc = atol + rtol * y[q].abs().max(ynew[q].abs());
        sum += (xq / sc).powi(2);
    }
    (sum / Y::CONTROLLED as f64).sqrt()
}
