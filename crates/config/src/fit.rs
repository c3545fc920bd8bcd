//! FIT.toml's schema: the model's sections, `[fit]`, `[[fit.stage]]`, `[[trial]]` and
//! `[[predict]]` tables and how a trial's data is given.

use std::collections::BTreeMap;
use std::path::PathBuf;

use hillfit_data::DataOptions;
use serde::{Deserialize, Serialize};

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
    /// Cycle frequency of a work loop, Hz. Absent for a record without cycles (an
    /// isometric or isovelocity trial, MODEL.md §12), which then names its `group`.
    pub frequency: Option<f64>,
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
