//! `hillfit fit FIT.toml`: fit activation constants (or any named parameters) to
//! measured force traces, one parameter set per group (by default a cycle frequency).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{Context, Result};
use hillfit_data::read_trace;
use hillfit_data::workloop;
use hillfit_inverse::fit::{self, FitOptions, FitResult, Loss, ModelParams, Param, Trial};
use hillfit_model::params::{Activation, DataOptions, Energetics, Muscle, SolverOptions};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{Global, bad_input};
use hillfit_data::outdir::Staging;
use hillfit_plot::{self as plot, Chart, Series, Style};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The fit file (TOML): `[muscle]`, `[activation]` (starting values), `[fit]`, `[[trial]]`.
    config: PathBuf,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FitFile {
    #[serde(default)]
    muscle: Muscle,
    #[serde(default)]
    activation: Activation,
    #[serde(default)]
    energetics: Energetics,
    #[serde(default)]
    solver: SolverOptions,
    #[serde(default)]
    fit: FitTable,
    #[serde(default)]
    trial: Vec<TrialTable>,
    /// Trials not fitted but predicted with a fitted group's parameters.
    #[serde(default)]
    predict: Vec<TrialTable>,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
enum Mode {
    /// One parameter set per group over all its trials.
    #[default]
    Joint,
    /// L&W: fit each trial, average per group.
    PerTrialAverage,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct FitTable {
    free: Vec<String>,
    loss: String,
    mode: Mode,
    starts: usize,
    seed: u64,
    max_iters: u64,
    /// Half-width of the random start perturbation in log units.
    spread: f64,
    /// Per-group starting values: `[fit.start."1.25"] k = 0.2`.
    start: BTreeMap<String, BTreeMap<String, f64>>,
    /// Successive stages; each fixes what the previous stages fitted.
    stage: Vec<StageTable>,
}

impl Default for FitTable {
    fn default() -> Self {
        Self {
            free: vec!["tau1".into(), "tau2".into(), "k".into(), "n".into()],
            loss: "sse".into(),
            mode: Mode::Joint,
            starts: 4,
            seed: 1,
            max_iters: 4000,
            spread: 0.3,
            start: BTreeMap::new(),
            stage: Vec::new(),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct StageTable {
    free: Vec<String>,
    /// Groups this stage fits (default: all).
    groups: Option<Vec<String>>,
    mode: Option<Mode>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TrialTable {
    /// A path, or a `[trial.data]` table with `path` and the units of INTERFACE.md.
    data: DataSpec,
    frequency: f64,
    /// The group it belongs to (`[[trial]]`) or whose parameters predict it
    /// (`[[predict]]`); default: the frequency.
    group: Option<String>,
    name: Option<String>,
    /// Low-pass the measured length before it drives the model: Butterworth order 2,
    /// zero phase, cutoff as a fraction of the Nyquist frequency (workloopR uses 0.05).
    /// Position transducers are noisy and the model differentiates length.
    smooth_length: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum DataSpec {
    Path(PathBuf),
    Table(DataTable),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DataTable {
    path: PathBuf,
    length_unit: Option<hillfit_model::params::LengthUnit>,
    force_unit: Option<hillfit_model::params::ForceUnit>,
    gear_ratio: Option<f64>,
    #[serde(default)]
    force_offset: hillfit_model::params::Offset,
    #[serde(default)]
    length_offset: hillfit_model::params::Offset,
    train_gap: Option<f64>,
}

impl DataSpec {
    fn split(&self) -> (PathBuf, DataOptions) {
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
struct GroupOut {
    group: String,
    frequency: f64,
    stage: usize,
    mode: Mode,
    trials: Vec<String>,
    values: BTreeMap<String, f64>,
    se: BTreeMap<String, Option<f64>>,
    corr_k_n: Option<f64>,
    cost: f64,
    rmse: f64,
    r2: f64,
    evaluations: u64,
    converged: bool,
    /// Parameters that ended on a search bound (the fit is then not an interior optimum).
    at_bounds: Vec<String>,
    #[serde(skip)]
    params: ModelParams,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    per_trial: Vec<FitResult>,
    #[serde(skip_serializing_if = "Option::is_none")]
    joint: Option<FitResult>,
}

/// Most starts of a fit (`fit.starts`) and Nelder–Mead iterations per start
/// (`fit.max_iters`): larger values are typing errors, not fits.
pub const MAX_STARTS: usize = 1000;
pub const MAX_ITERS: u64 = 10_000_000;

fn parse_file(path: &Path) -> Result<FitFile> {
    let text = crate::input::read_text(path)?;
    let file: FitFile =
        toml::from_str(&text).map_err(|e| bad_input(format!("{}: {}", path.display(), e.to_string().trim())))?;
    let at = |e: hillfit_model::ConfigError| bad_input(format!("{}: {e}", path.display()));
    file.muscle.validate().map_err(at)?;
    file.activation.validate().map_err(at)?;
    file.solver.validate().map_err(at)?;
    if file.trial.is_empty() {
        return Err(bad_input(format!("{}: no [[trial]] tables", path.display())));
    }
    let f = &file.fit;
    let at = |key: &str, v: String, rule: &str| bad_input(format!("{}: fit.{key} = {v}: {rule}", path.display()));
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

fn params_of(names: &[String], path: &Path) -> Result<Vec<Param>> {
    if names.is_empty() {
        return Err(bad_input(format!("{}: fit.free is empty", path.display())));
    }
    names.iter().map(|n| Param::parse(n).map_err(|e| bad_input(format!("{}: fit.free: {e}", path.display())))).collect()
}

impl Args {
    /// The arguments of `hillfit fit CONFIG`.
    pub fn for_config(config: PathBuf) -> Self {
        Self { config }
    }
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let path = &args.config;
    let file = parse_file(path)?;
    let loss = match file.fit.loss.as_str() {
        "sse" => Loss::Sse,
        "sae" => Loss::Sae,
        other => {
            return Err(bad_input(format!("{}: fit.loss = {other:?}: must be \"sse\" or \"sae\"", path.display())));
        }
    };
    let stages: Vec<StageTable> = if file.fit.stage.is_empty() {
        vec![StageTable { free: file.fit.free.clone(), groups: None, mode: Some(file.fit.mode) }]
    } else {
        file.fit.stage.clone()
    };
    let stage_params: Vec<Vec<Param>> = stages.iter().map(|s| params_of(&s.free, path)).collect::<Result<_>>()?;
    let base = ModelParams {
        muscle: file.muscle.clone(),
        activation: file.activation.clone(),
        energetics: file.energetics.clone(),
        solver: file.solver.clone(),
    };
    // Read every trial (paths relative to FIT.toml).
    let trials: Vec<Trial> =
        file.trial.iter().enumerate().map(|(i, t)| read_trial(path, "trial", i, t, &base)).collect::<Result<_>>()?;
    let predicted: Vec<Trial> = file
        .predict
        .iter()
        .enumerate()
        .map(|(i, t)| read_trial(path, "predict", i, t, &base))
        .collect::<Result<_>>()?;
    let mut inputs = vec![path.clone()];
    for list in [&file.trial, &file.predict] {
        inputs.extend(list.iter().map(|t| path.parent().unwrap_or(Path::new(".")).join(t.data.split().0)));
    }
    let stage_dir = Staging::new(&global.out_dir("fit"), global.force, &inputs)?;
    let mut groups: Vec<String> = Vec::new();
    for t in &trials {
        if !groups.contains(&t.group) {
            groups.push(t.group.clone());
        }
    }
    for g in file.fit.start.keys() {
        if !groups.contains(g) {
            return Err(bad_input(format!(
                "{}: fit.start.{g:?} names no group (groups: {})",
                path.display(),
                groups.join(", ")
            )));
        }
    }

    let pb = if global.quiet { ProgressBar::hidden() } else { ProgressBar::new_spinner() };
    pb.set_style(
        ProgressStyle::with_template("{spinner} fitting: {pos} evaluations, {msg} [{elapsed}]")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    let best = Mutex::new(f64::INFINITY);
    let progress = |c: f64| {
        pb.inc(1);
        if let Ok(mut b) = best.lock()
            && c < *b
        {
            *b = c;
            pb.set_message(format!("best cost {c:.6e}"));
        }
    };

    // Stage by stage; each group's parameters carry into later stages.
    let mut current: BTreeMap<String, ModelParams> = groups
        .iter()
        .map(|g| {
            let mut p = base.clone();
            if let Some(start) = file.fit.start.get(g) {
                for (k, v) in start {
                    match Param::parse(k) {
                        Ok(q) => q.set(&mut p, *v),
                        Err(e) => return Err(bad_input(format!("{}: fit.start.{g:?}: {e}", path.display()))),
                    }
                }
                // Starting values obey the same ranges as a config's.
                let checked = p.muscle.validate().and_then(|()| p.activation.validate());
                if let Err(e) = checked {
                    return Err(bad_input(format!("{}: fit.start.{g:?}: {e}", path.display())));
                }
            }
            Ok((g.clone(), p))
        })
        .collect::<Result<_>>()?;
    let mut outputs: Vec<GroupOut> = Vec::new();
    for (si, (stage, free)) in stages.iter().zip(&stage_params).enumerate() {
        let chosen: Vec<String> = match &stage.groups {
            Some(gs) => {
                for g in gs {
                    if !groups.contains(g) {
                        return Err(bad_input(format!("{}: stage {}: unknown group {g:?}", path.display(), si + 1)));
                    }
                }
                gs.clone()
            }
            None => groups.clone(),
        };
        let mode = stage.mode.unwrap_or(file.fit.mode);
        let opts = FitOptions {
            free: free.clone(),
            loss,
            starts: file.fit.starts,
            seed: file.fit.seed,
            max_iters: file.fit.max_iters,
            spread: file.fit.spread,
        };
        let results: Vec<Result<GroupOut>> = chosen
            .par_iter()
            .map(|g| {
                let start = &current[g];
                let members: Vec<&Trial> = trials.iter().filter(|t| &t.group == g).collect();
                fit_group(g, si, mode, start, &opts, &members, &progress)
            })
            .collect();
        let results: Vec<GroupOut> = results.into_iter().collect::<Result<_>>()?;
        // Carry: a stage that fitted one group hands its values to every group.
        if results.len() == 1 && groups.len() > 1 {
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
        outputs.retain(|o| !results.iter().any(|r| r.group == o.group));
        outputs.extend(results);
    }
    pb.finish_and_clear();
    outputs.sort_by_key(|o| groups.iter().position(|g| *g == o.group));

    for o in &outputs {
        let mut vals: Vec<(String, f64)> = vec![("rmse".into(), o.rmse), ("r2".into(), o.r2), ("cost".into(), o.cost)];
        vals.extend(o.values.iter().map(|(k, v)| (k.clone(), *v)));
        let vals: Vec<(&str, f64)> = vals.iter().map(|(k, v)| (k.as_str(), *v)).collect();
        crate::input::finite(&format!("{}: group {}", path.display(), o.group), &vals)?;
    }
    let last_free = stage_params.last().cloned().unwrap_or_default();
    write_tables(&stage_dir, &outputs, &last_free)?;
    for t in &trials {
        let p = outputs.iter().find(|o| o.group == t.group).map_or(&base, |o| &o.params);
        plot_trial(&stage_dir, t, p, "trial", "fitted model")?;
    }
    let mut predictions = Vec::new();
    for t in &predicted {
        let Some(o) = outputs.iter().find(|o| o.group == t.group) else {
            return Err(bad_input(format!("{}: predict {:?}: no fitted group {:?}", path.display(), t.name, t.group)));
        };
        let (rmse, r2, _) = fit::goodness(&o.params, &[t]);
        predictions.push(Prediction { trial: t.name.clone(), group: t.group.clone(), rmse, r2 });
        plot_trial(&stage_dir, t, &o.params, "predict", "predicted by the fit")?;
    }
    if !predictions.is_empty() {
        let mut csv = String::from("trial,group,rmse,r2\n");
        for p in &predictions {
            writeln!(csv, "{},{},{},{}", p.trial, p.group, p.rmse, p.r2)?;
        }
        fs::write(stage_dir.path("predictions.csv"), csv).context("writing predictions.csv")?;
    }
    let json = serde_json::json!({
        "config": path.display().to_string(),
        "loss": loss,
        "groups": outputs,
        "predictions": predictions,
    });
    fs::write(stage_dir.path("fit.json"), serde_json::to_string_pretty(&json)? + "\n").context("writing fit.json")?;
    let out = stage_dir.commit()?;
    if global.nested {
        return Ok(());
    }
    say!("{}", fs::read_to_string(out.join("table.md")).unwrap_or_default().trim_end_matches('\n'))?;
    for o in outputs.iter().filter(|o| !o.at_bounds.is_empty()) {
        say!("warning: group {}: {} ended on a search bound", o.group, o.at_bounds.join(", "))?;
    }
    for p in &predictions {
        say!("predicted {} with group {}: RMSE {:.4} P0, R² {:.4}", p.trial, p.group, p.rmse, p.r2)?;
    }
    say!("wrote {}/table.csv, table.md, fit.json and one plot per trial", out.display())?;
    Ok(())
}

fn read_trial(path: &Path, kind: &str, i: usize, t: &TrialTable, base: &ModelParams) -> Result<Trial> {
    let at = |msg: String| bad_input(format!("{}: {kind} {}: {msg}", path.display(), i + 1));
    if !(t.frequency > 0.0 && t.frequency.is_finite()) {
        return Err(at("frequency must be > 0".into()));
    }
    let (rel, opts) = t.data.split();
    let p = path.parent().unwrap_or(Path::new(".")).join(rel);
    opts.validate().map_err(|e| at(e.to_string()))?;
    let tr = read_trace(&p).map_err(|e| bad_input(e.to_string()))?;
    let mut m = tr.normalise(&opts, &base.muscle, base.activation.gate_width).map_err(|e| bad_input(e.to_string()))?;
    if let Some(w) = t.smooth_length {
        if !(w > 0.0 && w < 1.0) {
            return Err(at(format!("smooth_length = {w}: must be in (0, 1)")));
        }
        m.length_l0 = workloop::filtfilt(&workloop::butter2(w), &m.length_l0);
    }
    let name = t
        .name
        .clone()
        .unwrap_or_else(|| p.file_stem().map_or(format!("{kind}{}", i + 1), |s| s.to_string_lossy().into_owned()));
    let group = t.group.clone().unwrap_or_else(|| format!("{}", t.frequency));
    Trial::new(&name, &group, t.frequency, &m).map_err(|e| bad_input(e.to_string()))
}

/// How well fitted parameters predict a trial that was not fitted.
#[derive(Serialize)]
struct Prediction {
    trial: String,
    group: String,
    rmse: f64,
    r2: f64,
}

/// Fit one group in the given mode.
fn fit_group(
    group: &str,
    stage: usize,
    mode: Mode,
    start: &ModelParams,
    opts: &FitOptions,
    members: &[&Trial],
    progress: &(dyn Fn(f64) + Sync),
) -> Result<GroupOut> {
    let trials: Vec<String> = members.iter().map(|t| t.name.clone()).collect();
    let frequency = members.first().map_or(f64::NAN, |t| t.frequency);
    let (r, per_trial) = match mode {
        Mode::Joint => {
            let r = fit::fit(start, opts, members, progress).map_err(|e| bad_input(format!("group {group}: {e}")))?;
            (r, Vec::new())
        }
        Mode::PerTrialAverage => {
            let fits: Vec<FitResult> = members
                .iter()
                .map(|t| {
                    fit::fit(start, opts, &[*t], progress).map_err(|e| bad_input(format!("trial {}: {e}", t.name)))
                })
                .collect::<Result<_>>()?;
            (average(start, opts, members, &fits), fits)
        }
    };
    let name = |q: &Param| q.name().to_owned();
    Ok(GroupOut {
        group: group.to_owned(),
        frequency,
        stage: stage + 1,
        mode,
        trials,
        values: opts.free.iter().map(name).zip(r.values.iter().copied()).collect(),
        se: opts.free.iter().map(name).zip(r.se.iter().copied()).collect(),
        corr_k_n: r.corr_k_n,
        cost: r.cost,
        rmse: r.rmse,
        r2: r.r2,
        evaluations: r.evaluations,
        converged: r.converged,
        at_bounds: r.at_bounds.iter().map(name).collect(),
        params: start.with(&opts.free, &r.values),
        joint: (mode == Mode::Joint).then(|| r.clone()),
        per_trial,
    })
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
        cost,
        rmse,
        r2,
        evaluations: fits.iter().map(|f| f.evaluations).sum(),
        converged: fits.iter().all(|f| f.converged),
        at_bounds,
        starts: Vec::new(),
    }
}

const COLUMNS: [&str; 13] =
    ["group", "frequency", "p0", "l0", "vmax", "g", "s_l", "s_h", "x0", "tau1", "tau2", "k", "n"];

fn write_tables(stage: &Staging, outputs: &[GroupOut], free: &[Param]) -> Result<()> {
    let mut csv = COLUMNS.join(",");
    csv.push_str(",rmse,r2,cost,evaluations,converged");
    for q in free {
        write!(csv, ",{}_se", q.name())?;
    }
    csv.push('\n');
    let mut md =
        String::from("| group | f (Hz) | τ1 (s) | τ2 (s) | K | n | RMSE (P0) | R² | cost | evals | converged |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for o in outputs {
        let p = &o.params;
        let (m, a) = (&p.muscle, &p.activation);
        write!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            o.group,
            o.frequency,
            m.p0,
            m.l0,
            m.vmax,
            m.g,
            m.s_l,
            m.s_h,
            m.x0,
            a.tau1,
            a.tau2,
            a.k,
            a.n,
            o.rmse,
            o.r2,
            o.cost,
            o.evaluations,
            o.converged
        )?;
        for q in free {
            match o.se.get(q.name()).copied().flatten() {
                Some(s) => write!(csv, ",{s}")?,
                None => csv.push(','),
            }
        }
        csv.push('\n');
        let cell = |q: Param, v: f64| match o.se.get(q.name()).copied().flatten() {
            Some(s) if s >= 1e-4 => format!("{v:.4} ± {s:.4}"),
            Some(s) => format!("{v:.6} ± {s:.1e}"),
            None if o.values.contains_key(q.name()) => format!("{v:.4} ± ?"),
            None => format!("{v:.4} (fixed)"),
        };
        writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {:.4} | {:.4} | {:.4e} | {} | {} |",
            o.group,
            o.frequency,
            cell(Param::Tau1, a.tau1),
            cell(Param::Tau2, a.tau2),
            cell(Param::K, a.k),
            cell(Param::N, a.n),
            o.rmse,
            o.r2,
            o.cost,
            o.evaluations,
            o.converged
        )?;
    }
    fs::write(stage.path("table.csv"), csv).context("writing table.csv")?;
    fs::write(stage.path("table.md"), md).context("writing table.md")?;
    Ok(())
}

fn plot_trial(stage: &Staging, t: &Trial, p: &ModelParams, kind: &str, label: &str) -> Result<()> {
    let model = fit::model_force(p, t).unwrap_or_default();
    let safe: String =
        t.name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '.' || c == '-' { c } else { '_' }).collect();
    plot::write(
        &stage.path(&format!("{kind}_{safe}")),
        &Chart {
            title: format!("{} (group {}): measured and fitted force", t.name, t.group),
            x_label: "Time (s)".into(),
            y_label: "Force (P0)".into(),
            series: vec![
                Series {
                    name: "measured".into(),
                    points: t.time_s.iter().copied().zip(t.force_p0.iter().copied()).collect(),
                    style: Style::Line,
                    color: plot::PALETTE[0],
                },
                Series {
                    name: label.into(),
                    points: t.time_s.iter().copied().zip(model).collect(),
                    style: Style::Line,
                    color: plot::PALETTE[1],
                },
            ],
        },
    )
    .map_err(Into::into)
}
