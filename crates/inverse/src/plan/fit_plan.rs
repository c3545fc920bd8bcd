//! A checked fit file with its trials read, and its stages run in order.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::fit::{self, FitOptions, Loss, ModelParams, Param, Trial, TrialExtra};

use super::checks::*;
use super::error::{PlanError, Result};
use super::run::*;
use hillfit_config::fit::*;

/// A checked fit file with its trials read: everything [`FitPlan::run`] needs.
#[derive(Debug)]
pub struct FitPlan {
    /// The fit file, for messages (`fit.json`'s `config`).
    pub path: PathBuf,
    pub loss: Loss,
    pub base: ModelParams,
    /// Stages in order.
    pub stages: Vec<Stage>,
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
        self.stages.last().map_or(&[], |s| &s.free)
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
        self.stages.iter().map(|s| s.groups.as_ref().map_or(self.groups.len(), Vec::len)).sum()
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
        for (si, Stage { free, groups: chosen, mode }) in self.stages.iter().enumerate() {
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
            let values = o.values.iter().map(|(q, v)| (q.name(), *v));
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
                let mut names: Vec<Param> = Vec::new();
                for v in o.trial_values.values() {
                    for (q, _) in v.iter() {
                        if !names.contains(&q) {
                            names.push(q);
                        }
                    }
                }
                let (mut from_own, mut from_mean) = (false, false);
                for q in names {
                    if let Some((_, v)) = own.iter().find(|(r, _)| *r == q) {
                        q.set(&mut p, *v);
                        from_own = true;
                    } else if o.trials.iter().all(|t| o.trial_values.get(t).is_some_and(|m| m.contains(q))) {
                        let vals: Vec<f64> =
                            o.trial_values.values().filter_map(|m| m.get(q)).map(|v| v.value).collect();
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
