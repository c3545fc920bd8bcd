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
//! The solver integrates one smooth piece `[t0, t1]` at a time: callers cut the run at
//! every known discontinuity (gate edges, train onsets), so no step crosses one.

use crate::error::SimError;
use crate::real::{Dual1, Dual2, Real};

/// The derivative directions of the dual numbers the solvers seed: the stiff state
/// `y₀` and time (the Rosenbrock method's `∂f/∂y₀` and `∂f/∂t`).
const STATE: usize = 0;
const TIME: usize = 1;

/// A system `y' = f(t, y₀)` of `N` components, component 0 stiff.
pub trait System<const N: usize> {
    /// Everything the rates need that depends on time alone.
    type At<T: Real>: Copy;
    /// The time part at `t`.
    fn at<T: Real>(&self, t: T) -> Self::At<T>;
    /// The values of a time part computed on dual numbers.
    fn value_of(at: &Self::At<Dual2>) -> Self::At<f64>;
    /// A time part as dual-number constants (for `∂f/∂y₀` alone).
    fn lift(at: &Self::At<f64>) -> Self::At<Dual1>;
    /// The rates and `∂f₀/∂y₀` (systems may skip the quadratures' derivatives).
    fn rates_jac0(&self, at: &Self::At<f64>, y0: f64, above: bool) -> ([f64; N], f64) {
        let fd = self.rates(&Self::lift(at), Dual1::variable(y0, 0), above);
        (std::array::from_fn(|i| fd[i].v), fd[0].d[0])
    }
    /// The rates at a time part and state `y₀`. `above` says on which side of
    /// [`System::switch_level`] the current step lies: the formulas of that side apply,
    /// continued across the level, so that the right-hand side is smooth over the step
    /// (systems without a switching level ignore it).
    fn rates<T: Real>(&self, at: &Self::At<T>, y0: T, above: bool) -> [T; N];
    /// Factor turning component 0 into the physical quantity the tolerances apply to
    /// (the model integrates `p = P/Act_e`, but `atol` is in units of `P`).
    fn scale0(&self, _at: &Self::At<f64>) -> f64 {
        1.0
    }
    /// Time derivative of [`System::scale0`].
    fn scale0_rate(&self, _at: &Self::At<f64>) -> f64 {
        0.0
    }
    /// Projection of component 0 after each accepted step (identity by default).
    fn project0(&self, y0: f64) -> f64 {
        y0
    }
    /// The lower bound of component 0 that [`System::project0`] enforces, if any: where
    /// the state sits on it with a rate that does not point away, it stays there.
    fn floor0(&self) -> Option<f64> {
        None
    }
    /// A level of component 0 at which the rates have a kink or jump (the model:
    /// `p = 1`, where `V_CE` changes sign). Steps land on its crossings instead of
    /// straddling them.
    fn switch_level(&self) -> Option<f64> {
        None
    }
    /// How many leading components the error control watches (the rest are
    /// diagnostics integrated alongside).
    const CONTROLLED: usize = N;
}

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

/// Most coefficients a step's interpolant carries (degree ≤ 7).
pub const MAX_COEFFS: usize = 8;

/// One accepted step with its continuous extension: per component a polynomial in
/// `θ = (t − t0)/(t1 − t0)`, `y(θ) = Σ aₖθᵏ` (degree 4 for Rodas5P's dense output, the
/// collocation polynomial for Radau IIA).
#[derive(Clone, Copy, Debug)]
pub struct Step<const N: usize> {
    pub t0: f64,
    pub t1: f64,
    pub y0: [f64; N],
    pub y1: [f64; N],
    /// [`System::scale0`] at `t0` and `t1`.
    pub scale: [f64; 2],
    /// [`System::scale0_rate`] at `t0` and `t1`.
    pub scale_rate: [f64; 2],
    poly: [[f64; MAX_COEFFS]; N],
    coeffs: usize,
}

impl<const N: usize> Step<N> {
    /// A step without scale information (for locating crossings).
    pub(crate) fn bare(
        t0: f64,
        t1: f64,
        y0: [f64; N],
        y1: [f64; N],
        poly: [[f64; MAX_COEFFS]; N],
        coeffs: usize,
    ) -> Self {
        Self { t0, t1, y0, y1, scale: [1.0; 2], scale_rate: [0.0; 2], poly, coeffs }
    }

    pub(crate) fn with_scales(mut self, scale: [f64; 2], scale_rate: [f64; 2]) -> Self {
        self.scale = scale;
        self.scale_rate = scale_rate;
        self
    }

    fn theta(&self, t: f64) -> f64 {
        ((t - self.t0) / (self.t1 - self.t0)).clamp(0.0, 1.0)
    }

    /// The coefficients of component 0's interpolant (zero beyond its degree).
    pub(crate) fn poly0(&self) -> [f64; MAX_COEFFS] {
        self.poly[0]
    }

    /// Interpolated state at `t ∈ [t0, t1]`.
    pub fn at(&self, t: f64) -> [f64; N] {
        let th = self.theta(t);
        std::array::from_fn(|i| self.poly[i][..self.coeffs].iter().rev().fold(0.0, |acc, &c| acc * th + c))
    }

    /// Component 0 of the interpolant at `t ∈ [t0, t1]`.
    pub fn at0(&self, t: f64) -> f64 {
        let th = self.theta(t);
        self.poly[0][..self.coeffs].iter().rev().fold(0.0, |acc, &c| acc * th + c)
    }

    /// Time derivative of the interpolant of component `i` at `t ∈ [t0, t1]`.
    pub fn rate_at(&self, i: usize, t: f64) -> f64 {
        let th = self.theta(t);
        let mut d = 0.0;
        for k in (1..self.coeffs).rev() {
            d = d * th + k as f64 * self.poly[i][k];
        }
        d / (self.t1 - self.t0)
    }
}

/// How close to the switching level (relative) a step's end counts as on it.
pub(crate) const LANDED: f64 = 1e-9;

/// What an attempted step whose end lies on the other side of the switching level than
/// its branch says about the crossing.
pub(crate) enum Crossing {
    /// The step ends on the level, or crosses it only at its very end: accept it.
    None,
    /// Component 0 crosses the level at this interior time: land there.
    At(f64),
    /// The crossing is at the start (or the step never was on its branch's side): the
    /// step must be redone on the other branch.
    AtStart,
}

/// Locate the crossing of `level` by component 0 on the interpolant of an attempted step.
pub(crate) fn crossing<const N: usize>(level: f64, step: &Step<N>) -> Crossing {
    let tol = LANDED * (1.0 + level.abs());
    let (t, t_new) = (step.t0, step.t1);
    let (g0, g1) = (step.y0[0] - level, step.y1[0] - level);
    if g1.abs() <= tol {
        return Crossing::None;
    }
    if g0.abs() <= tol || (g0 > 0.0) == (g1 > 0.0) {
        return Crossing::AtStart;
    }
    let h = t_new - t;
    let tr = find_root(|tt| step.at0(tt) - level, t, t_new, g0, g1, 1e-12 * h);
    if tr - t <= 1e-6 * h {
        Crossing::AtStart
    } else if tr < t_new {
        Crossing::At(tr)
    } else {
        Crossing::None
    }
}

/// A root of `g` in `[a, b]`, given `g(a)` and `g(b)` of opposite signs, by the Illinois
/// variant of regula falsi, to `xtol` in the abscissa.
pub fn find_root<G: FnMut(f64) -> f64>(mut g: G, mut a: f64, mut b: f64, mut ga: f64, mut gb: f64, xtol: f64) -> f64 {
    let mut side = 0i8;
    for _ in 0..100 {
        if (b - a).abs() <= xtol {
            break;
        }
        let mut c = (a * gb - b * ga) / (gb - ga);
        if !(c > a.min(b) && c < a.max(b)) {
            c = 0.5 * (a + b);
        }
        let gc = g(c);
        if gc == 0.0 {
            return c;
        }
        if (gc > 0.0) == (gb > 0.0) {
            b = c;
            gb = gc;
            if side == -1 {
                ga *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            ga = gc;
            if side == 1 {
                gb *= 0.5;
            }
            side = 1;
        }
    }
    if ga.abs() < gb.abs() { a } else { b }
}

/// The step-size factor `0.9·err^(−1/5)` of an order-5(4) pair (`ln` and `exp` cost
/// less than `powf`).
#[inline(always)]
fn step_factor(err: f64) -> f64 {
    0.9 * (-0.2 * err.ln()).exp()
}

/// The next attempt from `t` towards `stop` with the proposed step `h`: the step, whether
/// it reaches `stop` (then exactly), and its end; an error when the step budget is spent
/// or the step has collapsed. Shared by the integrators.
pub(crate) fn next_step(
    stats: &Stats,
    max_steps: usize,
    h: f64,
    t: f64,
    stop: f64,
) -> Result<(f64, bool, f64), SimError> {
    if stats.steps + stats.rejected >= max_steps {
        return Err(SimError::TooManySteps { time: t, max_steps });
    }
    let remaining = stop - t;
    let last = h >= remaining * (1.0 - 1e-12);
    let h = if last { remaining } else { h };
    if h <= 1e-14 * t.abs().max(1e-3) && !last {
        return Err(SimError::StepSizeTooSmall { time: t, step: h });
    }
    Ok((h, last, if last { stop } else { t + h }))
}

/// Counters of solver work.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    pub steps: usize,
    pub rejected: usize,
    /// Evaluations of the state part of the right-hand side.
    pub evaluations: usize,
}

/// The adaptive Rodas5P integrator. It keeps its step size between calls, so a run cut
/// into pieces continues smoothly.
#[derive(Clone, Debug)]
pub struct Rodas {
    pub rtol: f64,
    pub atol: f64,
    /// Step budget over the integrator's life (a guard inside optimisations).
    pub max_steps: usize,
    h: f64,
    pub stats: Stats,
}

/// What one attempted step produced.
struct Attempt<const N: usize, A> {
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

impl Rodas {
    pub fn new(rtol: f64, atol: f64) -> Self {
        Self { rtol, atol, max_steps: 5_000_000, h: 0.0, stats: Stats::default() }
    }

    /// Integrate `sys` from `t0` to `t1`, updating `y` in place, calling `observe` on
    /// every accepted step.
    pub fn integrate<const N: usize, S: System<N>, F: FnMut(&Step<N>)>(
        &mut self,
        sys: &S,
        t0: f64,
        t1: f64,
        y: &mut [f64; N],
        mut observe: F,
    ) -> Result<(), SimError> {
        let mut t = t0;
        if self.h <= 0.0 {
            self.h = 1e-5_f64.min(t1 - t0);
        }
        let mut start = sys.at(Dual2::variable(t, TIME));
        let level = sys.switch_level();
        let ends = |at: &S::At<Dual2>| {
            let v = S::value_of(at);
            (sys.scale0(&v), sys.scale0_rate(&v))
        };
        let mut start_scale = ends(&start);
        // The side of the switching level a landing step crossed to: the next step's.
        let mut landed: Option<bool> = None;
        // Where the branch was last switched without a step (at most once per point).
        let mut flipped_at = f64::NAN;
        'steps: while t < t1 {
            let above = match (landed.take(), level) {
                (Some(side), _) => side,
                (None, Some(l)) => y[0] > l,
                (None, None) => false,
            };
            // Jacobian column and ∂f/∂t at (t, y₀), exact, by dual numbers.
            let fd = sys.rates(&start, Dual2::variable(y[0], STATE), above);
            self.stats.evaluations += 1;
            let f0: [f64; N] = std::array::from_fn(|i| fd[i].v);
            let jac: [f64; N] = std::array::from_fn(|i| fd[i].d[STATE]);
            let ft: [f64; N] = std::array::from_fn(|i| fd[i].d[TIME]);
            if f0.iter().chain(&jac).chain(&ft).any(|v| !v.is_finite()) {
                return Err(SimError::NonFinite { time: t });
            }
            // A crossing of the switching level found in this step, to land on, and the
            // side it leads to.
            let mut target: Option<(f64, bool)> = None;
            // Re-locations of the crossing on the (shorter, more accurate) landing step.
            let mut relocations = 0;
            loop {
                let (h, last, t_new) =
                    next_step(&self.stats, self.max_steps, self.h, t, target.map_or(t1, |(tr, _)| tr))?;
                let Some(a) = self.attempt(sys, t, t_new, y, &f0, &jac, &ft, above) else {
                    self.stats.rejected += 1;
                    self.h = 0.2 * h;
                    continue;
                };
                // A step whose end left its branch's side: land on the crossing, or
                // switch branch when the crossing is at the start.
                if let Some(l) = level
                    && relocations < 4
                    && (a.y[0] > l) != above
                {
                    match crossing(l, &a.step(t, t_new, y, &a.y)) {
                        Crossing::At(tr) => {
                            self.stats.rejected += 1;
                            target = Some((tr, !above));
                            relocations += 1;
                            if a.err > 1.0 {
                                self.h = step_factor(a.err).clamp(0.2, 1.0) * h;
                            }
                            continue;
                        }
                        Crossing::AtStart if flipped_at != t => {
                            self.stats.rejected += 1;
                            flipped_at = t;
                            landed = Some(!above);
                            continue 'steps;
                        }
                        _ => {}
                    }
                }
                if a.err <= 1.0 {
                    self.stats.steps += 1;
                    let mut ynew = a.y;
                    ynew[0] = sys.project0(ynew[0]);
                    let end_scale = ends(&a.end);
                    let step = a.step(t, t_new, y, &ynew);
                    observe(&step.with_scales([start_scale.0, end_scale.0], [start_scale.1, end_scale.1]));
                    *y = ynew;
                    t = t_new;
                    // A landing that stopped short of the level leaves the branch as it
                    // is: the next step finds the crossing again, on a shorter step.
                    if last
                        && let (Some((_, side)), Some(l)) = (target, level)
                        && ((y[0] - l).abs() <= LANDED * (1.0 + l.abs()) || (y[0] > l) == side)
                    {
                        landed = Some(side);
                    }
                    start = a.end;
                    start_scale = end_scale;
                    let fac = step_factor(a.err.max(1e-12)).clamp(0.2, 6.0);
                    // A short final piece (or a landing) must not shrink the next step.
                    if !last || fac * h > self.h {
                        self.h = fac * h;
                    }
                    break;
                }
                self.stats.rejected += 1;
                self.h = step_factor(a.err).clamp(0.2, 1.0) * h;
            }
        }
        Ok(())
    }

    /// One Rodas5P step from `t` to `t_new`; `None` when a stage is not finite.
    #[allow(clippy::too_many_arguments)]
    fn attempt<const N: usize, S: System<N>>(
        &mut self,
        sys: &S,
        t: f64,
        t_new: f64,
        y: &[f64; N],
        f0: &[f64; N],
        jac: &[f64; N],
        ft: &[f64; N],
        above: bool,
    ) -> Option<Attempt<N, S::At<Dual2>>> {
        let h = t_new - t;
        let hg = h * GAMMA;
        let denom = 1.0 / hg - jac[0];
        if !(denom.is_finite() && denom.abs() > 1e-300) {
            return None;
        }
        // (I/(hγ) − J)·k = r with J = [jac, 0, …]: the stiff stage is κ = r₀/denom; the
        // quadratures follow from their stage terms Gᵢ by fixed weights (QuadWeights).
        let inv_denom = 1.0 / denom;
        let end = sys.at(Dual2::variable(t_new, TIME));
        let end_value = S::value_of(&end);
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
            let f = if st == 0 {
                *f0
            } else if st < 5 {
                sys.rates(&sys.at(t + CT[st] * h), u_acc[st], above)
            } else {
                sys.rates(&end_value, u_acc[st], above)
            };
            let k0 = (f[0] + r_acc[st]) * inv_denom;
            kappa[st] = k0;
            for later in st + 1..STAGES {
                u_acc[later] += A[later][st] * k0;
                r_acc[later] += inv_h * C[later][st] * k0;
            }
            for i in 1..N {
                g[st][i] = f[i] + jac[i] * k0;
            }
        }
        self.stats.evaluations += STAGES - 1;
        let mut ynew = [0.0; N];
        let mut est = [0.0; N];
        // The last stage's argument already holds y₀ + Σ a₈ⱼκⱼ.
        ynew[0] = u_acc[STAGES - 1] + kappa[STAGES - 1];
        est[0] = kappa[STAGES - 1];
        for i in 1..N {
            let (mut b, mut e) = (QUAD.bt * h * ft[i], QUAD.et * h * ft[i]);
            for (gs, (qb, qe)) in g.iter().zip(QUAD.b.iter().zip(&QUAD.e)) {
                b += qb * gs[i];
                e += qe * gs[i];
            }
            ynew[i] = y[i] + h * b;
            est[i] = h * e;
        }
        // RMS of the scaled error estimates, component 0 in physical units.
        let w = sys.scale0(&end_value);
        let mut sum = 0.0f64;
        for i in 0..S::CONTROLLED {
            let f = if i == 0 { w } else { 1.0 };
            let sc = self.atol + self.rtol * f * y[i].abs().max(ynew[i].abs());
            sum += (f * est[i] / sc).powi(2);
        }
        let err = (sum / S::CONTROLLED as f64).sqrt();
        if !err.is_finite() || ynew.iter().any(|v| !v.is_finite()) {
            return None;
        }
        Some(Attempt { y: ynew, err, kappa, g, h, ft: *ft, end })
    }
}

impl<const N: usize, A> Attempt<N, A> {
    /// The step from `t` (state `y`) with its dense output,
    /// `y(θ) = (1−θ)·y0 + θ·(y1 + (1−θ)·(K1 + θ·K2 + θ²·K3))` in monomials.
    /// `y1` is the end state (the attempt's, or its projection).
    fn step(&self, t: f64, t_new: f64, y: &[f64; N], y1: &[f64; N]) -> Step<N> {
        let mut poly = [[0.0; MAX_COEFFS]; N];
        for (i, pi) in poly.iter_mut().enumerate() {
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
        let mut r = Rodas::new(1.0, 1.0);
        let mut y = [0.0, 0.0];
        let mut t = 0.0;
        for _ in 0..(1.0 / h).round() as usize {
            let fd = sys.rates(&Dual2::variable(t, TIME), Dual2::variable(y[0], STATE), false);
            let f0 = [fd[0].v, fd[1].v];
            let jac = [fd[0].d[STATE], fd[1].d[STATE]];
            let ft = [fd[0].d[TIME], fd[1].d[TIME]];
            y = r.attempt(sys, t, t + h, &y, &f0, &jac, &ft, false).map(|a| a.y).unwrap_or([f64::NAN; 2]);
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

    #[test]
    fn illinois_finds_roots() {
        let r = find_root(|x| x * x - 2.0, 0.0, 2.0, -2.0, 2.0, 1e-15);
        assert!((r - 2f64.sqrt()).abs() < 1e-14);
        let r = find_root(|x: f64| x.cos() - x, 0.0, 1.0, 1.0, 1f64.cos() - 1.0, 1e-15);
        assert!((r.cos() - r).abs() < 1e-14);
    }
}
