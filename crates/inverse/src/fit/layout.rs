//! A fit's coordinates beyond the group's shared parameters (MODEL.md §11.4–11.5): the
//! rundown rate and per-trial values, each trial's parameters from them, and the
//! Gauss–Newton errors of all coordinates together.

use super::{ModelParams, Param, Trial, model_force};

/// What a fit gives one trial beyond its group's shared parameters (MODEL.md
/// §11.4–11.5).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrialExtra {
    /// Hours since the group's `t_0` when the trial takes part in rundown (its
    /// `act_scale` is `exp(δ·hours)`); `None`: `s_j = 1`.
    pub rundown_hours: Option<f64>,
    /// The per-trial parameters this trial fits, one value of its own each.
    pub per_trial: Vec<Param>,
}

/// Bounds of the rundown rate `δ` (per hour, linear scale; MODEL.md §11.4).
pub const RUNDOWN_BOUNDS: (f64, f64) = (-3.0, 3.0);

/// One coordinate of a fit: a shared parameter, the rundown rate `δ`, or one trial's
/// value of a per-trial parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Column {
    Shared(Param),
    Rundown,
    /// (index of the trial among the fitted ones, parameter).
    Own(usize, Param),
}

impl Column {
    pub fn bounds(self) -> (f64, f64) {
        match self {
            Column::Shared(q) | Column::Own(_, q) => q.bounds(),
            Column::Rundown => RUNDOWN_BOUNDS,
        }
    }
    /// The search coordinate of value `v`.
    pub(crate) fn search_of(self, v: f64) -> f64 {
        match self {
            Column::Shared(q) | Column::Own(_, q) => q.to_search(v),
            Column::Rundown => v,
        }
    }
    /// The value at search coordinate `x`.
    pub(crate) fn value_of(self, x: f64) -> f64 {
        match self {
            Column::Shared(q) | Column::Own(_, q) => q.from_search(x),
            Column::Rundown => x,
        }
    }
}

/// The coordinates of a fit in order: the shared free parameters, `δ` when any trial
/// takes part in rundown, then each trial's per-trial parameters in trial order.
#[derive(Clone, Debug)]
pub struct Layout {
    pub columns: Vec<Column>,
    pub shared: usize,
    extras: Vec<TrialExtra>,
}

impl Layout {
    /// The layout of `free` over trials with `extras` (empty: no trial has any).
    pub fn new(free: &[Param], extras: &[TrialExtra]) -> Self {
        let mut columns: Vec<Column> = free.iter().map(|&q| Column::Shared(q)).collect();
        if extras.iter().any(|e| e.rundown_hours.is_some()) {
            columns.push(Column::Rundown);
        }
        for (j, e) in extras.iter().enumerate() {
            columns.extend(e.per_trial.iter().map(|&q| Column::Own(j, q)));
        }
        Layout { columns, shared: free.len(), extras: extras.to_vec() }
    }

    /// Whether the fit has coordinates beyond the shared parameters.
    pub fn extended(&self) -> bool {
        self.columns.len() > self.shared
    }

    /// `δ` among `values` (own units), if fitted.
    pub fn rundown(&self, values: &[f64]) -> Option<f64> {
        self.columns.iter().position(|c| *c == Column::Rundown).and_then(|i| values.get(i).copied())
    }

    /// Trial `j`'s parameters: the group's `shared`, with its rundown scale
    /// `act_scale = exp(δ·hours)` and its own values of per-trial parameters, from the
    /// layout's `values` (own units).
    pub fn trial_params(&self, shared: &ModelParams, values: &[f64], j: usize) -> ModelParams {
        let mut p = shared.clone();
        if !self.extended() {
            return p;
        }
        if let (Some(d), Some(h)) = (self.rundown(values), self.extras.get(j).and_then(|e| e.rundown_hours)) {
            p.activation.act_scale = (d * h).exp();
        }
        for (c, v) in self.columns.iter().zip(values) {
            if let Column::Own(i, q) = c {
                if *i == j {
                    q.set(&mut p, *v);
                }
            }
        }
        p
    }

    /// Every trial's parameters at `values` over the group's `shared` ones.
    pub fn all_params(&self, shared: &ModelParams, values: &[f64], n: usize) -> Vec<ModelParams> {
        (0..n).map(|j| self.trial_params(shared, values, j)).collect()
    }

    /// Starting values (own units): `base`'s for the shared and per-trial parameters, 0
    /// for `δ`.
    pub fn start(&self, base: &ModelParams) -> Vec<f64> {
        self.columns
            .iter()
            .map(|c| match c {
                Column::Shared(q) | Column::Own(_, q) => q.get(base),
                Column::Rundown => 0.0,
            })
            .collect()
    }
}

/// Gauss–Newton SEs and correlations of every coordinate of `layout` at `values` (own
/// units), `shared` the group's parameters: trial `j`'s sensitivities are taken at its
/// own parameters; a per-trial column is zero on the other trials, and `δ`'s column is
/// `∂F_j/∂s_j · s_j · hours_j` (MODEL.md §11.4).
pub fn layout_gauss_newton(
    layout: &Layout,
    shared: &ModelParams,
    values: &[f64],
    trials: &[&Trial],
) -> (Vec<Option<f64>>, Option<Vec<Vec<f64>>>) {
    use crate::sensitivity::{SensOptions, gauss_newton_from, trial_jacobian};
    let k = layout.columns.len();
    let none = || (vec![None; k], None);
    let opts = SensOptions::default();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); k];
    let (mut sse, mut m) = (0.0, 0usize);
    for (j, t) in trials.iter().enumerate() {
        let pj = layout.trial_params(shared, values, j);
        let Some(base) = model_force(&pj, t) else { return none() };
        // The trial's columns: (layout index, parameter, factor).
        let mut mine: Vec<(usize, Param, f64)> = Vec::new();
        for (i, c) in layout.columns.iter().enumerate() {
            match *c {
                // A trial with its own value of a shared parameter does not see the shared one.
                Column::Shared(q) if !layout.extras.get(j).is_some_and(|e| e.per_trial.contains(&q)) => {
                    mine.push((i, q, 1.0))
                }
                Column::Shared(_) => {}
                Column::Own(jj, q) if jj == j => mine.push((i, q, 1.0)),
                Column::Rundown => {
                    if let Some(h) = layout.extras.get(j).and_then(|e| e.rundown_hours) {
                        mine.push((i, Param::ActScale, pj.activation.act_scale * h));
                    }
                }
                Column::Own(..) => {}
            }
        }
        let free: Vec<Param> = mine.iter().map(|c| c.1).collect();
        let Ok(jac) = trial_jacobian(&pj, &free, t, &opts) else { return none() };
        sse += base.iter().zip(&t.force_p0).map(|(a, d)| (a - d) * (a - d)).sum::<f64>();
        m += base.len();
        let mut filled = vec![false; k];
        for ((i, _, f), col) in mine.iter().zip(jac) {
            cols[*i].extend(col.iter().map(|v| v * f));
            filled[*i] = true;
        }
        for (i, c) in cols.iter_mut().enumerate() {
            if !filled[i] {
                c.extend(std::iter::repeat_n(0.0, base.len()));
            }
        }
    }
    gauss_newton_from(&cols, sse, m)
}
