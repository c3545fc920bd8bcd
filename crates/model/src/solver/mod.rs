//! The stiff solvers of MODEL.md §6 and what they share.
//!
//! The model's ODE has one stiff state `y₀` (the normalised force) and quadratures
//! `y₁…` (work, heat, …) whose rates depend on `(t, y₀)` only ([`System`]). One step
//! controller, [`Driver`], integrates a smooth piece `[t0, t1]` with any [`Method`]: it
//! chooses the step size, holds the branch of the switching level (`V_CE = 0`) over a
//! step, lands on its crossings and on the floor of `y₀` (a slack SEE), keeps a state on
//! the floor, and limits the first step after the right-hand side changes. The methods
//! are Radau IIA with five stages ([`radau`], the default) and Rodas5P ([`rodas`]); each
//! supplies one attempted step, its dense output and where its stages show a crossing.
//!
//! Callers cut a run at every known discontinuity (gate edges, train onsets), so no step
//! crosses one.

mod driver;
pub mod radau;
pub mod rodas;

pub use driver::{Attempted, Driver, Method, Span, StartRates};
pub use radau::RadauIia;
pub use rodas::Rodas5p;

use crate::error::SimError;
use crate::real::{Dual1, Dual2, Real};

/// The default integrator: Radau IIA with five stages.
pub type Radau = Driver<RadauIia<5>>;
/// The second integrator, Rodas5P.
pub type Rodas = Driver<Rodas5p>;

impl Radau {
    /// Radau IIA (five stages) at the given tolerances.
    pub fn radau5(rtol: f64, atol: f64) -> Self {
        Driver::new(RadauIia::new(radau::tableau5()), rtol, atol)
    }
}

impl Rodas {
    /// Rodas5P at the given tolerances.
    pub fn rodas5p(rtol: f64, atol: f64) -> Self {
        Driver::new(Rodas5p, rtol, atol)
    }
}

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
    /// Projection of component 0 after each accepted step: onto [`System::floor0`].
    fn project0(&self, y0: f64) -> f64 {
        match self.floor0() {
            Some(floor) => y0.max(floor),
            None => y0,
        }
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

/// How far (relative) a point inside a step (a stage, or a sample of the dense output)
/// must lie across the switching level for the step to land on that crossing (a step
/// ending across always does).
pub(crate) const EXCURSION: f64 = 1e-5;

/// What an attempted step whose end lies on the other side of the switching level than
/// its branch says about the crossing.
pub enum Crossing {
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
    let (g0, g1) = (step.y0[0] - level, step.y1[0] - level);
    if g1.abs() <= tol {
        return Crossing::None;
    }
    if g0.abs() <= tol || (g0 > 0.0) == (g1 > 0.0) {
        return Crossing::AtStart;
    }
    crossing_between(step, level, (step.t0, g0), (step.t1, g1))
}

/// The crossing of `level` by component 0 of `step` between `ta` and `tb`, where it
/// lies `ga` and `gb` (opposite signs) from the level: `AtStart` within 1e-6 of the
/// step's start, `None` at its end.
#[inline(always)]
pub(crate) fn crossing_between<const N: usize>(
    step: &Step<N>,
    level: f64,
    (ta, ga): (f64, f64),
    (tb, gb): (f64, f64),
) -> Crossing {
    let h = step.t1 - step.t0;
    let tr = find_root(|tt| step.at0(tt) - level, ta, tb, ga, gb, 1e-12 * h);
    if tr - step.t0 <= 1e-6 * h {
        Crossing::AtStart
    } else if tr < step.t1 {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn illinois_finds_roots() {
        let r = find_root(|x| x * x - 2.0, 0.0, 2.0, -2.0, 2.0, 1e-15);
        assert!((r - 2f64.sqrt()).abs() < 1e-14);
        let r = find_root(|x: f64| x.cos() - x, 0.0, 1.0, 1.0, 1f64.cos() - 1.0, 1e-15);
        assert!((r.cos() - r).abs() < 1e-14);
    }
}
