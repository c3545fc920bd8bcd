//! The passive parallel element, MODEL.md §9.2 (an extension beyond L&W, off unless a
//! `[passive]` table is present).
//!
//! In parallel with the whole MTU, so the measured force is `F = P + P_PE` and the ODE
//! of §6 is unchanged:
//!
//! ```text
//! P_PE(L, V) = k_pe·(exp(s_pe·(L − l_slack)) − 1)   for L > l_slack, else 0
//!              − c_pe·V_MTU
//! ```
//!
//! with `L = L_MTU` relative to the mean length. `P_PE` depends on time only (through
//! the length input), so its work and heat are integrals of known functions: the
//! elastic part's work is a potential difference (closed form, exact across the slack
//! kink), the viscous part's `∫c_pe·V_MTU² dt` a Gauss–Legendre quadrature.

use crate::params::Passive;
use crate::protocol::LengthInput;

/// Work and heat of the passive element over an interval, `P0·L0`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PassiveTotals {
    /// `∫P_PE·V_MTU dt` (shortening-positive, like the MTU's work).
    pub work: f64,
    /// `∫c_pe·V_MTU² dt`, dissipated by the viscous part (not part of the muscle's `H`).
    pub heat: f64,
}

impl Passive {
    /// The elastic part `k_pe·(exp(s_pe·(L − l_slack)) − 1)` for `L > l_slack`, else 0, `P0`.
    pub fn elastic_force(&self, l: f64) -> f64 {
        let d = l - self.l_slack;
        if d > 0.0 { self.k_pe * (self.s_pe * d).exp_m1() } else { 0.0 }
    }

    /// `P_PE(L, V)`, `P0`: the elastic part minus `c_pe·V_MTU` (not clamped, §9.2).
    pub fn force(&self, l: f64, v_mtu: f64) -> f64 {
        self.elastic_force(l) - self.c_pe * v_mtu
    }

    /// Energy stored in the elastic part at length `L`, `U(L) = ∫_{l_slack}^{L} P_el dL'`
    /// `= k_pe·((exp(s_pe·d) − 1)/s_pe − d)`, `d = L − l_slack > 0` (else 0), `P0·L0`.
    pub fn elastic_energy(&self, l: f64) -> f64 {
        let d = l - self.l_slack;
        if d > 0.0 { self.k_pe * ((self.s_pe * d).exp_m1() / self.s_pe - d) } else { 0.0 }
    }

    /// Passive work and heat over `[t0, t1]` of a length input. `V_MTU = −dL/dt`, so
    /// the elastic work `∫P_el·V dt = −(U(L(t1)) − U(L(t0)))`; the viscous work is
    /// `−∫c_pe·V² dt`, the heat `+∫c_pe·V² dt`.
    /// The viscous quadrature is taken between the input's corners (MODEL.md §12), where
    /// the velocity is smooth.
    pub fn totals<L: LengthInput>(&self, length: &L, t0: f64, t1: f64) -> PassiveTotals {
        let elastic = -(self.elastic_energy(length.length(t1)) - self.elastic_energy(length.length(t0)));
        let mut edges = vec![t0];
        edges.extend(length.corners().into_iter().filter(|&c| c > t0 && c < t1));
        edges.push(t1);
        let heat = edges.windows(2).map(|w| self.viscous_heat(length, w[0], w[1])).sum::<f64>();
        PassiveTotals { work: elastic - heat, heat }
    }

    /// `∫c_pe·V_MTU² dt` over `[t0, t1]`, a smooth part of the input.
    fn viscous_heat<L: LengthInput>(&self, length: &L, t0: f64, t1: f64) -> f64 {
        if self.c_pe > 0.0 && t1 > t0 {
            // 8-point Gauss–Legendre on parts of at most 5 ms: exact to rounding for the
            // sinusoid up to tens of Hz, and for a sampled input's spline velocity as
            // accurate as the data.
            const X: [f64; 4] =
                [0.183_434_642_495_649_8, 0.525_532_409_916_329, 0.796_666_477_413_626_7, 0.960_289_856_497_536_3];
            const WG: [f64; 4] =
                [0.362_683_783_378_362, 0.313_706_645_877_887_3, 0.222_381_034_453_374_5, 0.101_228_536_290_376_3];
            let parts = (((t1 - t0) * 200.0).ceil() as usize).clamp(1, 10_000_000);
            let h = (t1 - t0) / parts as f64;
            let mut sum = 0.0;
            for i in 0..parts {
                let mid = t0 + (i as f64 + 0.5) * h;
                let mut part = 0.0;
                for (x, w) in X.iter().zip(WG) {
                    let d = 0.5 * h * x;
                    part += w * (length.velocity(mid - d).powi(2) + length.velocity(mid + d).powi(2));
                }
                sum += 0.5 * h * part;
            }
            self.c_pe * sum
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::Sinusoid;
    use crate::quad;

    #[test]
    fn force_and_energy_follow_the_formulas() {
        let p = Passive { k_pe: 0.05, s_pe: 10.0, l_slack: -0.02, c_pe: 0.01 };
        assert_eq!(p.elastic_force(-0.03), 0.0);
        assert!((p.elastic_force(0.03) - 0.05 * ((0.5f64).exp() - 1.0)).abs() < 1e-15);
        assert!((p.force(0.03, 2.0) - (p.elastic_force(0.03) - 0.02)).abs() < 1e-15);
        // U is the integral of the elastic force.
        let q = quad::simpson(|l| p.elastic_force(l), -0.02, 0.05, 1e-16);
        assert!((p.elastic_energy(0.05) - q).abs() < 1e-15);
        assert_eq!(p.elastic_energy(-0.05), 0.0);
    }

    #[test]
    fn viscous_heat_over_whole_cycles_is_closed_form() {
        // V = −(A/2)ω·sin(ωt): ∫₀^{nT} V² dt = (Aω/2)²·nT/2; elastic work over whole
        // cycles is zero (L returns).
        let s = Sinusoid { amplitude_pp: 0.12, frequency: 1.25 };
        let p = Passive { k_pe: 0.05, s_pe: 10.0, l_slack: 0.0, c_pe: 0.02 };
        let w = std::f64::consts::TAU * 1.25;
        let t = 2.0 / 1.25;
        let expect = 0.02 * (0.06 * w).powi(2) * t / 2.0;
        let tot = p.totals(&s, 0.0, t);
        assert!((tot.heat - expect).abs() < 1e-14 * expect, "{} vs {expect}", tot.heat);
        assert!((tot.work + expect).abs() < 1e-14 * expect);
    }
}
