//! L&W's smooth piece (MODEL.md §3–7): the stiff state `p = P/Act_e`, so that
//! `V_CE = Vmax·f⁻¹(p)` and the switch `V_CE = 0` is the level `p = 1`. What it shares
//! with the extended piece (`crate::extended`) is in `crate::piece`.

use crate::calcium::Track;
use crate::piece::{ActDrive, Model, N, P, PieceBase, PieceSpec, RunPiece, StatePart, TraceRow};
use crate::protocol::LengthInput;
use crate::real::{Dual1, Dual2, Real};
use crate::solver::{Step, System};

/// The right-hand side of L&W's model on one smooth piece.
pub(crate) struct Piece<'a, L> {
    base: PieceBase<'a, L>,
}

/// The time part of the right-hand side at one instant (MODEL.md §3, §4, §5, §7).
#[derive(Clone, Copy, Debug)]
pub struct PieceAt<T> {
    /// `Act`.
    act: T,
    /// `Act_e = max(Act, act_min)`, its reciprocal and its time derivative.
    act_e: T,
    inv_act_e: T,
    dact_e: T,
    /// `V_MTU`, `L0/s`.
    v_mtu: T,
    /// `hL/hM`.
    labile_factor: T,
}

impl<L: LengthInput> Piece<'_, L> {
    /// The state variable is the normalised force `p = P/Act_e` (so `V_CE = Vmax·f⁻¹(p)`,
    /// §3): at low activation `P` follows `Act` steeply while `p` stays smooth, which
    /// keeps the solver's steps long. `dp/dt = (dP/dt − p·dAct_e/dt)/Act_e`, with
    /// `dP/dt = S(P)·(V_CE − V_MTU)` (§6).
    /// `lengthening` picks the branch of `f⁻¹` and of the heat rate (`p > 1`, i.e.
    /// `V_CE < 0`); the solver holds it over a step.
    #[inline(always)]
    fn instant<T: Real>(&self, at: &PieceAt<T>, p: T, lengthening: bool) -> (StatePart<T>, [T; N]) {
        let st = self.stiff(at, p, lengthening);
        (st, self.base.rates(&st, at.v_mtu, at.labile_factor, p.value(), lengthening))
    }

    /// `P`, `V_CE`, `dP/dt` and `dp/dt` (§3, §6).
    #[inline(always)]
    fn stiff<T: Real>(&self, at: &PieceAt<T>, p: T, lengthening: bool) -> StatePart<T> {
        let m = self.base.model;
        let force = p * at.act_e;
        let v_ce = m.fv.velocity_on(p, lengthening) * m.muscle.vmax;
        let mut dforce = m.see.stiffness(force) * (v_ce - at.v_mtu);
        // A slack SEE cannot push: P stays ≥ 0 (§6).
        if p.value() <= 0.0 && dforce.value() < 0.0 {
            dforce = T::cst(0.0);
        }
        StatePart { force, v_ce, dforce, dstate: (dforce - p * at.dact_e) * at.inv_act_e, heat_act: at.act }
    }

    /// `Act`, `Act_e` and `dAct_e/dt` at `t` (§3, §4, §11.1, §11.4–11.5): the part of
    /// [`System::at`] a force needs, on its own for the force-only samples of a fit.
    #[inline(always)]
    fn act_parts<T: Real>(&self, t: T) -> (T, T, T) {
        let m = self.base.model;
        let ap = &m.activation;
        let ActDrive { act, rate_over_a, .. } = self.base.act_drive(t);
        let scale = self.base.act_scale;
        if scale != 1.0 {
            // §11.4–11.5: Act → s·Act, and everything downstream uses the scaled value.
            let d = act * (-act + 1.0) * rate_over_a * (ap.n * scale);
            let act = act * scale;
            if self.base.follows_act { (act, act, d) } else { (act, T::cst(m.fv.act_min), T::cst(0.0)) }
        } else if self.base.follows_act {
            (act, act, act * (-act + 1.0) * rate_over_a * ap.n)
        } else {
            (act, T::cst(m.fv.act_min), T::cst(0.0))
        }
    }

    /// Force `P = Act_e·p` and `dP/dt` on the interpolant of `step` at `t`.
    fn force_on(&self, step: &Step<N>, t: f64) -> (f64, f64) {
        let at = System::at(self, t);
        let p = step.at(t)[P];
        (at.act_e * p, at.dact_e * p + at.act_e * step.rate_at(P, t))
    }

    /// Largest force over an accepted step: the ends, and an interior maximum where
    /// `dP/dt` changes sign from + to −, located on the interpolant.
    fn peak_force(&self, step: &Step<N>) -> f64 {
        let end =
            |i: usize, t: f64, p: f64| (step.scale[i] * p, step.scale_rate[i] * p + step.scale[i] * step.rate_at(P, t));
        let (p0, d0) = end(0, step.t0, step.y0[P]);
        let (p1, d1) = end(1, step.t1, step.y1[P]);
        let mut best = p0.max(p1);
        if d0 > 0.0 && d1 < 0.0 {
            let g = |t: f64| self.force_on(step, t).1;
            let tol = 1e-12 * (step.t1 - step.t0).max(1e-300) + 1e-15 * step.t1.abs();
            let tm = crate::solver::find_root(g, step.t0, step.t1, d0, d1, tol);
            best = best.max(self.force_on(step, tm).0);
        }
        best
    }

    /// A trace row, or only its force.
    fn sample(&self, t: f64, y: &[f64; N], force_only: bool) -> TraceRow {
        if force_only {
            let force = self.act_parts(t).1 * y[P];
            let total_force = match &self.base.model.passive {
                Some(pe) => force + pe.force(self.base.length.length(t), self.base.v_mtu(t)),
                None => force,
            };
            TraceRow { t, force, total_force, ..Default::default() }
        } else {
            self.row(t, y)
        }
    }

    fn row(&self, t: f64, y: &[f64; N]) -> TraceRow {
        let at = System::at(self, t);
        let (st, rates) = self.instant(&at, y[P], self.base.lengthening_at(t, y[P]));
        self.base.row(t, y, at.act, at.v_mtu, &st, &rates)
    }
}

impl<L: LengthInput> System<N> for Piece<'_, L> {
    type At<T: Real> = PieceAt<T>;

    /// `a` (exact, §4), `Act`, `Act_e` with `dAct/dt = n·Act·(1 − Act)·(da/dt)/a`,
    /// `V_MTU` and the labile heat factor.
    #[inline(always)]
    fn at<T: Real>(&self, t: T) -> PieceAt<T> {
        let (act, act_e, dact_e) = self.act_parts(t);
        let labile_factor = self.base.labile_factor(act, t);
        PieceAt { act, act_e, inv_act_e: T::cst(1.0) / act_e, dact_e, v_mtu: self.base.v_mtu(t), labile_factor }
    }

    fn lift(at: &PieceAt<f64>) -> PieceAt<Dual1> {
        PieceAt {
            act: Dual1::cst(at.act),
            act_e: Dual1::cst(at.act_e),
            inv_act_e: Dual1::cst(at.inv_act_e),
            dact_e: Dual1::cst(at.dact_e),
            v_mtu: Dual1::cst(at.v_mtu),
            labile_factor: Dual1::cst(at.labile_factor),
        }
    }

    fn value_of(at: &PieceAt<Dual2>) -> PieceAt<f64> {
        PieceAt {
            act: at.act.v,
            act_e: at.act_e.v,
            inv_act_e: at.inv_act_e.v,
            dact_e: at.dact_e.v,
            v_mtu: at.v_mtu.v,
            labile_factor: at.labile_factor.v,
        }
    }

    #[inline(always)]
    fn rates<T: Real>(&self, at: &PieceAt<T>, p: T, above: bool) -> [T; N] {
        self.instant(at, p, above).1
    }

    /// Dual numbers for the stiff rate only; the quadratures' rates from its values.
    #[inline(always)]
    fn rates_jac0(&self, at: &PieceAt<f64>, p: f64, above: bool) -> ([f64; N], f64) {
        let d = self.stiff(&Self::lift(at), Dual1::variable(p, 0), above);
        let st =
            StatePart { force: d.force.v, v_ce: d.v_ce.v, dforce: d.dforce.v, dstate: d.dstate.v, heat_act: at.act };
        (self.base.rates(&st, at.v_mtu, at.labile_factor, p, above), d.dstate.d[0])
    }

    /// A slack SEE: `P = 0` while `dP/dt` would be negative (§6).
    fn floor0(&self) -> Option<f64> {
        Some(0.0)
    }

    /// `V_CE` changes sign at `p = 1`: the force–velocity curve has a kink there and
    /// the heat rate a jump (§3, §7).
    fn switch_level(&self) -> Option<f64> {
        Some(1.0)
    }

    /// Tolerances apply to the force `P = Act_e·p`.
    fn scale0(&self, at: &PieceAt<f64>) -> f64 {
        at.act_e
    }

    fn scale0_rate(&self, at: &PieceAt<f64>) -> f64 {
        at.dact_e
    }

    /// `p`, `W`, `H`; the CE work is a diagnostic.
    const CONTROLLED: usize = 3;
}

impl<'a, L: LengthInput> RunPiece<'a, L> for Piece<'a, L> {
    fn make(model: &'a Model, length: &'a L, pc: &PieceSpec, track: Option<&'a Track>) -> Self {
        Piece { base: PieceBase::new(model, length, pc, track) }
    }
    fn force_of(&self, t: f64, y0: f64) -> f64 {
        System::at(self, t).act_e * y0
    }
    fn step_peak(&self, step: &Step<N>) -> f64 {
        self.peak_force(step)
    }
    fn row_of(&self, t: f64, y: &[f64; N], force_only: bool) -> TraceRow {
        self.sample(t, y, force_only)
    }
}
