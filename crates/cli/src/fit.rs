//! `hillfit fit FIT.toml`: fit activation constants (or any named parameters) to
//! measured force traces, one parameter set per group (by default a cycle frequency).
//! The plan and the fitting are [`hillfit_inverse::plan`]; this writes the tables,
//! `fit.json` and the plots.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::figures;
use crate::outdir::Staging;
use anyhow::{Context, Result};
use hillfit_inverse::fit::{ModelParams, Trial};
use hillfit_inverse::plan::{FitJson, FitPlan, GroupOut, Prediction};

use crate::Global;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The fit file (TOML): `[muscle]`, `[activation]` (starting values), `[fit]`, `[[trial]]`.
    config: PathBuf,
}

pub use hillfit_inverse::plan::readable;

/// Write a fit's outputs into `dir`: `table.csv`, `table.md`, `fit.json`,
/// `predictions.csv`, the refinements' tables and a plot per trial; returns the Markdown
/// table and the predictions.
pub fn write_fit(dir: &Path, plan: &FitPlan, outputs: &[GroupOut]) -> Result<(String, Vec<Prediction>)> {
    let (csv, md) = hillfit_inverse::plan::tables(outputs, plan.last_free());
    let (profile, polish) = hillfit_inverse::outputs::refinements(outputs);
    let predictions = plan.predict(outputs);
    let texts =
        [("table.csv", Some(csv)), ("table.md", Some(md.clone())), ("profile.csv", profile), ("polish.csv", polish)];
    for (name, text) in texts.into_iter().filter_map(|(n, t)| t.map(|t| (n, t))) {
        fs::write(dir.join(name), text).with_context(|| format!("writing {name}"))?;
    }
    figures::design::profiles(dir, outputs)?;
    for t in &plan.trials {
        let p = outputs.iter().find(|o| o.group == t.group).map_or(&plan.base, |o| o.params_for(&t.name));
        write_trial(dir, t, p, "trial", "fitted model")?;
    }
    for (t, (_, p)) in plan.predicted.iter().zip(&predictions) {
        write_trial(dir, t, p, "predict", "predicted by the fit")?;
    }
    let predictions: Vec<_> = predictions.into_iter().map(|(p, _)| p).collect();
    if !predictions.is_empty() {
        let csv = hillfit_inverse::outputs::predictions(&predictions);
        fs::write(dir.join("predictions.csv"), csv).context("writing predictions.csv")?;
    }
    let provenance = crate::input::provenance(Some(&plan.path), Some(&plan.base.energetics))?;
    let mut json = serde_json::json!({
        "hillfit_version": provenance.hillfit_version,
        "config_sha256": provenance.config_sha256,
        "energetics": provenance.energetics,
    });
    if let (Some(o), serde_json::Value::Object(figures)) =
        (json.as_object_mut(), serde_json::to_value(FitJson::of(plan, outputs, &predictions))?)
    {
        o.extend(figures);
    }
    fs::write(dir.join("fit.json"), serde_json::to_string_pretty(&json)? + "\n").context("writing fit.json")?;
    Ok((md, predictions))
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let path = &args.config;
    let text = crate::input::read_text(path)?;
    let plan = FitPlan::from_file(path, &text)?;
    let stage_dir = Staging::new(&global.out_dir("fit"), global.force, &plan.inputs)?;
    // A bar over the group fits of every stage, the evaluations so far, and a line per
    // group as it finishes.
    let template = "{bar:30} {pos}/{len} group fits, {msg} [{elapsed} < {eta}]";
    let pb = crate::term::bar(global.quiet, plan.fits_total() as u64, template);
    let stats = Mutex::new((0u64, f64::INFINITY));
    let progress = |c: f64| {
        if let Ok(mut s) = stats.lock() {
            s.0 += 1;
            s.1 = s.1.min(c);
            if s.0 % 16 == 0 {
                pb.set_message(format!("{} evaluations, best cost {}", s.0, readable(s.1)));
            }
        }
    };
    let starts = plan.stages.len();
    let done = |o: &GroupOut| {
        pb.inc(1);
        let mut values: Vec<String> = o.values.iter().map(|(q, v)| format!("{} {}", q.name(), readable(*v))).collect();
        if let Some(r) = o.rundown {
            values.push(format!("rundown {} per hour", readable(r.value)));
        }
        pb.println(format!(
            "  group {}{}: {}; RMSE {} P0, cost {}, {} evaluations{}",
            o.group,
            if starts > 1 { format!(" (stage {})", o.stage) } else { String::new() },
            values.join(", "),
            readable(o.rmse),
            readable(o.cost),
            o.evaluations,
            if o.converged { "" } else { ", not converged" }
        ));
    };
    let outputs = plan.run_observed(&progress, &done)?;
    pb.finish_and_clear();

    let (md, predictions) = write_fit(stage_dir.dir(), &plan, &outputs)?;
    let out = stage_dir.commit()?;
    if global.nested {
        return Ok(());
    }
    say!("{}", md.trim_end_matches('\n'))?;
    for n in &plan.notes {
        say!("note: {n}")?;
    }
    for o in outputs.iter().filter(|o| !o.at_bounds.is_empty()) {
        say!("warning: group {}: {} ended on a search bound", o.group, o.at_bounds.join(", "))?;
    }
    for o in outputs.iter().filter(|o| o.r2 < 0.0) {
        say!("warning: group {}: {}", o.group, hillfit_inverse::plan::negative_r2(o.r2))?;
    }
    for p in &predictions {
        let worst = p.cycles.iter().map(|c| c.rel_error.abs()).reduce(f64::max);
        let work = worst.map_or(String::new(), |w| format!(", worst cycle work off by {:.1} % of measured", 100.0 * w));
        say!("predicted {} with group {}: RMSE {:.4} P0, R² {:.4}{work}", p.trial, p.group, p.rmse, p.r2)?;
        if p.r2 < 0.0 {
            say!(
                "warning: predicted {} with group {}: {}",
                p.trial,
                p.group,
                hillfit_inverse::plan::negative_r2(p.r2)
            )?;
        }
    }
    say!("wrote {}/table.csv, table.md, fit.json and per trial a plot and its samples (CSV)", out.display())?;
    Ok(())
}

/// A trial's samples (CSV) and plots at `p`.
fn write_trial(dir: &Path, t: &Trial, p: &ModelParams, kind: &str, label: &str) -> Result<()> {
    let model = hillfit_inverse::fit::model_force(p, t).unwrap_or_default();
    let length = hillfit_inverse::plan::trial_length(t);
    let name = format!("{kind}_{}.csv", figures::safe_name(&t.name));
    let csv = hillfit_inverse::outputs::trial_samples(t, &length, &model);
    fs::write(dir.join(&name), csv).with_context(|| format!("writing {name}"))?;
    let loops = hillfit_inverse::plan::is_work_loop(t).then_some(length.as_slice());
    // In SI with the P0 that normalised the trial and the muscle's L0.
    let si = figures::runs::Si { p0_n: t.p0_ref.unwrap_or(p.muscle.p0), l0_mm: p.muscle.l0 };
    figures::runs::trial(dir, t, &model, (kind, label), loops, si).map_err(Into::into)
}
