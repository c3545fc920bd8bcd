//! The step controller every method runs under (MODEL.md §6).
//!
//! One accepted step at a time: choose the branch of the switching level, snap a state
//! within the landing tolerance of the floor onto it, evaluate the rates at the start,
//! and try steps until one is accepted. An attempt whose end falls below the floor lands
//! on the floor's crossing (and ends on the floor when it stops within the tolerance
//! above it); one whose stages leave the branch's side lands on the first
//! crossing, or switches branch when the crossing is at the start (at most once per
//! point), or takes shorter steps where both branches leave at once (a tangency).

use super::{Crossing, LANDED, Stats, Step, System, crossing, find_root, next_step};
use crate::error::SimError;

/// The rates at the start of a step: values, `∂f/∂y₀` and (for methods that use it)
/// `∂f/∂t`.
#[derive(Clone, Copy, Debug)]
pub struct StartRates<const N: usize> {
    pub f0: [f64; N],
    pub jac: [f64; N],
    pub ft: [f64; N],
}

/// An attempted step: from `t` (state `y`, rates `f` there) to `t_new`, on the branch
/// `above` of the switching level.
#[derive(Clone, Copy, Debug)]
pub struct Span<'a, const N: usize> {
    pub t: f64,
    pub t_new: f64,
    pub y: &'a [f64; N],
    pub f: &'a StartRates<N>,
    pub above: bool,
}

impl<const N: usize> Span<'_, N> {
    /// The step's length.
    #[inline(always)]
    pub fn h(&self) -> f64 {
        self.t_new - self.t
    }
}

/// What an attempted step gives the controller.
pub trait Attempted<const N: usize, A> {
    /// The state at the end.
    fn end_state(&self) -> [f64; N];
    /// The scaled error estimate (accepted when ≤ 1).
    fn err(&self) -> f64;
    /// The time part at the end (the next step's start).
    fn end_at(&self) -> A;
}

/// One integration method: a step attempt and its dense output, under [`Driver`].
pub trait Method<const N: usize, Y: System<N>> {
    /// The time part at a step's start as the method keeps it.
    type At: Copy;
    /// One attempted step.
    type Attempt: Attempted<N, Self::At>;
    /// Largest step growth after an accepted step.
    const MAX_GROWTH: f64;
    /// The step-size factor `0.9·err^(−1/(q+1))`, `q` the order of the estimate.
    fn factor(err: f64) -> f64;
    /// The time part at `t`.
    fn at(sys: &Y, t: f64) -> Self::At;
    /// Its values.
    fn value(at: &Self::At) -> Y::At<f64>;
    /// The rates at the start of a step.
    fn start_rates(sys: &Y, at: &Self::At, y0: f64, above: bool) -> StartRates<N>;
    /// A new piece begins (the previous piece's steps no longer predict).
    fn begin(&mut self);
    /// One attempted step; `None` when it fails.
    fn attempt(&mut self, sys: &Y, span: Span<'_, N>, tol: (f64, f64), stats: &mut Stats) -> Option<Self::Attempt>;
    /// Where the step leaves its branch's side of `level`: `None` when it stays.
    fn off_side(&self, level: f64, a: &Self::Attempt, span: Span<'_, N>) -> Option<Crossing>;
    /// The step's interpolant, ending at `y1`; of component 0 only unless `all`
    /// (methods may give more).
    fn step(&self, a: &Self::Attempt, span: Span<'_, N>, y1: &[f64; N], all: bool) -> Step<N>;
    /// An attempt is accepted: final corrections before its end state is used.
    fn finish(&mut self, sys: &Y, a: &mut Self::Attempt, span: Span<'_, N>, stats: &mut Stats);
    /// The accepted step as observed.
    fn accepted(&mut self, t: f64, h: f64, step: &Step<N>);
}

/// The adaptive integrator: the shared controller around a method `M`. It keeps its
/// step size between calls, so a run cut into pieces continues smoothly.
#[derive(Clone, Debug)]
pub struct Driver<M> {
    pub rtol: f64,
    pub atol: f64,
    /// Step budget over the integrator's life (a guard inside optimisations).
    pub max_steps: usize,
    h: f64,
    /// Stiff rate and Jacobian where the last regime (piece or branch) ended.
    regime_end: Option<(f64, f64)>,
    /// The branch of the last step (which side of the switching level).
    branch: Option<bool>,
    /// Whether accepted steps carry the interpolant of every component (for sampling);
    /// otherwise of component 0 only.
    pub dense_all: bool,
    pub stats: Stats,
    method: M,
}

/// One call of [`Driver::integrate`]: where it is.
struct Run<A> {
    t: f64,
    /// Time part and tolerance scales (`scale0`, `scale0_rate`) at `t`.
    start: A,
    start_scale: (f64, f64),
    /// The side of the switching level a landing step crossed to: the next step's.
    landed: Option<bool>,
    /// Where the branch was last switched without a step (at most once per point).
    flipped_at: f64,
    last_above: bool,
}

/// The attempts at one step so far.
#[derive(Default)]
struct Tries {
    /// A crossing to land on, and the side it leads to: the step's own side for the
    /// floor, the other side for the switching level.
    target: Option<(f64, bool)>,
    /// Re-locations of a crossing on the (shorter, more accurate) landing step.
    relocations: usize,
    /// Step cuts where both branches cross back at once (a tangency).
    tangent_cuts: usize,
    /// Rejections (failures shrink faster when repeated; no growth after one).
    failures: usize,
}

/// What the crossing checks made of an attempt.
enum Verdict {
    /// Use it (accept or reject by its error).
    Judge,
    /// Try again towards a landing or with a shorter step.
    Retry,
    /// The branch switches at the start: begin the step again.
    Flip,
}

impl<M> Driver<M> {
    pub fn new(method: M, rtol: f64, atol: f64) -> Self {
        Self {
            rtol,
            atol,
            max_steps: 5_000_000,
            h: 0.0,
            regime_end: None,
            branch: None,
            dense_all: true,
            stats: Stats::default(),
            method,
        }
    }

    /// Integrate `sys` from `t0` to `t1`, updating `y`, calling `observe` on every
    /// accepted step.
    pub fn integrate<const N: usize, Y: System<N>, F: FnMut(&Step<N>)>(
        &mut self,
        sys: &Y,
        t0: f64,
        t1: f64,
        y: &mut [f64; N],
        mut observe: F,
    ) -> Result<(), SimError>
    where
        M: Method<N, Y>,
    {
        let first = self.h <= 0.0;
        let start = M::at(sys, t0);
        let v = M::value(&start);
        let mut run = Run {
            t: t0,
            start,
            start_scale: (sys.scale0(&v), sys.scale0_rate(&v)),
            landed: None,
            flipped_at: f64::NAN,
            last_above: false,
        };
        self.method.begin();
        while run.t < t1 {
            let above = self.branch_of(sys, &mut run, y);
            let f = M::start_rates(sys, &run.start, y[0], above);
            self.stats.evaluations += 1;
            if f.f0.iter().chain(&f.jac).chain(&f.ft).any(|v| !v.is_finite()) {
                return Err(SimError::NonFinite { time: run.t });
            }
            if first && run.t == t0 {
                // The first step: a tenth of the time the stiff component (O(1)) takes
                // to change by its own size at its initial rate.
                self.h = (0.1 * y[0].abs().max(1.0) / f.f0[0].abs()).min(1e-5).min(t1 - t0);
            }
            if let Some(before) = self.regime_end.take() {
                self.start_after_switch(before, f.f0[0], f.jac[0], y[0], run.start_scale.0);
            }
            run.last_above = above;
            self.one_step(sys, &mut run, t1, y, &f, above, &mut observe)?;
        }
        self.regime_end = Some(rate_and_jacobian(sys, &M::value(&run.start), y[0], run.last_above));
        Ok(())
    }

    /// The branch of the next step, and a state within the landing tolerance of the
    /// floor put on it (a landing on a slack SEE stops a hair above).
    #[inline(always)]
    fn branch_of<const N: usize, Y: System<N>, A>(&mut self, sys: &Y, run: &mut Run<A>, y: &mut [f64; N]) -> bool {
        let above = match (run.landed.take(), sys.switch_level()) {
            (Some(side), _) => side,
            // On the level (within the landing tolerance) the branch carries on, also
            // into a new piece: only a crossing changes it.
            (None, Some(l)) => match self.branch {
                Some(b) if (y[0] - l).abs() <= LANDED * (1.0 + l.abs()) => b,
                _ => y[0] > l,
            },
            (None, None) => false,
        };
        self.branch = Some(above);
        if let Some(fl) = sys.floor0()
            && y[0] > fl
            && y[0] <= fl + LANDED * (1.0 + fl.abs())
        {
            y[0] = fl;
        }
        above
    }

    /// Attempts from `run.t` until one is accepted (and observed) or the branch flips.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn one_step<const N: usize, Y: System<N>, F: FnMut(&Step<N>)>(
        &mut self,
        sys: &Y,
        run: &mut Run<M::At>,
        t1: f64,
        y: &mut [f64; N],
        f: &StartRates<N>,
        above: bool,
        observe: &mut F,
    ) -> Result<(), SimError>
    where
        M: Method<N, Y>,
    {
        let mut tries = Tries::default();
        self.aim_at_take_off(sys, run, t1, y, f, above, &mut tries)?;
        loop {
            let (h, last, t_new) =
                next_step(&self.stats, self.max_steps, self.h, run.t, tries.target.map_or(t1, |(tr, _)| tr))?;
            let span = Span { t: run.t, t_new, y: &*y, f, above };
            let Some(mut a) = self.method.attempt(sys, span, (self.rtol, self.atol), &mut self.stats) else {
                self.stats.rejected += 1;
                self.h = if tries.failures == 0 { 0.5 } else { 0.2 } * h;
                tries.failures += 1;
                continue;
            };
            match self.verdict(sys, run, &a, (span, h), &mut tries) {
                Verdict::Retry => continue,
                Verdict::Flip => return Ok(()),
                Verdict::Judge => {}
            }
            if a.err() <= 1.0 {
                self.method.finish(sys, &mut a, span, &mut self.stats);
                *y = self.accept(sys, run, &a, (span, h, last), &tries, observe);
                return Ok(());
            }
            self.stats.rejected += 1;
            tries.failures += 1;
            self.h = M::factor(a.err()).clamp(0.2, 1.0) * h;
        }
    }

    /// On the floor with a rate that keeps the state there, the step ends where that rate
    /// turns (the state takes off there), if it turns before the step would end: a held
    /// step past it would release the state late, by up to a step.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn aim_at_take_off<const N: usize, Y: System<N>>(
        &mut self,
        sys: &Y,
        run: &Run<M::At>,
        t1: f64,
        y: &[f64; N],
        f: &StartRates<N>,
        above: bool,
        tries: &mut Tries,
    ) -> Result<(), SimError>
    where
        M: Method<N, Y>,
    {
        let Some(fl) = sys.floor0() else { return Ok(()) };
        if !(y[0] == fl && f.f0[0] <= 0.0) {
            return Ok(());
        }
        let (h, _, t_new) = next_step(&self.stats, self.max_steps, self.h, run.t, t1)?;
        let mut rate = |t: f64| {
            self.stats.evaluations += 1;
            sys.rates(&sys.at(t), fl, above)[0]
        };
        let g1 = rate(t_new);
        if g1 > 0.0 {
            let tr = find_root(&mut rate, run.t, t_new, f.f0[0], g1, 1e-12 * h);
            if tr - run.t > 1e-6 * h && tr < t_new {
                tries.target = Some((tr, above));
            }
        }
        Ok(())
    }

    /// The floor and switching-level checks of an attempt.
    #[inline(always)]
    fn verdict<const N: usize, Y: System<N>>(
        &mut self,
        sys: &Y,
        run: &mut Run<M::At>,
        a: &M::Attempt,
        (span, h): (Span<'_, N>, f64),
        tries: &mut Tries,
    ) -> Verdict
    where
        M: Method<N, Y>,
    {
        let (t, y, above) = (span.t, span.y, span.above);
        // A step that ends below the floor (a slack SEE begins) lands on it; so does one
        // that dips below it inside and comes back (its stages, or for methods without
        // interior stages its interpolant, show where).
        if let Some(fl) = sys.floor0()
            && tries.relocations < 4
            && y[0] > fl
        {
            let target = if a.end_state()[0] < fl {
                crossing(fl, &self.method.step(a, span, &a.end_state(), false))
            } else {
                self.method.off_side(fl, a, Span { above: true, ..span }).unwrap_or(Crossing::None)
            };
            if let Crossing::At(tr) = target {
                self.land(tries, (tr, above), a.err(), h);
                return Verdict::Retry;
            }
        }
        // A step whose stages left its branch's side (at the end, or inside and back):
        // land on the first crossing, or switch branch when it is at the start.
        let Some(l) = sys.switch_level() else { return Verdict::Judge };
        if tries.relocations >= 4 {
            return Verdict::Judge;
        }
        match self.method.off_side(l, a, span) {
            Some(Crossing::At(tr)) => {
                self.land(tries, (tr, !above), a.err(), h);
                Verdict::Retry
            }
            Some(Crossing::AtStart) if run.flipped_at != t => {
                self.stats.rejected += 1;
                run.flipped_at = t;
                run.landed = Some(!above);
                self.regime_end = Some((span.f.f0[0], span.f.jac[0]));
                Verdict::Flip
            }
            Some(Crossing::AtStart) if tries.tangent_cuts < 8 => {
                // Both branches leave their side at once: the solution touches the level
                // here. Take shorter steps until one stays on its side, rather than a
                // long one on a branch that is wrong.
                self.stats.rejected += 1;
                tries.tangent_cuts += 1;
                self.h = 0.25 * h;
                Verdict::Retry
            }
            _ => Verdict::Judge,
        }
    }

    /// Aim the next attempt at a crossing (shrinking the step if this one failed).
    #[inline(always)]
    fn land<const N: usize, Y: System<N>>(&mut self, tries: &mut Tries, target: (f64, bool), err: f64, h: f64)
    where
        M: Method<N, Y>,
    {
        self.stats.rejected += 1;
        tries.target = Some(target);
        tries.relocations += 1;
        if err > 1.0 {
            self.h = M::factor(err).clamp(0.2, 1.0) * h;
        }
    }

    /// Take an accepted attempt (`h` the controller's step, `last` whether it reaches
    /// its target): project, observe, move on, and choose the next step; the new state.
    #[inline(always)]
    fn accept<const N: usize, Y: System<N>, F: FnMut(&Step<N>)>(
        &mut self,
        sys: &Y,
        run: &mut Run<M::At>,
        a: &M::Attempt,
        (span, h, last): (Span<'_, N>, f64, bool),
        tries: &Tries,
        observe: &mut F,
    ) -> [f64; N]
    where
        M: Method<N, Y>,
    {
        self.stats.steps += 1;
        let mut ynew = a.end_state();
        ynew[0] = sys.project0(ynew[0]);
        let end = a.end_at();
        let end_value = M::value(&end);
        let end_scale = (sys.scale0(&end_value), sys.scale0_rate(&end_value));
        // A landing on the floor ends on it when it stops within the tolerance: the
        // crossing was located on the step's interpolant, whose end may sit a little
        // above (the next step then holds the state there).
        if last
            && tries.target.is_some_and(|(_, side)| side == span.above)
            && let Some(fl) = sys.floor0()
            && (ynew[0] - fl) * end_scale.0 <= self.atol + self.rtol * end_scale.0 * fl.abs()
        {
            ynew[0] = fl;
        }
        let mut step = self.method.step(a, span, &ynew, self.dense_all);
        step.scale = [run.start_scale.0, end_scale.0];
        step.scale_rate = [run.start_scale.1, end_scale.1];
        observe(&step);
        self.method.accepted(run.t, h, &step);
        run.t = span.t_new;
        // A landing that stopped short of the level leaves the branch as it is: the next
        // step finds the crossing again, on a shorter step.
        if last
            && let (Some((_, side)), Some(l)) = (tries.target, sys.switch_level())
            && ((ynew[0] - l).abs() <= LANDED * (1.0 + l.abs()) || (ynew[0] > l) == side)
        {
            run.landed = Some(side);
            self.regime_end = Some(rate_and_jacobian(sys, &end_value, ynew[0], span.above));
        }
        run.start = end;
        run.start_scale = end_scale;
        // No growth right after a rejection (Hairer & Wanner's rule).
        let grow = if tries.failures > 0 { 1.0 } else { M::MAX_GROWTH };
        let fac = M::factor(a.err().max(1e-12)).clamp(0.2, grow);
        // A short final piece (or a landing) must not shrink the next step.
        if !last || fac * h > self.h {
            self.h = fac * h;
        }
        ynew
    }

    /// Limit the first step after a change of the right-hand side (a new piece, or a
    /// landing on the switching level). A jump of the stiff rate, or of its Jacobian
    /// (which moves the quasi-steady lag `f/J`), starts a transient of about
    /// `|Δf/J| + |f·Δ(1/J)|`; where that exceeds the tolerance the step starts at one
    /// time constant `1/|J|` instead of at the previous piece's length, which would
    /// only be halved through Newton failures.
    #[inline(always)]
    fn start_after_switch(&mut self, before: (f64, f64), f0: f64, j0: f64, y0: f64, w0: f64) {
        let (f_old, j_old) = before;
        if !(j0 < 0.0 && j_old < 0.0 && w0 > 0.0) {
            return;
        }
        let jump = ((f0 - f_old) / j0).abs() + (f_old * (1.0 / j0 - 1.0 / j_old)).abs();
        let sc = (self.atol + self.rtol * w0 * y0.abs()) / w0;
        if jump > sc {
            self.h = self.h.min(-1.0 / j0);
        }
    }
}

/// The stiff rate and its Jacobian at a state, on a branch.
#[inline(always)]
fn rate_and_jacobian<const N: usize, Y: System<N>>(sys: &Y, at: &Y::At<f64>, y0: f64, above: bool) -> (f64, f64) {
    let (f, j) = sys.rates_jac0(at, y0, above);
    (f[0], j)
}
