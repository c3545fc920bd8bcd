//! A Levenberg–Marquardt polish of a least-squares fit (`[fit] polish = true`), and
//! profile-likelihood intervals (`[fit] profile = ["k", "tau1"]`), both on the
//! sensitivities of [`crate::sensitivity`].
//!
//! The polish works in log-parameter space from the Nelder–Mead optimum: residuals with
//! the fit's own solver, Jacobian from tight extrapolated differences, steps
//! `(JᵀJ + λ·diag JᵀJ) δ = −Jᵀr`, λ raised on a rejected step and lowered on an
//! accepted one, within the search bounds; it stops when a step lowers the cost by less
//! than 1e-10 of itself.
//!
//! The profile of parameter `θj` fixes it on a grid of values around the optimum and
//! re-optimises the others (polish, warm-started from the neighbouring point). With the
//! noise variance unknown, the 95 % interval is where
//! `SSE(θj) ≤ SSE_min·(1 + F₀.₉₅(1, m−k)/(m−k))` (the F rule for nonlinear least
//! squares); for large `m` that is `ΔSSE/s² ≤ 3.84`, the χ²₁ rule with `s² = SSE/(m−k)`.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::Serialize;

use crate::fit::{ModelParams, Param, Trial, model_force};
use crate::sensitivity::{self, SensError, SensOptions};

/// The outcome of a polish.
#[derive(Clone, Debug, Serialize)]
pub struct Polished {
    pub values: Vec<f64>,
    /// SSE at `values` (the fit's solver), `P0²`.
    pub cost: f64,
    /// SSE at the start.
    pub start_cost: f64,
    pub iterations: usize,
    /// Forward solves made (residuals and sensitivities).
    pub solves: u64,
    /// Of `solves`, those spent on the finite-difference sensitivities of the steps.
    pub sensitivity_solves: u64,
    pub converged: bool,
}

/// The force residuals of every trial at `p`, the trials solved in parallel and joined
/// in trial order (the same residuals, and so the same cost, on any number of threads).
fn residuals(p: &ModelParams, trials: &[&Trial]) -> Option<Vec<f64>> {
    let each: Vec<Option<Vec<f64>>> = trials
        .par_iter()
        .map(|t| {
            let f = model_force(p, t)?;
            Some(f.iter().zip(&t.force_p0).map(|(m, d)| m - d).collect())
        })
        .collect();
    let mut r = Vec::new();
    for e in each {
        r.extend(e?);
    }
    Some(r)
}

/// Sensitivities for the polish steps: a step direction needs no 1e-5 accuracy (each
/// step is accepted or refused on the residuals, at the run's own tolerance), so a plain
/// central difference on solves at the default tolerances serves, with a step of 1e-3 in
/// the search coordinate (the solver's ~1e-8 noise over it is ~1e-5 of a column, its
/// truncation ~1e-7); the SEs reported after the polish use the tight ones. On
/// `configs/fit_workloopR.toml` the polish's costs agree with those of a 1e-10 or a 1e-12
/// Jacobian to six digits over 50 iterations, at 0.6× (0.2×) of their time.
pub const STEP_SENS: SensOptions = SensOptions { rtol: 1e-8, atol: 1e-10, step: 1e-3, richardson: false };

/// Damping factors of Levenberg–Marquardt's `λ` after a step that lowers the cost and
/// after one that does not. Gentler than the classical 10 and 10: a curved valley (the
/// passive constants of `configs/fit_workloopR.toml`) then alternates less between a
/// refused short step and an accepted one (its cost after 50 iterations 76.9723 instead
/// of 76.9753).
const LAMBDA_DOWN: f64 = 3.0;
const LAMBDA_UP: f64 = 2.0;

/// The residuals' Jacobian in search coordinates over every trial (the trials in
/// parallel, joined in trial order), with the forces of trials recorded in N scaled as
/// [`model_force`] scales them ([`sensitivity::trial_search_jacobian`]).
fn log_jac(p: &ModelParams, free: &[Param], trials: &[&Trial]) -> Result<Vec<Vec<f64>>, SensError> {
    let each: Vec<Result<Vec<Vec<f64>>, SensError>> =
        trials.par_iter().map(|t| sensitivity::trial_search_jacobian(p, free, t, &STEP_SENS)).collect();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); free.len()];
    for j in each {
        for (c, jc) in cols.iter_mut().zip(j?) {
            c.extend(jc);
        }
    }
    Ok(cols)
}

/// Forward solves of one polish Jacobian: a central difference (two solves) per free
/// parameter and trial, and a trial recorded in N with `p0` free one more (its `p0`
/// column is the force itself).
fn solves_per_jacobian(free: &[Param], trials: &[&Trial]) -> u64 {
    let per = if STEP_SENS.richardson { 4 } else { 2 };
    let p0 = free.contains(&Param::P0);
    trials.iter().map(|t| (free.len() * per + usize::from(p0 && t.p0_ref.is_some())) as u64).sum()
}

/// Polish `values` of `free` (over `base`) on `trials` by Levenberg–Marquardt.
pub fn polish(
    base: &ModelParams,
    free: &[Param],
    trials: &[&Trial],
    values: &[f64],
    max_iters: usize,
) -> Result<Polished, SensError> {
    let k = free.len();
    let fail = |problem: &'static str| SensError::Polish { problem };
    let mut x: Vec<f64> = free.iter().zip(values).map(|(q, v)| q.to_search(*v)).collect();
    let value = |x: &[f64]| -> Vec<f64> { free.iter().zip(x).map(|(q, v)| q.from_search(*v)).collect() };
    let at = |x: &[f64]| base.with(free, &value(x));
    let mut r = residuals(&at(&x), trials).ok_or_else(|| fail("the model could not be solved at the start"))?;
    let (mut solves, mut sensitivity_solves) = (trials.len() as u64, 0);
    let mut cost: f64 = r.iter().map(|v| v * v).sum();
    let start_cost = cost;
    let mut lambda = 1e-3;
    let (mut iterations, mut converged) = (0, false);
    'outer: while iterations < max_iters {
        iterations += 1;
        let cols = log_jac(&at(&x), free, trials)?;
        sensitivity_solves += solves_per_jacobian(free, trials);
        solves += solves_per_jacobian(free, trials);
        let jtj = DMatrix::from_fn(k, k, |a, b| cols[a].iter().zip(&cols[b]).map(|(u, v)| u * v).sum::<f64>());
        let g = DVector::from_fn(k, |a, _| cols[a].iter().zip(&r).map(|(u, v)| u * v).sum::<f64>());
        for _ in 0..12 {
            // A projected step: a parameter on a bound whose step points out of its
            // range is held there (its row and column dropped) and the rest solved
            // again, until no parameter is added; clamping such a step instead would
            // shorten the other components with it.
            let mut held = vec![false; k];
            let delta = loop {
                let mut m = jtj.clone();
                let mut rhs = -&g;
                for i in 0..k {
                    m[(i, i)] += lambda * jtj[(i, i)].max(1e-300);
                }
                for i in (0..k).filter(|&i| held[i]) {
                    for j in 0..k {
                        m[(i, j)] = 0.0;
                        m[(j, i)] = 0.0;
                    }
                    m[(i, i)] = 1.0;
                    rhs[i] = 0.0;
                }
                let Some(ch) = m.cholesky() else { break None };
                let delta = ch.solve(&rhs);
                let mut more = false;
                for (i, q) in free.iter().enumerate() {
                    let (lo, hi) = q.bounds();
                    let out =
                        (x[i] <= q.to_search(lo) && delta[i] < 0.0) || (x[i] >= q.to_search(hi) && delta[i] > 0.0);
                    if out && !held[i] {
                        held[i] = true;
                        more = true;
                    }
                }
                if !more {
                    break Some(delta);
                }
            };
            let Some(delta) = delta else {
                lambda *= LAMBDA_UP;
                continue;
            };
            let trial_x: Vec<f64> = x
                .iter()
                .zip(free)
                .zip(delta.iter())
                .map(|((xi, q), d)| {
                    let (lo, hi) = q.bounds();
                    (xi + d).clamp(q.to_search(lo), q.to_search(hi))
                })
                .collect();
            solves += trials.len() as u64;
            if let Some(rn) = residuals(&at(&trial_x), trials) {
                let c: f64 = rn.iter().map(|v| v * v).sum();
                if c < cost {
                    let gain = cost - c;
                    x = trial_x;
                    r = rn;
                    cost = c;
                    lambda = (lambda / LAMBDA_DOWN).max(1e-12);
                    if gain <= 1e-10 * cost {
                        converged = true;
                        break 'outer;
                    }
                    continue 'outer;
                }
            }
            lambda *= LAMBDA_UP;
        }
        // No step lowers the cost: the start is a minimum to the solver's precision.
        converged = true;
        break;
    }
    Ok(Polished { values: value(&x), cost, start_cost, iterations, solves, sensitivity_solves, converged })
}

/// The profile of one parameter.
#[derive(Clone, Debug, Serialize)]
pub struct Profile {
    pub parameter: String,
    /// `(value, SSE)` along the profile, ascending in value.
    pub points: Vec<(f64, f64)>,
    /// The SSE threshold of the 95 % interval.
    pub threshold: f64,
    /// The 95 % interval; an end is `None` where the profile never crosses the threshold
    /// within the scanned range (the interval is open on that side).
    pub lower: Option<f64>,
    pub upper: Option<f64>,
    /// The rule used.
    pub rule: &'static str,
}

/// 95 % quantile of F(1, d): `t²` with the Cornish–Fisher expansion of Student's t.
pub fn f95(d: f64) -> f64 {
    let z: f64 = 1.959_963_984_540_054;
    let t = z + (z.powi(3) + z) / (4.0 * d) + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * d * d);
    t * t
}

/// Profile each of `which` (a subset of `free`) at `n_points` values over
/// `θ̂·exp(±span)` in log space (a half-width of 3 SE where the SE is known, else 50 %),
/// re-optimising the other free parameters at each.
pub fn profile(
    base: &ModelParams,
    free: &[Param],
    trials: &[&Trial],
    best: &[f64],
    se: &[Option<f64>],
    which: &[Param],
    n_points: usize,
) -> Result<Vec<Profile>, SensError> {
    let m: usize = trials.iter().map(|t| t.time_s.len()).sum();
    let p0 = base.with(free, best);
    let sse_min: f64 = residuals(&p0, trials).map_or(f64::NAN, |r| r.iter().map(|v| v * v).sum());
    let dof = m.saturating_sub(free.len()).max(1) as f64;
    let threshold = sse_min * (1.0 + f95(dof) / dof);
    let mut out = Vec::new();
    for &q in which {
        let Some(j) = free.iter().position(|f| *f == q) else { continue };
        let v = best[j];
        // Half-width in search coordinates: ±3 SE, or ±50 % (±0.5 on a linear scale).
        let half = match q.scale() {
            crate::param::Scale::Log => se[j].map_or(0.5, |s| (3.0 * s / v).clamp(0.01, 2.0)),
            crate::param::Scale::Linear => se[j].map_or(0.5, |s| (3.0 * s).clamp(1e-3, 1.0)),
        };
        let others: Vec<Param> = free.iter().copied().filter(|f| *f != q).collect();
        let rest: Vec<f64> = free.iter().zip(best).filter(|(f, _)| **f != q).map(|(_, v)| *v).collect();
        let n = n_points.max(3) | 1;
        let mid = n / 2;
        let (lo, hi) = q.bounds();
        let grid: Vec<f64> = (0..n)
            .map(|i| q.from_search(q.to_search(v) + half * (2.0 * i as f64 / (n - 1) as f64 - 1.0)).clamp(lo, hi))
            .collect();
        let mut pts = vec![(v, sse_min); n];
        // Walk outwards from the optimum on each side, warm-starting from the neighbour.
        for side in [-1i64, 1] {
            let mut warm = rest.clone();
            let mut i = mid as i64 + side;
            while (0..n as i64).contains(&i) {
                let val = grid[i as usize];
                let mut b = base.clone();
                q.set(&mut b, val);
                let c = if others.is_empty() {
                    residuals(&b, trials).map_or(f64::INFINITY, |r| r.iter().map(|v| v * v).sum())
                } else {
                    match polish(&b, &others, trials, &warm, 30) {
                        Ok(r) => {
                            warm = r.values.clone();
                            r.cost
                        }
                        Err(_) => f64::INFINITY,
                    }
                };
                pts[i as usize] = (val, c);
                i += side;
            }
        }
        let cross = |a: (f64, f64), b: (f64, f64)| a.0 + (threshold - a.1) * (b.0 - a.0) / (b.1 - a.1);
        let lower = (0..mid).rev().find(|&i| pts[i].1 > threshold).map(|i| cross(pts[i], pts[i + 1]));
        let upper = (mid + 1..n).find(|&i| pts[i].1 > threshold).map(|i| cross(pts[i - 1], pts[i]));
        out.push(Profile {
            parameter: q.name().to_owned(),
            points: pts,
            threshold,
            lower,
            upper,
            rule: "SSE <= SSE_min*(1 + F95(1, m-k)/(m-k))",
        });
    }
    Ok(out)
}

/// What `[fit] polish` and `[fit] profile` add to a group's result.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Refinement {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub polish: Option<Polished>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub profile: Vec<Profile>,
}
