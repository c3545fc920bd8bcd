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

use super::{Attempted, Crossing, LANDED, MAX_COEFFS, Method, Span, StartRates, Stats, Step, System, crossing_between};
use crate::real::Dual1;

/// The coefficients of the `S`-stage method and its error estimate.
#[derive(Clone, Debug)]
pub struct Tableau<const S: usize> {
    /// Nodes `cᵢ` (the zeros of `P_S(2x − 1) − P_{S−1}(2x − 1)`, `c_S = 1`).
    pub c: [f64; S],
    /// `aᵢⱼ = ∫₀^{cᵢ} ℓⱼ(τ) dτ` over the Lagrange basis on the nodes.
    pub a: [[f64; S]; S],
    /// `γ₀`, the real eigenvalue of `A`: the weight of `f(t₀, y₀)` in the embedded
    /// formula and the filter's factor.
    pub gamma0: f64,
    /// Stiff estimate `γ₀·h·f₀ + Σ eᵢ·Zᵢ` (`e = (b̂ − b)ᵀA⁻¹`).
    pub e: [f64; S],
    /// Quadrature estimate `h·(γ₀·f₀ + Σ dᵢ·Fᵢ)` (`d = b̂ − b`).
    pub d: [f64; S],
    /// Interpolant through `θ = 0, c₁, …, c_S`: `coefficient_k = Σₘ basis[k][m]·valueₘ`.
    pub basis: [[f64; MAX_COEFFS]; MAX_COEFFS],
}

/// The five-stage tableau (order 9). Computed once by the code in this module's tests
/// (`tests::compute`, which checks these against it) and printed with `{:?}`, the shortest
/// decimal that reads back to the same `f64`, so the constants are that computation's
/// values bit for bit. The interpolation basis carries that computation's rounding
/// (e.g. `basis[0][1]` ≈ −6e-14 where the exact value is 0).
pub static TABLEAU5: Tableau<5> = Tableau {
    c: [0.0571041961145177, 0.2768430136381238, 0.5835904323689167, 0.8602401356562195, 1.0],
    a: [
        [
            0.07299886431790334,
            -0.026735331107945588,
            0.018676929763984357,
            -0.012879106093306437,
            0.0050428392338820165,
        ],
        [0.15377523147918243, 0.14621486784749338, -0.036444568905128066, 0.021233063119304688, -0.007935579902728768],
        [0.14006304568480984, 0.2989671294912834, 0.16758507013524884, -0.03396910168661769, 0.01094428874419225],
        [0.1448943081095347, 0.2765000687601592, 0.32579792291042103, 0.1287567532549098, -0.015708917378805365],
        [0.14371356079122585, 0.281356015149462, 0.3118265229757413, 0.22310390108357084, 0.039999999999999855],
    ],
    gamma0: 0.15906584442746918,
    e: [-4.4189977167963645, 0.5792348522566612, -0.1992375609534625, 0.09416748369194097, -0.03181316888549165],
    d: [-0.2523433122495462, 0.1603571221029692, -0.11627313434096201, 0.08100664894556328, -0.031813168885493445],
    basis: [
        [1.0, -5.684341886080802e-14, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [
            -25.00000000000054,
            27.780933944065453,
            -3.64147849804948,
            1.252547721169293,
            -0.5920031671846573,
            0.20000000000004903,
            0.0,
            0.0,
        ],
        [
            150.00000000000546,
            -208.0278573009094,
            77.8833760551217,
            -29.16741431783176,
            14.111895563614423,
            -4.80000000000046,
            0.0,
            0.0,
        ],
        [
            -350.00000000001666,
            524.1878839695166,
            -264.89491356823874,
            137.90290440414145,
            -72.39587480540413,
            25.20000000000143,
            0.0,
            0.0,
        ],
        [
            350.00000000001955,
            -543.8283560361617,
            317.67586907996747,
            -202.09087094361547,
            123.04335789979181,
            -44.8000000000017,
            0.0,
            0.0,
        ],
        [
            -126.00000000000782,
            199.88739542348907,
            -127.02285306880094,
            92.10283313613648,
            -64.16737549081745,
            25.20000000000068,
            0.0,
            0.0,
        ],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ],
};

/// The five-stage tableau (order 9).
pub fn tableau5() -> &'static Tableau<5> {
    &TABLEAU5
}

/// `xᵏ` by repeated multiplication: `powi` may round differently between builds, and
/// results must not depend on the optimisation level.
fn ipow(x: f64, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, _| acc * x)
}

/// LU factors of `M = I − h·A·diag(J)`, `J` the stiff Jacobian at each stage: `L` below
/// the diagonal (unit), `U` on and above it with reciprocal pivots on the diagonal, and
/// the row order. Elimination runs without row exchanges when every pivot is healthy
/// (the usual case: `M` is the identity plus a stable matrix), else with partial
/// pivoting; `None` if singular.
///
/// Hand-written rather than nalgebra's fixed-size LU because this is the solver's hot
/// loop, and there nalgebra is slower: `Matrix5::lu().try_inverse()` in place of
/// `inverse(&factor_m(..))` took 157.0 µs against 139.8 µs here for dogfish_1.25
/// (`cargo bench -p hillfit-model --bench simulate -- dogfish_1.25`, divan, medians of 7
/// alternating runs in one session), and its always-pivoting arithmetic moved the
/// outputs by up to 1.3e-12 relative.
#[inline(always)]
fn factor_m<const S: usize>(tab: &Tableau<S>, h: f64, jac: &[f64; S]) -> Option<([[f64; S]; S], [usize; S])> {
    let mut m = [[0.0; S]; S];
    for i in 0..S {
        for j in 0..S {
            m[i][j] = if i == j { 1.0 } else { 0.0 } - h * tab.a[i][j] * jac[j];
        }
    }
    let plain = eliminate(m, false);
    if plain.is_some() { plain } else { eliminate(m, true) }
}

#[inline(always)]
fn eliminate<const S: usize>(mut m: [[f64; S]; S], pivoting: bool) -> Option<([[f64; S]; S], [usize; S])> {
    let mut perm: [usize; S] = std::array::from_fn(|i| i);
    for col in 0..S {
        if pivoting {
            let mut piv = col;
            for r in col + 1..S {
                if m[r][col].abs() > m[piv][col].abs() {
                    piv = r;
                }
            }
            m.swap(col, piv);
            perm.swap(col, piv);
        }
        let d = m[col][col];
        // Without exchanges, a pivot much smaller than its column calls for them.
        let healthy = d.is_finite() && d != 0.0 && (pivoting || (col + 1..S).all(|r| m[r][col].abs() <= 1e3 * d.abs()));
        if !healthy {
            return None;
        }
        let inv = 1.0 / d;
        m[col][col] = inv;
        for r in col + 1..S {
            let f = m[r][col] * inv;
            m[r][col] = f;
            for k in col + 1..S {
                m[r][k] -= f * m[col][k];
            }
        }
    }
    Some((m, perm))
}

/// `M⁻¹` from the factors of [`factor_m`]: each Newton iteration is then a
/// matrix–vector product, whose rows are independent (a triangular solve is a chain).
#[inline(always)]
fn inverse<const S: usize>(lu: &([[f64; S]; S], [usize; S])) -> [[f64; S]; S] {
    let mut inv = [[0.0; S]; S];
    for j in 0..S {
        let mut e = [0.0; S];
        e[j] = 1.0;
        let col = lu_solve(lu, e);
        for i in 0..S {
            inv[i][j] = col[i];
        }
    }
    inv
}

/// Solve with the factors of [`factor_m`].
#[inline(always)]
fn lu_solve<const S: usize>(lu: &([[f64; S]; S], [usize; S]), r: [f64; S]) -> [f64; S] {
    let (m, perm) = lu;
    let mut x: [f64; S] = std::array::from_fn(|i| r[perm[i]]);
    for i in 1..S {
        let mut v = x[i];
        for k in 0..i {
            v -= m[i][k] * x[k];
        }
        x[i] = v;
    }
    for i in (0..S).rev() {
        let mut v = x[i];
        for k in i + 1..S {
            v -= m[i][k] * x[k];
        }
        x[i] = v * m[i][i];
    }
    x
}

/// Newton stops when its predicted remaining error is below this fraction of the
/// tolerance.
const KAPPA: f64 = 1e-4;
/// The previous step's polynomial predicts the stages of a step at most this much
/// longer (extrapolated further it is worse than no prediction).
const PREDICT_RATIO: f64 = 8.0;
/// Last Newton corrections (in units of the tolerance) above which an accepted step's
/// quadratures are re-evaluated at the converged stages rather than linearised.
const FINISH_ABOVE: f64 = 1e-3;
/// How far (relative) a stage inside a step must lie across the switching level for
/// the step to land on that crossing (a step ending across always does).
const EXCURSION: f64 = 1e-5;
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

    /// The first stage on the other side of the switching level than the step's branch
    /// (beyond the landing tolerance), and the crossing before it.
    #[inline(always)]
    fn off_side(&self, level: f64, a: &Self::Attempt, span: Span<'_, N>) -> Option<Crossing> {
        let above = span.above;
        let tol = LANDED * (1.0 + level.abs());
        // Inside the step only an excursion that matters: a brush with the level costs
        // less than landing on it (noisy measured lengths make many).
        let inside = EXCURSION * (1.0 + level.abs());
        let k = (0..S).find(|&i| {
            let off = (a.stage[i][0] - level).abs();
            (a.stage[i][0] > level) != above && off > if i == S - 1 { tol } else { inside }
        })?;
        Some(self.crossing_before(level, k, span, &a.stage))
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

#[cfg(test)]
mod tests {
    use nalgebra::{DMatrix, DVector};

    use super::*;

    /// Bisection of `g` on `[a, b]` (opposite signs at the ends) to machine precision.
    fn bisect(g: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
        let ga = g(a);
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if m <= a || m >= b {
                break;
            }
            if (g(m) > 0.0) == (ga > 0.0) {
                a = m;
            } else {
                b = m;
            }
        }
        0.5 * (a + b)
    }

    /// Nodes and weights of `n`-point Gauss–Legendre quadrature on `[−1, 1]`.
    fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
        let mut x = Vec::with_capacity(n);
        let mut w = Vec::with_capacity(n);
        for i in 0..n {
            // Newton from the Chebyshev-like first guess.
            let mut u = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            for _ in 0..100 {
                let d = n as f64 * (u * legendre(n, u) - legendre(n - 1, u)) / (u * u - 1.0);
                let step = legendre(n, u) / d;
                u -= step;
                if step.abs() < 1e-16 {
                    break;
                }
            }
            let d = n as f64 * (u * legendre(n, u) - legendre(n - 1, u)) / (u * u - 1.0);
            x.push(u);
            w.push(2.0 / ((1.0 - u * u) * d * d));
        }
        (x, w)
    }

    fn legendre(k: usize, u: f64) -> f64 {
        let (mut p0, mut p1) = (1.0, u);
        if k == 0 {
            return 1.0;
        }
        for j in 1..k {
            let p2 = ((2 * j + 1) as f64 * u * p1 - j as f64 * p0) / (j + 1) as f64;
            p0 = p1;
            p1 = p2;
        }
        p1
    }

    /// A dense solve for the tableau's small systems.
    fn solve(rows: Vec<Vec<f64>>, rhs: Vec<f64>) -> Vec<f64> {
        let n = rhs.len();
        let m = DMatrix::from_fn(n, n, |i, j| rows[i][j]);
        m.lu().solve(&DVector::from_vec(rhs)).expect("regular").as_slice().to_vec()
    }

    /// The `S`-stage Radau IIA tableau (S odd, `1 ≤ S < MAX_COEFFS`): the code that
    /// computed [`TABLEAU5`].
    fn compute<const S: usize>() -> Tableau<S> {
        assert!(S % 2 == 1 && S < MAX_COEFFS, "Radau IIA tableau for odd S < {MAX_COEFFS}");
        // Nodes.
        let g = |x: f64| legendre(S, 2.0 * x - 1.0) - legendre(S - 1, 2.0 * x - 1.0);
        let mut c = Vec::with_capacity(S);
        let grid = 20_000;
        let mut prev = (1e-7, g(1e-7));
        for i in 1..=grid {
            let x = 1e-7 + (0.999 - 1e-7) * i as f64 / grid as f64;
            let gx = g(x);
            if (gx > 0.0) != (prev.1 > 0.0) {
                c.push(bisect(g, prev.0, x));
            }
            prev = (x, gx);
        }
        c.push(1.0);
        assert_eq!(c.len(), S, "Radau IIA nodes");
        // A from the Lagrange basis in product form, integrated exactly by S-point
        // Gauss–Legendre quadrature (no Vandermonde system, so no lost digits).
        let (gx, gw) = gauss_legendre(S);
        let lagrange =
            |j: usize, x: f64| (0..S).filter(|&m| m != j).map(|m| (x - c[m]) / (c[j] - c[m])).product::<f64>();
        let mut a = [[0.0; S]; S];
        for i in 0..S {
            for j in 0..S {
                let half = 0.5 * c[i];
                a[i][j] = half * gx.iter().zip(&gw).map(|(&u, &w)| w * lagrange(j, half * (u + 1.0))).sum::<f64>();
            }
        }
        // γ₀: the real eigenvalue of A.
        let char_poly = |l: f64| DMatrix::from_fn(S, S, |i, j| a[i][j] - if i == j { l } else { 0.0 }).determinant();
        let mut gamma0 = f64::NAN;
        let mut prev = (1e-4, char_poly(1e-4));
        for i in 1..=4000 {
            let l = 1e-4 + i as f64 * (1.0 / 4000.0);
            let v = char_poly(l);
            if (v > 0.0) != (prev.1 > 0.0) {
                gamma0 = bisect(char_poly, prev.0, l);
                break;
            }
            prev = (l, v);
        }
        assert!(gamma0.is_finite(), "real eigenvalue of A");
        // Embedded weights b̂ of order S with b̂₀ = γ₀: Σ b̂ᵢ cᵢᵏ = 1/(k+1) − γ₀·[k = 0].
        let vt: Vec<Vec<f64>> = (0..S).map(|k| (0..S).map(|i| ipow(c[i], k)).collect()).collect();
        let rhs = (0..S).map(|k| 1.0 / (k + 1) as f64 - if k == 0 { gamma0 } else { 0.0 }).collect();
        let bhat = solve(vt, rhs);
        let d: [f64; S] = std::array::from_fn(|i| bhat[i] - a[S - 1][i]);
        // e = dᵀA⁻¹: Aᵀe = d.
        let at: Vec<Vec<f64>> = (0..S).map(|i| (0..S).map(|j| a[j][i]).collect()).collect();
        let ev = solve(at, d.to_vec());
        let e = std::array::from_fn(|i| ev[i]);
        // Interpolant through θ = 0, c₁, …, c_S.
        let nodes: Vec<f64> = std::iter::once(0.0).chain(c.iter().copied()).collect();
        let v: Vec<Vec<f64>> = (0..=S).map(|m| (0..=S).map(|k| ipow(nodes[m], k)).collect()).collect();
        let mut basis = [[0.0; MAX_COEFFS]; MAX_COEFFS];
        for m in 0..=S {
            let col = solve(v.clone(), (0..=S).map(|r| if r == m { 1.0 } else { 0.0 }).collect());
            for k in 0..=S {
                basis[k][m] = col[k];
            }
        }
        Tableau { c: std::array::from_fn(|i| c[i]), a, gamma0, e, d, basis }
    }

    /// B(2S−1): Σ bᵢ cᵢ^(k−1) = 1/k; C(S): Σⱼ aᵢⱼ cⱼ^(k−1) = cᵢᵏ/k; and the interpolation
    /// basis reproduces the nodes.
    fn check_order_conditions<const S: usize>(t: &Tableau<S>, tol: f64) {
        for k in 1..=2 * S - 1 {
            let s: f64 = (0..S).map(|i| t.a[S - 1][i] * t.c[i].powi(k as i32 - 1)).sum();
            assert!((s - 1.0 / k as f64).abs() < tol, "S = {S}: B({k}) off by {}", s - 1.0 / k as f64);
        }
        for i in 0..S {
            for k in 1..=S {
                let s: f64 = (0..S).map(|j| t.a[i][j] * t.c[j].powi(k as i32 - 1)).sum();
                assert!((s - t.c[i].powi(k as i32) / k as f64).abs() < tol, "S = {S}: C({k}) at node {i}");
            }
        }
        let nodes: Vec<f64> = std::iter::once(0.0).chain(t.c.iter().copied()).collect();
        for (n, &th) in nodes.iter().enumerate() {
            for m in 0..=S {
                let p: f64 = (0..=S).map(|k| t.basis[k][m] * ipow(th, k)).sum();
                let want = if m == n { 1.0 } else { 0.0 };
                assert!((p - want).abs() < 1e3 * tol, "S = {S}: basis {m} at node {n}: {p}");
            }
        }
    }

    #[test]
    fn tableaus_satisfy_their_order_conditions() {
        check_order_conditions(&TABLEAU5, 1e-14);
        let t3 = compute::<3>();
        check_order_conditions(&t3, 1e-14);
        check_order_conditions(&compute::<5>(), 1e-14);
        check_order_conditions(&compute::<7>(), 1e-14);
        // Hairer's RADAU5: 1/γ₀ = 3.637834252744496 for S = 3.
        assert!((1.0 / t3.gamma0 - 3.637_834_252_744_496).abs() < 1e-11);
    }

    #[test]
    fn the_constant_tableau_is_the_computed_one() {
        let t = compute::<5>();
        let close = |what: &str, x: f64, y: f64, scale: f64| {
            assert!((x - y).abs() <= 1e-13 * scale.max(1.0), "{what}: constant {x} vs computed {y}");
        };
        for i in 0..5 {
            close("c", TABLEAU5.c[i], t.c[i], 1.0);
            close("e", TABLEAU5.e[i], t.e[i], 1.0);
            close("d", TABLEAU5.d[i], t.d[i], 1.0);
            for j in 0..5 {
                close("a", TABLEAU5.a[i][j], t.a[i][j], 1.0);
            }
        }
        close("gamma0", TABLEAU5.gamma0, t.gamma0, 1.0);
        // The basis solves a Vandermonde system with entries up to ~500: its rounding
        // is relative to the row's size.
        for k in 0..MAX_COEFFS {
            let row = TABLEAU5.basis[k].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for m in 0..MAX_COEFFS {
                close("basis", TABLEAU5.basis[k][m], t.basis[k][m], 10.0 * row);
            }
        }
    }
}
