//! A stiffly accurate Rosenbrock solver (Rodas5P, Steinebach 2023, order 5(4) with an
//! order-4 continuous extension) for the model's structure, MODEL.md §6: one stiff
//! state `y₀` whose rate depends on `(t, y₀)`, plus quadratures `y₁…` (work, heat, …)
//! whose rates depend on `(t, y₀)` only. The Jacobian then has a single non-zero column,
//! so each stage's "linear solve" is one division; that column and `∂f/∂t` come exactly
//! from dual numbers. Rodas5P keeps its order on stiff problems whose solution follows a
//! slowly varying quasi-steady state (the Prothero–Robinson test), the situation of a
//! weakly activated muscle.
//!
//! The right-hand side is split into a part that depends on time only (activation,
//! MTU velocity, heat-rate factors: the costly transcendental functions) and a part that
//! depends on the state. Stages sharing a time share the time part, and the end of an
//! accepted step becomes the start of the next, so a step of 8 stages evaluates the
//! time part 5 times.
//!
//! It runs under the shared controller ([`super::Driver`]), like Radau IIA: the same
//! branch holding, landings and hold on the floor.

use super::{
    Attempted, Crossing, EXCURSION, LANDED, MAX_COEFFS, Method, Span, StartRates, Stats, Step, System, crossing_between,
};
use crate::real::Dual2;

/// The derivative directions of the dual numbers the solvers seed: the stiff state
/// `y₀` and time (the Rosenbrock method's `∂f/∂y₀` and `∂f/∂t`).
const STATE: usize = 0;
const TIME: usize = 1;

const STAGES: usize = 8;
// Rodas5P (Steinebach 2023, BIT Numer. Math. 63:27) in the transformed form of
// Hairer & Wanner: (I/(hγ) − J)·kᵢ = f(t + cᵢh, y + Σ aᵢⱼkⱼ) + Σ (Cᵢⱼ/h)·kⱼ + h·dᵢ·∂f/∂t.
const GAMMA: f64 = 0.211_937_563_194_290_14;
const A6: [f64; 5] =
    [-7.502846399306121, 2.561846144803919, -11.627539656261098, -0.18268767659942256, 0.030198172008377946];
const A: [[f64; STAGES - 1]; STAGES] = [
    [0.0; 7],
    [3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [2.849394379747939, 0.45842242204463923, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-6.954028509809101, 2.489845061869568, -10.358996098473584, 0.0, 0.0, 0.0, 0.0],
    [2.8029986275628964, 0.5072464736228206, -0.3988312541770524, -0.04721187230404641, 0.0, 0.0, 0.0],
    [A6[0], A6[1], A6[2], A6[3], A6[4], 0.0, 0.0],
    [A6[0], A6[1], A6[2], A6[3], A6[4], 1.0, 0.0],
    [A6[0], A6[1], A6[2], A6[3], A6[4], 1.0, 1.0],
];
const C: [[f64; STAGES - 1]; STAGES] = [
    [0.0; 7],
    [-14.155112264123755, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-17.97296035885952, -2.859693295451294, 0.0, 0.0, 0.0, 0.0, 0.0],
    [147.12150275711716, -1.41221402718213, 71.68940251302358, 0.0, 0.0, 0.0, 0.0],
    [165.43517024871676, -0.4592823456491126, 42.90938336958603, -5.961986721573306, 0.0, 0.0, 0.0],
    [24.854864614690072, -3.0009227002832186, 47.4931110020768, 5.5814197821558125, -0.6610691825249471, 0.0, 0.0],
    [
        30.91273214028599,
        -3.1208243349937974,
        77.79954646070892,
        34.28646028294783,
        -19.097331116725623,
        -28.087943162872662,
        0.0,
    ],
    [
        37.80277123390563,
        -3.2571969029072276,
        112.26918849496327,
        66.9347231244047,
        -40.06618937091002,
        -54.66780262877968,
        -9.48861652309627,
    ],
];
/// Stage times `cᵢ`; stages 6–8 all sit at the end of the step.
const CT: [f64; 5] = [0.0, 0.6358126895828704, 0.4095798393397535, 0.9769306725060716, 0.4288403609558664];
const D: [f64; 5] =
    [0.21193756319429014, -0.42387512638858027, -0.3384627126235924, 1.8046452872882734, 2.325825639765069];
/// Dense output: `y(θ) = (1−θ)·y0 + θ·(y1 + (1−θ)·(K1 + θ·(K2 + θ·K3)))`, `Kⱼ = Σ Hⱼᵢ·kᵢ`.
const H: [[f64; STAGES]; 3] = [
    [
        25.948786856663858,
        -2.5579724845846235,
        10.433815404888879,
        -2.3679251022685204,
        0.524948541321073,
        1.1241088310450404,
        0.4272876194431874,
        -0.17202221070155493,
    ],
    [
        -9.91568850695171,
        -0.9689944594115154,
        3.0438037242978453,
        -24.495224566215796,
        20.176138334709044,
        15.98066361424651,
        -6.789040303419874,
        -6.710236069923372,
    ],
    [
        11.419903575922262,
        2.8879645146136994,
        72.92137995996029,
        80.12511834622643,
        -52.072871366152654,
        -59.78993625266729,
        -0.15582684282751913,
        4.883087185713722,
    ],
];

/// The quadratures' share of a step as fixed weights. For a component whose rate does
/// not depend on itself, the stage recursion `kᵢ = hγ·(Fᵢ + h·dᵢ·T + Σ (Cᵢⱼ/h)·kⱼ + J·κᵢ)`
/// (`F` its stage rates, `T` its `∂f/∂t`, `J·κᵢ` the stiff stage's pull) is linear:
/// `k = hγ·M·G + h²γ·M·d·T` with `M = (I − γC)⁻¹` and `Gᵢ = Fᵢ + J·κᵢ`. The update, the
/// error estimate and the dense-output coefficients are then dot products with `G`.
struct QuadWeights {
    /// Update: `Δy = h·Σ bᵢGᵢ + h²·bt·T`.
    b: [f64; STAGES],
    bt: f64,
    /// Error estimate (the last stage).
    e: [f64; STAGES],
    et: f64,
    /// Dense-output coefficients `K₁…K₃`.
    dense: [[f64; STAGES]; 3],
    dense_t: [f64; 3],
}

const QUAD: QuadWeights = quad_weights();

/// `M = I + γ·C·M`, unit lower triangular.
const fn quad_m() -> [[f64; STAGES]; STAGES] {
    let mut m = [[0.0; STAGES]; STAGES];
    let mut i = 0;
    while i < STAGES {
        let mut j = 0;
        while j <= i {
            let mut v = if i == j { 1.0 } else { 0.0 };
            let mut l = j;
            while l < i {
                v += GAMMA * C[i][l] * m[l][j];
                l += 1;
            }
            m[i][j] = v;
            j += 1;
        }
        i += 1;
    }
    m
}

/// Row vectors `w` of the update (the last row of `A`, then 1), the error (`e₈`) and
/// the dense output (`Hᵣ`).
const fn quad_rows() -> [[f64; STAGES]; 5] {
    let mut rows = [[0.0; STAGES]; 5];
    let mut r = 0;
    while r < 5 {
        let mut i = 0;
        while i < STAGES {
            rows[r][i] = match r {
                0 => {
                    if i < STAGES - 1 {
                        A[STAGES - 1][i]
                    } else {
                        1.0
                    }
                }
                1 => {
                    if i == STAGES - 1 {
                        1.0
                    } else {
                        0.0
                    }
                }
                _ => H[r - 2][i],
            };
            i += 1;
        }
        r += 1;
    }
    rows
}

const fn quad_weights() -> QuadWeights {
    let m = quad_m();
    // M·d, with d = D on the first five stages and 0 on the last three.
    let mut md = [0.0; STAGES];
    let mut i = 0;
    while i < STAGES {
        let mut j = 0;
        while j < 5 {
            md[i] += m[i][j] * D[j];
            j += 1;
        }
        i += 1;
    }
    // γ·wᵀ·M and γ·wᵀ·M·d for each row vector w.
    let rows = quad_rows();
    let mut out = [[0.0; STAGES]; 5];
    let mut out_t = [0.0; 5];
    let mut r = 0;
    while r < 5 {
        let mut j = 0;
        while j < STAGES {
            let mut v = 0.0;
            let mut i = j;
            while i < STAGES {
                v += rows[r][i] * m[i][j];
                i += 1;
            }
            out[r][j] = GAMMA * v;
            out_t[r] += GAMMA * rows[r][j] * md[j];
            j += 1;
        }
        r += 1;
    }
    QuadWeights {
        b: out[0],
        bt: out_t[0],
        e: out[1],
        et: out_t[1],
        dense: [out[2], out[3], out[4]],
        dense_t: [out_t[2], out_t[3], out_t[4]],
    }
}

/// Rodas5P as a [`Method`] of the [`super::Driver`].
#[derive(Clone, Copy, Debug, Default)]
pub struct Rodas5p;

/// What one attempted step produced.
pub struct Attempt<const N: usize, A> {
    y: [f64; N],
    err: f64,
    /// Stiff stages `κᵢ`.
    kappa: [f64; STAGES],
    /// Quadrature stage terms `Gᵢ` (component 0 unused).
    g: [[f64; N]; STAGES],
    /// `h` and the quadratures' `∂f/∂t`, for the dense output.
    h: f64,
    ft: [f64; N],
    /// Time part at the end of the step, on dual numbers (the next step's start).
    end: A,
}

impl<const N: usize, A: Copy> Attempted<N, A> for Attempt<N, A> {
    fn end_state(&self) -> [f64; N] {
        self.y
    }
    fn err(&self) -> f64 {
        self.err
    }
    fn end_at(&self) -> A {
        self.end
    }
}

impl<const N: usize, Y: System<N>> Method<N, Y> for Rodas5p {
    /// The time part on dual numbers: its time derivative gives `∂f/∂t`.
    type At = Y::At<Dual2>;
    type Attempt = Attempt<N, Y::At<Dual2>>;
    const MAX_GROWTH: f64 = 6.0;

    /// `0.9·err^(−1/5)` of an order-5(4) pair (`ln` and `exp` cost less than `powf`).
    #[inline(always)]
    fn factor(err: f64) -> f64 {
        0.9 * (-0.2 * err.ln()).exp()
    }

    fn at(sys: &Y, t: f64) -> Y::At<Dual2> {
        sys.at(Dual2::variable(t, TIME))
    }

    fn value(at: &Y::At<Dual2>) -> Y::At<f64> {
        Y::value_of(at)
    }

    /// The Jacobian column and `∂f/∂t` at `(t, y₀)`, exact, by dual numbers.
    fn start_rates(sys: &Y, at: &Y::At<Dual2>, y0: f64, above: bool) -> StartRates<N> {
        let fd = sys.rates(at, Dual2::variable(y0, STATE), above);
        StartRates {
            f0: std::array::from_fn(|i| fd[i].v),
            jac: std::array::from_fn(|i| fd[i].d[STATE]),
            ft: std::array::from_fn(|i| fd[i].d[TIME]),
        }
    }

    fn begin(&mut self) {}

    /// One Rodas5P step from `t` to `t_new`; `None` when a stage is not finite.
    fn attempt(&mut self, sys: &Y, span: Span<'_, N>, tol: (f64, f64), stats: &mut Stats) -> Option<Self::Attempt> {
        let (h, y, f) = (span.h(), span.y, span.f);
        let end = sys.at(Dual2::variable(span.t_new, TIME));
        let end_value = Y::value_of(&end);
        let (kappa, g, y_last) = stages(sys, span, &end_value, stats)?;
        let mut ynew = [0.0; N];
        let mut est = [0.0; N];
        // The last stage's argument already holds y₀ + Σ a₈ⱼκⱼ.
        ynew[0] = y_last + kappa[STAGES - 1];
        est[0] = kappa[STAGES - 1];
        for i in 1..N {
            let (mut b, mut e) = (QUAD.bt * h * f.ft[i], QUAD.et * h * f.ft[i]);
            for (gs, (qb, qe)) in g.iter().zip(QUAD.b.iter().zip(&QUAD.e)) {
                b += qb * gs[i];
                e += qe * gs[i];
            }
            ynew[i] = y[i] + h * b;
            est[i] = h * e;
        }
        let err = error_norm::<N, Y>(tol, sys.scale0(&end_value), y, &ynew, &est);
        if !err.is_finite() || ynew.iter().any(|v| !v.is_finite()) {
            return None;
        }
        Some(Attempt { y: ynew, err, kappa, g, h, ft: f.ft, end })
    }

    /// Where the step left its branch's side, the crossing on its dense output (see
    /// `first_crossing`). Judged by the end state alone, a `V_CE` that crosses 0 and
    /// returns within one step kept the other branch's heat rate over the whole step
    /// (6e-5 of the turnover on a 275 Hz calcium work loop with a slow buffer).
    fn off_side(&self, level: f64, a: &Self::Attempt, span: Span<'_, N>) -> Option<Crossing> {
        first_crossing(level, &a.step(span.t, span.t_new, span.y, &a.y, false), span.above)
    }

    fn step(&self, a: &Self::Attempt, span: Span<'_, N>, y1: &[f64; N], _all: bool) -> Step<N> {
        a.step(span.t, span.t_new, span.y, y1, true)
    }

    fn finish(&mut self, _sys: &Y, _a: &mut Self::Attempt, _span: Span<'_, N>, _stats: &mut Stats) {}

    fn accepted(&mut self, _t: f64, _h: f64, _step: &Step<N>) {}
}

/// Interior points of a step's continuous extension at which [`first_crossing`] looks
/// for an excursion across the switching level.
const SIDE_SAMPLES: usize = 8;

/// Whether `step` (on the branch `above`) left its side of `level`, and where: it did if
/// its end lies across beyond the landing tolerance, or one of the samples
/// `θ = j/SIDE_SAMPLES` by more than [`EXCURSION`]; the crossing is then located between
/// the last sample on the side and the first one across (beyond the landing tolerance).
/// `None` when it did not, `AtStart` when the step starts across or leaves at its start.
fn first_crossing<const N: usize>(level: f64, step: &Step<N>, above: bool) -> Option<Crossing> {
    let tol = LANDED * (1.0 + level.abs());
    let inside = EXCURSION * (1.0 + level.abs());
    let h = step.t1 - step.t0;
    let off = |g: f64| if (g > 0.0) != above { g.abs() } else { 0.0 };
    let g_end = step.y1[0] - level;
    // The bracket of the first departure: the last point on the side before it, and it.
    let mut last = (step.t0, step.y0[0] - level);
    let mut first = None;
    let mut left = off(g_end) > tol;
    for j in 1..SIDE_SAMPLES {
        let t = step.t0 + h * j as f64 / SIDE_SAMPLES as f64;
        let g = step.at0(t) - level;
        let o = off(g);
        if first.is_none() {
            if o > tol { first = Some((t, g)) } else { last = (t, g) }
        }
        if o > inside {
            left = true;
            break;
        }
    }
    if !left {
        return None;
    }
    if off(step.y0[0] - level) > tol {
        return Some(Crossing::AtStart);
    }
    let (ta, ga) = last;
    let (tb, gb) = first.unwrap_or((step.t1, g_end));
    if ga.abs() <= tol || (ga > 0.0) == (gb > 0.0) {
        return Some(if ta - step.t0 <= 1e-6 * h { Crossing::AtStart } else { Crossing::At(ta) });
    }
    Some(crossing_between(step, level, (ta, ga), (tb, gb)))
}

/// Stiff stages `κ`, quadrature stage terms `G` and the last stage's stiff argument.
type Stages<const N: usize> = ([f64; STAGES], [[f64; N]; STAGES], f64);

/// On the floor with a rate that does not leave it (a slack SEE), the stiff component
/// stays there if it does so at every stage: `κ = 0`, and the quadratures integrate
/// their rates (`rates_at(stage, y₀)`) on the floor. `None` when the state is not held.
#[inline(always)]
fn held_on_floor<const N: usize>(
    floor: Option<f64>,
    (y0, f0): (f64, f64),
    rates_at: impl Fn(usize, f64) -> [f64; N],
    stats: &mut Stats,
) -> Option<Stages<N>> {
    let floor = floor?;
    if !(y0 <= floor && f0 <= 0.0) {
        return None;
    }
    let g: [[f64; N]; STAGES] = std::array::from_fn(|st| rates_at(st, floor));
    stats.evaluations += STAGES;
    g.iter().all(|gs| gs[0] <= 0.0).then_some(([0.0; STAGES], g, floor))
}

/// The eight stages of a step. `(I/(hγ) − J)·k = r` with `J = [jac, 0, …]`: the stiff
/// stage is `κ = r₀/denom`; the quadratures follow from their stage terms `Gᵢ` by fixed
/// weights ([`QuadWeights`]). A state held on the floor takes no stages. `None` when
/// the stiff system is singular.
fn stages<const N: usize, Y: System<N>>(
    sys: &Y,
    span: Span<'_, N>,
    end_value: &Y::At<f64>,
    stats: &mut Stats,
) -> Option<Stages<N>> {
    let Span { t, y, f, above, .. } = span;
    let h = span.h();
    // The stages' rates at a stiff state: stages 6–8 sit at the end of the step.
    let rates_at = |st: usize, p: f64| {
        if st < 5 { sys.rates(&sys.at(t + CT[st] * h), p, above) } else { sys.rates(end_value, p, above) }
    };
    if let Some(held) = held_on_floor(sys.floor0(), (y[0], f.f0[0]), rates_at, stats) {
        return Some(held);
    }
    let (jac, ft) = (&f.jac, &f.ft);
    let denom = 1.0 / (h * GAMMA) - jac[0];
    if !(denom.is_finite() && denom.abs() > 1e-300) {
        return None;
    }
    let inv_denom = 1.0 / denom;
    let inv_h = 1.0 / h;
    let mut kappa = [0.0; STAGES];
    let mut g = [[0.0; N]; STAGES];
    // Each stage's Σ aᵢⱼκⱼ and Σ (Cᵢⱼ/h)·κⱼ are accumulated as the κⱼ arrive, so that a
    // stage waits only for the previous κ, not for a sum over all of them: the stages
    // form one serial chain, and its latency is the step's cost.
    let mut u_acc = [y[0]; STAGES];
    let mut r_acc = [0.0; STAGES];
    for st in 0..5 {
        r_acc[st] = h * D[st] * ft[0];
    }
    for st in 0..STAGES {
        let fs = if st == 0 { f.f0 } else { rates_at(st, u_acc[st]) };
        let k0 = (fs[0] + r_acc[st]) * inv_denom;
        kappa[st] = k0;
        for later in st + 1..STAGES {
            u_acc[later] += A[later][st] * k0;
            r_acc[later] += inv_h * C[later][st] * k0;
        }
        for i in 1..N {
            g[st][i] = fs[i] + jac[i] * k0;
        }
    }
    stats.evaluations += STAGES - 1;
    Some((kappa, g, u_acc[STAGES - 1]))
}

/// RMS of the scaled error estimates `est`, component 0 in physical units (`w`).
fn error_norm<const N: usize, Y: System<N>>(
    (rtol, atol): (f64, f64),
    w: f64,
    y: &[f64; N],
    ynew: &[f64; N],
    est: &[f64; N],
) -> f64 {
    let mut sum = 0.0f64;
    for i in 0..Y::CONTROLLED {
        let f = if i == 0 { w } else { 1.0 };
        let sc = atol + rtol * f * y[i].abs().max(ynew[i].abs());
        sum += (f * est[i] / sc).powi(2);
    }
    (sum / Y::CONTROLLED as f64).sqrt()
}

impl<const N: usize, A> Attempt<N, A> {
    /// The step from `t` (state `y`) with its dense output,
    /// `y(θ) = (1−θ)·y0 + θ·(y1 + (1−θ)·(K1 + θ·K2 + θ²·K3))` in monomials.
    /// `y1` is the end state (the attempt's, or its projection); of component 0 only
    /// unless `all` (the side check needs the stiff state alone).
    fn step(&self, t: f64, t_new: f64, y: &[f64; N], y1: &[f64; N], all: bool) -> Step<N> {
        let mut poly = [[0.0; MAX_COEFFS]; N];
        for (i, pi) in poly.iter_mut().enumerate().take(if all { N } else { 1 }) {
            let k: [f64; 3] = std::array::from_fn(|r| {
                if i == 0 {
                    (0..STAGES).map(|j| H[r][j] * self.kappa[j]).sum::<f64>()
                } else {
                    let mut v = QUAD.dense_t[r] * self.h * self.ft[i];
                    for st in 0..STAGES {
                        v += QUAD.dense[r][st] * self.g[st][i];
                    }
                    self.h * v
                }
            });
            pi[..5].copy_from_slice(&[y[i], y1[i] - y[i] + k[0], k[1] - k[0], k[2] - k[1], -k[2]]);
        }
        Step::bare(t, t_new, *y, *y1, poly, 5)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_problems::Prothero;

    fn fixed_step_error(sys: &Prothero, h: f64) -> [f64; 2] {
        let mut stats = Stats::default();
        let mut y = [0.0, 0.0];
        let mut t = 0.0;
        for _ in 0..(1.0 / h).round() as usize {
            let at = <Rodas5p as Method<2, Prothero>>::at(sys, t);
            let f = <Rodas5p as Method<2, Prothero>>::start_rates(sys, &at, y[0], false);
            let span = Span { t, t_new: t + h, y: &y, f: &f, above: false };
            y = Rodas5p.attempt(sys, span, (1.0, 1.0), &mut stats).map_or([f64::NAN; 2], |a| a.y);
            t += h;
        }
        [y[0] - t.sin(), y[1] - (1.0 - t.cos())]
    }

    #[test]
    fn fifth_order_when_smooth_and_no_order_collapse_when_stiff() {
        let sys = Prothero { lambda: -1.0 };
        let (e1, e2) = (fixed_step_error(&sys, 0.05), fixed_step_error(&sys, 0.025));
        for i in 0..2 {
            let order = (e1[i] / e2[i]).abs().log2();
            assert!(order > 3.8, "non-stiff component {i}: observed order {order}");
        }
        // Very stiff: the error stays tiny (Rodas5 or Rodas4 would lose orders here).
        let sys = Prothero { lambda: -1e6 };
        let e = fixed_step_error(&sys, 0.05);
        assert!(e[0].abs() < 1e-12 && e[1].abs() < 1e-11, "stiff errors {e:?}");
    }
}
