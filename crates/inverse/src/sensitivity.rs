//! Parameter sensitivities of the forward model, `∂F(t_i)/∂θ` at a trial's sample times
//! (MODEL.md §10), and what they serve: Gauss–Newton standard errors and correlations.
//!
//! The derivatives are central differences on a tight solve (rtol 1e-12),
//! Richardson-extrapolated: with `D(h) = [F(θe^h) − F(θe^−h)]/2h` in log-parameter
//! space, `(4D(h/2) − D(h))/3` cancels the `h²` term. The step is small, `h = 4e-5`,
//! because force is not smooth everywhere in θ (an isometric twitch's `τ2` and `n`
//! columns carry an error proportional to `h` from a kink in the relaxation, 5e-5 at
//! `h = 4e-4`); at this step the solver noise is still ~1e-8 relative, because the
//! adaptive step sequence does not change under so small a perturbation. Measured
//! against plain central differences at `h = 6e-6` on a 1e-13 solve, every column agrees
//! to ≤ 1e-7 (MODEL.md §10 asks ≤ 1e-5). A step in log space is a relative step in the
//! parameter, so every parameter is treated alike whatever its unit.
//! A parameter at (or within a step of) a bound of its valid range, such as `rho = 0`
//! or `release_use = 0` (linear scale, where the step is `h` in the parameter's unit),
//! gets one-sided three-point differences into the range instead, Richardson-
//! extrapolated in the same way ([`Stencil`]): `(−3F(x) + 4F(x + h) − F(x + 2h))/2h` errs
//! by `−h²F‴/3`, which `h` and `h/2` cancel.
//! The four solves per parameter run in parallel; results do not depend on the thread
//! count (each column is computed by a fixed sequence of solves).

use hillfit_model::ode::{self, Drive, Integrator, Model, Sampling};
use hillfit_model::protocol::LengthInput;
use hillfit_model::registry::ModelParams;
use rayon::prelude::*;
use thiserror::Error;

use crate::covariance::Covariance;
use crate::param::{Param, Scale};
use crate::trial::{STEP_BUDGET, Trial, model_force};

/// A sensitivity that cannot be computed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SensError {
    /// The forward model failed at (or near) the given parameters.
    #[error("the forward model could not be solved with {name} = {value}: {msg}")]
    Solve { name: String, value: f64, msg: String },
    /// A parameter that is not positive has no logarithm.
    #[error("{name} = {value}: log-parameter sensitivities need a positive value")]
    NotPositive { name: String, value: f64 },
    /// A parameter whose valid range is too narrow for the step on either side.
    #[error("{name} = {value}: a step of {step} (search coordinates) leaves its range ({rule}) on both sides")]
    Range { name: String, value: f64, rule: &'static str, step: f64 },
    /// Tolerances or step outside their ranges.
    #[error(
        "sensitivity options rtol = {rtol}, atol = {atol}, step = {step}: need rtol in [1e-14, 1e-6], atol in \
         [1e-16, 1e-6], step in (0, 0.1]"
    )]
    Options { rtol: f64, atol: f64, step: f64 },
    /// A trial without samples.
    #[error("trial {trial}: no samples")]
    NoSamples { trial: String },
    /// A polish (Levenberg–Marquardt) that could not go on.
    #[error("polish: {problem}")]
    Polish { problem: &'static str },
}

/// How sensitivities are computed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensOptions {
    /// Relative tolerance of the tight solve.
    pub rtol: f64,
    /// Absolute tolerance of the tight solve (`P0`).
    pub atol: f64,
    /// Step in `ln θ` of the coarser difference.
    pub step: f64,
    /// Richardson extrapolation of the steps `h` and `h/2` (four solves per parameter);
    /// without it, one central difference (two solves).
    pub richardson: bool,
}

impl Default for SensOptions {
    fn default() -> Self {
        Self { rtol: 1e-12, atol: 1e-14, step: 4e-5, richardson: true }
    }
}

impl SensOptions {
    /// A finer, independent computation (for checking): a tighter solve, another formula
    /// (plain central differences) and another step.
    pub fn reference() -> Self {
        Self { rtol: 1e-13, atol: 1e-15, step: 6e-6, richardson: false }
    }

    fn check(&self) -> Result<(), SensError> {
        let ok = (1e-14..=1e-6).contains(&self.rtol)
            && (1e-16..=1e-6).contains(&self.atol)
            && self.step > 0.0
            && self.step <= 0.1;
        if ok { Ok(()) } else { Err(SensError::Options { rtol: self.rtol, atol: self.atol, step: self.step }) }
    }
}

/// Model force at `times` for any length drive, with the solver options of `p`; `None`
/// if the solve fails or gives a non-finite force.
pub fn forces<L: LengthInput>(p: &ModelParams, drive: &Drive<L>, times: &[f64]) -> Option<Vec<f64>> {
    let model =
        Model::new(p.muscle.clone(), p.activation.clone(), p.energetics.clone()).with_passive(p.passive.clone());
    let mut integrator = Integrator::new(&p.solver).with_max_steps(STEP_BUDGET);
    let mut out = Vec::with_capacity(times.len());
    ode::run_with(&model, drive, &mut integrator, Sampling::ForceAt(times), &mut |r| out.push(r.total_force)).ok()?;
    (out.len() == times.len() && out.iter().all(|f| f.is_finite())).then_some(out)
}

/// [`forces`] at `p`, where parameter `name` is at `value`, or the error that says so.
fn forces_at<L: LengthInput>(
    p: &ModelParams,
    drive: &Drive<L>,
    times: &[f64],
    name: &str,
    value: f64,
) -> Result<Vec<f64>, SensError> {
    forces(p, drive, times).ok_or_else(|| SensError::Solve {
        name: name.into(),
        value,
        msg: "the solve failed or gave a non-finite force".into(),
    })
}

/// The drive of a measured trial (its spline of length and its pulses).
pub fn trial_drive(trial: &Trial) -> Option<Drive<hillfit_model::protocol::SampledLength>> {
    Some(Drive {
        length: trial.length.clone(),
        trains: trial.trains.clone(),
        t_start: *trial.time_s.first()?,
        t_end: *trial.time_s.last()?,
        boundaries: vec![],
    })
}

/// How a column's differences are taken: central where every step stays inside the
/// parameter's valid range, else one-sided into the range (a parameter at a range bound
/// such as `rho = 0` or `release_use = 0`, or `tau_r = 0.1`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stencil {
    /// `[F(x + h) − F(x − h)]/2h`.
    Central,
    /// Three points up from `x`: `[−3F(x) + 4F(x + h) − F(x + 2h)]/2h`.
    Forward,
    /// Three points down from `x` (the forward formula with step `−h`).
    Backward,
}

impl Stencil {
    /// Offsets in search coordinates of the solves a column needs, for step `h`.
    fn offsets(self, h: f64, richardson: bool) -> Vec<f64> {
        let s = if self == Stencil::Backward { -h } else { h };
        match (self, richardson) {
            (Stencil::Central, true) => vec![h, -h, 0.5 * h, -0.5 * h],
            (Stencil::Central, false) => vec![h, -h],
            (_, true) => vec![0.0, 0.5 * s, s, 2.0 * s],
            (_, false) => vec![0.0, s, 2.0 * s],
        }
    }

    /// The derivative at sample `i` from the solves at [`Stencil::offsets`].
    fn derivative(self, f: &[Vec<f64>], i: usize, h: f64, richardson: bool) -> f64 {
        match (self, richardson) {
            (Stencil::Central, true) => {
                let d1 = (f[0][i] - f[1][i]) / (2.0 * h);
                let d2 = (f[2][i] - f[3][i]) / h;
                (4.0 * d2 - d1) / 3.0
            }
            (Stencil::Central, false) => (f[0][i] - f[1][i]) / (2.0 * h),
            (side, r) => {
                let s = if side == Stencil::Backward { -h } else { h };
                // Both three-point differences err by −s²F‴/3 + O(s³): Richardson of s
                // and s/2 cancels the s² term, as it does for the central ones.
                let (f0, a, b, c) = if r { (&f[0], &f[1], &f[2], &f[3]) } else { (&f[0], &f[1], &f[1], &f[2]) };
                let d1 = (-3.0 * f0[i] + 4.0 * b[i] - c[i]) / (2.0 * s);
                if r {
                    let d2 = (-3.0 * f0[i] + 4.0 * a[i] - b[i]) / s;
                    (4.0 * d2 - d1) / 3.0
                } else {
                    d1
                }
            }
        }
    }
}

/// The stencil of parameter `q` at value `v` for step `h` in search coordinates: central
/// where `x ± h` stay inside the parameter's valid range (the registry's rule), else
/// forward where `x + 2h` does, else backward where `x − 2h` does; `None` if neither
/// (a range narrower than the step).
pub fn stencil(q: Param, v: f64, h: f64) -> Option<Stencil> {
    let ok = |o: f64| {
        let w = q.from_search(q.to_search(v) + o);
        w.is_finite() && (q.info().valid.0)(w)
    };
    if ok(h) && ok(-h) {
        Some(Stencil::Central)
    } else if ok(2.0 * h) {
        Some(Stencil::Forward)
    } else if ok(-2.0 * h) {
        Some(Stencil::Backward)
    } else {
        None
    }
}

/// Sensitivities in search coordinates ([`crate::param::Param::to_search`]), one column
/// per free parameter: `cols[j][i] = ∂F(t_i)/∂ln θ_j = θ_j·∂F(t_i)/∂θ_j` for the
/// log-scale parameters, `∂F(t_i)/∂θ_j` for the linear ones. Each column is central or
/// one-sided by [`stencil`] (one-sided at a range bound, MODEL.md §10).
pub fn log_jacobian<L: LengthInput + Sync>(
    p: &ModelParams,
    free: &[Param],
    drive: &Drive<L>,
    times: &[f64],
    opts: &SensOptions,
) -> Result<Vec<Vec<f64>>, SensError> {
    opts.check()?;
    let stencils = free
        .iter()
        .map(|&q| {
            let v = q.get(p);
            let positive = v > 0.0 || q.scale() == Scale::Linear;
            if !(positive && v.is_finite()) {
                return Err(SensError::NotPositive { name: q.name().into(), value: v });
            }
            stencil(q, v, opts.step).ok_or_else(|| SensError::Range {
                name: q.name().into(),
                value: v,
                rule: q.info().valid.1,
                step: opts.step,
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    log_jacobian_stencils(p, free, drive, times, opts, &stencils)
}

/// [`log_jacobian`] with each column's stencil given (for checking a one-sided column
/// against the central one where both are defined); the steps are not checked against
/// the parameters' ranges.
pub fn log_jacobian_stencils<L: LengthInput + Sync>(
    p: &ModelParams,
    free: &[Param],
    drive: &Drive<L>,
    times: &[f64],
    opts: &SensOptions,
    stencils: &[Stencil],
) -> Result<Vec<Vec<f64>>, SensError> {
    opts.check()?;
    assert_eq!(free.len(), stencils.len(), "one stencil per free parameter");
    let mut tight = p.clone();
    tight.solver.rtol = opts.rtol;
    tight.solver.atol = opts.atol;
    let (h, r) = (opts.step, opts.richardson);
    let offsets: Vec<Vec<f64>> = stencils.iter().map(|s| s.offsets(h, r)).collect();
    let jobs: Vec<(usize, f64)> =
        offsets.iter().enumerate().flat_map(|(j, o)| o.iter().map(move |&o| (j, o))).collect();
    let solved: Vec<Result<Vec<f64>, SensError>> = jobs
        .par_iter()
        .map(|&(j, o)| {
            let q = free[j];
            let v = q.from_search(q.to_search(q.get(p)) + o);
            let mut pp = tight.clone();
            q.set(&mut pp, v);
            forces_at(&pp, drive, times, q.name(), v)
        })
        .collect();
    let mut solved = solved.into_iter().collect::<Result<Vec<_>, _>>()?.into_iter();
    Ok(stencils
        .iter()
        .zip(&offsets)
        .map(|(s, o)| {
            let f: Vec<Vec<f64>> = solved.by_ref().take(o.len()).collect();
            (0..times.len()).map(|i| s.derivative(&f, i, h, r)).collect()
        })
        .collect())
}

/// [`log_jacobian`]'s columns at `p` turned into the parameters' own units:
/// `cols[j][i] = ∂F(t_i)/∂θ_j`.
pub fn in_own_units(mut cols: Vec<Vec<f64>>, p: &ModelParams, free: &[Param]) -> Vec<Vec<f64>> {
    for (c, q) in cols.iter_mut().zip(free) {
        let slope = q.search_slope(q.get(p));
        c.iter_mut().for_each(|x| *x /= slope);
    }
    cols
}

/// The sensitivities of a measured trial at its sample times in search coordinates
/// ([`log_jacobian`]'s columns), of the force [`model_force`] gives: for a trial recorded
/// in N (`p0_ref`), every column scaled by `p0 / p0_ref` and `p0`'s column the force
/// itself (times the search slope), as [`trial_jacobian`] does in the parameters' units.
pub fn trial_search_jacobian(
    p: &ModelParams,
    free: &[Param],
    trial: &Trial,
    opts: &SensOptions,
) -> Result<Vec<Vec<f64>>, SensError> {
    trial_columns(p, free, trial, opts, Coordinates::Search)
}

/// The coordinates of a Jacobian's columns.
#[derive(Clone, Copy, PartialEq)]
enum Coordinates {
    /// The search coordinates of [`log_jacobian`].
    Search,
    /// The parameters' own units.
    Own,
}

/// A measured trial's columns at its sample times in `coords`, scaled to a trial
/// recorded in N ([`in_newtons`]).
fn trial_columns(
    p: &ModelParams,
    free: &[Param],
    trial: &Trial,
    opts: &SensOptions,
    coords: Coordinates,
) -> Result<Vec<Vec<f64>>, SensError> {
    let drive = trial_drive(trial).ok_or_else(|| SensError::NoSamples { trial: trial.name.clone() })?;
    let cols = log_jacobian(p, free, &drive, &trial.time_s, opts)?;
    let (mut cols, p0_slope) = match coords {
        Coordinates::Search => (cols, Param::P0.search_slope(p.muscle.p0)),
        // `v / r · 1` is `v / r` exactly.
        Coordinates::Own => (in_own_units(cols, p, free), 1.0),
    };
    in_newtons(&mut cols, p, free, (&drive, trial), p0_slope)?;
    Ok(cols)
}

/// Columns of the normalised force turned into those of a trial recorded in N
/// (`p0_ref`; nothing to do otherwise): the model predicts `p0 / p0_ref · G(θ)` with `G`
/// normalised and independent of p0, so every column scales by `p0 / p0_ref` and p0's
/// is `G / p0_ref` times `p0_slope` (its search slope in search coordinates, 1 in its
/// own units).
fn in_newtons(
    cols: &mut [Vec<f64>],
    p: &ModelParams,
    free: &[Param],
    (drive, trial): (&Drive<hillfit_model::protocol::SampledLength>, &Trial),
    p0_slope: f64,
) -> Result<(), SensError> {
    if let Some(r) = trial.p0_ref {
        for (c, q) in cols.iter_mut().zip(free) {
            if *q == Param::P0 {
                let g = forces_at(p, drive, &trial.time_s, "p0", p.muscle.p0)?;
                *c = g.iter().map(|v| v / r * p0_slope).collect();
            } else {
                c.iter_mut().for_each(|x| *x *= p.muscle.p0 / r);
            }
        }
    }
    Ok(())
}

/// The sensitivities of a measured trial at its sample times, in the parameters' units.
pub fn trial_jacobian(
    p: &ModelParams,
    free: &[Param],
    trial: &Trial,
    opts: &SensOptions,
) -> Result<Vec<Vec<f64>>, SensError> {
    trial_columns(p, free, trial, opts, Coordinates::Own)
}

/// Largest per-column relative difference `‖a_j − b_j‖/‖b_j‖` of two Jacobians.
pub fn column_rel_diff(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<f64> {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let d: f64 = x.iter().zip(y).map(|(u, v)| (u - v) * (u - v)).sum::<f64>().sqrt();
            let n: f64 = y.iter().map(|v| v * v).sum::<f64>().sqrt();
            if n > 0.0 { d / n } else { d }
        })
        .collect()
}

/// `JᵀJ` of column-stored sensitivities.
pub fn gram(cols: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let k = cols.len();
    (0..k).map(|a| (0..k).map(|b| cols[a].iter().zip(&cols[b]).map(|(x, y)| x * y).sum()).collect()).collect()
}

/// Gauss–Newton standard errors and correlations from column-stored sensitivities
/// `jac` (parameters' units) and the residual sum of squares over `m` samples:
/// `C = s²·(JᵀJ)⁻¹` with `s² = SSE/(m − k)`. A parameter in the null space of `JᵀJ`
/// gets `None`, and the correlations are then `None`.
pub fn gauss_newton_from(jac: &[Vec<f64>], sse: f64, m: usize) -> (Vec<Option<f64>>, Option<Vec<Vec<f64>>>) {
    let k = jac.len();
    let dof = m.saturating_sub(k).max(1) as f64;
    // Column-scaled Cholesky, with an eigen-decomposition where it is singular: a
    // parameter the data cannot pin gets no SE while the others keep theirs.
    let cov = Covariance::from_jacobian(jac, sse / dof);
    let corr = cov.unpinned.is_empty().then_some(cov.corr);
    (cov.se, corr)
}

/// Gauss–Newton SEs and correlations of a fit at `p` over `trials`, with sensitivities
/// from tight, Richardson-extrapolated differences ([`SensOptions::default`]) and the
/// residuals of `p`'s own solver (if a tight solve fails, [`plain_gauss_newton`]).
pub fn gauss_newton(p: &ModelParams, free: &[Param], trials: &[&Trial]) -> (Vec<Option<f64>>, Option<Vec<Vec<f64>>>) {
    let k = free.len();
    let opts = SensOptions::default();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); k];
    let (mut sse, mut m) = (0.0, 0usize);
    for t in trials {
        let Some(base) = model_force(p, t) else { return (vec![None; k], None) };
        // A trial the tight solve cannot do within the step budget falls back to the
        // plain differences of the fit's own solver.
        let Ok(j) = trial_jacobian(p, free, t, &opts) else { return plain_gauss_newton(p, free, trials) };
        sse += base.iter().zip(&t.force_p0).map(|(a, d)| (a - d) * (a - d)).sum::<f64>();
        m += base.len();
        for (c, jc) in cols.iter_mut().zip(j) {
            c.extend(jc);
        }
    }
    gauss_newton_from(&cols, sse, m)
}

/// Gauss–Newton standard errors at `p`: residual variance × (JᵀJ)⁻¹, with the Jacobian
/// of the force residuals by central differences (relative step 1e-4; one-sided where a
/// step would leave the parameter's range). Returns the SEs
/// and the correlation matrix ([`Covariance`]): a parameter the data cannot pin gets SE
/// `None`, and the correlation matrix is then `None`, as when a model solve fails.
pub fn plain_gauss_newton(
    p: &ModelParams,
    free: &[Param],
    trials: &[&Trial],
) -> (Vec<Option<f64>>, Option<Vec<Vec<f64>>>) {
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
        // One-sided at a bound of the parameter's range (rho = 0, release_use = 0, …).
        let valid = |w: f64| (q.info().valid.0)(w);
        let (up, down, span) = match (valid(v + h), valid(v - h)) {
            (true, false) => (v + h, v, h),
            (false, true) => (v, v - h, h),
            _ => (v + h, v - h, 2.0 * h),
        };
        let mut forces = [Vec::new(), Vec::new()];
        for (w, side) in [(up, 0), (down, 1)] {
            let mut pp = p.clone();
            q.set(&mut pp, w);
            match trials.iter().map(|t| model_force(&pp, t)).collect::<Option<Vec<_>>>() {
                Some(f) => forces[side] = f.concat(),
                None => return (vec![None; k], None),
            }
        }
        jac.push(forces[0].iter().zip(&forces[1]).map(|(a, b)| (a - b) / span).collect());
    }
    let resid: f64 =
        base.iter().zip(trials).flat_map(|(b, t)| b.iter().zip(&t.force_p0).map(|(m, d)| (m - d) * (m - d))).sum();
    let dof = m.saturating_sub(k).max(1) as f64;
    let s2 = resid / dof;
    let cov = Covariance::from_jacobian(&jac, s2);
    let corr = cov.unpinned.is_empty().then_some(cov.corr);
    (cov.se, corr)
}
