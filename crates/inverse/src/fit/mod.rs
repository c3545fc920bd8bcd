//! Fitting named model parameters (by default `τ1, τ2, K, n`) to measured force traces
//! with argmin's Nelder–Mead, as L&W fitted their Table 1.
//!
//! The cost runs the forward model driven by each trial's *measured* length (a cubic
//! spline through the samples) and pulse times, and compares model force with measured
//! force at the sample times. Parameters are searched in their registry scale ([`crate::param`]: log space for
//! positive ones, linearly for those whose range includes values ≤ 0),
//! within stated bounds; a forward solve that fails or leaves the bounds costs a large
//! penalty instead of aborting. Several seeded starts run in parallel and the best wins;
//! each start is deterministic, so results do not depend on the thread count.

use std::sync::atomic::{AtomicU64, Ordering};

use argmin::core::{CostFunction, Error as ArgminError, Executor, State, TerminationReason};
use argmin::solver::neldermead::NelderMead;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use thiserror::Error;

/// A fit that cannot be set up.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum FitError {
    #[error(transparent)]
    UnknownParam(#[from] hillfit_model::registry::UnknownParam),
    #[error(transparent)]
    Trial(#[from] TrialError),
    #[error("nothing to fit: no free parameters")]
    NoFreeParameters,
    #[error("nothing to fit: no trials")]
    NoTrials,
    #[error("the starting value of {name} = {value} is outside its bounds [{lo}, {hi}]")]
    OutOfBounds { name: String, value: f64, lo: f64, hi: f64 },
}

pub use crate::param::{Param, Scale};

pub use hillfit_model::registry::ModelParams;

// What a fit reads and reports, kept reachable here where callers have always found it.
pub use crate::covariance::{Covariance, SINGULAR_RCOND};
pub use crate::sensitivity::plain_gauss_newton as gauss_newton;
pub use crate::trial::{STEP_BUDGET, Trial, TrialError, model_force};

mod layout;
pub use layout::{Column, Layout, RUNDOWN_BOUNDS, TrialExtra, layout_gauss_newton};

/// How residuals are summed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Loss {
    /// Sum of squared residuals, `P0²`.
    Sse,
    /// Sum of absolute residuals, `P0`.
    Sae,
}

/// The cost of a failed solve or of leaving the bounds: far above any real cost.
pub const PENALTY: f64 = 1e12;

/// Loss of one trial at `p`, or [`PENALTY`] if the solve fails.
pub fn trial_cost(p: &ModelParams, trial: &Trial, loss: Loss) -> f64 {
    match model_force(p, trial) {
        Some(f) => f
            .iter()
            .zip(&trial.force_p0)
            .map(|(m, d)| match loss {
                Loss::Sse => (m - d) * (m - d),
                Loss::Sae => (m - d).abs(),
            })
            .sum(),
        None => PENALTY,
    }
}

/// The objective in search coordinates ([`Param::to_search`]).
struct Objective<'a> {
    base: &'a ModelParams,
    layout: &'a Layout,
    trials: &'a [&'a Trial],
    loss: Loss,
    evals: &'a AtomicU64,
    progress: &'a (dyn Fn(f64) + Sync),
}

impl Objective<'_> {
    /// The group's shared parameters and the layout's values (own units) at `x`.
    fn params_at(&self, x: &[f64]) -> Option<(ModelParams, Vec<f64>)> {
        let mut p = self.base.clone();
        let mut values = Vec::with_capacity(x.len());
        for (c, &v) in self.layout.columns.iter().zip(x) {
            let (lo, hi) = c.bounds();
            let v = c.value_of(v);
            if !(v >= lo && v <= hi) {
                return None;
            }
            if let Column::Shared(q) = c {
                q.set(&mut p, v);
            }
            values.push(v);
        }
        let ordered = |q: &ModelParams| q.muscle.s_h >= q.muscle.s_l;
        let ok = if self.layout.extended() {
            self.layout.all_params(&p, &values, self.trials.len()).iter().all(ordered)
        } else {
            ordered(&p)
        };
        ok.then_some((p, values))
    }

    fn eval(&self, x: &[f64]) -> f64 {
        self.evals.fetch_add(1, Ordering::Relaxed);
        let c = match self.params_at(x) {
            Some((p, values)) => {
                // Trials in parallel, summed in a fixed order: the same cost on any
                // number of threads.
                let costs: Vec<f64> = (0..self.trials.len())
                    .into_par_iter()
                    .map(|j| trial_cost(&self.layout.trial_params(&p, &values, j), self.trials[j], self.loss))
                    .collect();
                costs.iter().sum::<f64>().min(PENALTY)
            }
            None => PENALTY,
        };
        (self.progress)(c);
        c
    }
}

impl CostFunction for Objective<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Vec<f64>) -> Result<f64, ArgminError> {
        Ok(self.eval(x))
    }
}

/// Options of a fit.
#[derive(Clone, Debug)]
pub struct FitOptions {
    pub free: Vec<Param>,
    pub loss: Loss,
    /// Number of starts (the first at the configured values).
    pub starts: usize,
    pub seed: u64,
    /// Nelder–Mead iterations per start, restarts included.
    pub max_iters: u64,
    /// Half-width of the random start perturbation, in log units (0.3 ≈ ±30 %).
    pub spread: f64,
}

/// One start's outcome; values in the [`Layout`]'s order (the free parameters first).
#[derive(Clone, Debug, Serialize)]
pub struct StartResult {
    pub start: Vec<f64>,
    /// The loss at `start` (a fit started at known values reports their cost).
    pub start_cost: f64,
    pub values: Vec<f64>,
    pub cost: f64,
    pub iterations: u64,
    pub restarts: u32,
    pub converged: bool,
}

/// A fitted parameter set with its uncertainty.
#[derive(Clone, Debug, Serialize)]
pub struct FitResult {
    pub free: Vec<Param>,
    pub values: Vec<f64>,
    /// Gauss–Newton standard errors (`None` for a parameter the data cannot pin, see
    /// [`Covariance`]).
    pub se: Vec<Option<f64>>,
    /// Correlation of `k` and `n` when both are free.
    pub corr_k_n: Option<f64>,
    /// The correlation matrix of the free parameters, in `free` order (`None` when a
    /// parameter is unpinned or a solve failed).
    pub corr: Option<Vec<Vec<f64>>>,
    /// The loss at `values` over the trials.
    pub cost: f64,
    /// Root mean square force residual, `P0`.
    pub rmse: f64,
    /// Coefficient of determination of force.
    pub r2: f64,
    pub evaluations: u64,
    pub converged: bool,
    /// Free parameters that ended within 0.1 % of a search bound.
    pub at_bounds: Vec<Param>,
    pub starts: Vec<StartResult>,
    /// The coordinates beyond the shared ones (MODEL.md §11.4–11.5): `δ` and the
    /// per-trial values, in the [`Layout`]'s order, with their Gauss–Newton SEs from the
    /// same covariance as `se`; empty without rundown or per-trial parameters.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub extra_values: Vec<f64>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub extra_se: Vec<Option<f64>>,
    /// Whether `δ` ended within 0.1 % of its range's ends.
    #[serde(skip)]
    pub rundown_at_bound: bool,
}

fn simplex(x: &[f64], step: f64) -> Vec<Vec<f64>> {
    let mut s = vec![x.to_vec()];
    for i in 0..x.len() {
        let mut v = x.to_vec();
        v[i] += step;
        s.push(v);
    }
    s
}

/// How a fit's Nelder–Mead search ends.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum End {
    /// Nelder–Mead to its own end: simplex costs within 1e-8 of the cost, restarted
    /// from its best point until a restart gains less than 1e-7 of the cost; the
    /// Gauss–Newton SEs at that end.
    #[default]
    NelderMead,
    /// A Levenberg–Marquardt polish follows (`[fit] polish`, polish.rs): Nelder–Mead
    /// stops once its simplex's costs lie within [`HANDOFF`] of the cost, without
    /// restarts, and the SEs are left to the end of the polish (`se` all `None`,
    /// `corr` `None`).
    Polish,
}

/// The simplex spread (relative to the cost) at which Nelder–Mead hands over to the
/// polish ([`End::Polish`]): the polish's Gauss–Newton model then takes over within 7–10
/// steps on recovery-8's fits and fit_dogfish's well-determined groups (18 on its
/// poorly determined 5 Hz one), where Nelder–Mead's remaining decades to its own end
/// (1e-8) cost 3–4× its evaluations so far. Measured against a hand-over at 1e-5: the
/// same or lower costs (to 1e-6 relative) at 0.55–0.87× the CPU time.
pub const HANDOFF: f64 = 1e-3;

/// Nelder–Mead from `x`, restarted from its best point with a fresh simplex until a
/// restart no longer improves the cost by more than 1e-7 of itself, or the cost reaches
/// `floor` (the forward solver's own noise level); with [`End::Polish`], one run to a
/// simplex spread of [`HANDOFF`].
fn minimise(
    obj: &Objective,
    x: Vec<f64>,
    max_iters: u64,
    floor: f64,
    end: End,
) -> (Vec<f64>, f64, f64, u64, u32, bool) {
    let (mut x, mut f) = (x.clone(), obj.eval(&x));
    let f_start = f;
    let (mut iters, mut restarts, mut converged) = (0u64, 0u32, false);
    let mut step = 0.1;
    let (rel, restart) = match end {
        End::NelderMead => (1e-8, true),
        End::Polish => (HANDOFF, false),
    };
    while iters < max_iters {
        if f <= floor {
            converged = true;
            break;
        }
        let tol = (rel * f.abs()).max(0.1 * floor);
        let Ok(solver) = NelderMead::new(simplex(&x, step)).with_sd_tolerance(tol) else { break };
        let problem = Objective { ..*obj };
        let run = Executor::new(problem, solver).configure(|s| s.max_iters(max_iters - iters)).run();
        let Ok(res) = run else { break };
        let state = res.state();
        iters += state.get_iter();
        let stopped = matches!(state.get_termination_reason(), Some(TerminationReason::SolverConverged));
        let (Some(bx), fx) = (state.get_best_param().cloned(), state.get_best_cost()) else { break };
        let improved = fx < f - 1e-7 * f.abs() && fx > floor;
        if fx < f {
            x = bx;
            f = fx;
        }
        if !improved || !restart {
            converged = stopped;
            break;
        }
        restarts += 1;
        step = 0.05;
    }
    (x, f, f_start, iters, restarts, converged)
}

/// The starts of a fit in search coordinates: `x0`, then `opts.starts − 1` points
/// jittered by up to `±opts.spread` (ChaCha8 from `opts.seed`).
fn starts_around(x0: &[f64], opts: &FitOptions) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    (0..opts.starts.max(1))
        .map(|i| {
            let jitter: Vec<f64> = x0.iter().map(|_| rng.random_range(-1.0..=1.0) * opts.spread).collect();
            if i == 0 { x0.to_vec() } else { x0.iter().zip(&jitter).map(|(a, b)| a + b).collect() }
        })
        .collect()
}

/// The parameters within 0.1 % of a search bound (of the range, or of the factor for a
/// log-scale one).
pub fn at_bounds(free: &[Param], values: &[f64]) -> Vec<Param> {
    free.iter()
        .zip(values)
        .filter(|(q, v)| {
            let (lo, hi) = q.bounds();
            let near = 1e-3 * (hi - lo);
            match q.scale() {
                Scale::Log => **v <= lo * 1.001 || **v >= hi / 1.001,
                Scale::Linear => **v <= lo + near || **v >= hi - near,
            }
        })
        .map(|(q, _)| *q)
        .collect()
}

/// Fit `opts.free` jointly over `trials`, starting from `base`.
pub fn fit(
    base: &ModelParams,
    opts: &FitOptions,
    trials: &[&Trial],
    progress: &(dyn Fn(f64) + Sync),
) -> Result<FitResult, FitError> {
    fit_with(base, opts, trials, &[], None, progress)
}

/// [`fit`] with each trial's rundown time and per-trial parameters (`extras`, in the
/// order of `trials`, or empty), the coordinates beyond the shared ones starting at
/// `extra_start` (in the [`Layout`]'s order; default: `δ = 0`, per-trial values at
/// `base`'s).
pub fn fit_with(
    base: &ModelParams,
    opts: &FitOptions,
    trials: &[&Trial],
    extras: &[TrialExtra],
    extra_start: Option<&[f64]>,
    progress: &(dyn Fn(f64) + Sync),
) -> Result<FitResult, FitError> {
    fit_ending(base, opts, trials, extras, extra_start, End::NelderMead, progress)
}

/// [`fit_with`] ending as `end` says: with [`End::Polish`] the caller polishes the
/// result and computes its SEs there.
pub fn fit_ending(
    base: &ModelParams,
    opts: &FitOptions,
    trials: &[&Trial],
    extras: &[TrialExtra],
    extra_start: Option<&[f64]>,
    end: End,
    progress: &(dyn Fn(f64) + Sync),
) -> Result<FitResult, FitError> {
    if opts.free.is_empty() && extras.iter().all(|e| e.per_trial.is_empty() && e.rundown_hours.is_none()) {
        return Err(FitError::NoFreeParameters);
    }
    if trials.is_empty() {
        return Err(FitError::NoTrials);
    }
    for &q in &opts.free {
        let (lo, hi) = q.bounds();
        let v = q.get(base);
        if !(v >= lo && v <= hi) {
            return Err(FitError::OutOfBounds { name: q.name().into(), value: v, lo, hi });
        }
    }
    let layout = Layout::new(&opts.free, extras);
    let mut start = layout.start(base);
    if let Some(tail) = extra_start.filter(|t| t.len() == start.len() - layout.shared) {
        start[layout.shared..].copy_from_slice(tail);
    }
    for (c, &v) in layout.columns.iter().zip(&start).skip(layout.shared) {
        let (lo, hi) = c.bounds();
        if !(v >= lo && v <= hi) {
            let name = match c {
                Column::Own(j, q) => format!("{} of trial {}", q.name(), trials[*j].name),
                _ => "rundown".into(),
            };
            return Err(FitError::OutOfBounds { name, value: v, lo, hi });
        }
    }
    let x0: Vec<f64> = layout.columns.iter().zip(&start).map(|(c, v)| c.search_of(*v)).collect();
    let starts = starts_around(&x0, opts);
    // The solver's tolerance sets how far any cost can be trusted: force errors of
    // ~10·rtol of the data's scale.
    let scale: f64 = trials.iter().flat_map(|t| t.force_p0.iter()).map(|d| d * d).sum();
    let floor = match opts.loss {
        Loss::Sse => (10.0 * base.solver.rtol).powi(2) * scale,
        Loss::Sae => 10.0 * base.solver.rtol * scale.sqrt(),
    };
    let evals = AtomicU64::new(0);
    let obj = Objective { base, layout: &layout, trials, loss: opts.loss, evals: &evals, progress };
    let cols = &layout.columns;
    let results: Vec<StartResult> = starts
        .par_iter()
        .map(|s| {
            let (x, f, start_cost, iterations, restarts, converged) =
                minimise(&obj, s.clone(), opts.max_iters, floor, end);
            StartResult {
                start: cols.iter().zip(s).map(|(q, v)| q.value_of(*v)).collect(),
                start_cost,
                values: cols.iter().zip(&x).map(|(q, v)| q.value_of(*v)).collect(),
                cost: f,
                iterations,
                restarts,
                converged,
            }
        })
        .collect();
    // Best cost wins; ties go to the lower start index, whatever the thread count.
    let best =
        results.iter().enumerate().min_by(|a, b| a.1.cost.total_cmp(&b.1.cost).then(a.0.cmp(&b.0))).map(|(i, _)| i);
    let best = &results[best.unwrap_or(0)];
    let k = layout.shared;
    let p = base.with(&opts.free, &best.values[..k]);
    // SEs from tight, extrapolated sensitivities (sensitivity.rs, MODEL.md §10).
    let (se_all, corr_all) = if end == End::Polish {
        (vec![None; layout.columns.len()], None)
    } else if layout.extended() {
        layout_gauss_newton(&layout, &p, &best.values, trials)
    } else {
        crate::sensitivity::gauss_newton(&p, &opts.free, trials)
    };
    let corr: Option<Vec<Vec<f64>>> =
        corr_all.map(|c| c.into_iter().take(k).map(|row| row.into_iter().take(k).collect()).collect());
    let kk = opts.free.iter().position(|q| *q == Param::K);
    let n = opts.free.iter().position(|q| *q == Param::N);
    let corr_k_n = match (kk, n, &corr) {
        (Some(a), Some(b), Some(c)) => Some(c[a][b]),
        _ => None,
    };
    let each = layout.all_params(&p, &best.values, trials.len());
    let (rmse, r2, sse) = goodness_each(&each, trials);
    let cost = match opts.loss {
        Loss::Sse => sse,
        Loss::Sae => trials.iter().zip(&each).map(|(t, q)| trial_cost(q, t, Loss::Sae)).sum(),
    };
    let at_bounds = at_bounds(&opts.free, &best.values[..k]);
    let rundown_at_bound = layout.rundown(&best.values).is_some_and(|d| {
        let (lo, hi) = RUNDOWN_BOUNDS;
        d <= lo + 1e-3 * (hi - lo) || d >= hi - 1e-3 * (hi - lo)
    });
    Ok(FitResult {
        at_bounds,
        free: opts.free.clone(),
        values: best.values[..k].to_vec(),
        se: se_all[..k].to_vec(),
        corr_k_n,
        corr,
        cost,
        rmse,
        r2,
        evaluations: evals.load(Ordering::Relaxed),
        converged: best.converged,
        starts: results.clone(),
        extra_values: best.values[k..].to_vec(),
        extra_se: se_all[k..].to_vec(),
        rundown_at_bound,
    })
}

/// RMSE, R² and SSE of force over the trials at `p`.
pub fn goodness(p: &ModelParams, trials: &[&Trial]) -> (f64, f64, f64) {
    let each = vec![p.clone(); trials.len()];
    goodness_each(&each, trials)
}

/// [`goodness`] with each trial at its own parameters (`ps[j]` for `trials[j]`).
pub fn goodness_each(ps: &[ModelParams], trials: &[&Trial]) -> (f64, f64, f64) {
    let (mut sse, mut n, mut sum, mut sum2) = (0.0, 0usize, 0.0, 0.0);
    for (t, p) in trials.iter().zip(ps) {
        let f = model_force(p, t);
        for (i, d) in t.force_p0.iter().enumerate() {
            let m = f.as_ref().map_or(f64::NAN, |f| f[i]);
            sse += (m - d) * (m - d);
            sum += d;
            sum2 += d * d;
            n += 1;
        }
    }
    let n_f = n as f64;
    let sst = sum2 - sum * sum / n_f;
    ((sse / n_f).sqrt(), 1.0 - sse / sst, sse)
}
