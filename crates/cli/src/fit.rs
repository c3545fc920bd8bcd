//! `hillfit fit FIT.toml`: fit activation constants (or any named parameters) to
//! measured force traces, one parameter set per group (by default a cycle frequency).
//! The plan and the fitting are [`hillfit_inverse::plan`]; this writes the tables,
//! `fit.json` and the plots.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{Context, Result};
use hillfit_data::outdir::Staging;
use hillfit_inverse::fit::{self, ModelParams, Param, Trial};
use hillfit_inverse::plan::{FitPlan, GroupOut, Prediction};
use hillfit_plot::{self as plot, Chart, Series, Style};
use indicatif::{ProgressBar, ProgressStyle};

use crate::{Global, bad_input};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The fit file (TOML): `[muscle]`, `[activation]` (starting values), `[fit]`, `[[trial]]`.
    config: PathBuf,
}

pub use hillfit_inverse::plan::readable;

/// Write a fit's outputs into `dir`: `table.csv`, `table.md`, `fit.json`,
/// `predictions.csv` and a plot per trial; returns the Markdown table and the predictions.
pub fn write_fit(dir: &Path, plan: &FitPlan, outputs: &[GroupOut]) -> Result<(String, Vec<Prediction>)> {
    let md = write_tables(dir, outputs, plan.last_free())?;
    crate::design::write_refinements(dir, outputs)?;
    for t in &plan.trials {
        let p = outputs.iter().find(|o| o.group == t.group).map_or(&plan.base, |o| &o.params);
        plot_trial(dir, t, p, "trial", "fitted model")?;
    }
    let predictions = plan.predict(outputs);
    for (t, (_, p)) in plan.predicted.iter().zip(&predictions) {
        plot_trial(dir, t, p, "predict", "predicted by the fit")?;
    }
    let predictions: Vec<_> = predictions.into_iter().map(|(p, _)| p).collect();
    if !predictions.is_empty() {
        let mut csv = String::from("trial,group,rmse,r2,cycle,measured_work_j,predicted_work_j,work_rel_error\n");
        for p in &predictions {
            writeln!(csv, "{},{},{},{},,,,", p.trial, p.group, p.rmse, p.r2)?;
            for c in &p.cycles {
                let (a, b, e) = (c.measured_j, c.predicted_j, c.rel_error);
                writeln!(csv, "{},{},,,{},{a},{b},{e}", p.trial, p.group, c.cycle)?;
            }
        }
        fs::write(dir.join("predictions.csv"), csv).context("writing predictions.csv")?;
    }
    let provenance = crate::input::Provenance::of(Some(&plan.path), Some(&plan.base.energetics))?;
    let json = serde_json::json!({
        "hillfit_version": provenance.hillfit_version,
        "config_sha256": provenance.config_sha256,
        "energetics": provenance.energetics,
        "config": plan.path.display().to_string(),
        "loss": plan.loss,
        "groups": outputs,
        "predictions": predictions,
        "twitch_starts": plan.twitch_starts,
    });
    fs::write(dir.join("fit.json"), serde_json::to_string_pretty(&json)? + "\n").context("writing fit.json")?;
    Ok((md, predictions))
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let path = &args.config;
    let text = crate::input::read_text(path)?;
    let plan = FitPlan::from_file(path, &text).map_err(|e| bad_input(e.0))?;
    let stage_dir = Staging::new(&global.out_dir("fit"), global.force, &plan.inputs)?;
    // A bar over the group fits of every stage, the evaluations so far, and a line per
    // group as it finishes.
    let pb = if global.quiet { ProgressBar::hidden() } else { ProgressBar::new(plan.fits_total() as u64) };
    pb.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} group fits, {msg} [{elapsed} < {eta}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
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
        let values: Vec<String> = o.values.iter().map(|(k, v)| format!("{k} {}", readable(*v))).collect();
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
    let outputs = plan.run_observed(&progress, &done).map_err(|e| bad_input(e.0))?;
    pb.finish_and_clear();

    let (md, predictions) = write_fit(stage_dir.dir(), &plan, &outputs)?;
    let out = stage_dir.commit()?;
    if global.nested {
        return Ok(());
    }
    say!("{}", md.trim_end_matches('\n'))?;
    for o in outputs.iter().filter(|o| !o.at_bounds.is_empty()) {
        say!("warning: group {}: {} ended on a search bound", o.group, o.at_bounds.join(", "))?;
    }
    for p in &predictions {
        let worst =
            p.cycles.iter().map(|c| c.rel_error.abs()).fold(None, |a: Option<f64>, e| Some(a.map_or(e, |a| a.max(e))));
        let work = worst.map_or(String::new(), |w| format!(", cycle work within {:.1} % of measured", 100.0 * w));
        say!("predicted {} with group {}: RMSE {:.4} P0, R² {:.4}{work}", p.trial, p.group, p.rmse, p.r2)?;
    }
    say!("wrote {}/table.csv, table.md, fit.json and per trial a plot and its samples (CSV)", out.display())?;
    Ok(())
}

fn write_tables(dir: &Path, outputs: &[GroupOut], free: &[Param]) -> Result<String> {
    let (csv, md) = hillfit_inverse::plan::tables(outputs, free);
    fs::write(dir.join("table.csv"), csv).context("writing table.csv")?;
    fs::write(dir.join("table.md"), &md).context("writing table.md")?;
    Ok(md)
}

fn plot_trial(dir: &Path, t: &Trial, p: &ModelParams, kind: &str, label: &str) -> Result<()> {
    let model = fit::model_force(p, t).unwrap_or_default();
    let safe: String =
        t.name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '.' || c == '-' { c } else { '_' }).collect();
    // The samples behind the plots, for residual analyses.
    let length = hillfit_inverse::plan::trial_length(t);
    let mut csv = String::from("time_s,length_l0,measured_p0,model_p0\n");
    for (i, (s, f)) in t.time_s.iter().zip(&t.force_p0).enumerate() {
        writeln!(csv, "{s},{},{f},{}", length[i], model.get(i).copied().unwrap_or(f64::NAN))?;
    }
    fs::write(dir.join(format!("{kind}_{safe}.csv")), csv).with_context(|| format!("writing {kind}_{safe}.csv"))?;
    // A trial whose length moves gets its work loops too: force against length.
    if hillfit_inverse::plan::is_work_loop(t) {
        let series = |name: &str, f: &[f64], color| Series {
            name: name.into(),
            points: length.iter().copied().zip(f.iter().copied()).collect(),
            style: Style::Line,
            color,
        };
        let chart = Chart {
            title: format!("{} (group {}): work loops", t.name, t.group),
            x_label: "Length (L0, from the mean)".into(),
            y_label: "Force (P0)".into(),
            series: vec![series("measured", &t.force_p0, plot::PALETTE[0]), series(label, &model, plot::PALETTE[1])],
        };
        plot::write(&dir.join(format!("{kind}_{safe}_loops")), &chart)?;
    }
    plot::write(
        &dir.join(format!("{kind}_{safe}")),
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
