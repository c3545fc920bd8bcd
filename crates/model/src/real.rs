//! A small scalar abstraction so that the model's right-hand side is written once and
//! evaluated either on plain `f64` (every solver stage) or on [`Dual`] numbers, which
//! carry exact first derivatives in `N` seeded directions (the solvers seed the stiff
//! state and time: the Jacobians `∂f/∂y₀` and `∂f/∂t`, MODEL.md §6).

use std::ops::{Add, Div, Mul, Neg, Sub};

/// The arithmetic the model needs. Comparisons and branch decisions use [`Real::value`].
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// A constant (zero derivative).
    fn cst(x: f64) -> Self;
    /// The plain value.
    fn value(self) -> f64;
    fn exp(self) -> Self;
    fn ln(self) -> Self;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    /// `eˣ`, by a Taylor polynomial when `|x| ≤ 0.35` (of degree 8 up to 0.03 and 13
    /// beyond; exact to rounding) and by [`Real::exp`] otherwise: for arguments that are
    /// usually small.
    fn exp_near(self) -> Self;
    /// `self^n` for `self > 0`.
    fn powf(self, n: f64) -> Self {
        (self.ln() * n).exp()
    }
    /// `|self|`, differentiated by the sign of the value.
    fn abs(self) -> Self {
        if self.value() < 0.0 { -self } else { self }
    }
}

impl Real for f64 {
    #[inline(always)]
    fn cst(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn value(self) -> f64 {
        self
    }
    #[inline(always)]
    fn exp(self) -> Self {
        f64::exp(self)
    }
    #[inline(always)]
    fn exp_near(self) -> Self {
        let x = self.abs();
        if x <= 0.03 {
            exp_taylor8(self)
        } else if x <= 0.35 {
            exp_taylor(self)
        } else {
            f64::exp(self)
        }
    }
    #[inline(always)]
    fn ln(self) -> Self {
        f64::ln(self)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        f64::sin(self)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        f64::cos(self)
    }
    /// `exp(n·ln x)`: several times faster than libm's `pow`, accurate to a few ulp
    /// for the arguments the model meets.
    #[inline(always)]
    fn powf(self, n: f64) -> Self {
        (n * self.ln()).exp()
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
}

/// `eˣ` for `|x| ≤ 0.35`: the Taylor polynomial to degree 13 (remainder below 1e-17
/// relative), by Estrin's scheme.
#[inline(always)]
fn exp_taylor(x: f64) -> f64 {
    let x2 = x * x;
    let x4 = x2 * x2;
    let x8 = x4 * x4;
    let c01 = 1.0 + x;
    let c23 = 1.0 / 2.0 + x * (1.0 / 6.0);
    let c45 = 1.0 / 24.0 + x * (1.0 / 120.0);
    let c67 = 1.0 / 720.0 + x * (1.0 / 5040.0);
    let c89 = 1.0 / 40_320.0 + x * (1.0 / 362_880.0);
    let c1011 = 1.0 / 3_628_800.0 + x * (1.0 / 39_916_800.0);
    let c1213 = 1.0 / 479_001_600.0 + x * (1.0 / 6_227_020_800.0);
    ((c01 + x2 * c23) + x4 * (c45 + x2 * c67)) + x8 * ((c89 + x2 * c1011) + x4 * c1213)
}

/// `eˣ` for `|x| ≤ 0.03`: the Taylor polynomial to degree 8 (remainder below 1e-19).
#[inline(always)]
fn exp_taylor8(x: f64) -> f64 {
    let x2 = x * x;
    let x4 = x2 * x2;
    let lo = (1.0 + x) + x2 * (1.0 / 2.0 + x * (1.0 / 6.0));
    let hi = (1.0 / 24.0 + x * (1.0 / 120.0)) + x2 * (1.0 / 720.0 + x * (1.0 / 5040.0));
    lo + x4 * (hi + x4 * (1.0 / 40_320.0))
}

/// A forward-mode dual number: a value `v` and its derivatives `d` in `N` directions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const N: usize> {
    pub v: f64,
    pub d: [f64; N],
}

/// One derivative direction.
pub type Dual1 = Dual<1>;
/// Two derivative directions.
pub type Dual2 = Dual<2>;

impl<const N: usize> Dual<N> {
    /// The variable `i` (of `N`) at `v`: derivative 1 in direction `i`, 0 in the others.
    #[inline(always)]
    pub fn variable(v: f64, i: usize) -> Self {
        let mut d = [0.0; N];
        d[i] = 1.0;
        Self { v, d }
    }
    /// `g(self)` from `g`'s value `v` and derivative `dg` there.
    #[inline(always)]
    fn chain(self, v: f64, dg: f64) -> Self {
        Self { v, d: self.d.map(|x| dg * x) }
    }
    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> [f64; N] {
        std::array::from_fn(|i| f(self.d[i], o.d[i]))
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self { v: self.v + o.v, d: self.zip(o, |a, b| a + b) }
    }
}
impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Self { v: self.v - o.v, d: self.zip(o, |a, b| a - b) }
    }
}
impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline(always)]
    #[allow(clippy::suspicious_arithmetic_impl)] // the product rule
    fn mul(self, o: Self) -> Self {
        Self { v: self.v * o.v, d: self.zip(o, |a, b| a * o.v + self.v * b) }
    }
}
impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.v;
        let v = self.v * inv;
        Self { v, d: self.zip(o, |a, b| (a - v * b) * inv) }
    }
}
impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self { v: -self.v, d: self.d.map(|x| -x) }
    }
}
impl<const N: usize> Add<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: f64) -> Self {
        Self { v: self.v + o, ..self }
    }
}
impl<const N: usize> Sub<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: f64) -> Self {
        Self { v: self.v - o, ..self }
    }
}
impl<const N: usize> Mul<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: f64) -> Self {
        Self { v: self.v * o, d: self.d.map(|x| x * o) }
    }
}
impl<const N: usize> Div<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: f64) -> Self {
        self * (1.0 / o)
    }
}

impl<const N: usize> Real for Dual<N> {
    #[inline(always)]
    fn cst(x: f64) -> Self {
        Self { v: x, d: [0.0; N] }
    }
    #[inline(always)]
    fn value(self) -> f64 {
        self.v
    }
    #[inline(always)]
    fn exp(self) -> Self {
        let e = self.v.exp();
        self.chain(e, e)
    }
    #[inline(always)]
    fn exp_near(self) -> Self {
        let e = self.v.exp_near();
        self.chain(e, e)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        self.chain(self.v.ln(), 1.0 / self.v)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        self.chain(self.v.sin(), self.v.cos())
    }
    #[inline(always)]
    fn cos(self) -> Self {
        self.chain(self.v.cos(), -self.v.sin())
    }
    #[inline(always)]
    fn powf(self, n: f64) -> Self {
        let p = (n * self.v.ln()).exp();
        self.chain(p, n * p / self.v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_near_is_exp_to_rounding_on_every_tier() {
        for i in -4000..=4000 {
            let x = i as f64 * 1e-4; // −0.4 … 0.4, across both polynomial tiers and libm
            let (a, b) = (x.exp_near(), x.exp());
            assert!((a - b).abs() <= 2.0 * f64::EPSILON * b, "x = {x}: {a} vs {b}");
        }
        let d = Dual2::variable(0.01, 1).exp_near();
        assert!((d.v - 0.01f64.exp()).abs() < 1e-16 && (d.d[1] - d.v).abs() < 1e-16 && d.d[0] == 0.0);
    }

    #[test]
    fn dual_derivatives_match_finite_differences() {
        let f = |p: Dual2, t: Dual2| (p * t.sin()).exp() / (p.powf(2.5) + t.cos() * 3.0).ln();
        let (p0, t0) = (0.7, 0.3);
        let d = f(Dual2::variable(p0, 0), Dual2::cst(t0));
        let e = f(Dual2::cst(p0), Dual2::variable(t0, 1));
        let g = |p: f64, t: f64| f(Dual2::cst(p), Dual2::cst(t)).v;
        let h = 1e-6;
        let dp = (g(p0 + h, t0) - g(p0 - h, t0)) / (2.0 * h);
        let dt = (g(p0, t0 + h) - g(p0, t0 - h)) / (2.0 * h);
        assert!((d.d[0] - dp).abs() < 1e-8, "{} vs {}", d.d[0], dp);
        assert!((e.d[1] - dt).abs() < 1e-8, "{} vs {}", e.d[1], dt);
        let f1 = |p: Dual1| (p * 0.3f64.sin()).exp() / (p.powf(2.5) + Dual1::cst(0.3f64.cos() * 3.0)).ln();
        let d1 = f1(Dual1::variable(p0, 0));
        assert!((d1.v - d.v).abs() < 1e-15 && (d1.d[0] - d.d[0]).abs() < 1e-12, "{d1:?} vs {d:?}");
    }
}
