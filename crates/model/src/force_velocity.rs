//! Contractile element force–velocity relation and its inverse, MODEL.md §3.

use crate::params::Muscle;
use crate::real::Real;

/// Hill's hyperbola with the lengthening branch of MODEL.md §3. Velocities are in
/// `Vmax` units, shortening-positive; forces in units of `Act·P0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceVelocity {
    /// `G = P0/a = Vmax/b`.
    pub g: f64,
    /// `E`, the lengthening plateau (`ecc_force_max`).
    pub e: f64,
    /// `c`, the lengthening curvature (`ecc_curvature`).
    pub c: f64,
    /// `act_min`, the activation floor of the inverse.
    pub act_min: f64,
    /// `v_cap`, the lengthening speed cap of the inverse (`v_ecc_cap`).
    pub v_cap: f64,
}

impl ForceVelocity {
    pub fn from_muscle(m: &Muscle) -> Self {
        Self { g: m.g, e: m.ecc_force_max, c: m.ecc_curvature, act_min: m.act_min, v_cap: m.v_ecc_cap }
    }

    /// `f(v)`: normalised force at full activation at normalised speed `v = V_CE/Vmax`:
    /// `(1 − v)/(1 + G·v)` for `0 ≤ v ≤ 1`, `0` for `v > 1`, and
    /// `E − (E − 1)·(1 + v)/(1 − c·G·v)` for `v < 0`.
    #[inline(always)]
    pub fn force<T: Real>(&self, v: T) -> T {
        self.force_on(v, v.value() < 0.0)
    }

    /// `f(v)` on a chosen branch: the shortening hyperbola (still `0` for `v > 1`) or
    /// the lengthening branch, each continued analytically across `v = 0`. The solver
    /// fixes the branch over a step and lands its steps on `v = 0` (MODEL.md §3, §6), so
    /// that every step sees a smooth right-hand side.
    #[inline(always)]
    pub fn force_on<T: Real>(&self, v: T, lengthening: bool) -> T {
        if lengthening {
            -((v + 1.0) / (v * (-self.c * self.g) + 1.0)) * (self.e - 1.0) + self.e
        } else if v.value() > 1.0 {
            T::cst(0.0)
        } else {
            (-v + 1.0) / (v * self.g + 1.0)
        }
    }

    pub fn lengthening_asymptote(&self) -> f64 {
        self.e + (self.e - 1.0) / (self.c * self.g)
    }

    /// `Act_e = max(Act, act_min)`.
    #[inline(always)]
    pub fn effective_activation<T: Real>(&self, act: T) -> T {
        if act.value() > self.act_min { act } else { T::cst(self.act_min) }
    }

    /// Inverse `v = f⁻¹(p)` for `p = P/Act_e`, clamped (MODEL.md §3):
    /// `v = 1` for `p ≤ 0`; the hyperbola for `0 < p ≤ 1`; the lengthening branch above,
    /// with `v = −v_cap` where no speed balances the force; then `v ≥ −v_cap`.
    #[inline(always)]
    pub fn velocity<T: Real>(&self, p: T) -> T {
        self.velocity_on(p, p.value() > 1.0)
    }

    /// `f⁻¹(p)` on a chosen branch (see [`ForceVelocity::force_on`]): the hyperbola,
    /// with `v = 1` for `p ≤ 0`, or the lengthening branch with its clamp at `−v_cap`.
    #[inline(always)]
    pub fn velocity_on<T: Real>(&self, p: T, lengthening: bool) -> T {
        if !lengthening {
            if p.value() <= 0.0 { T::cst(1.0) } else { (-p + 1.0) / (p * self.g + 1.0) }
        } else {
            let q = (-p + self.e) / (self.e - 1.0);
            let den = q * (self.c * self.g) + 1.0;
            if den.value() > 0.0 {
                let v = (q - 1.0) / den;
                if v.value() > -self.v_cap { v } else { T::cst(-self.v_cap) }
            } else {
                T::cst(-self.v_cap)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fv() -> ForceVelocity {
        ForceVelocity::from_muscle(&Muscle::default())
    }

    #[test]
    fn continuous_at_zero_and_limits() {
        let f = fv();
        assert_eq!(f.force(0.0), 1.0);
        assert!((f.force(1e-12) - 1.0).abs() < 1e-10);
        assert!((f.force(-1e-12) - 1.0).abs() < 1e-10);
        assert_eq!(f.force(1.0), 0.0);
        assert_eq!(f.force(1.5), 0.0);
        assert!((f.force(-1e9) - f.lengthening_asymptote()).abs() < 1e-6);
        // Plateau near 1.5 P0 for moderate stretch speeds.
        assert!(f.force(-0.5) > 1.45 && f.force(-0.5) < f.lengthening_asymptote());
    }

    #[test]
    fn inverse_round_trips_on_both_branches() {
        let f = fv();
        for i in 0..=2000 {
            let v = -1.0 + i as f64 * 0.001; // −1 … 1
            let p = f.force(v);
            let back = f.velocity(p);
            assert!((back - v).abs() < 1e-12, "v = {v}: f = {p}, back {back}");
        }
        // And the other way, over the force range the inverse covers.
        for i in 1..1500 {
            let p = i as f64 * 0.001;
            assert!((f.force(f.velocity(p)) - p).abs() < 1e-12);
        }
    }

    #[test]
    fn inverse_clamps() {
        let f = fv();
        assert_eq!(f.velocity(0.0), 1.0);
        assert_eq!(f.velocity(-3.0), 1.0);
        assert_eq!(f.velocity(f.lengthening_asymptote() + 0.01), -f.v_cap);
        // Just below the asymptote the speed would exceed the cap.
        let p = f.force(-2.0 * f.v_cap);
        assert_eq!(f.velocity(p), -f.v_cap);
    }
}
