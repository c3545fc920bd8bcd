//! Running a plan's group fits: one group's fit (joint or per-trial average), its
//! polish and profiles, what it reports (`GroupOut`), and held-out trials' predictions.

use std::collections::BTreeMap;

use hillfit_data::workloop;
use serde::Serialize;

use super::error::{PlanError, Result};
use crate::fit::{self, Column, FitOptions, FitResult, Layout, Loss, ModelParams, Param, Trial, TrialExtra};
use crate::polish::{self, Refinement};
use crate::sensitivity::{self, SensError};
use hillfit_config::fit::Mode;
use hillfit_model::registry::ByParam;

/// One stage's result for one group.
#[derive(Serialize)]
pub struct GroupOut {
    pub group: String,
    pub frequency: f64,
    pub stage: usize,
    pub mode: Mode,
    pub trials: Vec<String>,
    pub values: ByParam<f64>,
    pub se: ByParam<Option<f64>>,
    /// Whether the data pin each free parameter (MODEL.md §9.5): `false` where the
    /// information is singular or near-singular and `se` is `null` — a finding, not a
    /// failure.
    pub identifiable: ByParam<bool>,
    pub corr_k_n: Option<f64>,
    pub cost: f64,
    pub rmse: f64,
    pub r2: f64,
    pub evaluations: u64,
    pub converged: bool,
    /// Parameters that ended on a search bound (the fit is then not an interior optimum).
    pub at_bounds: Vec<String>,
    /// `1/(1 + Kⁿ)`, the most `Act` can be with an L&W gate (MODEL.md §11.3); absent for
    /// the calcium model.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub act_at_full_activator: Option<f64>,
    /// The rundown rate `δ` per hour with its SE (MODEL.md §11.4), when the group's
    /// trials take part in rundown.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rundown: Option<ValueSe>,
    /// Per fitted trial, its per-trial parameters' values with their SEs (MODEL.md §11.5;
    /// the group's first trial's `act_scale` is held at 1, with no SE).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub trial_values: BTreeMap<String, ByParam<ValueSe>>,
    #[serde(skip)]
    pub params: ModelParams,
    /// Each fitted trial's parameters where they differ from `params` (rundown, per-trial
    /// values); see [`GroupOut::params_for`].
    #[serde(skip)]
    pub trial_params: BTreeMap<String, ModelParams>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub per_trial: Vec<FitResult>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub joint: Option<FitResult>,
    /// `[fit] polish` and `[fit] profile` results.
    #[serde(flatten)]
    pub refinement: Refinement,
}

/// A fitted value with its Gauss–Newton standard error (`None`: unpinned, or held).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ValueSe {
    pub value: f64,
    pub se: Option<f64>,
}

impl GroupOut {
    /// The parameters that model fitted trial `trial` (the group's, with its rundown scale
    /// and per-trial values).
    pub fn params_for(&self, trial: &str) -> &ModelParams {
        self.trial_params.get(trial).unwrap_or(&self.params)
    }
}

/// `1/(1 + Kⁿ)` for an L&W gate (MODEL.md §11.3), `None` for the calcium model.
pub(crate) fn act_at_full_activator(p: &ModelParams) -> Option<f64> {
    (p.activation.model != hillfit_model::params::GateModel::Calcium)
        .then(|| 1.0 / (1.0 + p.activation.k.powf(p.activation.n)))
}

/// How well fitted parameters predict a trial that was not fitted.
#[derive(Serialize)]
pub struct Prediction {
    pub trial: String,
    pub group: String,
    pub rmse: f64,
    pub r2: f64,
    /// Per-cycle work of a trial whose length moves (empty for an isometric one).
    pub cycles: Vec<CycleWork>,
    /// Where its per-trial values came from (MODEL.md §11.5): `own` (`[predict.values]`),
    /// `mean` (of the fitted trials'), `own+mean`; absent without per-trial parameters.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub per_trial_from: Option<String>,
}

/// One cycle's net work, measured and predicted, by `hillfit analyze`'s rule
/// ([`workloop::analyze`], L0-to-L0 cycles, `−∮F dL`) on the trial's own samples: the
/// measured force and the model's total force `P + P_PE` (the work of the MTU and the
/// passive element, MODEL.md §9.2 `total_work`) against the same (smoothed) length.
#[derive(Clone, Debug, Serialize)]
pub struct CycleWork {
    pub cycle: usize,
    pub measured_j: f64,
    pub predicted_j: f64,
    /// `(predicted − measured) / |measured|`.
    pub rel_error: f64,
}

/// The trial's length at its sample times, `L0`.
pub fn trial_length(t: &Trial) -> Vec<f64> {
    t.time_s.iter().map(|&s| hillfit_model::protocol::LengthInput::length(&t.length, s)).collect()
}

pub(crate) fn sample_hz(t: &Trial) -> f64 {
    let n = t.time_s.len();
    (n - 1) as f64 / (t.time_s[n - 1] - t.time_s[0])
}

/// Whether the trial's length runs through cycles at its frequency (by `hillfit
/// analyze`'s cycle rule), so it has work loops; an isometric trial has none.
pub fn is_work_loop(t: &Trial) -> bool {
    t.time_s.len() >= 2
        && t.frequency.is_finite()
        && !workloop::cycle_bounds(&trial_length(t), sample_hz(t), t.frequency, workloop::CycleDef::Lo).is_empty()
}

/// The cycles' work of trial `t` measured and predicted at `p`; forces in N with the
/// `p0` that normalised them (`base`'s, or the trial's `p0_ref`), lengths in m.
pub fn cycle_work(base: &ModelParams, p: &ModelParams, t: &Trial) -> Vec<CycleWork> {
    if !is_work_loop(t) {
        return Vec::new();
    }
    let length = trial_length(t);
    let Some(model) = fit::model_force(p, t) else { return Vec::new() };
    let (f_n, l_m) = (t.p0_ref.unwrap_or(base.muscle.p0), base.muscle.l0 * 1e-3);
    let length_m: Vec<f64> = length.iter().map(|l| l * l_m).collect();
    let newtons = |f: &[f64]| f.iter().map(|v| v * f_n).collect::<Vec<f64>>();
    let hz = sample_hz(t);
    let cycles =
        |f: &[f64]| workloop::analyze(&t.time_s, &length_m, &newtons(f), hz, t.frequency, workloop::CycleDef::Lo);
    cycles(&t.force_p0)
        .iter()
        .zip(cycles(&model))
        .map(|(m, q)| CycleWork {
            cycle: m.cycle,
            measured_j: m.work_j,
            predicted_j: q.work_j,
            rel_error: (q.work_j - m.work_j) / m.work_j.abs(),
        })
        .collect()
}

/// Fit one group in the given mode; `extras` are its members' (MODEL.md §11.4–11.5),
/// `extra_start` the start of their coordinates (the previous stage's result).
#[allow(clippy::too_many_arguments)]
pub(crate) fn fit_group(
    group: &str,
    stage: usize,
    mode: Mode,
    start: &ModelParams,
    opts: &FitOptions,
    (members, extras): (&[&Trial], &[TrialExtra]),
    (extra_start, end): (Option<&[f64]>, fit::End),
    progress: &(dyn Fn(f64) + Sync),
) -> Result<GroupOut> {
    let trials: Vec<String> = members.iter().map(|t| t.name.clone()).collect();
    // The group's cycle frequency: its first work loop's (NaN, written as null or an empty
    // cell, for a group of isometric and isovelocity records only).
    let frequency = members.iter().map(|t| t.frequency).find(|f| f.is_finite()).unwrap_or(f64::NAN);
    let (r, per_trial) = match mode {
        Mode::Joint => {
            let r = fit::fit_ending(start, opts, members, extras, extra_start, end, progress)
                .map_err(|source| PlanError::Fit { group: group.to_owned(), source })?;
            (r, Vec::new())
        }
        Mode::PerTrialAverage => {
            let fits: Vec<FitResult> = members
                .iter()
                .map(|t| {
                    fit::fit(start, opts, &[*t], progress)
                        .map_err(|source| PlanError::TrialFit { trial: t.name.clone(), source })
                })
                .collect::<Result<_>>()?;
            (average(start, opts, members, &fits), fits)
        }
    };
    let name = |q: &Param| q.name().to_owned();
    let params = start.with(&opts.free, &r.values);
    let layout = Layout::new(&opts.free, if mode == Mode::Joint { extras } else { &[] });
    let all: Vec<f64> = r.values.iter().chain(&r.extra_values).copied().collect();
    let all_se: Vec<Option<f64>> = r.se.iter().chain(&r.extra_se).copied().collect();
    let mut rundown = None;
    let mut trial_values: BTreeMap<String, ByParam<ValueSe>> = BTreeMap::new();
    let mut trial_params = BTreeMap::new();
    if layout.extended() {
        for (i, c) in layout.columns.iter().enumerate() {
            let v = ValueSe { value: all[i], se: all_se[i] };
            match *c {
                Column::Rundown => rundown = Some(v),
                Column::Own(j, q) => {
                    trial_values.entry(trials[j].clone()).or_default().insert(q, v);
                }
                Column::Shared(_) => {}
            }
        }
        // The first trial's act_scale, held at 1, is its value too.
        if extras.iter().skip(1).any(|e| e.per_trial.contains(&Param::ActScale)) {
            let held = ValueSe { value: params.activation.act_scale, se: None };
            trial_values.entry(trials[0].clone()).or_default().insert(Param::ActScale, held);
        }
        for (j, t) in trials.iter().enumerate() {
            trial_params.insert(t.clone(), layout.trial_params(&params, &all, j));
        }
    }
    let mut at_bounds: Vec<String> = r.at_bounds.iter().map(name).collect();
    if r.rundown_at_bound {
        at_bounds.push("rundown".into());
    }
    Ok(GroupOut {
        group: group.to_owned(),
        frequency,
        stage: stage + 1,
        mode,
        trials,
        values: opts.free.iter().copied().zip(r.values.iter().copied()).collect(),
        se: opts.free.iter().copied().zip(r.se.iter().copied()).collect(),
        identifiable: opts.free.iter().copied().zip(r.se.iter().map(Option::is_some)).collect(),
        corr_k_n: r.corr_k_n,
        cost: r.cost,
        rmse: r.rmse,
        r2: r.r2,
        evaluations: r.evaluations,
        converged: r.converged,
        at_bounds,
        act_at_full_activator: act_at_full_activator(&params),
        rundown,
        trial_values,
        params,
        trial_params,
        joint: (mode == Mode::Joint).then(|| r.clone()),
        per_trial,
        refinement: Default::default(),
    })
}

/// Polish a joint SSE fit's result in place (values, cost, fit statistics and the
/// Gauss–Newton SEs at the polished values; Nelder–Mead's end stays in `joint`, with the
/// SEs and correlations of the final values), and profile the parameters `profile`
/// (those that are free). A fit polished here ended with [`fit::End::Polish`], so its
/// SEs are computed here, at the end, whether or not the polish moved it; if the polish
/// fails, Nelder–Mead's end stands with its SEs, or the error is returned when
/// `[fit] polish = true` asked for the polish.
pub(crate) fn refine(
    out: &mut GroupOut,
    members: &[&Trial],
    free: &[Param],
    (polish_on, explicit): (bool, bool),
    profile_of: &[Param],
) -> std::result::Result<(), SensError> {
    let values: Vec<f64> = free.iter().map(|q| out.values.get(*q).copied().unwrap_or(q.get(&out.params))).collect();
    if polish_on {
        match polish::polish(&out.params, free, members, &values, 50) {
            Ok(r) => {
                if r.cost < out.cost {
                    out.params = out.params.with(free, &r.values);
                    for (q, v) in free.iter().zip(&r.values) {
                        out.values.insert(*q, *v);
                    }
                    let (rmse, r2, sse) = fit::goodness(&out.params, members);
                    (out.rmse, out.r2, out.cost) = (rmse, r2, sse);
                    out.act_at_full_activator = act_at_full_activator(&out.params);
                    out.at_bounds = fit::at_bounds(free, &r.values).iter().map(|q| q.name().to_owned()).collect();
                }
                // Nelder–Mead stopped at the hand-over: the fit ends where the polish
                // does.
                out.converged = r.converged;
                out.refinement.polish = Some(r);
            }
            Err(e) if explicit => return Err(e),
            Err(_) => {}
        }
        let (se, corr) = sensitivity::gauss_newton(&out.params, free, members);
        for (q, s) in free.iter().zip(&se) {
            out.se.insert(*q, *s);
            out.identifiable.insert(*q, s.is_some());
        }
        let k = free.iter().position(|q| *q == Param::K);
        let n = free.iter().position(|q| *q == Param::N);
        out.corr_k_n = match (k, n, &corr) {
            (Some(a), Some(b), Some(c)) => Some(c[a][b]),
            _ => None,
        };
        if let Some(j) = out.joint.as_mut() {
            (j.se, j.corr, j.corr_k_n) = (se, corr, out.corr_k_n);
        }
    }
    let which: Vec<Param> = profile_of.iter().copied().filter(|q| free.contains(q)).collect();
    if !which.is_empty() {
        let values: Vec<f64> = free.iter().map(|q| q.get(&out.params)).collect();
        let se: Vec<Option<f64>> = free.iter().map(|q| out.se.get(*q).copied().flatten()).collect();
        out.refinement.profile = polish::profile(&out.params, free, members, &values, &se, &which, 13)?;
    }
    Ok(())
}

/// L&W's per-trial average as one result: the mean of the trials' values, the standard
/// error of that mean (one trial: its own Gauss–Newton SE), and the fit statistics of the
/// mean over the group.
pub(crate) fn average(start: &ModelParams, opts: &FitOptions, members: &[&Trial], fits: &[FitResult]) -> FitResult {
    let n = fits.len() as f64;
    let k = opts.free.len();
    let mean: Vec<f64> = (0..k).map(|i| fits.iter().map(|f| f.values[i]).sum::<f64>() / n).collect();
    let se: Vec<Option<f64>> = (0..k)
        .map(|i| {
            if fits.len() > 1 {
                let var = fits.iter().map(|f| (f.values[i] - mean[i]).powi(2)).sum::<f64>() / (n - 1.0);
                Some((var / n).sqrt())
            } else {
                fits.first().and_then(|f| f.se[i])
            }
        })
        .collect();
    let p = start.with(&opts.free, &mean);
    let (rmse, r2, sse) = fit::goodness(&p, members);
    let cost = match opts.loss {
        Loss::Sse => sse,
        Loss::Sae => members.iter().map(|t| fit::trial_cost(&p, t, Loss::Sae)).sum(),
    };
    let mut at_bounds: Vec<Param> = Vec::new();
    for q in fits.iter().flat_map(|f| &f.at_bounds) {
        if !at_bounds.contains(q) {
            at_bounds.push(*q);
        }
    }
    FitResult {
        free: opts.free.clone(),
        values: mean,
        se,
        corr_k_n: None,
        corr: None,
        cost,
        rmse,
        r2,
        evaluations: fits.iter().map(|f| f.evaluations).sum(),
        converged: fits.iter().all(|f| f.converged),
        at_bounds,
        starts: Vec::new(),
        extra_values: Vec::new(),
        extra_se: Vec::new(),
        rundown_at_bound: false,
    }
}
