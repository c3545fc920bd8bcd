//! Heat, work and efficiency, MODEL.md §7 (L&W Eqs. 5–11). Rates in `P0·L0/s`.

use crate::force_velocity::ForceVelocity;
use crate::params::{Energetics, Muscle, Thermoelastic};
use crate::real::Real;

/// The heat model's constants.
/// Rates (s⁻¹) and weights of the labile heat's two exponentials (Eq. 7).
const LABILE_RATE: (f64, f64) = (0.72, 0.022);
const LABILE_WEIGHT: (f64, f64) = (0.8, 0.175);

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeatModel {
    pub vmax: f64,
    pub g: f64,
    /// Decision (c) of MODEL.md §7: `hT` in both branches (`thermoelastic = "always"`)
    /// or only while shortening (`"shortening"`).
    pub thermoelastic_always: bool,
    /// Decision (d): add `hL` to Eq. 10 while lengthening.
    pub lengthening_adds_labile: bool,
}

/// The state the heat rate depends on at one instant.
#[derive(Clone, Copy, Debug)]
pub struct HeatInputs<T> {
    /// Crossbridge activation `Act` (the true one, not `Act_e`).
    pub act: T,
    /// CE velocity `V_CE`, `L0/s`, shortening-positive.
    pub v_ce: T,
    /// Force `P`, `P0`.
    pub force: T,
    /// `dP/dt`, `P0/s`.
    pub dforce: T,
    /// `hL/hM` at this instant, from [`HeatModel::labile_factor`].
    pub labile_factor: T,
}

impl HeatModel {
    pub fn new(m: &Muscle, e: &Energetics) -> Self {
        Self {
            vmax: m.vmax,
            g: m.g,
            thermoelastic_always: e.thermoelastic == Thermoelastic::Always,
            lengthening_adds_labile: e.lengthening_adds_labile,
        }
    }

    /// Stable maintenance heat rate `hM = Act·Vmax/G²` (Eq. 5).
    #[inline(always)]
    pub fn stable<T: Real>(&self, act: T) -> T {
        act * (self.vmax / (self.g * self.g))
    }

    /// `hL/hM = 0.8·e^(−0.72τ) + 0.175·e^(−0.022τ)` (Eq. 6), `τ` in s since the onset of
    /// the most recent train (Decision (d)); zero before the first train.
    #[inline(always)]
    pub fn labile_factor<T: Real>(tau: Option<T>) -> T {
        match tau {
            Some(tau) => {
                (tau * -LABILE_RATE.0).exp() * LABILE_WEIGHT.0 + (tau * -LABILE_RATE.1).exp() * LABILE_WEIGHT.1
            }
            None => T::cst(0.0),
        }
    }

    /// The two exponentials of the labile factor, `e^(−0.72·τ₀)` and `e^(−0.022·τ₀)`, at
    /// a reference time `τ₀` after the onset (the start of a solver piece).
    pub fn labile_base(tau0: f64) -> (f64, f64) {
        ((-LABILE_RATE.0 * tau0).exp(), (-LABILE_RATE.1 * tau0).exp())
    }

    /// The labile factor `s` after the reference time of `base`: the same exponentials
    /// as [`HeatModel::labile_factor`], each as `base·e^(−rate·s)`, where the short
    /// factor's argument is small and [`Real::exp_near`] evaluates it without libm.
    #[inline(always)]
    pub fn labile_factor_after<T: Real>(base: (f64, f64), s: T) -> T {
        (s * -LABILE_RATE.0).exp_near() * (LABILE_WEIGHT.0 * base.0)
            + (s * -LABILE_RATE.1).exp_near() * (LABILE_WEIGHT.1 * base.1)
    }

    /// Total heat rate `dH/dt` (Eqs. 5–10, MODEL.md §7):
    /// `hM + hL + hS + hT` while `V_CE ≥ 0`, with `hS = Act·V_CE/G`, `hT = −0.014·dP/dt`;
    /// `hM·(0.3 + 0.7·e^(−8·(f(v) − 1))) + P·|V_CE| + hT` while `V_CE < 0` (Eq. 10 with
    /// Decisions (a)–(c)), `hT` dropped there with `thermoelastic = "shortening"` and
    /// `hL` added with `lengthening_adds_labile` (Decision d).
    #[inline(always)]
    pub fn rate<T: Real>(&self, fv: &ForceVelocity, x: HeatInputs<T>) -> T {
        self.rate_on(fv, x, x.v_ce.value() < 0.0)
    }

    /// The heat rate with the branch chosen by the caller (`lengthening` for Eq. 10),
    /// each formula continued across `V_CE = 0`; the solver holds the branch fixed over
    /// a step and lands steps on `V_CE = 0` (MODEL.md §6, §7). At the tie `V_CE = 0`
    /// Decision (f) picks the branch (see `crate::piece`: `heat_branch`, and
    /// `PieceBase::lengthening_at` for the trace).
    #[inline(always)]
    pub fn rate_on<T: Real>(&self, fv: &ForceVelocity, x: HeatInputs<T>, lengthening: bool) -> T {
        let h_m = self.stable(x.act);
        let h_t = x.dforce * -0.014;
        if !lengthening {
            let h_l = h_m * x.labile_factor;
            let h_s = x.act * x.v_ce / self.g;
            h_m + h_l + h_s + h_t
        } else {
            let f = fv.force_on(x.v_ce / self.vmax, true);
            let mut h = h_m * (((f - 1.0) * -8.0).exp() * 0.7 + 0.3) + x.force * (-x.v_ce);
            if self.lengthening_adds_labile {
                h = h + h_m * x.labile_factor;
            }
            if self.thermoelastic_always {
                h = h + h_t;
            }
            h
        }
    }
}

/// `W/E`, or `None` (undefined) when `E ≤ 0` (§7).
pub fn efficiency(work: f64, energy: f64) -> Option<f64> {
    (energy > 0.0).then(|| work / energy)
}

/// The efficiency of an interval (a cycle, a run) in which `pulses` stimulus pulses
/// were delivered: `None` when `E ≤ 0` or when there was no pulse (MODEL.md §7: an
/// unstimulated cycle has no efficiency, whatever its passive energy balance).
pub fn interval_efficiency(work: f64, energy: f64, pulses: usize) -> Option<f64> {
    if pulses == 0 { None } else { efficiency(work, energy) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heat_rates_follow_the_equations() {
        let m = Muscle::default();
        let hm = HeatModel::new(&m, &Energetics::default());
        let fv = ForceVelocity::from_muscle(&m);
        let base = HeatInputs {
            act: 0.5,
            v_ce: 1.0,
            force: 0.3,
            dforce: 2.0,
            labile_factor: HeatModel::labile_factor(Some(0.1)),
        };
        let h_m = 0.5 * 3.8 / 16.0;
        let h_l = h_m * (0.8 * (-0.072f64).exp() + 0.175 * (-0.0022f64).exp());
        let expect = h_m + h_l + 0.5 * 1.0 / 4.0 - 0.014 * 2.0;
        assert!((hm.rate(&fv, base) - expect).abs() < 1e-15);
        // Lengthening: Eq. 10 with f(v) and +P|V_CE|.
        let len = HeatInputs { v_ce: -0.38, ..base };
        let f = fv.force(-0.1);
        let expect = h_m * (0.3 + 0.7 * (-8.0 * (f - 1.0)).exp()) + 0.3 * 0.38 - 0.028;
        assert!((hm.rate(&fv, len) - expect).abs() < 1e-15);
        // Decision (c): hT in both branches by default; "shortening" drops it while
        // lengthening. Decision (d): the option adds hL while lengthening.
        let short = HeatModel { thermoelastic_always: false, ..hm };
        assert!((short.rate(&fv, len) - (expect + 0.028)).abs() < 1e-15);
        assert!((short.rate(&fv, base) - hm.rate(&fv, base)).abs() < 1e-15);
        let opt = HeatModel { lengthening_adds_labile: true, ..hm };
        assert!((opt.rate(&fv, len) - (expect + h_l)).abs() < 1e-15);
        // hT is −0.014·dP/dt on both branches (it integrates to −0.014·ΔP).
        for x in [base, len] {
            let flat = HeatInputs { dforce: 0.0, ..x };
            assert!((hm.rate(&fv, x) - hm.rate(&fv, flat) + 0.028).abs() < 1e-15);
        }
        // No train yet: no labile heat.
        assert_eq!(HeatModel::labile_factor(None::<f64>), 0.0);
        // The piecewise form (a base at τ₀, then s after it) is the same function, on
        // both sides of exp_near's switch to libm at |0.72·s| = 0.35.
        for (tau0, s) in [(0.0, 0.0), (0.01, 0.2), (0.3, 0.48), (0.3, 0.49), (2.0, 1.5), (0.05, 30.0)] {
            let direct = HeatModel::labile_factor(Some(tau0 + s));
            let after = HeatModel::labile_factor_after(HeatModel::labile_base(tau0), s);
            assert!((direct - after).abs() < 4.0 * f64::EPSILON * direct, "τ0 {tau0}, s {s}: {direct} vs {after}");
        }
        assert_eq!(efficiency(1.0, 0.0), None);
        assert_eq!(efficiency(1.0, 4.0), Some(0.25));
        assert_eq!(interval_efficiency(1.0, 4.0, 0), None);
        assert_eq!(interval_efficiency(1.0, 4.0, 2), Some(0.25));
    }
}
