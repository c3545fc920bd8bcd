//! The checks of a parsed FIT.toml (stages, names, what is used, the extras of
//! rundown and per-trial parameters), the starting values of each group, and a trial
//! read from its data file.

use std::collections::BTreeMap;
use std::path::Path;

use hillfit_data::{read_trace, workloop};

use super::error::{PlanError, Result, rule};
use crate::fit::{Loss, ModelParams, Param, Trial, TrialExtra};
use hillfit_config::fit::*;

/// A stage: its free parameters, the groups it fits (`None`: all) and the mode.
#[derive(Clone, Debug, PartialEq)]
pub struct Stage {
    /// The parameters this stage fits.
    pub free: Vec<Param>,
    /// The groups it fits (`None`: every group).
    pub groups: Option<Vec<String>>,
    /// One parameter set per group, or L&W's per-trial average.
    pub mode: Mode,
}

/// The loss and the stages of `[fit]`, with the profiled parameters free in the last
/// stage and polish or profiles only on least squares.
pub(crate) fn stages_of(
    fit: &FitTable,
    path: &Path,
    model: hillfit_model::params::GateModel,
) -> Result<(Loss, Vec<Stage>)> {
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
        stages.push(Stage {
            free: params_of(&s.free, path, &key)?,
            groups: s.groups.clone(),
            mode: s.mode.unwrap_or(fit.mode),
        });
    }
    let last: &[Param] = stages.last().map_or(&[], |s: &Stage| &s.free);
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
pub(crate) fn check_names(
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
    for (si, Stage { groups: chosen, .. }) in stages.iter().enumerate() {
        if let Some(g) = chosen.iter().flatten().find(|g| !groups.contains(g)) {
            return Err(rule(path, format!("stage {}: unknown group {g:?}", si + 1)));
        }
    }
    if stages.iter().any(|s| s.free.contains(&Param::P0)) {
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
pub(crate) fn unique_names(path: &Path, lists: [(&[TrialTable], &[Trial]); 2]) -> Result<()> {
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
pub(crate) fn check_used(
    path: &Path,
    fit: &FitTable,
    stages: &[Stage],
    starts: &BTreeMap<String, ModelParams>,
) -> Result<()> {
    use hillfit_model::registry::{unused_by_model, unused_message};
    // What earlier stages fitted has moved from its start by the time a later one runs.
    let mut so_far: Vec<Param> = Vec::new();
    for (si, Stage { free, groups: chosen, .. }) in stages.iter().enumerate() {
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
pub(crate) fn twitch_starts(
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
            let s = crate::twitch::start_from_twitch(p, t).map_err(|e| at(e.to_string()))?;
            (p.activation.tau1, p.activation.tau2) = (s.tau1, s.tau2);
            twitch_starts.push((g.clone(), s));
        }
    }
    Ok(twitch_starts)
}

/// The fit's extras (MODEL.md §11.4–11.5): per fitted trial its rundown hours and
/// per-trial parameters, per predicted trial its rundown hours and `[predict.values]`;
/// every rule of `rundown`, `mtimes`, `per_trial`, `own` and `values` checked by name.
pub(crate) type Extras = (Vec<TrialExtra>, Vec<TrialExtra>, Vec<Vec<(Param, f64)>>);

pub(crate) fn extras_of(
    path: &Path,
    file: &FitFile,
    stages: &[Stage],
    (trials, predicted): (&[Trial], &[Trial]),
    starts: &BTreeMap<String, ModelParams>,
) -> Result<Extras> {
    let fit = &file.fit;
    let at = |msg: String| rule(path, msg);
    let shared: Vec<Param> = stages.iter().flat_map(|s| s.free.iter().copied()).collect();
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
    if (fit.rundown || !per_trial.is_empty() || any_own) && stages.iter().any(|s| s.mode == Mode::PerTrialAverage) {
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

pub(crate) fn parse_file(path: &Path, text: &str) -> Result<FitFile> {
    let file: FitFile = hillfit_data::toml_file::parse(text).map_err(|e| {
        let msg = e.message;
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
pub(crate) fn params_of(names: &[String], path: &Path, key: &str) -> Result<Vec<Param>> {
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

pub(crate) fn params_of_opt(names: &[String], path: &Path, key: &str) -> Result<Vec<Param>> {
    if names.is_empty() { Ok(vec![]) } else { params_of(names, path, key) }
}

/// The first item of `items` that appears again later.
pub(crate) fn twice<T: PartialEq>(items: &[T]) -> Option<&T> {
    items.iter().enumerate().find(|(i, x)| items[i + 1..].contains(x)).map(|(_, x)| x)
}

/// A group's starting parameters: the base with `[fit.start."GROUP"]` set, checked
/// against the same ranges as a config's.
pub(crate) fn start_of(
    path: &Path,
    g: &str,
    base: &ModelParams,
    start: Option<&BTreeMap<String, f64>>,
) -> Result<ModelParams> {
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
pub(crate) fn read_trial(
    path: &Path,
    kind: &str,
    i: usize,
    t: &TrialTable,
    base: &ModelParams,
) -> Result<(Trial, Vec<String>)> {
    let at = |message: String| PlanError::Table { path: path.to_owned(), kind: kind.to_owned(), index: i + 1, message };
    if let Some(f) = t.frequency
        && !(f > 0.0 && f.is_finite())
    {
        return Err(at("frequency must be > 0".into()));
    }
    if t.frequency.is_none() && t.group.is_none() {
        return Err(at("a trial without `frequency` (an isometric or isovelocity record, MODEL.md §12) needs \
                       an explicit `group`"
            .into()));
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
    if t.smooth_length.is_none()
        && let Some(q) = hillfit_data::quantisation(&tr.length)
    {
        // The spline of a staircase has a velocity that swings at every step, and the
        // model follows V_MTU: a fit took 15× as long on a length rounded to 1e-5 mm.
        tr.notes.push(format!(
            "{}: the length is quantised (steps of {q:.3e} in the file's units): its spline's velocity swings at \
             every step, which the solver must follow (slow fits); set smooth_length = 0.05 in this trial's table \
             (or record length at a finer resolution)",
            p.display()
        ));
    }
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
    // Without a frequency the trial has no cycles (NaN: `is_work_loop` is false).
    let frequency = t.frequency.unwrap_or(f64::NAN);
    let group = t.group.clone().unwrap_or_else(|| format!("{frequency}"));
    let mut trial = Trial::new(&name, &group, frequency, &m)?;
    trial.p0_ref = physical.then_some(base.muscle.p0);
    Ok((trial, tr.notes))
}
