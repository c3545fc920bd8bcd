//! The right-hand side with the extensions of MODEL.md §9.1 (force–length) and §9.3
//! (velocity-dependent `K`), used when either is on; with both off the run takes the
//! plain piece (`crate::plain`), so L&W's model is computed exactly as before.
//!
//! **State.** The stiff state is `q = P/(Act_e·f_L)`, so that `V_CE = Vmax·f⁻¹(q)` and
//! the branch switch `V_CE = 0` stays at the constant level `q = 1`, on which the
//! integrators land (with `f_L = 1` and `kv = 0` it is the `p = P/Act_e` of §6).
//! With `q` known, everything else is explicit or a scalar solve:
//!
//! * §9.3: `V_CE` follows from `q` alone, so `K_eff = K·(1 + kv·max(V_CE, 0)/Vmax)` and
//!   `Act = aⁿ/(aⁿ + K_effⁿ)` are explicit. This is the same model as MODEL.md's fixed
//!   point `Act = g(Act)` at fixed `P` (the map `q ↦ P` is increasing, so each `P` has
//!   one `q`), without an iteration. The kink of `max(V_CE, 0)` is at `q = 1`, the
//!   switching level: each branch uses its own formula continued across it (`K_eff =
//!   K` on the lengthening branch), so the integrators land on it as on `V_CE = 0`.
//! * §9.1: `P` solves `P = q·Act_e·f_L(1 + lce_offset + L_MTU − x(P))`, a scalar equation
//!   with a bracketed root (`0 < f_L ≤ 1`), by safeguarded Newton; one more Newton step
//!   on dual numbers at the root carries the exact derivatives (implicit function
//!   theorem), so the Jacobian stays exact.
//!
//! Then `dP/dt = S(P)·(V_CE − V_MTU)` (§6) and, with `D = Act_e·f_L` and `P = q·D`,
//!
//! ```text
//! dq/dt = (dP/dt·(1 − q·∂D/∂P) − q·∂D/∂t) / (D + q·∂D/∂q)
//! ```
//!
//! (`∂D/∂P = −Act_e·f_L'/S(P)` through `x(P)`, `∂D/∂t` through `a(t)` and `L_MTU(t)`,
//! `∂D/∂q = f_L·∂Act_e/∂V_CE·dV_CE/dq` through `K_eff`). Heat terms that scale with
//! `Act` use `Act·f_L` (§9.1), and `Act` is the true (velocity-dependent) one (§3).
//!
//! With §9.3 on, `Act` can fall below `act_min` inside a piece planned at `V_CE ≤ 0`
//! (shortening lowers `Act`); `Act_e = max(Act, act_min)` is then taken as it is, a kink
//! the step control meets without landing on it (the random-protocol property test
//! shows the 1e-6 contract holds).

use crate::calcium::Track;
use crate::params::ForceLength;
use crate::piece::{ActDrive, Model, N, P, PieceBase, PieceSpec, RunPiece, StatePart, TraceRow};
use crate::protocol::LengthInput;
use crate::real::{Dual1, Dual2, Real};
use crate::solver::{Step, System, find_root};

/// One smooth piece with the §9 extensions (compare `crate::plain`'s piece).
pub(crate) struct ExtPiece<'a, L> {
    base: PieceBase<'a, L>,
    /// `1/γ` of the Gaussian force–length curve; `None` without it (`f_L = 1`).
    inv_gamma: Option<f64>,
    /// `kv` of §9.3.
    kv: f64,
}

/// The time part at one instant.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ExtAt<T> {
    /// `Act` at `K_eff = K`, and `r₀ = (a/K)ⁿ`.
    act0: T,
    r0: T,
    /// `n·(da/dt)/a`.
    n_rate: T,
    v_mtu: T,
    /// `1 + lce_offset + L_MTU(t)`: the CE length with a slack SEE.
    l_c: T,
    /// `f_L(l_c)` (1 without force–length): the root's first guess, once per time.
    fl_c: f64,
    labile_factor: T,
}

/// A Newton iterate of the force–length root and what the final step needs there:
/// `x(p)`, `S(p)`, `dS/dP(p)`, and `f_L`, `f_L'` at `c − x(p)`.
struct Root {
    p: f64,
    x: f64,
    s: f64,
    ds: f64,
    f: f64,
    df: f64,
}

/// Relative Newton step below which the force–length root's iterate is close enough
/// for the final dual-number step (its error is then about the square of this).
const ROOT_STEP: f64 = 1e-9;

/// The state part at one instant.
struct Stiff<T> {
    act: T,
    fl: T,
    force: T,
    v_ce: T,
    dforce: T,
    dq: T,
}

impl<L: LengthInput> ExtPiece<'_, L> {
    /// `f_L(l) = exp(−(l − 1)²/γ)` and `f_L'(l)`.
    #[inline(always)]
    fn fl<T: Real>(inv_gamma: f64, l: T) -> (T, T) {
        let d = l - 1.0;
        let f = (-(d * d) * inv_gamma).exp();
        (f, -(d * f) * (2.0 * inv_gamma))
    }

    /// The root `P*` of `P = q·A·f_L(c − x(P))` (f64), bracketed by `[0, q·A]` (or
    /// `[q·A, 0]` for `q < 0`) because `0 < f_L ≤ 1`: safeguarded Newton from one
    /// fixed-point step (`fl_c = f_L(c)`), stopped at the iterate whose next step is below
    /// [`ROOT_STEP`] (relative). The caller's Newton step on dual numbers from that
    /// iterate finishes it, to rounding; the iterate comes with everything that step
    /// needs, so the step evaluates no transcendental function.
    fn solve_force(&self, inv_gamma: f64, q: f64, a: f64, c: f64, fl_c: f64) -> Root {
        let see = &self.base.model.see;
        let eval = |p: f64| {
            let (x, s, ds) = see.extension_stiffness(p);
            let (f, df) = Self::fl(inv_gamma, c - x);
            Root { p, x, s, ds, f, df }
        };
        let qa = q * a;
        if qa == 0.0 {
            return eval(0.0);
        }
        let (mut lo, mut hi) = if qa > 0.0 { (0.0, qa) } else { (qa, 0.0) };
        let mut p = qa * Self::fl(inv_gamma, c - see.extension(qa * fl_c)).0;
        for _ in 0..60 {
            let e = eval(p);
            let (r, dr) = (p - qa * e.f, 1.0 + qa * e.df / e.s);
            if r == 0.0 {
                return e;
            }
            if r > 0.0 {
                hi = hi.min(p);
            } else {
                lo = lo.max(p);
            }
            let newton = p - r / dr;
            let next = if dr > 0.0 && newton >= lo && newton <= hi { newton } else { 0.5 * (lo + hi) };
            if (next - p).abs() <= ROOT_STEP * p.abs() {
                return e;
            }
            p = next;
        }
        eval(p)
    }

    #[inline(always)]
    fn stiff<T: Real>(&self, at: &ExtAt<T>, q: T, lengthening: bool) -> Stiff<T> {
        let m = self.base.model;
        let (fv, vmax, act_min, n) = (&m.fv, m.muscle.vmax, m.fv.act_min, m.activation.n);
        let v = fv.velocity_on(q, lengthening);
        let v_ce = v * vmax;
        // §9.3: K_eff = K·(1 + kv·V_CE/Vmax) on the shortening branch (continued across
        // V_CE = 0 over a step), K on the lengthening branch.
        let (act, dact_dv) = if self.kv > 0.0 && !lengthening && at.r0.value().is_finite() {
            let mut k1 = v * self.kv + 1.0;
            if k1.value() < 1e-6 {
                k1 = T::cst(1e-6);
            }
            let r = at.r0 * k1.powf(-n);
            let act = r / (r + 1.0);
            (act, -(act * (-act + 1.0)) * (n * self.kv) / k1)
        } else {
            (at.act0, T::cst(0.0))
        };
        // §11.4–11.5: Act → s·Act (multiplying by s = 1 is exact).
        let s = self.base.act_scale;
        let (act, dact_dv, dact_t) = (act * s, dact_dv * s, act * (-act + 1.0) * at.n_rate * s);
        let floored = !self.base.follows_act || (self.kv > 0.0 && act.value() <= act_min);
        let (act_e, dact_t, dact_v) =
            if floored { (T::cst(act_min), T::cst(0.0), T::cst(0.0)) } else { (act, dact_t, dact_dv) };
        // §9.1: P from q, with f_L at l_CE = c − x(P).
        let (force, fl, d_p, d_t, stiffness) = match self.inv_gamma {
            None => {
                let force = q * act_e;
                (force, T::cst(1.0), T::cst(0.0), dact_t, m.see.stiffness(force))
            }
            Some(ig) => {
                let rt = self.solve_force(ig, q.value(), act_e.value(), at.l_c.value(), at.fl_c);
                let slope = 1.0 + q.value() * act_e.value() * rt.df / rt.s;
                // One Newton step on dual numbers at the iterate: exact first derivatives
                // (implicit function theorem). The step moves P by at most ROOT_STEP
                // (relative), so f_L, f_L' and S after it are the iterate's continued to
                // first order: exact for the derivatives, and for the values to ~1e-19.
                let f_c = (at.l_c - at.l_c.value()) * rt.df + rt.f;
                let resid = -(q * act_e * f_c) + rt.p;
                let force = -(resid / slope) + rt.p;
                let dp = force - rt.p;
                let dl = at.l_c - at.l_c.value() - dp / rt.s;
                let u = at.l_c.value() - rt.x - 1.0;
                let d2f = rt.f * (4.0 * u * u * ig * ig - 2.0 * ig);
                let fl = dl * rt.df + rt.f;
                let dfl = dl * d2f + rt.df;
                let s = dp * rt.ds + rt.s;
                (force, fl, -(act_e * dfl) / s, dact_t * fl + act_e * dfl * -at.v_mtu, s)
            }
        };
        let mut dforce = stiffness * (v_ce - at.v_mtu);
        // A slack SEE cannot push: P stays ≥ 0 (§6).
        if q.value() <= 0.0 && dforce.value() < 0.0 {
            dforce = T::cst(0.0);
        }
        let d = act_e * fl;
        // ∂D/∂q = f_L·∂Act_e/∂v·dv/dq (shortening branch: v = (1 − q)/(1 + Gq)).
        let d_q = if dact_v.value() != 0.0 && q.value() > 0.0 {
            let g = fv.g;
            let den = q * g + 1.0;
            -(fl * dact_v * (1.0 + g) / (den * den))
        } else {
            T::cst(0.0)
        };
        let dq = (dforce * (-(q * d_p) + 1.0) - q * d_t) / (d + q * d_q);
        Stiff { act, fl, force, v_ce, dforce, dq }
    }

    #[inline(always)]
    fn rates_on<T: Real>(&self, at: &ExtAt<T>, q: T, lengthening: bool) -> ([T; N], Stiff<T>) {
        let st = self.stiff(at, q, lengthening);
        // Heat terms that scale with Act take Act·f_L (§9.1).
        let part =
            StatePart { force: st.force, v_ce: st.v_ce, dforce: st.dforce, dstate: st.dq, heat_act: st.act * st.fl };
        (self.base.rates(&part, at.v_mtu, at.labile_factor, q.value(), lengthening), st)
    }

    /// `P` at `t` for state `q`.
    fn force_at(&self, t: f64, q: f64) -> f64 {
        let at = System::at(self, t);
        self.stiff(&at, q, q > 1.0).force
    }

    /// Largest value of `pick(state part)` over an accepted step: the ends, and an
    /// interior maximum where its derivative along the interpolant (`∂/∂t + ∂/∂q·dq/dt`,
    /// by dual numbers; not the stiff right-hand side at an interpolated state, which
    /// amplifies its error) changes sign from + to −. Serves the peak force and, with
    /// §9.3, the peak `Act`.
    fn max_along(&self, step: &Step<N>, pick: impl Fn(&Stiff<Dual2>) -> Dual2) -> f64 {
        let along = |t: f64, q: f64| {
            // Seeds: derivative 0 along the state, 1 along time (as in the solver).
            let at = System::at(self, Dual2::variable(t, 1));
            let v = pick(&self.stiff(&at, Dual2::variable(q, 0), q > 1.0));
            (v.v, v.d[1] + v.d[0] * step.rate_at(P, t))
        };
        let (v0, d0) = along(step.t0, step.y0[P]);
        let (v1, d1) = along(step.t1, step.y1[P]);
        let mut best = v0.max(v1);
        if d0 > 0.0 && d1 < 0.0 {
            let g = |t: f64| along(t, step.at0(t)).1;
            let tol = 1e-12 * (step.t1 - step.t0).max(1e-300) + 1e-15 * step.t1.abs();
            let tm = find_root(g, step.t0, step.t1, d0, d1, tol);
            best = best.max(along(tm, step.at0(tm)).0);
        }
        best
    }
}

impl<'a, L: LengthInput> RunPiece<'a, L> for ExtPiece<'a, L> {
    fn make(model: &'a Model, length: &'a L, pc: &PieceSpec, track: Option<&'a Track>) -> Self {
        let mu = &model.muscle;
        ExtPiece {
            base: PieceBase::new(model, length, pc, track),
            inv_gamma: (mu.force_length == ForceLength::Gaussian).then(|| 1.0 / mu.fl_gamma),
            kv: model.activation.k_velocity,
        }
    }

    fn force_of(&self, t: f64, y0: f64) -> f64 {
        self.force_at(t, y0)
    }

    /// Largest `P` over an accepted step: the ends, and an interior maximum where `dP/dt`
    /// along the interpolant (`∂P/∂t + ∂P/∂q·dq/dt`, by dual numbers; not the stiff
    /// right-hand side at an interpolated state, which amplifies its error) changes
    /// sign from + to −.
    fn step_peak(&self, step: &Step<N>) -> f64 {
        self.max_along(step, |st| st.force)
    }

    fn row_of(&self, t: f64, y: &[f64; N], force_only: bool) -> TraceRow {
        let at = System::at(self, t);
        let (rates, st) = self.rates_on(&at, y[P], self.base.lengthening_at(t, y[P]));
        if force_only {
            let passive_force = self.base.model.passive_force(self.base.length.length(t), at.v_mtu);
            return TraceRow { t, force: st.force, total_force: st.force + passive_force, ..Default::default() };
        }
        let part =
            StatePart { force: st.force, v_ce: st.v_ce, dforce: st.dforce, dstate: st.dq, heat_act: st.act * st.fl };
        self.base.row(t, y, st.act, at.v_mtu, &part, &rates)
    }

    /// Largest `Act` over an accepted step with §9.3 on (`Act` then depends on `V_CE`):
    /// the ends, and an interior maximum where `dAct/dt` along the interpolant changes
    /// sign from + to −. Without §9.3 `Act` is a function of time alone (`None`).
    fn step_peak_act(&self, step: &Step<N>) -> Option<f64> {
        (self.kv != 0.0).then(|| self.max_along(step, |st| st.act))
    }
}

impl<L: LengthInput> System<N> for ExtPiece<'_, L> {
    type At<T: Real> = ExtAt<T>;

    #[inline(always)]
    fn at<T: Real>(&self, t: T) -> ExtAt<T> {
        let m = self.base.model;
        let ActDrive { act: act0, r: r0, n_rate, .. } = self.base.act_drive(t);
        let labile_factor = self.base.labile_factor(act0, t);
        let v_mtu = self.base.v_mtu(t);
        let tv = t.value();
        // L_MTU(t) with its time derivative −V_MTU.
        let l_c = (t - tv) * -v_mtu + (1.0 + m.muscle.lce_offset + self.base.length.length(tv));
        let fl_c = self.inv_gamma.map_or(1.0, |ig| Self::fl(ig, l_c.value()).0);
        ExtAt { act0, r0, n_rate, v_mtu, l_c, fl_c, labile_factor }
    }

    fn lift(at: &ExtAt<f64>) -> ExtAt<Dual1> {
        ExtAt {
            act0: Dual1::cst(at.act0),
            r0: Dual1::cst(at.r0),
            n_rate: Dual1::cst(at.n_rate),
            v_mtu: Dual1::cst(at.v_mtu),
            l_c: Dual1::cst(at.l_c),
            fl_c: at.fl_c,
            labile_factor: Dual1::cst(at.labile_factor),
        }
    }

    fn value_of(at: &ExtAt<Dual2>) -> ExtAt<f64> {
        ExtAt {
            act0: at.act0.v,
            r0: at.r0.v,
            n_rate: at.n_rate.v,
            v_mtu: at.v_mtu.v,
            l_c: at.l_c.v,
            fl_c: at.fl_c,
            labile_factor: at.labile_factor.v,
        }
    }

    #[inline(always)]
    fn rates<T: Real>(&self, at: &ExtAt<T>, q: T, above: bool) -> [T; N] {
        self.rates_on(at, q, above).0
    }

    fn floor0(&self) -> Option<f64> {
        Some(0.0)
    }

    /// `V_CE = 0` at `q = 1` (and the kink of `max(V_CE, 0)` in `K_eff`).
    fn switch_level(&self) -> Option<f64> {
        Some(1.0)
    }

    /// Tolerances apply to `P = Act_e·f_L·q`; `Act_e` at `K_eff = K` bounds it.
    fn scale0(&self, at: &ExtAt<f64>) -> f64 {
        if self.base.follows_act { at.act0 * self.base.act_scale } else { self.base.model.fv.act_min }
    }

    fn scale0_rate(&self, at: &ExtAt<f64>) -> f64 {
        if self.base.follows_act { at.act0 * (1.0 - at.act0) * at.n_rate * self.base.act_scale } else { 0.0 }
    }

    const CONTROLLED: usize = 3;
}
