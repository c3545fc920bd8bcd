//! What every smooth piece of a run shares (MODEL.md §6): the state's indices, the
//! muscle with its derived curves ([`Model`]), the rows of `trace.csv`, a piece's plan
//! and common fields, the heat-rate branch rule, and the interface the run loop drives
//! ([`RunPiece`]). L&W's piece is in `crate::plain`, the extended one in
//! `crate::extended`; both build on this.

use crate::calcium::Track;
use crate::energetics::{HeatInputs, HeatModel};
use crate::force_velocity::ForceVelocity;
use crate::params::{Activation, Config, Energetics, Muscle, Passive};
use crate::protocol::LengthInput;
use crate::real::Real;
use crate::see::See;
use crate::solver::{Step, System};

/// Indices in the state vector: `p`, then the quadratures.
pub(crate) const P: usize = 0;
pub(crate) const W: usize = 1;
pub(crate) const H: usize = 2;
pub(crate) const WCE: usize = 3;
pub(crate) const N: usize = 4;

/// The muscle with its derived curves: everything the ODE needs except the drive.
#[derive(Clone, Debug)]
pub struct Model {
    pub muscle: Muscle,
    pub activation: Activation,
    pub energetics: Energetics,
    pub see: See,
    pub fv: ForceVelocity,
    pub heat: HeatModel,
    /// The passive parallel element (MODEL.md §9.2), if the config has one.
    pub passive: Option<Passive>,
}

impl Model {
    /// The model without a passive element (add one with [`Model::with_passive`]).
    pub fn new(muscle: Muscle, activation: Activation, energetics: Energetics) -> Self {
        let see = See::from_muscle(&muscle);
        let fv = ForceVelocity::from_muscle(&muscle);
        let heat = HeatModel::new(&muscle, &energetics);
        Self { muscle, activation, energetics, see, fv, heat, passive: None }
    }

    /// The same model with (or without) the passive element of MODEL.md §9.2.
    pub fn with_passive(mut self, passive: Option<Passive>) -> Self {
        self.passive = passive;
        self
    }

    /// The model of a config: `[muscle]`, `[activation]`, `[energetics]`, `[passive]`.
    pub fn from_config(cfg: &Config) -> Self {
        Self::new(cfg.muscle.clone(), cfg.activation.clone(), cfg.energetics.clone()).with_passive(cfg.passive.clone())
    }

    /// Whether §9.1 or §9.3 is on, so the run takes the extended piece (`extended.rs`).
    pub fn extended(&self) -> bool {
        self.muscle.force_length != crate::params::ForceLength::None || self.activation.k_velocity > 0.0
    }

    /// The passive force `P_PE(L_MTU, V_MTU)` (MODEL.md §9.2), 0 without the element.
    pub fn passive_force(&self, l_mtu: f64, v_mtu: f64) -> f64 {
        self.passive.as_ref().map_or(0.0, |p| p.force(l_mtu, v_mtu))
    }
}

/// The model's state and rates at one instant (one row of `trace.csv`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TraceRow {
    /// Time, s.
    pub t: f64,
    /// `L_MTU`, `L0` (about the input's reference length).
    pub l_mtu: f64,
    /// `V_MTU`, `L0/s`, shortening-positive.
    pub v_mtu: f64,
    /// Gate state (0 or 1).
    pub gate: u8,
    /// Activator `a`.
    pub a: f64,
    /// Crossbridge activation `Act`.
    pub act: f64,
    /// Force `P`, `P0`.
    pub force: f64,
    /// SEE extension `x(P)`, `L0`.
    pub x_see: f64,
    /// CE length `l_CE = 1 + lce_offset + L_MTU − x_SEE`, `L0` (MODEL.md §9.1; with a
    /// slack SEE and `lce_offset = 0` the CE is at its optimum at the mean MTU length).
    pub l_ce: f64,
    /// `V_CE`, `L0/s`, shortening-positive.
    pub v_ce: f64,
    /// `dW/dt = P·V_MTU`, `P0·L0/s`.
    pub work_rate: f64,
    /// `dH/dt`, `P0·L0/s`.
    pub heat_rate: f64,
    /// Work so far, `P0·L0`.
    pub work: f64,
    /// Heat so far, `P0·L0`.
    pub heat: f64,
    /// `E = W + H` so far, `P0·L0`.
    pub energy: f64,
    /// Passive force `P_PE` (MODEL.md §9.2), `P0`; 0 without a passive element.
    pub passive_force: f64,
    /// Measured force `F = P + P_PE`, `P0` (`= force` without a passive element).
    pub total_force: f64,
    /// The calcium model's buffer occupancy `b` (MODEL.md §11.1); 0 for L&W's gates.
    pub buffer: f64,
    /// The available release `R` (MODEL.md §11.2); 1 without depletion.
    pub release: f64,
}

/// What every smooth piece knows: the gate is constant, the activator starts at `a0` at
/// `t0` (or, for the calcium model, follows the run's [`Track`] on `ca`), and the most
/// recent train onset is fixed.
pub(crate) struct PieceBase<'a, L> {
    pub(crate) model: &'a Model,
    pub(crate) length: &'a L,
    /// The calcium model's activator (MODEL.md §11.1), if the model is `"calcium"`.
    pub(crate) track: Option<&'a Track>,
    /// The track's Taylor steps that cover the piece (empty for L&W's gates).
    pub(crate) ca: &'a [crate::calcium::Step],
    /// The scale `s` on `Act` (MODEL.md §11.4–11.5; 1 is the model as written).
    pub(crate) act_scale: f64,
    pub(crate) gate_open: bool,
    pub(crate) a0: f64,
    pub(crate) t0: f64,
    /// Whether `Act > act_min` on this piece, so `Act_e = Act` (else `act_min`).
    pub(crate) follows_act: bool,
    /// `ln a0` (for the closed gate's log-linear decay), `−∞` when `a0 = 0`.
    pub(crate) ln_a0: f64,
    /// `ln K`.
    pub(crate) ln_k: f64,
    /// The labile heat's two exponentials at `t0` (see [`HeatModel::labile_base`]).
    pub(crate) labile0: Option<(f64, f64)>,
    /// `V_MTU` where it is constant on the piece (an isovelocity ramp, MODEL.md §12).
    pub(crate) v_piece: Option<f64>,
}

impl<'a, L: LengthInput> PieceBase<'a, L> {
    pub(crate) fn new(model: &'a Model, length: &'a L, pc: &PieceSpec, track: Option<&'a Track>) -> Self {
        PieceBase {
            model,
            length,
            track,
            ca: track.map_or(&[], |tr| &tr.steps[pc.steps.0..pc.steps.1]),
            act_scale: model.activation.act_scale,
            gate_open: pc.gate_open,
            a0: pc.a0,
            t0: pc.s,
            follows_act: pc.follows_act,
            ln_a0: pc.a0.ln(),
            ln_k: model.activation.k.ln(),
            labile0: pc.onset.map(|on| HeatModel::labile_base(pc.s - on)),
            v_piece: length.piece_velocity(pc.s, pc.e),
        }
    }

    /// `V_MTU` at `t` on this piece: the piece's constant where the input has one (so a
    /// stage at a corner sees the piece's own velocity), else the input's.
    #[inline(always)]
    pub(crate) fn v_mtu<T: Real>(&self, t: T) -> T {
        match self.v_piece {
            Some(v) => T::cst(v),
            None => self.length.velocity(t),
        }
    }

    /// The calcium model's `c` and `dc/dt` at `t` (MODEL.md §11.1), from the Taylor step
    /// that holds `t`.
    #[inline(always)]
    pub(crate) fn ca_at<T: Real>(&self, t: T) -> (T, T) {
        let i = if self.ca.len() == 1 { 0 } else { self.ca.partition_point(|s| s.t0 <= t.value()).saturating_sub(1) };
        self.ca[i].c_at(t)
    }

    /// Whether the activation is rising at `t`, for Decision (f) of MODEL.md §7: the
    /// gate is open, or for the calcium model `dc/dt > 0` (§11.3).
    pub(crate) fn rising(&self, t: f64) -> bool {
        if self.track.is_some() { self.ca_at(t).1 > 0.0 } else { self.gate_open }
    }

    /// The activator at `t`: `a` of §4, or `c` of §11.1.
    pub(crate) fn activator(&self, t: f64) -> f64 {
        match self.track {
            Some(_) => self.ca_at(t).0,
            None => crate::activation::activator(&self.model.activation, self.gate_open, self.a0, t - self.t0),
        }
    }

    /// The activation's drive at `t` (MODEL.md §4, §11.1), as both pieces take it.
    /// While the gate is closed `a` decays log-linearly, so `r` needs no logarithm.
    #[inline(always)]
    pub(crate) fn act_drive<T: Real>(&self, t: T) -> ActDrive<T> {
        let ap = &self.model.activation;
        let dt = t - self.t0;
        let (r, rate_over_a, n_rate) = if self.track.is_some() {
            // §11.1: r = (c/K)ⁿ with c from the run's Taylor track.
            let (c, dc) = self.ca_at(t);
            if c.value() > 0.0 {
                let rate = dc / c;
                (((c.ln() - self.ln_k) * ap.n).exp(), rate, rate * ap.n)
            } else {
                (T::cst(0.0), T::cst(0.0), T::cst(0.0))
            }
        } else if self.gate_open {
            let a = crate::activation::activator(ap, true, self.a0, dt);
            let rate = (-a + 1.0) / (a * ap.tau1);
            if a.value() > 0.0 {
                (((a.ln() - self.ln_k) * ap.n).exp(), rate, rate * ap.n)
            } else {
                (T::cst(0.0), rate, T::cst(0.0))
            }
        } else if self.a0 > 0.0 {
            let ln_a = dt * (-1.0 / ap.tau2) + self.ln_a0;
            (((ln_a - self.ln_k) * ap.n).exp(), T::cst(-1.0 / ap.tau2), T::cst(-ap.n / ap.tau2))
        } else {
            (T::cst(0.0), T::cst(0.0), T::cst(0.0))
        };
        let act = if r.value().is_finite() { r / (r + 1.0) } else { T::cst(1.0) };
        ActDrive { act, r, rate_over_a, n_rate }
    }

    /// `hL/hM` at `t` (MODEL.md §7): the labile heat's factor while `Act > 0`.
    #[inline(always)]
    pub(crate) fn labile_factor<T: Real>(&self, act: T, t: T) -> T {
        match self.labile0 {
            Some(base) if act.value() > 0.0 => HeatModel::labile_factor_after(base, t - self.t0),
            _ => T::cst(0.0),
        }
    }

    /// The branch at a trace time for stiff state `p` (switch level 1). Decision (f) of
    /// MODEL.md §7: at the tie `V_CE = 0` (within the solver's landing tolerance) the
    /// branch is shortening while the activation rises and `Act > act_min` (a tetanus
    /// plateau, where `dAct/dt > 0` even when it rounds to 0), lengthening otherwise (an
    /// isometric relaxation), as the integrator holds it; rounding does not choose.
    pub(crate) fn lengthening_at(&self, t: f64, p: f64) -> bool {
        if (p - 1.0).abs() <= 2.0 * crate::solver::LANDED { !(self.rising(t) && self.follows_act) } else { p > 1.0 }
    }

    /// The four rates (stiff state, work, heat, CE work) from the state part: the heat
    /// rate of §7 on the branch [`heat_branch`] picks, with `heat_act` the activation
    /// the heat terms scale with (`Act`, or `Act·f_L` under §9.1).
    #[inline(always)]
    pub(crate) fn rates<T: Real>(
        &self,
        s: &StatePart<T>,
        v_mtu: T,
        labile_factor: T,
        y0: f64,
        lengthening: bool,
    ) -> [T; N] {
        let inputs = HeatInputs { act: s.heat_act, v_ce: s.v_ce, force: s.force, dforce: s.dforce, labile_factor };
        let branch = heat_branch(self.follows_act, v_mtu.value(), y0, lengthening);
        let heat = self.model.heat.rate_on(&self.model.fv, inputs, branch);
        [s.dstate, s.force * v_mtu, heat, s.force * s.v_ce]
    }

    /// A row of `trace.csv` at `t` from the state `y`, its rates and the state part.
    pub(crate) fn row(
        &self,
        t: f64,
        y: &[f64; N],
        act: f64,
        v_mtu: f64,
        s: &StatePart<f64>,
        rates: &[f64; N],
    ) -> TraceRow {
        let m = self.model;
        let force = s.force;
        let x_see = m.see.extension(force);
        let l_mtu = self.length.length(t);
        let passive_force = m.passive_force(l_mtu, v_mtu);
        let (buffer, release) = self.buffer_release(t);
        TraceRow {
            t,
            l_mtu,
            v_mtu,
            gate: self.gate_open as u8,
            a: self.activator(t),
            act,
            force,
            x_see,
            l_ce: 1.0 + m.muscle.lce_offset + l_mtu - x_see,
            v_ce: s.v_ce,
            work_rate: rates[W],
            heat_rate: rates[H],
            work: y[W],
            heat: y[H],
            energy: y[W] + y[H],
            passive_force,
            total_force: force + passive_force,
            buffer,
            release,
        }
    }

    /// The trace's `buffer` and `release` at `t` (0 and 1 for L&W's gates).
    pub(crate) fn buffer_release(&self, t: f64) -> (f64, f64) {
        match self.track {
            Some(tr) => (tr.b(t), tr.release(t)),
            None => (0.0, 1.0),
        }
    }
}

/// The activation's drive at one time: `r = (a/K)ⁿ` (`a` the activator, `c` for the
/// calcium model; 0 where it is not positive), `Act = r/(1 + r)` (1 where `r`
/// overflows), `(da/dt)/a` and `n·(da/dt)/a`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ActDrive<T> {
    pub(crate) act: T,
    pub(crate) r: T,
    pub(crate) rate_over_a: T,
    pub(crate) n_rate: T,
}

/// What a piece's state algebra gives at one state: `P`, `V_CE`, `dP/dt`, the stiff
/// state's rate, and the activation the heat terms scale with.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StatePart<T> {
    pub(crate) force: T,
    pub(crate) v_ce: T,
    pub(crate) dforce: T,
    pub(crate) dstate: T,
    pub(crate) heat_act: T,
}

/// The branch of the heat rate (MODEL.md §7, Decision f): the step's branch, except
/// where an isometric muscle (`V_MTU = 0`) with `Act ≤ act_min` (constant `Act_e`) sits
/// on the tie `V_CE = 0`: there the lengthening branch holds. On such a piece the
/// stiff state relaxes monotonically onto `p = 1` and never crosses it, so the rule
/// cannot shift a crossing; it decides the tie an integrator would otherwise inherit
/// from the rest transient (which reaches `p = 1` from below). Elsewhere at the tie
/// (a tetanus plateau, gate open, `Act > act_min`) the integrators hold the shortening
/// branch they arrive on, and after a twitch the lengthening one.
#[inline(always)]
pub(crate) fn heat_branch(follows_act: bool, v_mtu: f64, p: f64, lengthening: bool) -> bool {
    lengthening || (!follows_act && v_mtu == 0.0 && (p - 1.0).abs() <= 2.0 * crate::solver::LANDED)
}

/// A smooth piece's right-hand side as the run loop uses it: built from its
/// [`PieceSpec`], it reports the force of a state, the peak force over a step and
/// trace rows. `crate::plain::Piece` is L&W's model (MODEL.md §1–8); [`crate::extended::ExtPiece`]
/// adds force–length and velocity-dependent `K` (§9.1, §9.3).
pub(crate) trait RunPiece<'a, L: LengthInput>: System<N> + Sized {
    fn make(model: &'a Model, length: &'a L, pc: &PieceSpec, track: Option<&'a Track>) -> Self;
    /// Force `P` at `t` for stiff state `y0`.
    fn force_of(&self, t: f64, y0: f64) -> f64;
    /// Largest `P` over an accepted step.
    fn step_peak(&self, step: &Step<N>) -> f64;
    /// A trace row (or only its forces).
    fn row_of(&self, t: f64, y: &[f64; N], force_only: bool) -> TraceRow;
    /// Largest `Act` over an accepted step where `Act` depends on the state (§9.3);
    /// `None` where it is a function of time alone.
    fn step_peak_act(&self, _step: &Step<N>) -> Option<f64> {
        None
    }
}

/// One smooth piece of the run: constant gate, activator `a0` at its start `s`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PieceSpec {
    pub(crate) s: f64,
    pub(crate) e: f64,
    pub(crate) gate_open: bool,
    pub(crate) a0: f64,
    pub(crate) onset: Option<f64>,
    /// Whether `Act > act_min` on the piece (at `V_CE ≤ 0` with §9.3's `K_eff`).
    pub(crate) follows_act: bool,
    /// The calcium track's steps `[from, to)` that cover the piece (`(0, 0)` for L&W's gates).
    pub(crate) steps: (usize, usize),
}
