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
use crate::piece::{H, N, P, PieceSpec, RunPiece, W, WCE};
pub use crate::piece::{Model, TraceRow};
use crate::plain::Piece;
use crate::protocol::LengthInput;
use crate::schedule::{peak_activation, plan_calcium, plan_pieces};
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
