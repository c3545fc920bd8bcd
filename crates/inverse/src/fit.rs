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
use hillfit_data::Measured;
use hillfit_model::activation::Train;
use hillfit_model::ode::{self, Drive, Integrator, Model, Sampling};
use hillfit_model::protocol::SampledLength;
use nalgebra::DMatrix;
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
    #[error("trial {trial}: {msg}")]
    Trial { trial: String, msg: String },
    #[error("nothing to fit: {0}")]
    Empty(String),
    #[error("the starting value of {name} = {value} is outside its bounds [{lo}, {hi}]")]
    OutOfBounds { name: String, value: f64, lo: f64, hi: f64 },
}

pub use crate::param::{Param, Scale};

pub use hillfit_model::registry::ModelParams;

/// One measured trial in model units, ready to drive the model.
#[derive(Clone, Debug)]
pub struct Trial {
    pub name: String,
    pub group: String,
    /// Cycle frequency, Hz (for tables).
    pub frequency: f64,
    pub time_s: Vec<f64>,
    pub force_p0: Vec<f64>,
    pub length: SampledLength,
    pub trains: Vec<Train>,
    /// The `p0` (N) that normalised a force recorded in physical units (N or mN);
    /// `None` for data already in `P0`. With it, a model whose `p0` differs predicts
    /// `p0 / p0_ref` times its normalised force, so `p0` can be fitted (MODEL.md §9.5):
    /// residuals stay in units of `p0_ref` (multiply by it for N).
    pub p0_ref: Option<f64>,
}

impl Trial {
    pub fn new(name: &str, group: &str, frequency: f64, m: &Measured) -> Result<Trial, FitError> {
        let err = |msg: String| FitError::Trial { trial: name.to_owned(), msg };
        let length = SampledLength::new(m.time_s.clone(), m.length_l0.clone()).map_err(|e| err(e.to_string()))?;
        if m.trains.is_empty() {
            return Err(err("no stimulus pulses: there is nothing to fit activation to".into()));
        }
        Ok(Trial {
            name: name.to_owned(),
            group: group.to_owned(),
            frequency,
            time_s: m.time_s.clone(),
            force_p0: m.force_p0.clone(),
            length,
            trains: m.trains.clone(),
            p0_ref: None,
        })
    }
}

/// How residuals are summed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Loss {
    /// Sum of squared residuals, `P0²`.
    Sse,
    /// Sum of absolute residuals, `P0`.
    Sae,
}

/// Step budget of one forward solve inside a fit: a solve that needs more is a region
/// of parameter space where the model is pathological, and is penalised.
pub const STEP_BUDGET: usize = 200_000;

/// The cost of a failed solve or of leaving the bounds: far above any real cost.
pub const PENALTY: f64 = 1e12;

/// Model force at a trial's sample times; `None` if the solve fails.
pub fn model_force(p: &ModelParams, trial: &Trial) -> Option<Vec<f64>> {
    let model =
        Model::new(p.muscle.clone(), p.activation.clone(), p.energetics.clone()).with_passive(p.passive.clone());
    let drive = Drive {
        length: trial.length.clone(),
        trains: trial.trains.clone(),
        t_start: trial.time_s[0],
        t_end: *trial.time_s.last()?,
        boundaries: vec![],
    };
    let mut integrator = Integrator::new(&p.solver).with_max_steps(STEP_BUDGET);
    let mut out = Vec::with_capacity(trial.time_s.len());
    // 1 exactly when p0 is not fitted (x / x), so plain fits are unchanged.
    let scale = trial.p0_ref.map_or(1.0, |r| p.muscle.p0 / r);
    ode::run_with(&model, &drive, &mut integrator, Sampling::ForceAt(&trial.time_s), &mut |r| {
        out.push(scale * r.total_force)
    })
    .ok()?;
    (out.len() == trial.time_s.len() && out.iter().all(|f| f.is_finite())).then_some(out)
}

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
    free: &'a [Param],
    trials: &'a [&'a Trial],
    loss: Loss,
    evals: &'a AtomicU64,
    progress: &'a (dyn Fn(f64) + Sync),
}

impl Objective<'_> {
    fn params_at(&self, x: &[f64]) -> Option<ModelParams> {
        let mut p = self.base.clone();
        for (q, &v) in self.free.iter().zip(x) {
            let (lo, hi) = q.bounds();
            let v = q.from_search(v);
            if !(v >= lo && v <= hi) {
                return None;
            }
            q.set(&mut p, v);
        }
        (p.muscle.s_h >= p.muscle.s_l).then_some(p)
    }

    fn eval(&self, x: &[f64]) -> f64 {
        self.evals.fetch_add(1, Ordering::Relaxed);
        let c = match self.params_at(x) {
            Some(p) => {
                // Trials in parallel, summed in a fixed order: the same cost on any
                // number of threads.
                let costs: Vec<f64> = self.trials.par_iter().map(|t| trial_cost(&p, t, self.loss)).collect();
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

/// One start's outcome.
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

/// Nelder–Mead from `x`, restarted from its best point with a fresh simplex until a
/// restart no longer improves the cost by more than 1e-7 of itself, or the cost reaches
/// `floor` (the forward solver's own noise level).
fn minimise(obj: &Objective, x: Vec<f64>, max_iters: u64, floor: f64) -> (Vec<f64>, f64, f64, u64, u32, bool) {
    let (mut x, mut f) = (x.clone(), obj.eval(&x));
    let f_start = f;
    let (mut iters, mut restarts, mut converged) = (0u64, 0u32, false);
    let mut step = 0.1;
    while iters < max_iters {
        if f <= floor {
            converged = true;
            break;
        }
        let tol = (1e-8 * f.abs()).max(0.1 * floor);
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
        if !improved {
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
fn at_bounds(free: &[Param], values: &[f64]) -> Vec<Param> {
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
    if opts.free.is_empty() {
        return Err(FitError::Empty("no free parameters".into()));
    }
    if trials.is_empty() {
        return Err(FitError::Empty("no trials".into()));
    }
    for &q in &opts.free {
        let (lo, hi) = q.bounds();
        let v = q.get(base);
        if !(v >= lo && v <= hi) {
            return Err(FitError::OutOfBounds { name: q.name().into(), value: v, lo, hi });
        }
    }
    let x0: Vec<f64> = opts.free.iter().map(|q| q.to_search(q.get(base))).collect();
    let starts = starts_around(&x0, opts);
    // The solver's tolerance sets how far any cost can be trusted: force errors of
    // ~10·rtol of the data's scale.
    let scale: f64 = trials.iter().flat_map(|t| t.force_p0.iter()).map(|d| d * d).sum();
    let floor = match opts.loss {
        Loss::Sse => (10.0 * base.solver.rtol).powi(2) * scale,
        Loss::Sae => 10.0 * base.solver.rtol * scale.sqrt(),
    };
    let evals = AtomicU64::new(0);
    let obj = Objective { base, free: &opts.free, trials, loss: opts.loss, evals: &evals, progress };
    let results: Vec<StartResult> = starts
        .par_iter()
        .map(|s| {
            let (x, f, start_cost, iterations, restarts, converged) = minimise(&obj, s.clone(), opts.max_iters, floor);
            StartResult {
                start: opts.free.iter().zip(s).map(|(q, v)| q.from_search(*v)).collect(),
                start_cost,
                values: opts.free.iter().zip(&x).map(|(q, v)| q.from_search(*v)).collect(),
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
    let p = base.with(&opts.free, &best.values);
    // SEs from tight, extrapolated sensitivities (sensitivity.rs, MODEL.md §10).
    let (se, corr) = crate::sensitivity::gauss_newton(&p, &opts.free, trials);
    let k = opts.free.iter().position(|q| *q == Param::K);
    let n = opts.free.iter().position(|q| *q == Param::N);
    let corr_k_n = match (k, n, &corr) {
        (Some(a), Some(b), Some(c)) => Some(c[a][b]),
        _ => None,
    };
    let (rmse, r2, sse) = goodness(&p, trials);
    let cost = match opts.loss {
        Loss::Sse => sse,
        Loss::Sae => trials.iter().map(|t| trial_cost(&p, t, Loss::Sae)).sum(),
    };
    let at_bounds = at_bounds(&opts.free, &best.values);
    Ok(FitResult {
        at_bounds,
        free: opts.free.clone(),
        values: best.values.clone(),
        se,
        corr_k_n,
        corr,
        cost,
        rmse,
        r2,
        evaluations: evals.load(Ordering::Relaxed),
        converged: best.converged,
        starts: results,
    })
}

/// RMSE, R² and SSE of force over the trials at `p`.
pub fn goodness(p: &ModelParams, trials: &[&Trial]) -> (f64, f64, f64) {
    let (mut sse, mut n, mut sum, mut sum2) = (0.0, 0usize, 0.0, 0.0);
    for t in trials {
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

/// Gauss–Newton standard errors at `p`: residual variance × (JᵀJ)⁻¹, with the Jacobian
/// of the force residuals by central differences (relative step 1e-4). Returns the SEs
/// and the correlation matrix ([`Covariance`]): a parameter the data cannot pin gets SE
/// `None`, and the correlation matrix is then `None`, as when a model solve fails.
pub fn gauss_newton(p: &ModelParams, free: &[Param], trials: &[&Trial]) -> (Vec<Option<f64>>, Option<Vec<Vec<f64>>>) {
    let k = free.len();
    let base: Vec<Vec<f64>> = match trials.iter().map(|t| model_force(p, t)).collect::<Option<Vec<_>>>() {
        Some(b) => b,
        None => return (vec![None; k], None),
    };
    let m: usize = base.iter().map(Vec::len).sum();
    let mut jac: Vec<Vec<f64>> = Vec::with_capacity(k);
    for &q in free {
        let v = q.get(p);
        let h = match q.scale() {
            Scale::Log => 1e-4 * v.abs().max(1e-12),
            Scale::Linear => 1e-4 * v.abs().max(0.1),
        };
        let mut forces = [Vec::new(), Vec::new()];
        for (s, side) in [(1.0, 0), (-1.0, 1)] {
            let mut pp = p.clone();
            q.set(&mut pp, v + s * h);
            match trials.iter().map(|t| model_force(&pp, t)).collect::<Option<Vec<_>>>() {
                Some(f) => forces[side] = f.concat(),
                None => return (vec![None; k], None),
            }
        }
        jac.push(forces[0].iter().zip(&forces[1]).map(|(a, b)| (a - b) / (2.0 * h)).collect());
    }
    let resid: f64 =
        base.iter().zip(trials).flat_map(|(b, t)| b.iter().zip(&t.force_p0).map(|(m, d)| (m - d) * (m - d))).sum();
    let dof = m.saturating_sub(k).max(1) as f64;
    let s2 = resid / dof;
    let cov = Covariance::from_jacobian(&jac, s2);
    let corr = cov.unpinned.is_empty().then_some(cov.corr);
    (cov.se, corr)
}

/// Below this reciprocal condition number (1-norm) of the column-scaled information
/// matrix `D⁻¹JᵀJD⁻¹` (`D` the column norms of `J`) the Cholesky inverse is not trusted
/// and the eigen-decomposition decides which parameters the data pin; also the
/// eigenvalue, relative to the largest, below which a direction counts as unpinned
/// (a singular value of the scaled `J` below 1e-6 of the largest: the forward model's
/// own noise, at its tolerance of about 1e-6, hides it).
pub const SINGULAR_RCOND: f64 = 1e-12;

/// A parameter whose direction lies more than this fraction (squared) in the unpinned
/// directions gets no standard error.
const UNPINNED_WEIGHT: f64 = 1e-6;

/// The Gauss–Newton covariance `s²·(JᵀJ)⁻¹` of a least-squares fit.
#[derive(Clone, Debug, PartialEq)]
pub struct Covariance {
    /// Standard errors; `None` for a parameter the data cannot pin (its direction lies
    /// in the null space of `JᵀJ`, or its column of `J` is zero).
    pub se: Vec<Option<f64>>,
    /// Correlation matrix; rows and columns of unpinned parameters are NaN.
    pub corr: Vec<Vec<f64>>,
    /// Indices of the parameters the data cannot pin.
    pub unpinned: Vec<usize>,
    /// Reciprocal condition number (1-norm) of the column-scaled information matrix; 0
    /// when it is singular.
    pub rcond: f64,
}

impl Covariance {
    /// From the Jacobian's columns (`jac[i]`: the residuals' derivatives with respect
    /// to parameter `i`) and the residual variance `s2`. The information matrix is
    /// scaled to a unit diagonal and inverted by Cholesky; when that fails or is
    /// ill-conditioned (`rcond < SINGULAR_RCOND`), by its eigen-decomposition, as a
    /// pseudo-inverse over the directions the data pin.
    pub fn from_jacobian(jac: &[Vec<f64>], s2: f64) -> Self {
        let k = jac.len();
        let rows = jac.first().map_or(0, Vec::len);
        let j = DMatrix::from_fn(rows, k, |r, c| jac[c][r]);
        let norms: Vec<f64> = (0..k).map(|c| j.column(c).norm()).collect();
        let usable = |c: usize| norms[c] > 0.0 && norms[c].is_finite();
        // The columns the data can say anything about, scaled to unit norm.
        let kept: Vec<usize> = (0..k).filter(|&c| usable(c)).collect();
        let js = DMatrix::from_fn(rows, kept.len(), |r, c| j[(r, kept[c])] / norms[kept[c]]);
        let info = js.tr_mul(&js);
        let (inv_s, rcond, null) = scaled_inverse(&info);
        let mut unpinned: Vec<usize> = (0..k).filter(|&c| !usable(c)).collect();
        unpinned.extend(null.iter().map(|&c| kept[c]));
        unpinned.sort_unstable();
        // (JᵀJ)⁻¹ over the pinned parameters.
        let mut inv = vec![vec![f64::NAN; k]; k];
        for (a, &ca) in kept.iter().enumerate() {
            for (b, &cb) in kept.iter().enumerate() {
                if !null.contains(&a) && !null.contains(&b) {
                    inv[ca][cb] = inv_s[(a, b)] / (norms[ca] * norms[cb]);
                }
            }
        }
        let se = (0..k).map(|i| (inv[i][i] > 0.0).then(|| (s2 * inv[i][i]).sqrt())).collect();
        let corr = (0..k).map(|a| (0..k).map(|b| inv[a][b] / (inv[a][a] * inv[b][b]).sqrt()).collect()).collect();
        Self { se, corr, unpinned, rcond: if null.is_empty() { rcond } else { 0.0 } }
    }

    /// A sentence naming the parameters the data cannot pin, if any (`names[i]` is
    /// parameter `i`'s name).
    pub fn message(&self, names: &[&str]) -> Option<String> {
        if self.unpinned.is_empty() {
            return None;
        }
        let list: Vec<&str> = self.unpinned.iter().map(|&i| names.get(i).copied().unwrap_or("?")).collect();
        Some(format!(
            "the data cannot pin {} (the information matrix JᵀJ is singular in {}): no standard error",
            list.join(", "),
            if list.len() == 1 { "its direction" } else { "their directions" }
        ))
    }
}

/// Inverse of a unit-diagonal information matrix, its reciprocal condition number and
/// the indices of the parameters in its (near-)null space. Cholesky first; when that
/// fails or the result is ill-conditioned, the pseudo-inverse from the symmetric
/// eigen-decomposition over the eigenvalues above `SINGULAR_RCOND` of the largest.
fn scaled_inverse(info: &DMatrix<f64>) -> (DMatrix<f64>, f64, Vec<usize>) {
    let k = info.nrows();
    let norm1 = |m: &DMatrix<f64>| (0..m.ncols()).map(|c| m.column(c).lp_norm(1)).fold(0.0, f64::max);
    if k == 0 {
        return (DMatrix::zeros(0, 0), 1.0, vec![]);
    }
    if let Some(ch) = info.clone().cholesky() {
        let inv = ch.inverse();
        let rcond = 1.0 / (norm1(info) * norm1(&inv));
        if rcond >= SINGULAR_RCOND && inv.iter().all(|v| v.is_finite()) {
            return (inv, rcond, vec![]);
        }
    }
    let eig = info.clone().symmetric_eigen();
    let top = eig.eigenvalues.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut inv = DMatrix::zeros(k, k);
    let mut null_weight = vec![0.0; k];
    for (n, &l) in eig.eigenvalues.iter().enumerate() {
        let v = eig.eigenvectors.column(n);
        if l > SINGULAR_RCOND * top {
            inv += v * v.transpose() / l;
        } else {
            for i in 0..k {
                null_weight[i] += v[i] * v[i];
            }
        }
    }
    let null = (0..k).filter(|&i| null_weight[i] > UNPINNED_WEIGHT || null_weight[i].is_nan()).collect();
    (inv, 0.0, null)
}
