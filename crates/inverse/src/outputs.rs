//! The text outputs of a fit and a design (CSV tables and a FIT.toml skeleton), built
//! from the libraries' results so that the `hillfit` commands and scripts write the same
//! files. Empty cells stand for `None` or a non-finite value.

use std::fmt::Write as _;
use std::time::Instant;

use hillfit_data::csvout::Table;

use crate::design::{self, Candidate, DesignError, DesignPlan, Kind, Selection, Step, VerifyRow};
use crate::plan::{GroupOut, Prediction};
use crate::sensitivity::SensOptions;

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| format!("{x}"))
}

fn num(v: f64) -> String {
    if v.is_finite() { format!("{v}") } else { String::new() }
}

/// `profile.csv` (the profile-likelihood 95 % interval beside the Gauss–Newton ±1.96 SE
/// interval, per group and parameter) and `polish.csv` of `[fit] profile` and `[fit]
/// polish`; `None` for each not asked for.
pub fn refinements(outputs: &[GroupOut]) -> (Option<String>, Option<String>) {
    let mut prof = Table::header([
        "group",
        "parameter",
        "value",
        "gn_se",
        "gn_lower",
        "gn_upper",
        "profile_lower",
        "profile_upper",
        "threshold",
        "rule",
    ]);
    let mut pol =
        Table::header(["group", "start_cost", "cost", "iterations", "solves", "converged", "nelder_mead_evaluations"]);
    let (mut any_prof, mut any_pol) = (false, false);
    for o in outputs {
        if let Some(p) = &o.refinement.polish {
            any_pol = true;
            pol.push([
                o.group.clone(),
                p.start_cost.to_string(),
                p.cost.to_string(),
                p.iterations.to_string(),
                p.solves.to_string(),
                p.converged.to_string(),
                o.evaluations.to_string(),
            ]);
        }
        for pr in &o.refinement.profile {
            any_prof = true;
            let v = o.values.get_named(&pr.parameter).copied().unwrap_or(f64::NAN);
            let se = o.se.get_named(&pr.parameter).copied().flatten();
            prof.push([
                o.group.clone(),
                pr.parameter.clone(),
                v.to_string(),
                opt(se),
                opt(se.map(|s| v - 1.96 * s)),
                opt(se.map(|s| v + 1.96 * s)),
                opt(pr.lower),
                opt(pr.upper),
                pr.threshold.to_string(),
                pr.rule.to_string(),
            ]);
        }
    }
    (any_prof.then(|| prof.finish()), any_pol.then(|| pol.finish()))
}

/// `predictions.csv`: how well the fit predicts each trial it did not fit, a row per
/// trial and one per cycle of a work loop (measured against predicted work); with
/// per-trial parameters (MODEL.md §11.5) a last column `per_trial_from` says where each
/// trial's values came from (`own`, `mean`, `own+mean`).
pub fn predictions(p: &[Prediction]) -> String {
    let from = p.iter().any(|q| q.per_trial_from.is_some());
    let mut head =
        vec!["trial", "group", "rmse", "r2", "cycle", "measured_work_j", "predicted_work_j", "work_rel_error"];
    if from {
        head.push("per_trial_from");
    }
    let mut csv = Table::header(head);
    for p in p {
        let (t, g) = (p.trial.as_str(), p.group.as_str());
        let tail = p.per_trial_from.clone().unwrap_or_default();
        let row = |mut r: Vec<String>| {
            if from {
                r.push(tail.clone());
            }
            r
        };
        let s = |x: &str| x.to_owned();
        csv.push(row(vec![s(t), s(g), p.rmse.to_string(), p.r2.to_string(), s(""), s(""), s(""), s("")]));
        for c in &p.cycles {
            let (a, b, e) = (c.measured_j, c.predicted_j, c.rel_error);
            csv.push(row(vec![
                s(t),
                s(g),
                s(""),
                s(""),
                c.cycle.to_string(),
                a.to_string(),
                b.to_string(),
                e.to_string(),
            ]));
        }
    }
    csv.finish()
}

/// A trial's samples behind its plots (`<kind>_<name>.csv`, for residual analyses):
/// time, length, measured and model force.
pub fn trial_samples(t: &crate::fit::Trial, length: &[f64], model: &[f64]) -> String {
    let mut csv = Table::header(["time_s", "length_l0", "measured_p0", "model_p0"]);
    for (i, (s, f)) in t.time_s.iter().zip(&t.force_p0).enumerate() {
        csv.push([*s, length[i], *f, model.get(i).copied().unwrap_or(f64::NAN)].map(|x| x.to_string()));
    }
    csv.finish()
}

/// What [`design()`] found: the candidates, the choice, and the predicted SEs and
/// correlations of the chosen and the baseline designs (MODEL.md §10).
pub struct DesignOutcome {
    pub candidates: Vec<Candidate>,
    pub selection: Selection,
    /// The chosen design after each addition.
    pub steps: Vec<Step>,
    pub chosen_se: Vec<Option<f64>>,
    pub chosen_corr: Option<Vec<Vec<f64>>>,
    pub baseline_se: Vec<Option<f64>>,
    pub baseline_corr: Option<Vec<Vec<f64>>>,
    /// Seconds spent evaluating the candidates and selecting.
    pub seconds: (f64, f64),
}

/// Evaluate every candidate of `plan` (`tick` once per candidate, in parallel), choose
/// the design and predict its SEs and the baseline's. `cancelled` is polled before each
/// candidate (the baseline's too) and before the selection; once it returns true the
/// call ends with [`DesignError::Cancelled`].
pub fn design(
    plan: &DesignPlan,
    opts: &SensOptions,
    tick: &(dyn Fn() + Sync),
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Result<DesignOutcome, DesignError> {
    let candidates: Vec<Candidate> = (0..plan.n_candidates()).map(|i| plan.candidate(i)).collect();
    let t0 = Instant::now();
    let infos = design::evaluate(plan, &candidates, opts, tick, cancelled)?;
    design::check_informed(plan, &infos)?;
    let t_eval = t0.elapsed().as_secs_f64();
    if cancelled() {
        return Err(DesignError::Cancelled);
    }
    let t1 = Instant::now();
    let selection = design::select(&infos, plan.n_trials, plan.criterion)?;
    let t_select = t1.elapsed().as_secs_f64();
    let p = plan.free.len();
    let steps = design::steps(plan, &infos, &selection.chosen);
    let chosen: Vec<_> = selection.chosen.iter().map(|&i| infos[i].clone()).collect();
    let (chosen_se, chosen_corr) = plan.predict(&design::total(&chosen, p));
    let base = design::evaluate(plan, &plan.baseline, opts, &|| {}, cancelled)?;
    let (baseline_se, baseline_corr) =
        if plan.baseline.is_empty() { (vec![None; p], None) } else { plan.predict(&design::total(&base, p)) };
    Ok(DesignOutcome {
        candidates,
        selection,
        steps,
        chosen_se,
        chosen_corr,
        baseline_se,
        baseline_corr,
        seconds: (t_eval, t_select),
    })
}

impl DesignOutcome {
    /// The chosen candidates, in order of choice.
    pub fn chosen(&self) -> Vec<Candidate> {
        self.selection.chosen.iter().map(|&i| self.candidates[i]).collect()
    }

    /// `design.csv`: each step of the choice with its `log det`, information gain and SEs.
    pub fn design_csv(&self, plan: &DesignPlan) -> String {
        let p = plan.free.len();
        let mut header: Vec<String> =
            ["step", "candidate", "kind", "frequency", "duty", "phase", "stim_frequency", "log_det", "info_gain"]
                .map(String::from)
                .to_vec();
        header.extend(plan.free.iter().map(|q| format!("{}_se", q.name())));
        let mut csv = Table::header(header);
        let mut prev = f64::NAN;
        for (k, s) in self.steps.iter().enumerate() {
            let c = &self.candidates[s.candidate];
            let gain = if k == 0 || s.score.rank < p { f64::NAN } else { s.log_det - prev };
            let mut row = vec![(k + 1).to_string(), s.candidate.to_string(), c.kind.name().to_owned()];
            row.extend([c.frequency, c.duty, c.phase, c.stim_frequency, s.log_det, gain].map(num));
            row.extend(s.se.iter().map(|se| opt(*se)));
            csv.push(row);
            prev = s.log_det;
        }
        csv.finish()
    }

    /// `compare.csv`: chosen against baseline SE per parameter.
    pub fn compare_csv(&self, plan: &DesignPlan) -> String {
        let mut cmp = Table::header(["parameter", "chosen_se", "baseline_se"]);
        for (i, q) in plan.free.iter().enumerate() {
            cmp.push([q.name().to_owned(), opt(self.chosen_se[i]), opt(self.baseline_se[i])]);
        }
        cmp.finish()
    }

    /// `correlations.csv`: the predicted correlation matrices of both designs.
    pub fn correlations_csv(&self, plan: &DesignPlan) -> String {
        let names: Vec<&str> = plan.free.iter().map(|q| q.name()).collect();
        let mut corr = Table::header(["design", "parameter"].into_iter().chain(names.iter().copied()));
        for (which, m) in [("chosen", &self.chosen_corr), ("baseline", &self.baseline_corr)] {
            if let Some(m) = m {
                for (i, q) in names.iter().enumerate() {
                    let mut row = vec![which.to_owned(), (*q).to_owned()];
                    row.extend(m[i].iter().map(|v| format!("{v}")));
                    corr.push(row);
                }
            }
        }
        corr.finish()
    }
}

impl DesignOutcome {
    /// The choice for the terminal: timings, chosen trials, SEs against the baseline,
    /// `--verify`'s `(rows, seconds, replicates)` when run, and the caveat.
    pub fn summary_text(
        &self,
        plan: &DesignPlan,
        threads: usize,
        verified: Option<(&[VerifyRow], f64, usize)>,
    ) -> String {
        let dash = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map_or("-".into(), f);
        let (t_eval, t_select) = self.seconds;
        let mut o = String::new();
        let (n, p, swaps) = (self.candidates.len(), plan.free.len(), self.selection.swaps);
        let _ = writeln!(
            o,
            "{n} candidates evaluated in {t_eval:.2} s ({p} free parameters, {threads} threads); selection {t_select:.3} s, {swaps} exchange(s)"
        );
        let _ = writeln!(o, "chosen ({} criterion):", if plan.criterion == design::Criterion::D { "D" } else { "A" });
        for c in self.chosen() {
            let _ = writeln!(o, "  {}", c.label());
        }
        let _ = writeln!(o, "{:<12} {:>12} {:>12} {:>12}", "parameter", "prior", "chosen_se", "baseline_se");
        let e3 = |v: f64| format!("{v:.3e}");
        for (i, q) in plan.free.iter().enumerate() {
            let (c, b) = (dash(self.chosen_se[i], &e3), dash(self.baseline_se[i], &e3));
            let _ = writeln!(o, "{:<12} {:>12.5} {c:>12} {b:>12}", q.name(), q.get(&plan.prior));
        }
        if let Some((rows, secs, r)) = verified.filter(|v| !v.0.is_empty()) {
            let _ = writeln!(o, "verify ({r} replicates, {secs:.1} s):");
            for r in rows {
                let ratio = dash(r.predicted_se, &|s| format!("{:.2}", r.empirical_sd / s));
                let warn = match r.predicted_se {
                    Some(s) if !(0.6..=1.6).contains(&(r.empirical_sd / s)) => "  <- linear prediction fails",
                    _ => "",
                };
                let predicted = r.predicted_se.map_or(String::new(), |v| format!("{}", (v * 1e6).round() / 1e6));
                let _ = writeln!(
                    o,
                    "  {:<8} {:<10} predicted {predicted:>10} empirical {:>10.3e} ratio {ratio:>5} coverage {:.2}{warn}",
                    r.design, r.parameter, r.empirical_sd, r.coverage
                );
            }
        }
        o.push_str(
            "SEs are predicted at the prior values, for one parameter set across every frequency of the grid: only as \
             good as the prior (check with --verify); a lab that fits K and n per frequency should design at one frequency.\n",
        );
        o
    }
}

/// `verify.csv`: predicted against empirical SE of `--verify`'s replicate fits.
pub fn verify_csv(rows: &[VerifyRow]) -> String {
    let mut v = Table::header([
        "design",
        "parameter",
        "predicted_se",
        "empirical_sd",
        "coverage",
        "sd_ratio",
        "bias",
        "replicates",
    ]);
    for row in rows {
        let ratio = row.predicted_se.map(|s| row.empirical_sd / s);
        v.push([
            row.design.to_string(),
            row.parameter.to_string(),
            opt(row.predicted_se),
            row.empirical_sd.to_string(),
            row.coverage.to_string(),
            opt(ratio),
            row.bias.to_string(),
            row.replicates.to_string(),
        ]);
    }
    v.finish()
}

/// The tables of a FIT.toml skeleton, each written by serde (so every value is spelled
/// as TOML spells it, a name with quotes or control characters included).
mod skeleton {
    use serde::Serialize;

    #[derive(Serialize)]
    pub struct Model<'a> {
        pub muscle: &'a hillfit_model::params::Muscle,
        pub activation: &'a hillfit_model::params::Activation,
        #[serde(skip_serializing_if = "Option::is_none")]
        pub passive: Option<&'a hillfit_model::params::Passive>,
    }

    #[derive(Serialize)]
    pub struct Fit<'a> {
        pub free: Vec<&'a str>,
        pub loss: &'static str,
        pub mode: &'static str,
        pub starts: u32,
    }

    #[derive(Serialize)]
    pub struct Trial {
        pub data: String,
        #[serde(skip_serializing_if = "Option::is_none")]
        pub frequency: Option<f64>,
        pub group: &'static str,
        pub name: String,
    }

    /// One table (or array-of-tables entry) as TOML text.
    pub fn toml<T: Serialize>(value: &T) -> String {
        // Plain structs of numbers and strings always serialise.
        toml::to_string(value).unwrap_or_default()
    }
}

/// A FIT.toml skeleton for the chosen trials: the prior as starting values, the free
/// parameters, one `[[trial]]` per chosen condition with a placeholder data path.
pub fn fit_skeleton(plan: &DesignPlan, chosen: &[Candidate]) -> String {
    let (m, a) = (&plan.prior.muscle, &plan.prior.activation);
    let mut s = String::new();
    let _ = writeln!(s, "# FIT.toml skeleton from hillfit design: record these trials, put each file's path");
    let _ = writeln!(s, "# in `data`, then run `hillfit fit` on this file. Starting values: the design's prior.");
    let model = skeleton::Model { muscle: m, activation: a, passive: plan.prior.passive.as_ref() };
    s.push_str(&skeleton::toml(&model));
    let fit =
        skeleton::Fit { free: plan.free.iter().map(|q| q.name()).collect(), loss: "sse", mode: "joint", starts: 4 };
    let _ = writeln!(s, "\n{}", skeleton::toml(&std::collections::BTreeMap::from([("fit", fit)])));
    for (i, c) in chosen.iter().enumerate() {
        let what = match c.kind {
            Kind::WorkLoop => format!(
                "work loop: frequency {} Hz, duty {}, phase {} %, stimulus {} Hz, amplitude {} L0, {} cycle(s)",
                c.frequency, c.duty, c.phase, c.stim_frequency, plan.protocol.amplitude_pp, plan.protocol.cycles
            ),
            Kind::Twitch => "isometric twitch: one pulse".to_owned(),
            Kind::Tetanus => format!("isometric tetanus: {} s at {} Hz", plan.tetanus_duration, c.stim_frequency),
            Kind::Train(p) => format!("isometric train: {p} pulse(s) at {} Hz", c.stim_frequency),
            Kind::Ramp(v) => {
                let r = &plan.ramp;
                format!(
                    "isovelocity ramp (MODEL.md §12): {} L0/s for {} s from {} s, a {} s tetanus at {} Hz, {} s record",
                    v.0, r.duration, r.start, r.stim_duration, c.stim_frequency, r.run_duration
                )
            }
        };
        let (n, kind) = (i + 1, c.kind.file_name());
        let trial = skeleton::Trial {
            data: format!("trial{n}_{kind}.csv"),
            // A ramp has no cycles: its trial names its group alone (MODEL.md §12).
            frequency: (!matches!(c.kind, Kind::Ramp(_))).then_some(c.frequency),
            group: "design",
            name: format!("trial{n}_{kind}"),
        };
        let table = skeleton::toml(&std::collections::BTreeMap::from([("trial", [trial])]));
        let _ = writeln!(s, "# {what}\n{table}");
    }
    s
}

/// The columns of `estimate.csv`, in the order of [`crate::EstimateRow::columns`].
pub const ESTIMATE_HEADER: &str = "t,l_mtu,force,x_see,l_ce,v_ce,act,heat_rate,work,heat,energy";

impl crate::EstimateRow {
    /// The values of an `estimate.csv` row ([`ESTIMATE_HEADER`]).
    pub fn columns(&self) -> [f64; 11] {
        let r = self;
        [r.t, r.l_mtu, r.force, r.x_see, r.l_ce, r.v_ce, r.act, r.heat_rate, r.work, r.heat, r.energy]
    }
}

/// An estimate's totals in SI units (`estimate.json`'s `si`), from `P0` (N) and `L0` (mm).
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct EstimateSi {
    pub work_j: f64,
    pub heat_j: f64,
    pub energy_j: f64,
}

impl EstimateSi {
    pub fn of(s: &crate::EstimateSummary, p0_n: f64, l0_mm: f64) -> EstimateSi {
        let j = p0_n * l0_mm * 1e-3;
        EstimateSi { work_j: s.work * j, heat_j: s.heat * j, energy_j: s.energy * j }
    }
}

/// `estimate.json`'s figures (without the provenance the command adds): the totals and
/// their SI values; every front end's estimate result is this value.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct EstimateJson<'a> {
    #[serde(flatten)]
    pub summary: &'a crate::EstimateSummary,
    pub si: EstimateSi,
}

/// The first value of an estimate that is not finite, by name (outputs are finite or
/// refused): a row of the trace (named `<rows> at t = …`, where `rows` is what the front
/// end calls it), then the totals.
pub fn estimate_non_finite(
    rows: &[crate::EstimateRow],
    s: &crate::EstimateSummary,
    si: &EstimateSi,
    rows_name: &str,
) -> Option<(String, f64)> {
    if let Some(r) = rows.iter().find(|r| r.columns().iter().any(|v| !v.is_finite())) {
        return Some((format!("{rows_name} at t = {} s", r.t), f64::NAN));
    }
    [
        ("work", s.work),
        ("heat", s.heat),
        ("energy", s.energy),
        ("work_j", si.work_j),
        ("heat_j", si.heat_j),
        ("energy_j", si.energy_j),
    ]
    .into_iter()
    .find(|(_, v)| !v.is_finite())
    .map(|(n, v)| (n.to_owned(), v))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The skeleton is TOML whatever the muscle's name holds (quotes, a tab, a control
    /// character, non-ASCII letters), and its model sections read back as the prior.
    #[test]
    fn the_fit_skeleton_reads_back_for_any_muscle_name() {
        let path = format!("{}/../../configs/design_dogfish.toml", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(path).unwrap();
        let name = "Muskel \"A\"\té \u{7}";
        let text = text.replace("name = \"dogfish 1.25 Hz\"", &format!("name = {}", toml::Value::from(name)));
        let plan = DesignPlan::parse(&text).unwrap();
        assert_eq!(plan.prior.muscle.name, name);
        let skel = fit_skeleton(&plan, &[]);
        let back: toml::Table = toml::from_str(&skel).unwrap_or_else(|e| panic!("{e}\n{skel}"));
        assert_eq!(back["muscle"]["name"].as_str(), Some(name));
        assert_eq!(back["muscle"]["p0"].as_float(), Some(plan.prior.muscle.p0));
        assert_eq!(back["activation"]["k"].as_float(), Some(plan.prior.activation.k));
        assert_eq!(back["fit"]["free"].as_array().map(Vec::len), Some(plan.free.len()));
    }

    /// The skeleton's `[muscle]` and `[activation]` are the prior's, every key (its SEE
    /// sharpness, force–length curve and gate timing included), and the skeleton reads
    /// as a FIT.toml.
    #[test]
    fn the_fit_skeleton_carries_the_whole_prior() {
        let path = format!("{}/../../configs/design_dogfish.toml", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(path).unwrap();
        let text = text
            .replace("[muscle]\n", "[muscle]\nsee_k = 40.0\nforce_length = \"gaussian\"\nfl_gamma = 0.5\n")
            .replace("[activation]\n", "[activation]\ndelay = 0.01\ngate_width = 0.004\n");
        let plan = DesignPlan::parse(&text).unwrap();
        assert_eq!((plan.prior.muscle.see_k, plan.prior.activation.delay), (40.0, 0.01));
        let skel = fit_skeleton(&plan, &[]);
        let file: hillfit_config::fit::FitFile =
            hillfit_data::toml_file::parse(&skel).unwrap_or_else(|e| panic!("{}\n{skel}", e.message));
        assert_eq!(file.muscle, plan.prior.muscle);
        assert_eq!(file.activation, plan.prior.activation);
    }
}
