//! Series elastic element, MODEL.md §2 (L&W Eq. 1 as corrected).

use crate::params::Muscle;
use crate::quad;
use crate::real::Real;

/// The SEE's stiffness curve with its derived constants.
///
/// `S(P) = m + h·(1 − e^(−k·|P − X0|))·sign(P − X0)`, `m = (SH + SL)/2`,
/// `h = (SH − SL)/2` (**Decision** §2: L&W print `(SH + SL)/2` for `h`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct See {
    /// `SL`, `P0/L0`.
    pub s_l: f64,
    /// `SH`, `P0/L0`.
    pub s_h: f64,
    /// `X0`, `P0`.
    pub x0: f64,
    /// `k`, `1/P0`.
    pub k: f64,
    m: f64,
    h: f64,
    /// `e^(−k·X0)`.
    e_x0: f64,
    /// `x(X0)`, `L0`.
    ext_x0: f64,
}

impl See {
    pub fn new(s_l: f64, s_h: f64, x0: f64, k: f64) -> Self {
        let m = 0.5 * (s_h + s_l);
        let h = 0.5 * (s_h - s_l);
        let e_x0 = (-k * x0).exp();
        let mut see = Self { s_l, s_h, x0, k, m, h, e_x0, ext_x0: 0.0 };
        see.ext_x0 = see.extension_low(x0);
        see
    }

    pub fn from_muscle(m: &Muscle) -> Self {
        Self::new(m.s_l, m.s_h, m.x0, m.see_k)
    }

    /// Stiffness `S(P)` in `P0/L0` (Eq. 1).
    #[inline(always)]
    pub fn stiffness<T: Real>(&self, force_p0: T) -> T {
        let d = force_p0 - self.x0;
        // Beyond k·|P − X0| = 40 the exponential is below 5e-18 and changes neither S
        // nor dS/dP in double precision: skip it.
        let kd = d.abs() * self.k;
        if kd.value() > 40.0 {
            return T::cst(if d.value() >= 0.0 { self.s_h } else { self.s_l });
        }
        let e = (-kd).exp();
        if d.value() >= 0.0 {
            // m + h(1 − e) = SH − h·e
            e * (-self.h) + self.s_h
        } else {
            // m − h(1 − e) = SL + h·e
            e * self.h + self.s_l
        }
    }

    /// Closed-form extension on the low branch (`P ≤ X0`; also its analytic
    /// continuation for `P < 0`).
    fn extension_low(&self, p: f64) -> f64 {
        let num = self.s_l + self.h * self.e_x0;
        let den = self.s_l + self.h * (-self.k * (self.x0 - p)).exp();
        p / self.s_l + (num / den).ln() / (self.k * self.s_l)
    }

    /// SEE extension `x(P) = ∫₀ᴾ dP/S(P)` in `L0`, closed form (MODEL.md §2).
    ///
    /// Strictly increasing. For `P < 0` (measured noise) the low-branch formula
    /// continues analytically, so a noisy zero force maps to a near-zero extension
    /// without bias.
    pub fn extension(&self, force_p0: f64) -> f64 {
        let p = force_p0;
        if p <= self.x0 {
            self.extension_low(p)
        } else {
            let w = p - self.x0;
            let num = self.s_h - self.h * (-self.k * w).exp();
            let den = self.s_h - self.h;
            self.ext_x0 + w / self.s_h + (num / den).ln() / (self.k * self.s_h)
        }
    }

    /// `x(P)`, `S(P)` and `dS/dP` together: the three share one exponential (the values
    /// are those of [`See::extension`] and [`See::stiffness`] bit for bit).
    #[inline(always)]
    pub fn extension_stiffness(&self, force_p0: f64) -> (f64, f64, f64) {
        let p = force_p0;
        let d = p - self.x0;
        let kd = d.abs() * self.k;
        let e = (-kd).exp();
        let x = if p <= self.x0 {
            let num = self.s_l + self.h * self.e_x0;
            let den = self.s_l + self.h * e;
            p / self.s_l + (num / den).ln() / (self.k * self.s_l)
        } else {
            let num = self.s_h - self.h * e;
            let den = self.s_h - self.h;
            self.ext_x0 + d / self.s_h + (num / den).ln() / (self.k * self.s_h)
        };
        // As in `stiffness`: beyond k·|P − X0| = 40 the exponential does not count.
        if kd > 40.0 {
            (x, if d >= 0.0 { self.s_h } else { self.s_l }, 0.0)
        } else if d >= 0.0 {
            (x, e * (-self.h) + self.s_h, self.h * self.k * e)
        } else {
            (x, e * self.h + self.s_l, self.h * self.k * e)
        }
    }

    /// L&W's secant estimate `P/S(P)` (Eq. 12), the option `see_extension = "secant"`.
    pub fn extension_secant(&self, force_p0: f64) -> f64 {
        force_p0 / self.stiffness(force_p0)
    }

    /// Inverse of [`See::extension`]: the force `P(x)` in `P0` at extension `x` in `L0`,
    /// by Newton's method safeguarded with bisection on the bracket `S ∈ [SL, SH]`.
    pub fn force_at_extension(&self, ext_l0: f64) -> f64 {
        if ext_l0 == 0.0 {
            return 0.0;
        }
        let (mut lo, mut hi) =
            if ext_l0 > 0.0 { (self.s_l * ext_l0, self.s_h * ext_l0) } else { (self.s_h * ext_l0, self.s_l * ext_l0) };
        let mut p = 0.5 * (lo + hi);
        for _ in 0..100 {
            let r = self.extension(p) - ext_l0;
            if r == 0.0 {
                return p;
            }
            if r > 0.0 {
                hi = p;
            } else {
                lo = p;
            }
            let newton = p - r * self.stiffness(p);
            let next = if newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
            if (next - p).abs() <= 1e-15 * (1.0 + p.abs()) {
                return next;
            }
            p = next;
        }
        p
    }

    /// Elastic energy stored at force `P`, `U(P) = ∫₀ᴾ P/S(P) dP`, in `P0·L0`
    /// (MODEL.md §2), by adaptive quadrature split at `X0`.
    pub fn elastic_energy(&self, force_p0: f64) -> f64 {
        let f = |p: f64| p / self.stiffness(p);
        let p = force_p0;
        if p > self.x0 && self.x0 > 0.0 {
            quad::simpson(f, 0.0, self.x0, 1e-15) + quad::simpson(f, self.x0, p, 1e-15)
        } else {
            quad::simpson(f, 0.0, p, 1e-15)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dogfish() -> See {
        See::from_muscle(&Muscle::default())
    }

    #[test]
    fn extension_stiffness_is_extension_and_stiffness_bit_for_bit() {
        for see in [dogfish(), See::new(10.0, 40.0, 0.3, 20.0), See::new(16.0, 16.0, 0.2, 50.0)] {
            for i in 0..=2000 {
                let p = -0.5 + i as f64 * 0.001;
                for p in [p, see.x0, see.x0 + 40.0 / see.k, see.x0 - 40.0 / see.k] {
                    let (x, s, ds) = see.extension_stiffness(p);
                    assert_eq!(x.to_bits(), see.extension(p).to_bits(), "x at {p}");
                    assert_eq!(s.to_bits(), see.stiffness(p).to_bits(), "S at {p}");
                    // Central differences (at X0, where S'' jumps, off by ~k²·h·step/2).
                    let step = 1e-7;
                    let fd = (see.stiffness(p + step) - see.stiffness(p - step)) / (2.0 * step);
                    assert!((ds - fd).abs() < 1e-5 * (1.0 + fd.abs()), "dS/dP at {p}: {ds} vs {fd}");
                }
            }
        }
    }

    #[test]
    fn stiffness_runs_from_sl_to_sh() {
        let s = dogfish();
        assert!((s.stiffness(0.15) - 19.0).abs() < 1e-12, "S(X0) = m");
        assert!((s.stiffness(5.0) - 22.0).abs() < 1e-12);
        // At P = 0 the low branch is SL + h·e^(−k·X0).
        assert!((s.stiffness(0.0) - (16.0 + 3.0 * (-7.5f64).exp())).abs() < 1e-12);
    }

    #[test]
    fn extension_matches_quadrature_of_compliance() {
        for see in [dogfish(), See::new(10.0, 40.0, 0.3, 20.0), See::new(16.0, 16.0, 0.2, 50.0)] {
            for &p in &[0.0, 0.01, 0.1, 0.15, 0.2, 0.5, 1.0, 1.6] {
                let q = if p > see.x0 {
                    quad::simpson(|u| 1.0 / see.stiffness(u), 0.0, see.x0, 1e-15)
                        + quad::simpson(|u| 1.0 / see.stiffness(u), see.x0, p, 1e-15)
                } else {
                    quad::simpson(|u| 1.0 / see.stiffness(u), 0.0, p, 1e-15)
                };
                let x = see.extension(p);
                assert!((x - q).abs() < 1e-13, "P = {p}: closed form {x} vs quadrature {q}");
            }
        }
    }

    #[test]
    fn extension_inverse_round_trips() {
        let s = dogfish();
        for i in 0..=400 {
            let p = -0.05 + i as f64 * 0.005;
            let back = s.force_at_extension(s.extension(p));
            assert!((back - p).abs() < 1e-12, "P = {p} came back as {back}");
        }
    }

    #[test]
    fn extension_is_strictly_increasing_and_near_physical_size() {
        let s = dogfish();
        let mut last = f64::NEG_INFINITY;
        for i in 0..1000 {
            let x = s.extension(i as f64 * 0.0015);
            assert!(x > last);
            last = x;
        }
        // With h = (SH − SL)/2, full force stretches the SEE ~5 % of L0, not ~2 L0.
        let x1 = s.extension(1.0);
        assert!(x1 > 1.0 / 22.0 && x1 < 1.0 / 16.0, "x(1) = {x1}");
    }

    #[test]
    fn elastic_energy_is_the_integral_of_force_over_extension() {
        // U(P) = P·x(P) − ∫ x dP (integration by parts), an independent route.
        let s = dogfish();
        for &p in &[0.1, 0.15, 0.7, 1.3] {
            let parts = p * s.extension(p) - quad::simpson(|u| s.extension(u), 0.0, p, 1e-15);
            assert!((s.elastic_energy(p) - parts).abs() < 1e-13);
        }
    }
}
