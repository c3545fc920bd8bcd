//! The forward model's ODE, MODEL.md §6, driven by any length input and pulse list.
//!
//! State: the normalised force `p = P/Act_e` (stiff; smooth where `P` is not), with
//! work `W`, heat `H` and CE work `∫P·V_CE dt` as quadratures. The activator `a` is exact between gate edges (§4); the run is cut at
//! every gate edge, train onset and interval boundary, so the solver never steps across
//! a discontinuity of the right-hand side's smooth pieces.

use crate::activation::{self, Train};
use crate::calcium::Track;
use crate::error::SimError;
use crate::extended::ExtPiece;
use crate::params::GateModel;
use crate::params::Method;
use crate::params::SolverOptions;
use crate::passive::PassiveTotals;
use crate::piece::{ActDrive, H, N, P, PieceBase, PieceSpec, RunPiece, StatePart, W, WCE};
pub use crate::piece::{Model, TraceRow};
use crate::protocol::LengthInput;
use crate::real::{Dual1, Dual2, Real};
use crate::solver::{Radau, Rodas, Stats, Step, System};

/// What drives a run: the MTU length, the stimulus trains, the time span and the
/// boundaries of the intervals (e.g. cycles) over which work and heat are reported.
#[derive(Clone, Debug)]
pub struct Drive<L> {
    pub length: L,
    pub trains: Vec<Train>,
    /// Start of the run, s. The muscle starts at rest: `P = 0`, `a = 0`.
    pub t_start: f64,
    /// End of the run, s.
    pub t_end: f64,
    /// Interval boundaries strictly inside `(t_start, t_end)`, ascending.
    pub boundaries: Vec<f64>,
}

/// When to report trace rows.
#[derive(Clone, Copy, Debug)]
pub enum Sampling<'a> {
    None,
    /// Every `dt` seconds from `t_start`, and at `t_end`.
    Every(f64),
    /// At these times (ascending, within the run).
    At(&'a [f64]),
    /// At these times, force only: rows carry `t` and `force` and nothing else (the
    /// cheap path for fitting).
    ForceAt(&'a [f64]),
}

/// Work and heat over one reporting interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    pub t_start: f64,
    pub t_end: f64,
    /// `P0·L0`.
    pub work: f64,
    /// `P0·L0`.
    pub heat: f64,
    /// Stimulus pulses `t_k` in `[t_start, t_end)` of the interval (MODEL.md §7: a pulse
    /// on a boundary belongs to the interval it starts).
    pub n_pulses: usize,
    /// Work and heat of the passive element (MODEL.md §9.2), if there is one.
    pub passive: Option<PassiveTotals>,
}

/// Results of a run (normalised units).
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// Net work done by the MTU, `P0·L0`.
    pub work: f64,
    /// Heat, `P0·L0`.
    pub heat: f64,
    /// Work done by the CE, `∫P·V_CE dt`, `P0·L0`.
    pub ce_work: f64,
    /// Largest force over the run, `P0`.
    pub peak_force: f64,
    /// Largest crossbridge activation `Act` over the run (of the continuous solution,
    /// MODEL.md §11.3).
    pub peak_act: f64,
    /// Force at the end, `P0`.
    pub final_force: f64,
    /// Pulses delivered inside the run, `t_start ≤ t_k < t_end` (MODEL.md §7).
    pub n_pulses: usize,
    /// Work and heat per interval (one more than the boundaries).
    pub intervals: Vec<Interval>,
    /// Work and heat of the passive element over the run (MODEL.md §9.2), if there is one.
    pub passive: Option<PassiveTotals>,
    /// The state at each corner of the length input inside the run (an isovelocity
    /// ramp's start and end, MODEL.md §12), as trace rows of the piece that ends there.
    pub corners: Vec<TraceRow>,
    pub stats: Stats,
}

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

/// Iterates the requested sample times in order.
struct Sampler<'a> {
    sampling: Sampling<'a>,
    next: usize,
    t_start: f64,
    t_end: f64,
    n_every: usize,
}

impl<'a> Sampler<'a> {
    fn new(sampling: Sampling<'a>, t_start: f64, t_end: f64) -> Self {
        let n_every = match sampling {
            Sampling::Every(dt) => ((t_end - t_start) / dt + 1e-9).floor() as usize,
            _ => 0,
        };
        Self { sampling, next: 0, t_start, t_end, n_every }
    }

    fn peek(&self) -> Option<f64> {
        match self.sampling {
            Sampling::None => None,
            Sampling::Every(dt) => {
                if self.next <= self.n_every {
                    Some((self.t_start + self.next as f64 * dt).min(self.t_end))
                } else if self.next == self.n_every + 1 {
                    // The end itself, unless the grid already landed on it.
                    let last = self.t_start + self.n_every as f64 * dt;
                    (self.t_end - last > 1e-9 * dt).then_some(self.t_end)
                } else {
                    None
                }
            }
            Sampling::At(ts) | Sampling::ForceAt(ts) => ts.get(self.next).copied(),
        }
    }
}

/// The stiff integrator of a run (`[solver] method`).
#[derive(Clone, Debug)]
pub enum Integrator {
    Radau5(Radau),
    Rodas5p(Rodas),
}

impl Integrator {
    pub fn new(solver: &SolverOptions) -> Self {
        match solver.method {
            Method::Radau5 => Integrator::Radau5(Radau::radau5(solver.rtol, solver.atol)),
            Method::Rodas5p => Integrator::Rodas5p(Rodas::rodas5p(solver.rtol, solver.atol)),
        }
    }

    /// Step budget over the integrator's life (a guard inside optimisations).
    pub fn with_max_steps(mut self, max_steps: usize) -> Self {
        match &mut self {
            Integrator::Radau5(r) => r.max_steps = max_steps,
            Integrator::Rodas5p(r) => r.max_steps = max_steps,
        }
        self
    }

    pub fn stats(&self) -> Stats {
        match self {
            Integrator::Radau5(r) => r.stats,
            Integrator::Rodas5p(r) => r.stats,
        }
    }

    fn integrate<Y: System<N>, F: FnMut(&Step<N>)>(
        &mut self,
        piece: &Y,
        t0: f64,
        t1: f64,
        y: &mut [f64; N],
        observe: F,
    ) -> Result<(), SimError> {
        match self {
            Integrator::Radau5(r) => r.integrate(piece, t0, t1, y, observe),
            Integrator::Rodas5p(r) => r.integrate(piece, t0, t1, y, observe),
        }
    }
}

/// Run the model over `drive`, reporting trace rows at `sampling` to `sink`.
pub fn run<L: LengthInput>(
    model: &Model,
    drive: &Drive<L>,
    solver: &SolverOptions,
    sampling: Sampling<'_>,
    sink: &mut dyn FnMut(&TraceRow),
) -> Result<Outcome, SimError> {
    run_with(model, drive, &mut Integrator::new(solver), sampling, sink)
}

/// A run's span and sampling must make sense.
fn check_run(t_start: f64, t_end: f64, sampling: Sampling<'_>) -> Result<(), SimError> {
    if !(t_start.is_finite() && t_end.is_finite() && t_end > t_start) {
        return Err(SimError::Span { t_start, t_end });
    }
    if let Sampling::Every(dt) = sampling
        && !(dt > 0.0 && dt.is_finite())
    {
        return Err(SimError::TraceStep { dt });
    }
    if let Sampling::At(ts) | Sampling::ForceAt(ts) = sampling
        && ts.windows(2).any(|w| w[1].partial_cmp(&w[0]).is_none_or(|o| o.is_lt()))
    {
        return Err(SimError::SampleOrder);
    }
    Ok(())
}

/// Cut points of the pieces: the span's ends, gate edges (or the calcium model's release
/// times), train onsets and the drive's boundaries, inside `[t_start, t_end]`, sorted, each once.
fn cut_points(
    (t_start, t_end): (f64, f64),
    windows: &[(f64, f64)],
    onsets: &[f64],
    boundaries: &[f64],
    releases: &[f64],
) -> Vec<f64> {
    let mut cuts: Vec<f64> =
        Vec::with_capacity(2 * windows.len() + onsets.len() + boundaries.len() + releases.len() + 2);
    cuts.push(t_start);
    cuts.extend(windows.iter().flat_map(|&(a, b)| [a, b]));
    cuts.extend(releases);
    cuts.extend(onsets);
    cuts.extend(boundaries);
    cuts.push(t_end);
    cuts.retain(|&c| c >= t_start && c <= t_end);
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    cuts
}

/// [`run`] with a caller-configured integrator (step budget).
pub fn run_with<L: LengthInput>(
    model: &Model,
    drive: &Drive<L>,
    integrator: &mut Integrator,
    sampling: Sampling<'_>,
    sink: &mut dyn FnMut(&TraceRow),
) -> Result<Outcome, SimError> {
    check_run(drive.t_start, drive.t_end, sampling)?;
    let (t_start, t_end) = (drive.t_start, drive.t_end);
    let calcium = model.activation.model == GateModel::Calcium;
    let windows = activation::gate_windows(&model.activation, &drive.trains);
    let track = calcium.then(|| {
        let mut all: Vec<f64> = drive.trains.iter().flat_map(|t| &t.pulses).copied().collect();
        all.sort_by(f64::total_cmp);
        Track::build(&model.activation, &all, t_start, t_end)
    });
    let mut onsets: Vec<f64> = drive.trains.iter().map(|t| t.onset).collect();
    onsets.sort_by(f64::total_cmp);
    let mut pulse_times: Vec<f64> =
        drive.trains.iter().flat_map(|t| &t.pulses).copied().filter(|&t| t >= t_start && t < t_end).collect();
    pulse_times.sort_by(f64::total_cmp);
    let n_pulses = pulse_times.len();
    // Pulses in [from, to) (MODEL.md §7: a pulse at exactly (c+1)T belongs to cycle c+1).
    let pulses_in =
        |from: f64, to: f64| pulse_times.partition_point(|&t| t < to) - pulse_times.partition_point(|&t| t < from);

    let releases = track.as_ref().map_or(&[][..], |tr| &tr.releases[..]);
    let corners: Vec<f64> = drive.length.corners().into_iter().filter(|&c| c > t_start && c <= t_end).collect();
    let mut bounds = drive.boundaries.clone();
    bounds.extend(&corners);
    let cuts = cut_points((t_start, t_end), &windows, &onsets, &bounds, releases);
    let pieces = match &track {
        Some(tr) => plan_calcium(model, &cuts, tr, &onsets),
        None => plan_pieces(model, &cuts, &windows, &onsets),
    };
    let force_only = matches!(sampling, Sampling::ForceAt(_));

    if let Integrator::Radau5(r) = integrator {
        // Only sampled runs need the interpolants of the quadratures.
        r.dense_all = !matches!(sampling, Sampling::None);
    }
    let mut sampler = Sampler::new(sampling, t_start, t_end);
    let mut intervals = Vec::with_capacity(drive.boundaries.len() + 1);
    let mut run = March {
        y: [0.0; N],
        peak: 0.0,
        peak_act: None,
        final_force: 0.0,
        mark: (t_start, 0.0, 0.0),
        sampler: &mut sampler,
        intervals: &mut intervals,
        pulses_in: &pulses_in,
        corners: &corners,
        corner_rows: Vec::with_capacity(corners.len()),
    };
    // Each piece type has its own instantiation of the integrators: L&W's model runs
    // the code it had before the extensions existed (the solver driver inlines its
    // helpers into each, so neither instantiation pays for the other).
    let tr = track.as_ref();
    if model.extended() {
        run.pieces::<L, ExtPiece<'_, L>>(model, drive, tr, integrator, &pieces, force_only, sink)?;
    } else {
        run.pieces::<L, Piece<'_, L>>(model, drive, tr, integrator, &pieces, force_only, sink)?;
    }
    let (y, peak, final_force, mark) = (run.y, run.peak, run.final_force, run.mark);
    let corner_rows = std::mem::take(&mut run.corner_rows);
    let peak_act = run.peak_act.unwrap_or_else(|| peak_activation(model, tr, &pieces));
    intervals.push(Interval {
        t_start: mark.0,
        t_end,
        work: y[W] - mark.1,
        heat: y[H] - mark.2,
        n_pulses: pulses_in(mark.0, t_end),
        passive: model.passive.as_ref().map(|pe| pe.totals(&drive.length, mark.0, t_end)),
    });
    // Run totals as the sum of the intervals' (so that they add up exactly).
    let passive = model.passive.as_ref().map(|_| {
        intervals
            .iter()
            .filter_map(|iv| iv.passive)
            .fold(PassiveTotals::default(), |acc, p| PassiveTotals { work: acc.work + p.work, heat: acc.heat + p.heat })
    });
    Ok(Outcome {
        work: y[W],
        heat: y[H],
        ce_work: y[WCE],
        peak_force: peak,
        peak_act,
        final_force,
        n_pulses,
        intervals,
        passive,
        corners: corner_rows,
        stats: integrator.stats(),
    })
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

/// The run loop's state across pieces.
struct March<'r, 's, F: Fn(f64, f64) -> usize> {
    y: [f64; N],
    peak: f64,
    /// Largest `Act` over the steps, where it depends on the state (§9.3).
    peak_act: Option<f64>,
    final_force: f64,
    /// Start of the current interval, with `W` and `H` there.
    mark: (f64, f64, f64),
    sampler: &'r mut Sampler<'s>,
    intervals: &'r mut Vec<Interval>,
    pulses_in: &'r F,
    /// The length input's corners inside the run, ascending, and the rows taken there.
    corners: &'r [f64],
    corner_rows: Vec<TraceRow>,
}

impl<F: Fn(f64, f64) -> usize> March<'_, '_, F> {
    /// Integrate every piece in turn, sampling rows and closing intervals.
    // The run's parts (model, drive, activator track, integrator, plan, sampling, sink)
    // are borrowed with different lifetimes and mutability; a struct of them would only
    // rename the arguments.
    #[allow(clippy::too_many_arguments)]
    fn pieces<'a, L: LengthInput, Y: RunPiece<'a, L>>(
        &mut self,
        model: &'a Model,
        drive: &'a Drive<L>,
        track: Option<&'a Track>,
        integrator: &mut Integrator,
        pieces: &[PieceSpec],
        force_only: bool,
        sink: &mut dyn FnMut(&TraceRow),
    ) -> Result<(), SimError> {
        let t_end = drive.t_end;
        let mut boundaries = drive.boundaries.iter().copied().filter(|&b| b > drive.t_start && b < t_end).peekable();
        for pc in pieces {
            let piece = Y::make(model, &drive.length, pc, track);
            let (peak, peak_act, sampler) = (&mut self.peak, &mut self.peak_act, &mut *self.sampler);
            let obs = |step: &Step<N>| {
                *peak = peak.max(piece.step_peak(step));
                if let Some(a) = piece.step_peak_act(step) {
                    *peak_act = Some(peak_act.map_or(a, |b: f64| b.max(a)));
                }
                while let Some(ts) = sampler.peek() {
                    if ts >= step.t1 {
                        break;
                    }
                    if ts >= step.t0 {
                        // The interpolant keeps P ≥ 0 as the steps do (§6).
                        // A force-only sample needs P's interpolant alone.
                        let mut y = if force_only { [0.0; N] } else { step.at(ts) };
                        if force_only {
                            y[P] = step.at0(ts);
                        }
                        y[P] = piece.project0(y[P]);
                        sink(&piece.row_of(ts, &y, force_only));
                    }
                    sampler.next += 1;
                }
            };
            let y = &mut self.y;
            integrator.integrate(&piece, pc.s, pc.e, y, obs)?;
            self.final_force = piece.force_of(pc.e, y[P]);
            if self.corners.get(self.corner_rows.len()) == Some(&pc.e) {
                self.corner_rows.push(piece.row_of(pc.e, y, false));
            }
            let mark = self.mark;
            if boundaries.peek() == Some(&pc.e) {
                boundaries.next();
                self.intervals.push(Interval {
                    t_start: mark.0,
                    t_end: pc.e,
                    work: y[W] - mark.1,
                    heat: y[H] - mark.2,
                    n_pulses: (self.pulses_in)(mark.0, pc.e),
                    passive: model.passive.as_ref().map(|pe| pe.totals(&drive.length, mark.0, pc.e)),
                });
                self.mark = (pc.e, y[W], y[H]);
            }
            if pc.e == t_end {
                while let Some(ts) = self.sampler.peek() {
                    if ts > t_end {
                        break;
                    }
                    sink(&piece.row_of(ts, y, force_only));
                    self.sampler.next += 1;
                }
            }
        }
        Ok(())
    }
}

/// Cut the run into smooth pieces: between consecutive `cuts`, and additionally where
/// `Act` crosses `act_min`, the kink of `Act_e = max(Act, act_min)` (MODEL.md §3). The
/// crossing time is exact: `a(t)` is an exponential and `Act(a)` is monotone.
fn plan_pieces(model: &Model, cuts: &[f64], windows: &[(f64, f64)], onsets: &[f64]) -> Vec<PieceSpec> {
    let act = &model.activation;
    // Act·s = act_min (§11.4–11.5; dividing by s = 1 is exact).
    let r = model.fv.act_min / act.act_scale;
    // Activator level at which Act = act_min.
    let a_star = act.k * (r / (1.0 - r)).powf(1.0 / act.n);
    let mut pieces = Vec::with_capacity(cuts.len() + 8);
    let (mut window_idx, mut onset_idx, mut a) = (0, 0, 0.0f64);
    for seg in cuts.windows(2) {
        let (s, e) = (seg[0], seg[1]);
        if e <= s {
            continue;
        }
        while window_idx < windows.len() && windows[window_idx].1 <= s {
            window_idx += 1;
        }
        let gate_open = window_idx < windows.len() && windows[window_idx].0 <= s;
        while onset_idx < onsets.len() && onsets[onset_idx] <= s {
            onset_idx += 1;
        }
        let onset = onset_idx.checked_sub(1).map(|i| onsets[i]);
        let cross = if gate_open && a < a_star {
            -act.tau1 * ((1.0 - a_star) / (1.0 - a)).ln()
        } else if !gate_open && a > a_star {
            act.tau2 * (a / a_star).ln()
        } else {
            f64::INFINITY
        };
        let split = s + cross;
        // Which side of act_min a piece is on, judged at its middle.
        let follows = |a0: f64, s: f64, e: f64| {
            activation::crossbridge(act, activation::activator(act, gate_open, a0, 0.5 * (e - s))) > r
        };
        if cross > 0.0 && split < e && split > s {
            pieces.push(PieceSpec {
                s,
                e: split,
                gate_open,
                a0: a,
                onset,
                follows_act: follows(a, s, split),
                steps: (0, 0),
            });
            let a_mid = activation::activator(act, gate_open, a, split - s);
            pieces.push(PieceSpec {
                s: split,
                e,
                gate_open,
                a0: a_mid,
                onset,
                follows_act: follows(a_mid, split, e),
                steps: (0, 0),
            });
        } else {
            pieces.push(PieceSpec { s, e, gate_open, a0: a, onset, follows_act: follows(a, s, e), steps: (0, 0) });
        }
        a = activation::activator(act, gate_open, a, e - s);
    }
    pieces
}

/// The calcium model's pieces (MODEL.md §11.3): between consecutive `cuts` (which hold
/// every release time), split where `c` crosses the level at which `s·Act = act_min`, and
/// under it at the track's step boundaries, each with the track's steps that cover it.
fn plan_calcium(model: &Model, cuts: &[f64], track: &Track, onsets: &[f64]) -> Vec<PieceSpec> {
    let act = &model.activation;
    let r = model.fv.act_min / act.act_scale;
    let c_star = if r < 1.0 { act.k * (r / (1.0 - r)).powf(1.0 / act.n) } else { f64::INFINITY };
    let mut pieces = Vec::with_capacity(2 * cuts.len());
    let mut onset_idx = 0;
    let mut points = Vec::new();
    for seg in cuts.windows(2) {
        let (s, e) = (seg[0], seg[1]);
        if e <= s {
            continue;
        }
        while onset_idx < onsets.len() && onsets[onset_idx] <= s {
            onset_idx += 1;
        }
        let onset = onset_idx.checked_sub(1).map(|i| onsets[i]);
        points.clear();
        points.push(s);
        if c_star.is_finite() {
            points.extend(track.crossings(c_star, s, e));
        }
        points.push(e);
        for w in points.windows(2) {
            let (a, b) = (w[0], w[1]);
            if b <= a {
                continue;
            }
            let c_mid = track.c(0.5 * (a + b));
            let follows_act = activation::crossbridge(act, c_mid) * act.act_scale > model.fv.act_min;
            // Under act_min the stiff state does not see Act (Act_e = act_min), so its
            // steps grow long, and one carried over from rest into the piece after a
            // release would jump the whole transient of Act: the heat quadrature's error
            // estimate sees it only at the stage times and can miss it. There the piece is
            // cut at the track's step boundaries too, so that no solver step spans more
            // than one Taylor step (about 1.5 of the fastest active time constant of q, c, b).
            let mut from_t = a;
            let inner = if follows_act { &[][..] } else { track.steps.get(track.step_index(a) + 1..).unwrap_or(&[]) };
            for t in inner.iter().map(|st| st.t0).take_while(|&t| t < b).chain([b]) {
                if t <= from_t {
                    continue;
                }
                let from = track.step_index(from_t);
                let to = track.steps.partition_point(|st| st.t0 < t).max(from + 1);
                pieces.push(PieceSpec {
                    s: from_t,
                    e: t,
                    gate_open: false,
                    a0: 0.0,
                    onset,
                    follows_act,
                    steps: (from, to),
                });
                from_t = t;
            }
        }
    }
    pieces
}

/// The largest `Act` over the run where it is a function of time alone (without §9.3):
/// L&W's `a` is monotone on every piece (rising while the gate is open, falling while it
/// is closed), so the ends of the pieces hold it; the calcium model's `c` peaks inside
/// the intervals between releases, where [`Track::max_c`] finds it. `Act = s·aⁿ/(aⁿ + Kⁿ)`
/// is increasing in the activator.
fn peak_activation(model: &Model, track: Option<&Track>, pieces: &[PieceSpec]) -> f64 {
    let act = &model.activation;
    let a_max = match track {
        Some(tr) => match (tr.steps.first(), tr.steps.last()) {
            (Some(f), Some(l)) => tr.max_c(f.t0, l.t1),
            _ => 0.0,
        },
        None => pieces
            .iter()
            .fold(0.0f64, |m, pc| m.max(pc.a0).max(activation::activator(act, pc.gate_open, pc.a0, pc.e - pc.s))),
    };
    activation::crossbridge(act, a_max) * act.act_scale
}
