//! A fit plan (INTERFACE.md `hillfit fit`): the FIT.toml schema, its trials read and
//! normalised (paths relative to the file, optional length smoothing), groups with
//! their starting values, and stages run in order, each group's result carrying into
//! the next stage; `mode = "per_trial_average"` fits each trial and averages per group
//! (L&W's procedure). The CLI only writes what [`FitPlan::run`] returns.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use hillfit_data::DataOptions;
use hillfit_data::csvout::Table;
use hillfit_data::{read_trace, workloop};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::fit::{
    self, Column, FitError, FitOptions, FitResult, Layout, Loss, ModelParams, Param, Trial, TrialError, TrialExtra,
};
use crate::polish::{self, Refinement};
use crate::sensitivity::{self, SensError};

/// A fit file that cannot be used or a fit that cannot be run; the message names the
/// file and the key, trial or group.
#[derive(Debug, Error)]
pub enum PlanError {
    /// FIT.toml is not TOML, or has an unknown or mistyped key: the reader's message (it
    /// names line and column), with a hint where one helps.
    #[error("{}: {message}{hint}", path.display())]
    Parse { path: PathBuf, message: String, hint: &'static str },
    /// A value of a model section outside its documented range.
    #[error("{}: {source}", path.display())]
    Config { path: PathBuf, source: hillfit_model::ConfigError },
    /// A key of `[fit]` whose value breaks its rule.
    #[error("{}: {key} = {value}: {rule}", path.display())]
    Key { path: PathBuf, key: String, value: String, rule: String },
    /// A rule of the file that its keys together break (the message names them).
    #[error("{}: {message}", path.display())]
    Rule { path: PathBuf, message: String },
    /// A `[[trial]]` or `[[predict]]` table (`kind`, 1-based `index`) that breaks a rule.
    #[error("{}: {kind} {index}: {message}", path.display())]
    Table { path: PathBuf, kind: String, index: usize, message: String },
    /// A trial's data file that cannot be read or normalised (the reader's message names
    /// the file).
    #[error(transparent)]
    Read(#[from] hillfit_data::ReadError),
    /// A measured trial that cannot drive the model.
    #[error(transparent)]
    Trial(#[from] TrialError),
    /// A group's fit that cannot be run.
    #[error("group {group}: {source}")]
    Fit { group: String, source: FitError },
    /// One trial's fit of a `per_trial_average` group that cannot be run.
    #[error("trial {trial}: {source}")]
    TrialFit { trial: String, source: FitError },
    /// A group's sensitivities (the polish, profiles) that could not be computed.
    #[error("group {group}: {source}")]
    Sens { group: String, source: SensError },
    /// A fitted group whose result is not finite: the model could not be solved on
    /// every trial.
    #[error(
        "{}: group {group}: the result {what} is not finite ({value}); the model could not be solved on every trial",
        path.display()
    )]
    NotFinite { path: PathBuf, group: String, what: String, value: f64 },
}

impl PlanError {
    /// Whether the input is at fault (exit status 2), not a failed solve (exit status 1).
    /// A non-finite result is the input's (INTERFACE.md: a value that would be written
    /// as NaN or infinity exits 2 naming the input).
    pub fn is_input(&self) -> bool {
        !matches!(self, PlanError::Sens { source: SensError::Solve { .. }, .. })
    }
}

type Result<T> = std::result::Result<T, PlanError>;

/// A [`PlanError::Rule`] of the file at `path`.
fn rule(path: &Path, message: impl Into<String>) -> PlanError {
    PlanError::Rule { path: path.to_owned(), message: message.into() }
}

hillfit_model::config_sections! {
/// FIT.toml: the model's sections but `[protocol]` and `[output]` (each trial's protocol
/// comes from its file and table; the passive element, when present, is fitted against
/// `P + P_PE`), then `[fit]`, the trials and the predicted trials.
pub struct FitFile
sections [muscle, activation, energetics, passive, solver]
{
    #[serde(default)]
    pub fit: FitTable,
    #[serde(default)]
    pub trial: Vec<TrialTable>,
    /// Trials not fitted but predicted with a fitted group's parameters.
    #[serde(default)]
    pub predict: Vec<TrialTable>,
}
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// One parameter set per group over all its trials.
    #[default]
    Joint,
    /// L&W: fit each trial, average per group.
    PerTrialAverage,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FitTable {
    /// Default: `["tau1", "tau2", "k", "n"]`, or `["tau_r", "tau_d", "k", "n"]` under
    /// `[activation] model = "calcium"` (MODEL.md §11.1).
    pub free: Option<Vec<String>>,
    pub loss: String,
    pub mode: Mode,
    #[serde(deserialize_with = "whole_starts")]
    pub starts: usize,
    #[serde(deserialize_with = "whole_seed")]
    pub seed: u64,
    #[serde(deserialize_with = "whole_max_iters")]
    pub max_iters: u64,
    /// Half-width of the random start perturbation in log units.
    pub spread: f64,
    /// Per-group starting values: `[fit.start."1.25"] k = 0.2`.
    pub start: BTreeMap<String, BTreeMap<String, f64>>,
    /// Successive stages; each fixes what the previous stages fitted.
    pub stage: Vec<StageTable>,
    /// Levenberg–Marquardt polish after Nelder–Mead (joint SSE fits; polish.rs). Unset:
    /// on wherever it is available (joint stages of an SSE fit without rundown or
    /// per-trial parameters); `false`: Nelder–Mead's own end; `true`: refused where it
    /// is not available.
    pub polish: Option<bool>,
    /// Profile-likelihood intervals of these free parameters (last stage; polish.rs).
    pub profile: Vec<String>,
    /// A `[[trial]]` name: every group starts with the `τ1, τ2` at which the model's
    /// twitch has that trial's time to peak and half-relaxation time (twitch.rs).
    pub start_from_twitch: Option<String>,
    /// Rundown across the day (MODEL.md §11.4): each trial's `Act` scaled by
    /// `exp(δ·(t_j − t_0)/3600)`, `δ` per hour fitted.
    pub rundown: bool,
    /// workloopR's `ddfmtimes.csv` (`File_ID`, `mtime`): the trials' recording times by
    /// data file name, for `rundown`.
    pub mtimes: Option<PathBuf>,
    /// Parameters fitted with one value per fitted trial (MODEL.md §11.5).
    pub per_trial: Vec<String>,
}

impl Default for FitTable {
    fn default() -> Self {
        Self {
            free: None,
            loss: "sse".into(),
            mode: Mode::Joint,
            starts: 4,
            seed: 1,
            max_iters: 4000,
            spread: 0.3,
            start: BTreeMap::new(),
            stage: Vec::new(),
            polish: None,
            profile: Vec::new(),
            start_from_twitch: None,
            rundown: false,
            mtimes: None,
            per_trial: Vec::new(),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageTable {
    pub free: Vec<String>,
    /// Groups this stage fits (default: all).
    pub groups: Option<Vec<String>>,
    pub mode: Option<Mode>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialTable {
    /// A path, or a `[trial.data]` table with `path` and the units of INTERFACE.md.
    pub data: DataSpec,
    pub frequency: f64,
    /// The group it belongs to (`[[trial]]`) or whose parameters predict it
    /// (`[[predict]]`); default: the frequency.
    pub group: Option<String>,
    pub name: Option<String>,
    /// Low-pass the measured length before it drives the model: Butterworth order 2,
    /// zero phase, cutoff as a fraction of the Nyquist frequency (workloopR uses 0.05).
    /// Position transducers are noisy and the model differentiates length.
    pub smooth_length: Option<f64>,
    /// Recording time, s, for `[fit] rundown` (MODEL.md §11.4).
    pub recorded_at: Option<f64>,
    /// `false`: the trial takes no part in rundown (`s_j = 1`, does not set `t_0`).
    pub rundown: Option<bool>,
    /// Per-trial parameters of this trial alone, beyond `[fit] per_trial` (`[[trial]]`).
    #[serde(default)]
    pub own: Vec<String>,
    /// A predicted trial's own values of per-trial parameters (`[predict.values]`).
    #[serde(default)]
    pub values: BTreeMap<String, f64>,
}

/// `data = "file.csv"`, or a `[trial.data]` table with `path` and the units of
/// INTERFACE.md — one or the other, never both (TOML forbids the key twice).
#[derive(Debug)]
pub enum DataSpec {
    Path(PathBuf),
    Table(DataTable),
}

impl<'de> Deserialize<'de> for DataSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::{Error, MapAccess, Visitor, value::MapAccessDeserializer};
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = DataSpec;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(
                    "data = \"file.csv\" (a path), or a [trial.data] table with path = \"file.csv\" and units — \
                     one of the two forms, not both",
                )
            }
            fn visit_str<E: Error>(self, v: &str) -> std::result::Result<DataSpec, E> {
                Ok(DataSpec::Path(PathBuf::from(v)))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> std::result::Result<DataSpec, A::Error> {
                DataTable::deserialize(MapAccessDeserializer::new(map)).map(DataSpec::Table)
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataTable {
    pub path: PathBuf,
    pub length_unit: Option<hillfit_data::LengthUnit>,
    pub force_unit: Option<hillfit_data::ForceUnit>,
    pub gear_ratio: Option<f64>,
    #[serde(default)]
    pub force_offset: hillfit_data::Offset,
    #[serde(default)]
    pub length_offset: hillfit_data::Offset,
    pub train_gap: Option<f64>,
}

impl DataSpec {
    pub fn split(&self) -> (PathBuf, DataOptions) {
        match self {
            DataSpec::Path(p) => (p.clone(), DataOptions::default()),
            DataSpec::Table(t) => (
                t.path.clone(),
                DataOptions {
                    length_unit: t.length_unit,
                    force_unit: t.force_unit,
                    gear_ratio: t.gear_ratio,
                    force_offset: t.force_offset.clone(),
                    length_offset: t.length_offset.clone(),
                    train_gap: t.train_gap,
                },
            ),
        }
    }
}

/// One stage's result for one group.
#[derive(Serialize)]
pub struct GroupOut {
    pub group: String,
    pub frequency: f64,
    pub stage: usize,
    pub mode: Mode,
    pub trials: Vec<String>,
    pub values: BTreeMap<String, f64>,
    pub se: BTreeMap<String, Option<f64>>,
    /// Whether the data pin each free parameter (MODEL.md §9.5): `false` where the
    /// information is singular or near-singular and `se` is `null` — a finding, not a
    /// failure.
    pub identifiable: BTreeMap<String, bool>,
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
    pub trial_values: BTreeMap<String, BTreeMap<String, ValueSe>>,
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
fn act_at_full_activator(p: &ModelParams) -> Option<f64> {
    (p.activation.model != hillfit_model::params::GateModel::Calcium)
        .then(|| 1.0 / (1.0 + p.activation.k.powf(p.activation.n)))
}

/// Most starts of a fit (`fit.starts`) and Nelder–Mead iterations per start
/// (`fit.max_iters`): larger values are typing errors, not fits.
pub const MAX_STARTS: usize = 1000;
pub const MAX_ITERS: u64 = 10_000_000;

/// `fit.starts` as read: a whole number, its range [`MAX_STARTS`] checked in the plan.
fn whole_starts<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<usize, D::Error> {
    hillfit_model::whole::whole(d, "fit.starts", "must be in 1..=1000", MAX_STARTS as u64).map(|n| n as usize)
}

/// `fit.seed`: any whole number that 64 bits hold.
fn whole_seed<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<u64, D::Error> {
    hillfit_model::whole::whole(d, "fit.seed", "must be in 0..=18446744073709551615", u64::MAX)
}

/// `fit.max_iters` as read: a whole number, its range [`MAX_ITERS`] checked in the plan.
fn whole_max_iters<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<u64, D::Error> {
    hillfit_model::whole::whole(d, "fit.max_iters", "must be in 1..=10000000", MAX_ITERS)
}

/// A stage: its free parameters, the groups it fits (`None`: all) and the mode.
type Stage = (Vec<Param>, Option<Vec<String>>, Mode);

/// The loss and the stages of `[fit]`, with the profiled parameters free in the last
/// stage and polish or profiles only on least squares.
fn stages_of(fit: &FitTable, path: &Path, model: hillfit_model::params::GateModel) -> Result<(Loss, Vec<Stage>)> {
    let loss = match fit.loss.as_str() {
        "sse" => Loss::Sse,
        "sae" => Loss::Sae,
        other => {
            return Err(PlanError::Key {
                path: path.to_owned(),
                key: "fit.loss".into(),
                value: format!("{other:?}"),
                rule: "must be \"sse\" or \"sae\"".into(),
            });
        }
    };
    let tables: Vec<StageTable> = if fit.stage.is_empty() {
        let free = fit.free.clone().unwrap_or_else(|| default_free(model).iter().map(|s| (*s).to_owned()).collect());
        vec![StageTable { free, groups: None, mode: Some(fit.mode) }]
    } else {
        fit.stage.clone()
    };
    let mut stages = Vec::with_capacity(tables.len());
    for (i, s) in tables.iter().enumerate() {
        let key = if fit.stage.is_empty() { "fit.free".to_owned() } else { format!("fit.stage[{}].free", i + 1) };
        if let Some(g) = s.groups.as_deref().and_then(twice) {
            return Err(rule(path, format!("fit.stage[{}].groups: {g:?} is given twice", i + 1)));
        }
        stages.push((params_of(&s.free, path, &key)?, s.groups.clone(), s.mode.unwrap_or(fit.mode)));
    }
    let last: &[Param] = stages.last().map_or(&[], |s: &(Vec<Param>, _, _)| &s.0);
    for q in params_of_opt(&fit.profile, path, "fit.profile")? {
        if !last.contains(&q) {
            return Err(rule(path, format!("fit.profile: {} is not free in the last stage", q.name())));
        }
    }
    if (fit.polish == Some(true) || !fit.profile.is_empty()) && loss != Loss::Sse {
        return Err(rule(path, "fit.polish and fit.profile need loss = \"sse\""));
    }
    Ok((loss, stages))
}

/// A fit's free parameters when `fit.free` is not given: L&W's activation constants, or
/// the calcium model's (MODEL.md §11.1).
pub fn default_free(model: hillfit_model::params::GateModel) -> [&'static str; 4] {
    match model {
        hillfit_model::params::GateModel::Calcium => ["tau_r", "tau_d", "k", "n"],
        _ => ["tau1", "tau2", "k", "n"],
    }
}

/// Every name the file uses exists: start and stage groups, predicted trials' groups;
/// a free `p0` needs trials in physical units.
fn check_names(
    path: &Path,
    fit: &FitTable,
    stages: &[Stage],
    groups: &[String],
    (trials, predicted): (&[Trial], &[Trial]),
) -> Result<()> {
    for g in fit.start.keys() {
        if !groups.contains(g) {
            return Err(rule(path, format!("fit.start.{g:?} names no group (groups: {})", groups.join(", "))));
        }
    }
    for (si, (_, chosen, _)) in stages.iter().enumerate() {
        if let Some(g) = chosen.iter().flatten().find(|g| !groups.contains(g)) {
            return Err(rule(path, format!("stage {}: unknown group {g:?}", si + 1)));
        }
    }
    if stages.iter().any(|s| s.0.contains(&Param::P0)) {
        if let Some(t) = trials.iter().chain(predicted).find(|t| t.p0_ref.is_none()) {
            return Err(rule(
                path,
                format!(
                    "fit.free: p0 needs force in physical units (N or mN: the file's unit or data.force_unit), \
                 but trial {:?} is in P0 (MODEL.md §9.5)",
                    t.name
                ),
            ));
        }
    }
    for t in predicted {
        if !groups.contains(&t.group) {
            return Err(rule(path, format!("predict {:?}: no fitted group {:?}", t.name, t.group)));
        }
    }
    Ok(())
}

/// Every trial's name (given, or its data file's stem) is unique among the `[[trial]]`
/// and `[[predict]]` trials once made a file name ([`crate::trial::file_stem`]) and
/// compared without case, so that no trial's output files (`trial_<name>.csv`, its
/// plots) overwrite another's and `fit.json` names each trial once.
fn unique_names(path: &Path, lists: [(&[TrialTable], &[Trial]); 2]) -> Result<()> {
    let mut seen: Vec<(String, &Trial, &TrialTable)> = Vec::new();
    for (tables, trials) in lists {
        for (table, t) in tables.iter().zip(trials) {
            let key = crate::trial::file_stem(&t.name).to_lowercase();
            if let Some((_, a, at)) = seen.iter().find(|(k, _, _)| *k == key) {
                return Err(rule(
                    path,
                    format!(
                        "trials {:?} (data {}) and {:?} (data {}) have one name as file names ({}); give each \
                     trial its own `name = \"...\"` (in file names, characters other than letters, digits, '.' and \
                     '-' become '_', and case is ignored)",
                        a.name,
                        at.data.split().0.display(),
                        t.name,
                        table.data.split().0.display(),
                        crate::trial::file_stem(&t.name)
                    ),
                ));
            }
            seen.push((key, t, table));
        }
    }
    Ok(())
}

/// Every free parameter of every stage is one the model uses (a passive constant needs
/// `[passive]`, `fl_gamma` and `lce_offset` a force–length curve, …: MODEL.md §9), in
/// at least one of the stage's groups as they start (with what earlier stages free
/// counted as free); the others are refused by name before any fitting, since no data
/// could say anything about them.
fn check_used(path: &Path, fit: &FitTable, stages: &[Stage], starts: &BTreeMap<String, ModelParams>) -> Result<()> {
    use hillfit_model::registry::{unused_by_model, unused_message};
    // What earlier stages fitted has moved from its start by the time a later one runs.
    let mut so_far: Vec<Param> = Vec::new();
    for (si, (free, chosen, _)) in stages.iter().enumerate() {
        so_far.extend(free.iter().copied());
        let mut fitted = starts.iter().filter(|(g, _)| chosen.as_ref().is_none_or(|c| c.contains(g))).map(|(_, p)| p);
        let Some(first) = fitted.next() else { continue };
        let unused: Vec<_> = free
            .iter()
            .filter_map(|&q| unused_by_model(q, first, &so_far).map(|why| (q, why)))
            .filter(|&(q, _)| fitted.clone().all(|p| unused_by_model(q, p, &so_far).is_some()))
            .collect();
        if !unused.is_empty() {
            let key = if fit.stage.is_empty() { "fit.free".to_owned() } else { format!("stage {}: free", si + 1) };
            return Err(rule(path, format!("{key}: {}", unused_message(&unused))));
        }
    }
    Ok(())
}

/// `[fit] start_from_twitch`: τ1, τ2 starts of every group from the named trial's
/// twitch kinetics.
fn twitch_starts(
    path: &Path,
    name: Option<&str>,
    trials: &[Trial],
    groups: &[String],
    starts: &mut BTreeMap<String, ModelParams>,
) -> Result<Vec<(String, crate::twitch::TwitchStart)>> {
    let mut twitch_starts = Vec::new();
    if let Some(name) = name {
        let at = |e: String| PlanError::Key {
            path: path.to_owned(),
            key: "fit.start_from_twitch".into(),
            value: format!("{name:?}"),
            rule: e,
        };
        let names = || trials.iter().map(|t| t.name.as_str()).collect::<Vec<_>>().join(", ");
        let t = trials.iter().find(|t| t.name == name).ok_or_else(|| at(format!("no such trial ({})", names())))?;
        for g in groups {
            let Some(p) = starts.get_mut(g) else { continue };
            let s = crate::twitch::start_from_twitch(p, t).map_err(at)?;
            (p.activation.tau1, p.activation.tau2) = (s.tau1, s.tau2);
            twitch_starts.push((g.clone(), s));
        }
    }
    Ok(twitch_starts)
}

/// The fit's extras (MODEL.md §11.4–11.5): per fitted trial its rundown hours and
/// per-trial parameters, per predicted trial its rundown hours and `[predict.values]`;
/// every rule of `rundown`, `mtimes`, `per_trial`, `own` and `values` checked by name.
type Extras = (Vec<TrialExtra>, Vec<TrialExtra>, Vec<Vec<(Param, f64)>>);

fn extras_of(
    path: &Path,
    file: &FitFile,
    stages: &[Stage],
    (trials, predicted): (&[Trial], &[Trial]),
    starts: &BTreeMap<String, ModelParams>,
) -> Result<Extras> {
    let fit = &file.fit;
    let at = |msg: String| rule(path, msg);
    let shared: Vec<Param> = stages.iter().flat_map(|s| s.0.iter().copied()).collect();
    let per_trial = params_of_opt(&fit.per_trial, path, "fit.per_trial")?;
    let mut own: Vec<Vec<Param>> = Vec::with_capacity(file.trial.len());
    for (i, t) in file.trial.iter().enumerate() {
        own.push(params_of_opt(&t.own, path, &format!("trial {} ({}): own", i + 1, trials[i].name))?);
        if !t.values.is_empty() {
            return Err(at(format!(
                "trial {} ({}): values: only a [[predict]] trial gives values (a fitted trial's per-trial values are \
                 fitted)",
                i + 1,
                trials[i].name
            )));
        }
    }
    for (i, t) in file.predict.iter().enumerate() {
        if !t.own.is_empty() {
            return Err(at(format!(
                "predict {} ({}): own: a predicted trial fits nothing; give its values in [predict.values]",
                i + 1,
                predicted[i].name
            )));
        }
    }
    let any_own = own.iter().any(|o| !o.is_empty());
    let keyed = |j: Option<usize>| match j {
        None => "fit.per_trial".to_owned(),
        Some(j) => format!("trial {} ({}): own", j + 1, trials[j].name),
    };
    let listed = per_trial
        .iter()
        .map(|&q| (q, None))
        .chain(own.iter().enumerate().flat_map(|(j, o)| o.iter().map(move |&q| (q, Some(j)))));
    for (q, j) in listed.clone() {
        // A trial's own value of a shared parameter is allowed (the others keep the
        // shared one); a name of `per_trial` is every trial's, so not shared too.
        if j.is_none() && shared.contains(&q) {
            return Err(at(format!(
                "{}: {} is also free (fit.free or a stage's free): a parameter is shared or per trial, not both",
                keyed(j),
                q.name()
            )));
        }
        if fit.rundown && q == Param::ActScale {
            return Err(at(format!(
                "{}: act_scale per trial and fit.rundown = true both set each trial's scale of Act: choose one \
                 (MODEL.md §11.5)",
                keyed(j)
            )));
        }
        // act_scale is the one name that is per-trial only (never free): not refused here.
        let inert = |p: &ModelParams| hillfit_model::registry::unused_by_model(q, p, &[]);
        if let Some(why) = starts.values().next().and_then(inert).filter(|_| q != Param::ActScale) {
            return Err(at(format!("{}: {} is {why}", keyed(j), q.name())));
        }
    }
    if fit.rundown && shared.contains(&Param::ActScale) {
        return Err(at("fit.free: act_scale and fit.rundown = true both set the scale of Act: choose one \
         (MODEL.md §11.4)"
            .into()));
    }
    if (fit.rundown || !per_trial.is_empty() || any_own) && stages.iter().any(|s| s.2 == Mode::PerTrialAverage) {
        let what = if fit.rundown { "fit.rundown" } else { "fit.per_trial (or a trial's own)" };
        return Err(at(format!(
            "{what} needs mode = \"joint\": mode = \"per_trial_average\" fits each trial alone (MODEL.md §11.4–11.5)"
        )));
    }
    if (fit.rundown || !per_trial.is_empty() || any_own) && (fit.polish == Some(true) || !fit.profile.is_empty()) {
        return Err(at("fit.polish and fit.profile are not available with fit.rundown or per-trial parameters".into()));
    }
    // Recording times, s: `recorded_at`, else the mtimes file's row for the data file.
    let mtimes: Option<Vec<(String, f64)>> = match &fit.mtimes {
        Some(m) => {
            let p = path.parent().unwrap_or(Path::new(".")).join(m);
            let text = std::fs::read_to_string(&p)
                .map_err(|e| at(format!("fit.mtimes = {:?}: cannot read {}: {e}", m.display(), p.display())))?;
            Some(hillfit_data::batch::parse_mtimes(&text).map_err(|e| rule(&p, e))?)
        }
        None => None,
    };
    if mtimes.is_some() && !fit.rundown {
        return Err(at("fit.mtimes is read only with fit.rundown = true".into()));
    }
    let time_of = |kind: &str, i: usize, table: &TrialTable, t: &Trial| -> Result<Option<f64>> {
        if !fit.rundown || table.rundown == Some(false) {
            return Ok(None);
        }
        if let Some(s) = table.recorded_at {
            if !s.is_finite() {
                return Err(at(format!("{kind} {} ({}): recorded_at = {s}: must be finite (s)", i + 1, t.name)));
            }
            return Ok(Some(s));
        }
        let file_name = table.data.split().0.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
        if let Some((_, s)) = mtimes.iter().flatten().find(|(id, _)| *id == file_name) {
            return Ok(Some(*s));
        }
        Err(at(format!(
            "{kind} {} ({}): fit.rundown = true needs the trial's recording time: recorded_at = SECONDS in its \
             table{}, or rundown = false in its table to leave it out (MODEL.md §11.4)",
            i + 1,
            t.name,
            if fit.mtimes.is_some() { format!(", or a row for {file_name:?} in fit.mtimes") } else { String::new() }
        )))
    };
    let fitted_times: Vec<Option<f64>> = file
        .trial
        .iter()
        .zip(trials)
        .enumerate()
        .map(|(i, (tb, t))| time_of("trial", i, tb, t))
        .collect::<Result<_>>()?;
    let predicted_times: Vec<Option<f64>> = file
        .predict
        .iter()
        .zip(predicted)
        .enumerate()
        .map(|(i, (tb, t))| time_of("predict", i, tb, t))
        .collect::<Result<_>>()?;
    // t_0 per group: the earliest time among its fitted trials that take part.
    let t0 = |g: &str| {
        trials
            .iter()
            .zip(&fitted_times)
            .filter(|(t, s)| t.group == g && s.is_some())
            .filter_map(|(_, s)| *s)
            .reduce(f64::min)
    };
    let hours = |g: &str, s: Option<f64>| s.zip(t0(g)).map(|(s, t0)| (s - t0) / 3600.0);
    let mut extras = Vec::with_capacity(trials.len());
    for (j, t) in trials.iter().enumerate() {
        let mut names = per_trial.clone();
        for &q in &own[j] {
            if !names.contains(&q) {
                names.push(q);
            }
        }
        // A common scale trades off against K: the group's first fitted trial keeps 1.
        let first = trials.iter().position(|u| u.group == t.group) == Some(j);
        if first {
            names.retain(|q| *q != Param::ActScale);
        }
        extras.push(TrialExtra { rundown_hours: hours(&t.group, fitted_times[j]), per_trial: names });
    }
    let mut predicted_extras = Vec::with_capacity(predicted.len());
    let mut values = Vec::with_capacity(predicted.len());
    for (i, (tb, t)) in file.predict.iter().zip(predicted).enumerate() {
        let names: Vec<Param> = trials
            .iter()
            .zip(&extras)
            .filter(|(u, _)| u.group == t.group)
            .flat_map(|(_, e)| e.per_trial.iter().copied())
            .collect();
        let mut own_values = Vec::with_capacity(tb.values.len());
        for (k, v) in &tb.values {
            let key = format!("predict {} ({}): values.{k}", i + 1, t.name);
            let q = Param::parse(k).map_err(|e| at(format!("{key}: {e}")))?;
            if !names.contains(&q) {
                return Err(at(format!(
                    "{key}: {k} is not a per-trial parameter of group {:?} (fit.per_trial or a fitted trial's own)",
                    t.group
                )));
            }
            let (lo, hi) = q.bounds();
            if !(*v >= lo && *v <= hi) {
                return Err(at(format!("{key} = {v}: outside [{lo}, {hi}]")));
            }
            own_values.push((q, *v));
        }
        predicted_extras.push(TrialExtra { rundown_hours: hours(&t.group, predicted_times[i]), per_trial: vec![] });
        values.push(own_values);
    }
    Ok((extras, predicted_extras, values))
}

fn parse_file(path: &Path, text: &str) -> Result<FitFile> {
    let file: FitFile = hillfit_data::toml_file::parse(text).map_err(|msg| {
        let hint = if msg.contains("given twice") && msg.contains("data") {
            "\n(a trial's data is either data = \"file.csv\" or a [trial.data] table with path = \"file.csv\" \
                 and its units, not both)"
        } else {
            ""
        };
        PlanError::Parse { path: path.to_owned(), message: msg.trim().to_owned(), hint }
    })?;
    let at = |source| PlanError::Config { path: path.to_owned(), source };
    file.muscle.validate().map_err(at)?;
    file.activation.validate().map_err(at)?;
    file.solver.validate().map_err(at)?;
    if file.trial.is_empty() {
        return Err(rule(path, "no [[trial]] tables"));
    }
    let f = &file.fit;
    let at = |key: &str, value: String, rule: &str| PlanError::Key {
        path: path.to_owned(),
        key: format!("fit.{key}"),
        value,
        rule: rule.to_owned(),
    };
    if !(1..=MAX_STARTS).contains(&f.starts) {
        return Err(at("starts", f.starts.to_string(), &format!("must be in 1..={MAX_STARTS}")));
    }
    if !(1..=MAX_ITERS).contains(&f.max_iters) {
        return Err(at("max_iters", f.max_iters.to_string(), &format!("must be in 1..={MAX_ITERS}")));
    }
    if !(0.0..=5.0).contains(&f.spread) {
        return Err(at("spread", f.spread.to_string(), "must be in [0, 5] (log units)"));
    }
    Ok(file)
}

/// The parameters of the list `key` (`fit.free`, …): not empty, each known, none twice.
fn params_of(names: &[String], path: &Path, key: &str) -> Result<Vec<Param>> {
    if names.is_empty() {
        return Err(rule(path, format!("{key} is empty")));
    }
    let params: Vec<Param> =
        names.iter().map(|n| Param::parse(n).map_err(|e| rule(path, format!("{key}: {e}")))).collect::<Result<_>>()?;
    if let Some(q) = twice(&params) {
        return Err(rule(path, format!("{key}: {} is given twice", q.name())));
    }
    Ok(params)
}

fn params_of_opt(names: &[String], path: &Path, key: &str) -> Result<Vec<Param>> {
    if names.is_empty() { Ok(vec![]) } else { params_of(names, path, key) }
}

/// The first item of `items` that appears again later.
pub(crate) fn twice<T: PartialEq>(items: &[T]) -> Option<&T> {
    items.iter().enumerate().find(|(i, x)| items[i + 1..].contains(x)).map(|(_, x)| x)
}

/// A checked fit file with its trials read: everything [`FitPlan::run`] needs.
#[derive(Debug)]
pub struct FitPlan {
    /// The fit file, for messages (`fit.json`'s `config`).
    pub path: PathBuf,
    pub loss: Loss,
    pub base: ModelParams,
    /// Stages in order: free parameters, the groups fitted (`None`: all), the mode.
    pub stages: Vec<(Vec<Param>, Option<Vec<String>>, Mode)>,
    /// Fitted trials, and `[[predict]]` trials predicted with a group's result.
    pub trials: Vec<Trial>,
    pub predicted: Vec<Trial>,
    /// Groups in order of first appearance among the trials.
    pub groups: Vec<String>,
    /// Each group's starting parameters (`[fit.start."GROUP"]` over the base).
    pub starts: BTreeMap<String, ModelParams>,
    /// Every file the plan reads (the fit file, each trial's data).
    pub inputs: Vec<PathBuf>,
    /// Per group, the `τ1, τ2` start derived from a twitch (`fit.start_from_twitch`).
    pub twitch_starts: Vec<(String, crate::twitch::TwitchStart)>,
    /// How the trials' files were read, for the user (e.g. a `.ddf` artefact row left
    /// out), in the order of the trials.
    pub notes: Vec<String>,
    /// Per fitted trial (in `trials` order), its rundown time and per-trial parameters
    /// (MODEL.md §11.4–11.5); all default without `[fit] rundown` or `per_trial`.
    pub extras: Vec<TrialExtra>,
    /// Per predicted trial, its rundown time (`per_trial` unused) and its own values of
    /// per-trial parameters (`[predict.values]`).
    pub predicted_extras: Vec<TrialExtra>,
    pub predicted_values: Vec<Vec<(Param, f64)>>,
    table: FitTable,
}

impl FitPlan {
    /// Parse and check the text of the fit file at `path` and read its trials (paths
    /// relative to the file). Every fault is a [`PlanError`] naming the file and key.
    ///
    /// ```
    /// use hillfit_inverse::plan::FitPlan;
    ///
    /// let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/fit_dogfish.toml");
    /// let plan = FitPlan::from_file(&path, &std::fs::read_to_string(&path).unwrap())?;
    /// assert_eq!(plan.groups, ["0.71", "1.25", "5"]);
    /// assert_eq!(plan.trials.len(), 9);
    /// // `plan.run(&|_cost| {})` fits every group (about a second on two cores).
    ///
    /// let bad = std::fs::read_to_string(&path).unwrap().replace("starts = 2", "starts = 0");
    /// let e = FitPlan::from_file(&path, &bad).unwrap_err();
    /// assert!(e.is_input() && e.to_string().ends_with("fit.starts = 0: must be in 1..=1000"), "{e}");
    /// # Ok::<(), hillfit_inverse::plan::PlanError>(())
    /// ```
    ///
    /// # Errors
    ///
    /// A [`PlanError`]: the file's text ([`PlanError::Parse`]), a section's range
    /// ([`PlanError::Config`]), a key of `[fit]` ([`PlanError::Key`]), a rule its keys
    /// break together ([`PlanError::Rule`]), a trial's table ([`PlanError::Table`]), its
    /// data file ([`PlanError::Read`]) or its stimulus ([`PlanError::Trial`]).
    pub fn from_file(path: &Path, text: &str) -> Result<FitPlan> {
        let file = parse_file(path, text)?;
        let (loss, stages) = stages_of(&file.fit, path, file.activation.model)?;
        let base = ModelParams {
            muscle: file.muscle.clone(),
            activation: file.activation.clone(),
            energetics: file.energetics.clone(),
            solver: file.solver.clone(),
            passive: file.passive.clone(),
        };
        let mut notes = Vec::new();
        let mut read = |kind: &str, list: &[TrialTable]| -> Result<Vec<Trial>> {
            let mut out = Vec::with_capacity(list.len());
            for (i, t) in list.iter().enumerate() {
                let (trial, n) = read_trial(path, kind, i, t, &base)?;
                out.push(trial);
                notes.extend(n);
            }
            Ok(out)
        };
        let trials = read("trial", &file.trial)?;
        let predicted = read("predict", &file.predict)?;
        unique_names(path, [(&file.trial, &trials), (&file.predict, &predicted)])?;
        let mut inputs = vec![path.to_path_buf()];
        for list in [&file.trial, &file.predict] {
            inputs.extend(list.iter().map(|t| path.parent().unwrap_or(Path::new(".")).join(t.data.split().0)));
        }
        let mut groups: Vec<String> = Vec::new();
        for t in &trials {
            if !groups.contains(&t.group) {
                groups.push(t.group.clone());
            }
        }
        check_names(path, &file.fit, &stages, &groups, (&trials, &predicted))?;
        let mut starts = BTreeMap::new();
        for g in &groups {
            starts.insert(g.clone(), start_of(path, g, &base, file.fit.start.get(g))?);
        }
        check_used(path, &file.fit, &stages, &starts)?;
        let twitch_starts = twitch_starts(path, file.fit.start_from_twitch.as_deref(), &trials, &groups, &mut starts)?;
        let extras = extras_of(path, &file, &stages, (&trials, &predicted), &starts)?;
        if let Some(m) = &file.fit.mtimes {
            inputs.push(path.parent().unwrap_or(Path::new(".")).join(m));
        }
        Ok(FitPlan {
            extras: extras.0,
            predicted_extras: extras.1,
            predicted_values: extras.2,
            path: path.to_path_buf(),
            loss,
            base,
            stages,
            trials,
            predicted,
            groups,
            starts,
            inputs,
            twitch_starts,
            notes,
            table: file.fit,
        })
    }

    /// Whether joint stages end with the Levenberg–Marquardt polish: `[fit] polish` as
    /// given, and where it is not given wherever the polish is available (an SSE fit
    /// without rundown or per-trial parameters).
    pub fn polish_on(&self) -> bool {
        let extended = self.extras.iter().any(|e| e.rundown_hours.is_some() || !e.per_trial.is_empty());
        self.loss == Loss::Sse && self.table.polish.unwrap_or(!extended)
    }

    /// The free parameters of the last stage (the columns of the table's SEs).
    pub fn last_free(&self) -> &[Param] {
        self.stages.last().map_or(&[], |s| &s.0)
    }

    /// Run the stages in order; a stage that fitted one group hands its values to every
    /// group, otherwise each group carries its own. Returns one result per group, in
    /// group order (the last stage that fitted it). `progress` gets every cost evaluated.
    ///
    /// # Errors
    ///
    /// [`PlanError::Fit`] (or [`PlanError::TrialFit`]) for a group that cannot be
    /// fitted, [`PlanError::Sens`] for a polish or profile that fails where the file asked
    /// for it, [`PlanError::NotFinite`] for a result that is not finite.
    pub fn run(&self, progress: &(dyn Fn(f64) + Sync)) -> Result<Vec<GroupOut>> {
        self.run_observed(progress, &|_| {})
    }

    /// How many group fits the stages hold (for progress reports).
    pub fn fits_total(&self) -> usize {
        self.stages.iter().map(|(_, chosen, _)| chosen.as_ref().map_or(self.groups.len(), Vec::len)).sum()
    }

    /// [`FitPlan::run`], calling `done` as each group's fit of a stage finishes.
    pub fn run_observed(
        &self,
        progress: &(dyn Fn(f64) + Sync),
        done: &(dyn Fn(&GroupOut) + Sync),
    ) -> Result<Vec<GroupOut>> {
        let mut current = self.starts.clone();
        // Per group, the rundown and per-trial values so far (the next stage starts there).
        let mut tails: BTreeMap<String, Vec<f64>> = BTreeMap::new();
        let mut outputs: Vec<GroupOut> = Vec::new();
        for (si, (free, chosen, mode)) in self.stages.iter().enumerate() {
            let chosen = chosen.clone().unwrap_or_else(|| self.groups.clone());
            let opts = FitOptions {
                free: free.clone(),
                loss: self.loss,
                starts: self.table.starts,
                seed: self.table.seed,
                max_iters: self.table.max_iters,
                spread: self.table.spread,
            };
            let profile = if si + 1 == self.stages.len() {
                params_of_opt(&self.table.profile, &self.path, "fit.profile")?
            } else {
                vec![]
            };
            let polish_here = self.polish_on() && *mode == Mode::Joint;
            let end = if polish_here { fit::End::Polish } else { fit::End::NelderMead };
            let results: Vec<Result<GroupOut>> = chosen
                .par_iter()
                .map(|g| {
                    let (members, extras) = self.members(g);
                    let tail = tails.get(g).map(Vec::as_slice);
                    let mut r =
                        fit_group(g, si, *mode, &current[g], &opts, (&members, &extras), (tail, end), progress)?;
                    if polish_here || (!profile.is_empty() && *mode == Mode::Joint && self.loss == Loss::Sse) {
                        refine(&mut r, &members, free, (polish_here, self.table.polish == Some(true)), &profile)
                            .map_err(|source| PlanError::Sens { group: r.group.clone(), source })?;
                    }
                    done(&r);
                    Ok(r)
                })
                .collect();
            let results: Vec<GroupOut> = results.into_iter().collect::<Result<_>>()?;
            if results.len() == 1 && self.groups.len() > 1 {
                for p in current.values_mut() {
                    for &q in free {
                        q.set(p, q.get(&results[0].params));
                    }
                }
            } else {
                for r in &results {
                    current.insert(r.group.clone(), r.params.clone());
                }
            }
            for r in &results {
                if let Some(j) = r.joint.as_ref().filter(|j| !j.extra_values.is_empty()) {
                    tails.insert(r.group.clone(), j.extra_values.clone());
                }
            }
            outputs.retain(|o| !results.iter().any(|r| r.group == o.group));
            outputs.extend(results);
        }
        outputs.sort_by_key(|o| self.groups.iter().position(|g| *g == o.group));
        for o in &outputs {
            let named = [("rmse", o.rmse), ("r2", o.r2), ("cost", o.cost)];
            let values = o.values.iter().map(|(k, v)| (k.as_str(), *v));
            if let Some((what, v)) = named.into_iter().chain(values).find(|(_, v)| !v.is_finite()) {
                return Err(PlanError::NotFinite {
                    path: self.path.clone(),
                    group: o.group.clone(),
                    what: what.to_owned(),
                    value: v,
                });
            }
        }
        Ok(outputs)
    }

    /// Group `g`'s fitted trials with their extras.
    fn members(&self, g: &str) -> (Vec<&Trial>, Vec<TrialExtra>) {
        let mut members = Vec::new();
        let mut extras = Vec::new();
        for (t, e) in self.trials.iter().zip(&self.extras) {
            if t.group == g {
                members.push(t);
                extras.push(e.clone());
            }
        }
        (members, extras)
    }

    /// The `[[predict]]` trials predicted with their group's fitted parameters: at their
    /// own rundown time (MODEL.md §11.4), and with per-trial parameters from their
    /// `[predict.values]` or else the mean of the fitted trials' values (§11.5).
    pub fn predict(&self, outputs: &[GroupOut]) -> Vec<(Prediction, ModelParams)> {
        self.predicted
            .iter()
            .enumerate()
            .filter_map(|(i, t)| {
                let o = outputs.iter().find(|o| o.group == t.group)?;
                let mut p = o.params.clone();
                if let (Some(d), Some(h)) = (o.rundown, self.predicted_extras.get(i).and_then(|e| e.rundown_hours)) {
                    p.activation.act_scale = (d.value * h).exp();
                }
                let own = self.predicted_values.get(i).map_or(&[][..], Vec::as_slice);
                let mut names: Vec<&str> = Vec::new();
                for v in o.trial_values.values() {
                    for k in v.keys() {
                        if !names.contains(&k.as_str()) {
                            names.push(k);
                        }
                    }
                }
                let (mut from_own, mut from_mean) = (false, false);
                for k in names {
                    let Ok(q) = Param::parse(k) else { continue };
                    if let Some((_, v)) = own.iter().find(|(r, _)| *r == q) {
                        q.set(&mut p, *v);
                        from_own = true;
                    } else if o.trials.iter().all(|t| o.trial_values.get(t).is_some_and(|m| m.contains_key(k))) {
                        let vals: Vec<f64> =
                            o.trial_values.values().filter_map(|m| m.get(k)).map(|v| v.value).collect();
                        q.set(&mut p, vals.iter().sum::<f64>() / vals.len() as f64);
                        from_mean = true;
                    }
                    // A name only some trials have of their own (`own`): the others',
                    // and so a predicted trial's, is the group's shared value.
                }
                let per_trial_from = match (from_own, from_mean) {
                    (true, false) => Some("own".to_owned()),
                    (false, true) => Some("mean".to_owned()),
                    (true, true) => Some("own+mean".to_owned()),
                    (false, false) => None,
                };
                let (rmse, r2, _) = fit::goodness(&p, &[t]);
                let cycles = cycle_work(&self.base, &p, t);
                let trial = t.name.clone();
                Some((Prediction { trial, group: t.group.clone(), rmse, r2, cycles, per_trial_from }, p))
            })
            .collect()
    }
}

/// A group's starting parameters: the base with `[fit.start."GROUP"]` set, checked
/// against the same ranges as a config's.
fn start_of(path: &Path, g: &str, base: &ModelParams, start: Option<&BTreeMap<String, f64>>) -> Result<ModelParams> {
    let mut p = base.clone();
    let Some(start) = start else { return Ok(p) };
    for (k, v) in start {
        match Param::parse(k) {
            Ok(q) => q.set(&mut p, *v),
            Err(e) => return Err(rule(path, format!("fit.start.{g:?}: {e}"))),
        }
    }
    if p.passive.is_some() && base.passive.is_none() {
        return Err(rule(
            path,
            format!("fit.start.{g:?}: a passive parameter needs a [passive] table (MODEL.md §9.2)"),
        ));
    }
    let checked = p.muscle.validate().and_then(|()| p.activation.validate());
    let checked = checked.and_then(|()| p.passive.as_ref().map_or(Ok(()), |q| q.validate()));
    checked.map_err(|e| rule(path, format!("fit.start.{g:?}: {e}")))?;
    Ok(p)
}

/// A trial as the fit reads it, with the reader's notes.
fn read_trial(path: &Path, kind: &str, i: usize, t: &TrialTable, base: &ModelParams) -> Result<(Trial, Vec<String>)> {
    let at = |message: String| PlanError::Table { path: path.to_owned(), kind: kind.to_owned(), index: i + 1, message };
    if !(t.frequency > 0.0 && t.frequency.is_finite()) {
        return Err(at("frequency must be > 0".into()));
    }
    let (rel, opts) = t.data.split();
    let p = path.parent().unwrap_or(Path::new(".")).join(rel);
    opts.validate().map_err(|e| at(e.to_string()))?;
    if base.passive.is_some() && opts.force_offset == hillfit_data::Offset::Keyword("baseline".into()) {
        return Err(at("data.force_offset = \"baseline\" is refused with a [passive] element: the baseline is the \
                      passive force the element carries (MODEL.md §9.2)"
            .into()));
    }
    let mut tr = read_trace(&p)?;
    tr.drop_artefact();
    let physical = opts.force_unit.or(tr.force_unit).is_some_and(|u| u != hillfit_data::ForceUnit::P0);
    let mut m = tr.normalise(&opts, &base.muscle, base.activation.gate_width)?;
    if let Some(w) = t.smooth_length {
        if !(w > 0.0 && w < 1.0) {
            return Err(at(format!("smooth_length = {w}: must be in (0, 1)")));
        }
        m.length_l0 = workloop::smooth(&workloop::butter2(w), &m.length_l0);
    }
    let name = t
        .name
        .clone()
        .unwrap_or_else(|| p.file_stem().map_or(format!("{kind}{}", i + 1), |s| s.to_string_lossy().into_owned()));
    let group = t.group.clone().unwrap_or_else(|| format!("{}", t.frequency));
    let mut trial = Trial::new(&name, &group, t.frequency, &m)?;
    trial.p0_ref = physical.then_some(base.muscle.p0);
    Ok((trial, tr.notes))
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

fn sample_hz(t: &Trial) -> f64 {
    let n = t.time_s.len();
    (n - 1) as f64 / (t.time_s[n - 1] - t.time_s[0])
}

/// Whether the trial's length runs through cycles at its frequency (by `hillfit
/// analyze`'s cycle rule), so it has work loops; an isometric trial has none.
pub fn is_work_loop(t: &Trial) -> bool {
    t.time_s.len() >= 2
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
fn fit_group(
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
    let frequency = members.first().map_or(f64::NAN, |t| t.frequency);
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
    let mut trial_values: BTreeMap<String, BTreeMap<String, ValueSe>> = BTreeMap::new();
    let mut trial_params = BTreeMap::new();
    if layout.extended() {
        for (i, c) in layout.columns.iter().enumerate() {
            let v = ValueSe { value: all[i], se: all_se[i] };
            match *c {
                Column::Rundown => rundown = Some(v),
                Column::Own(j, q) => {
                    trial_values.entry(trials[j].clone()).or_default().insert(q.name().to_owned(), v);
                }
                Column::Shared(_) => {}
            }
        }
        // The first trial's act_scale, held at 1, is its value too.
        if extras.iter().skip(1).any(|e| e.per_trial.contains(&Param::ActScale)) {
            let held = ValueSe { value: params.activation.act_scale, se: None };
            trial_values.entry(trials[0].clone()).or_default().insert("act_scale".into(), held);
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
        values: opts.free.iter().map(name).zip(r.values.iter().copied()).collect(),
        se: opts.free.iter().map(name).zip(r.se.iter().copied()).collect(),
        identifiable: opts.free.iter().map(name).zip(r.se.iter().map(Option::is_some)).collect(),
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
fn refine(
    out: &mut GroupOut,
    members: &[&Trial],
    free: &[Param],
    (polish_on, explicit): (bool, bool),
    profile_of: &[Param],
) -> std::result::Result<(), SensError> {
    let values: Vec<f64> =
        free.iter().map(|q| out.values.get(q.name()).copied().unwrap_or(q.get(&out.params))).collect();
    if polish_on {
        match polish::polish(&out.params, free, members, &values, 50) {
            Ok(r) => {
                if r.cost < out.cost {
                    out.params = out.params.with(free, &r.values);
                    for (q, v) in free.iter().zip(&r.values) {
                        out.values.insert(q.name().to_owned(), *v);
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
            out.se.insert(q.name().to_owned(), *s);
            out.identifiable.insert(q.name().to_owned(), s.is_some());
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
        let se: Vec<Option<f64>> = free.iter().map(|q| out.se.get(q.name()).copied().flatten()).collect();
        out.refinement.profile = polish::profile(&out.params, free, members, &values, &se, &which, 13)?;
    }
    Ok(())
}

/// L&W's per-trial average as one result: the mean of the trials' values, the standard
/// error of that mean (one trial: its own Gauss–Newton SE), and the fit statistics of the
/// mean over the group.
fn average(start: &ModelParams, opts: &FitOptions, members: &[&Trial], fits: &[FitResult]) -> FitResult {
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

/// `fit.json`'s figures (without the provenance the command adds): every front end's
/// fit result carries these fields.
#[derive(Serialize)]
pub struct FitJson<'a> {
    /// The fit file.
    pub config: String,
    pub loss: Loss,
    pub groups: &'a [GroupOut],
    pub predictions: &'a [Prediction],
    /// `[fit] start_from_twitch`: each group's τ1, τ2 starts from the twitch's kinetics
    /// (empty without it).
    pub twitch_starts: &'a [(String, crate::twitch::TwitchStart)],
}

impl<'a> FitJson<'a> {
    pub fn of(plan: &'a FitPlan, groups: &'a [GroupOut], predictions: &'a [Prediction]) -> Self {
        FitJson {
            config: plan.path.display().to_string(),
            loss: plan.loss,
            groups,
            predictions,
            twitch_starts: &plan.twitch_starts,
        }
    }
}

/// The leading columns of `table.csv`.
pub const COLUMNS: [&str; 13] =
    ["group", "frequency", "p0", "l0", "vmax", "g", "s_l", "s_h", "x0", "tau1", "tau2", "k", "n"];

/// A number for people: four significant digits, in exponent form only when very large
/// or small (`0.1679`, `1.234e-7`, not `1.6794e0`).
pub fn readable(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return x.to_string();
    }
    let mag = x.abs().log10().floor();
    if (-3.0..5.0).contains(&mag) {
        let decimals = (3.0 - mag).max(0.0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.3e}")
    }
}

/// `table.csv` and `table.md` (INTERFACE.md `hillfit fit`, laid out like L&W Table 1)
/// of a fit's results; `free` are the parameters whose SE columns the CSV carries.
pub fn tables(outputs: &[GroupOut], free: &[Param]) -> (String, String) {
    (csv_table(outputs, free), md_table(outputs, free))
}

/// [`table_columns`] for these results: with `rundown` and `rundown_se` (δ per hour,
/// MODEL.md §11.4) when any group fitted a rundown.
pub fn table_columns_of(outputs: &[GroupOut], free: &[Param]) -> Vec<TableColumn> {
    let mut cols = table_columns(free);
    if outputs.iter().any(|o| o.rundown.is_some()) {
        let value: fn(&GroupOut) -> Cell = |o| Cell::Maybe(o.rundown.map(|r| r.value));
        let se: fn(&GroupOut) -> Cell = |o| Cell::Maybe(o.rundown.and_then(|r| r.se));
        cols.push(TableColumn { name: "rundown".into(), kind: CellKind::Number, get: Get::Of(value) });
        cols.push(TableColumn { name: "rundown_se".into(), kind: CellKind::Number, get: Get::Of(se) });
    }
    cols
}

/// A cell of the fit table.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    Text(String),
    Number(f64),
    /// A figure that may be undefined (a standard error): an empty CSV cell.
    Maybe(Option<f64>),
    Count(u64),
    Flag(bool),
}

impl std::fmt::Display for Cell {
    /// The cell as `table.csv` writes it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Cell::Text(s) => f.write_str(s),
            Cell::Number(v) | Cell::Maybe(Some(v)) => write!(f, "{v}"),
            Cell::Maybe(None) => Ok(()),
            Cell::Count(n) => write!(f, "{n}"),
            Cell::Flag(b) => write!(f, "{b}"),
        }
    }
}

/// What a column of the fit table holds (a front end's type for it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellKind {
    Text,
    /// Numbers, some possibly undefined.
    Number,
    Count,
    Flag,
}

/// How a column reads a group's result.
#[derive(Clone, Copy, Debug)]
enum Get {
    Of(fn(&GroupOut) -> Cell),
    Value(Param),
    Se(Param),
}

/// A column of the fit table (`table.csv`, and every front end's fit table).
#[derive(Clone, Debug)]
pub struct TableColumn {
    pub name: String,
    pub kind: CellKind,
    get: Get,
}

impl TableColumn {
    /// This column's cell of a group's row.
    pub fn cell(&self, o: &GroupOut) -> Cell {
        match self.get {
            Get::Of(f) => f(o),
            Get::Value(q) => Cell::Number(q.get(&o.params)),
            Get::Se(q) => Cell::Maybe(o.se.get(q.name()).copied().flatten()),
        }
    }
}

/// The columns of the fit table, in order: every parameter of the leading [`COLUMNS`],
/// the fit's figures, an SE column per free parameter, then each free parameter that is
/// not among the leading columns (MODEL.md §9.5). The one description `table.csv` and
/// the other front ends' tables are built from.
pub fn table_columns(free: &[Param]) -> Vec<TableColumn> {
    type Of = fn(&GroupOut) -> Cell;
    let fixed: [(&str, CellKind, Of); 18] = [
        ("group", CellKind::Text, |o| Cell::Text(o.group.clone())),
        ("frequency", CellKind::Number, |o| Cell::Number(o.frequency)),
        ("p0", CellKind::Number, |o| Cell::Number(o.params.muscle.p0)),
        ("l0", CellKind::Number, |o| Cell::Number(o.params.muscle.l0)),
        ("vmax", CellKind::Number, |o| Cell::Number(o.params.muscle.vmax)),
        ("g", CellKind::Number, |o| Cell::Number(o.params.muscle.g)),
        ("s_l", CellKind::Number, |o| Cell::Number(o.params.muscle.s_l)),
        ("s_h", CellKind::Number, |o| Cell::Number(o.params.muscle.s_h)),
        ("x0", CellKind::Number, |o| Cell::Number(o.params.muscle.x0)),
        ("tau1", CellKind::Number, |o| Cell::Number(o.params.activation.tau1)),
        ("tau2", CellKind::Number, |o| Cell::Number(o.params.activation.tau2)),
        ("k", CellKind::Number, |o| Cell::Number(o.params.activation.k)),
        ("n", CellKind::Number, |o| Cell::Number(o.params.activation.n)),
        ("rmse", CellKind::Number, |o| Cell::Number(o.rmse)),
        ("r2", CellKind::Number, |o| Cell::Number(o.r2)),
        ("cost", CellKind::Number, |o| Cell::Number(o.cost)),
        ("evaluations", CellKind::Count, |o| Cell::Count(o.evaluations)),
        ("converged", CellKind::Flag, |o| Cell::Flag(o.converged)),
    ];
    let mut cols: Vec<TableColumn> =
        fixed.into_iter().map(|(name, kind, f)| TableColumn { name: name.to_owned(), kind, get: Get::Of(f) }).collect();
    debug_assert!(cols.iter().zip(COLUMNS).all(|(c, n)| c.name == n));
    for &q in free {
        cols.push(TableColumn { name: format!("{}_se", q.name()), kind: CellKind::Number, get: Get::Se(q) });
    }
    for &q in free.iter().filter(|q| !COLUMNS.contains(&q.name())) {
        cols.push(TableColumn { name: q.name().to_owned(), kind: CellKind::Number, get: Get::Value(q) });
    }
    cols
}

/// `table.csv`: the columns of [`table_columns`], a row per group.
fn csv_table(outputs: &[GroupOut], free: &[Param]) -> String {
    let cols = table_columns_of(outputs, free);
    let mut csv = Table::header(cols.iter().map(|c| c.name.as_str()));
    for o in outputs {
        csv.push(cols.iter().map(|c| c.cell(o).to_string()));
    }
    csv.finish()
}

/// `table.md`: L&W Table 1's columns (τ1, τ2, K, n with their SEs), then any other free
/// parameter, then the fit's figures.
fn md_table(outputs: &[GroupOut], free: &[Param]) -> String {
    let shown = [Param::Tau1, Param::Tau2, Param::K, Param::N];
    let more: Vec<Param> = free.iter().copied().filter(|q| !shown.contains(q)).collect();
    let mut md = String::from("| group | f (Hz) | τ1 (s) | τ2 (s) | K | n |");
    let mut rule = String::from("|---|---|---|---|---|---|");
    for q in &more {
        let unit = q.info().unit;
        let _ = if unit.is_empty() { write!(md, " {} |", q.name()) } else { write!(md, " {} ({unit}) |", q.name()) };
        rule.push_str("---|");
    }
    md.push_str(" RMSE (P0) | R² | cost | evals | converged |\n");
    md.push_str(&rule);
    md.push_str("---|---|---|---|---|\n");
    for o in outputs {
        let (p, a) = (&o.params, &o.params.activation);
        let cell = |q: Param, v: f64| match o.se.get(q.name()).copied().flatten() {
            Some(s) if s >= 1e-4 => format!("{v:.4} ± {s:.4}"),
            Some(s) => format!("{v:.6} ± {s:.1e}"),
            None if o.values.contains_key(q.name()) => format!("{v:.4} ± ?"),
            None => format!("{v:.4} (fixed)"),
        };
        let _ = write!(
            md,
            "| {} | {} | {} | {} | {} | {} |",
            o.group,
            o.frequency,
            cell(Param::Tau1, a.tau1),
            cell(Param::Tau2, a.tau2),
            cell(Param::K, a.k),
            cell(Param::N, a.n)
        );
        for &q in &more {
            let _ = write!(md, " {} |", cell(q, q.get(p)));
        }
        let r2 = if o.r2 < 0.0 { format!("{:.4} ⚠", o.r2) } else { format!("{:.4}", o.r2) };
        let _ = writeln!(md, " {:.4} | {r2} | {} | {} | {} |", o.rmse, readable(o.cost), o.evaluations, o.converged);
    }
    if outputs.iter().any(|o| o.r2 < 0.0) {
        md.push_str("\n⚠ R² < 0: the fitted model predicts the measured force worse than the force's mean does\n");
    }
    md
}

/// What a negative R² means, for a warning: the fit is worse than no model at all.
pub fn negative_r2(r2: f64) -> String {
    format!(
        "R² {r2:.4} is negative: the model predicts the measured force worse than the force's mean does (check the \
         trial's units, offsets and smoothing)"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The messages are the ones the `format!` calls built before the errors were typed,
    /// and only a failed solve is not the input's fault.
    #[test]
    fn messages_and_kinds() {
        let path = || PathBuf::from("fit.toml");
        let solve = SensError::Solve { name: "k".into(), value: 0.2, msg: "step size".into() };
        let cases = [
            (
                PlanError::Key {
                    path: path(),
                    key: "fit.starts".into(),
                    value: "0".into(),
                    rule: "must be in 1..=1000".into(),
                },
                "fit.toml: fit.starts = 0: must be in 1..=1000",
                true,
            ),
            (
                PlanError::Rule { path: path(), message: "no [[trial]] tables".into() },
                "fit.toml: no [[trial]] tables",
                true,
            ),
            (
                PlanError::Table {
                    path: path(),
                    kind: "trial".into(),
                    index: 2,
                    message: "frequency must be > 0".into(),
                },
                "fit.toml: trial 2: frequency must be > 0",
                true,
            ),
            (
                PlanError::Parse { path: path(), message: "line 3, column 1: unknown key".into(), hint: "" },
                "fit.toml: line 3, column 1: unknown key",
                true,
            ),
            (
                PlanError::Fit { group: "5".into(), source: FitError::NoFreeParameters },
                "group 5: nothing to fit: no free parameters",
                true,
            ),
            (
                PlanError::TrialFit { trial: "a".into(), source: FitError::NoTrials },
                "trial a: nothing to fit: no trials",
                true,
            ),
            (
                PlanError::Sens { group: "5".into(), source: solve },
                "group 5: the forward model could not be solved with k = 0.2: step size",
                false,
            ),
            (
                PlanError::Sens { group: "5".into(), source: SensError::Polish { problem: "singular" } },
                "group 5: polish: singular",
                true,
            ),
            (
                PlanError::NotFinite { path: path(), group: "5".into(), what: "rmse".into(), value: f64::NAN },
                "fit.toml: group 5: the result rmse is not finite (NaN); the model could not be solved on every trial",
                true,
            ),
        ];
        for (e, text, input) in cases {
            assert_eq!(e.to_string(), text);
            assert_eq!(e.is_input(), input, "{text}");
        }
    }
}
