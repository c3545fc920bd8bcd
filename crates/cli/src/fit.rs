//! `hillfit fit FIT.toml`: fit activation constants (or any named parameters) to
//! measured force traces, one parameter set per group (by default a cycle frequency).
//! The plan and the fitting are [`hillfit_inverse::plan`]; this writes the tables,
//! `fit.json` and the plots.

use std::fmt::Write as _;
use std::fs;
use std::path::PathBuf;
use std::sync::Mutex;

use anyhow::{Context, Result};
use hillfit_data::outdir::Staging;
use hillfit_inverse::fit::{self, ModelParams, Param, Trial};
use hillfit_inverse::plan::{FitPlan, GroupOut};
use hillfit_plot::{self as plot, Chart, Series, Style};
use indicatif::{ProgressBar, ProgressStyle};

use crate::{Global, bad_input};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The fit file (TOML): `[muscle]`, `[activation]` (starting values), `[fit]`, `[[trial]]`.
    config: PathBuf,
}

impl Args {
    /// The arguments of `hillfit fit CONFIG`.
    pub fn for_config(config: PathBuf) -> Self {
        Self { config }
    }
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let path = &args.config;
    let text = crate::input::read_text(path)?;
    let plan = FitPlan::from_file(path, &text).map_err(|e| bad_input(e.0))?;
    let stage_dir = Staging::new(&global.out_dir("fit"), global.force, &plan.inputs)?;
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
    let outputs = plan.run(&progress).map_err(|e| bad_input(e.0))?;
    pb.finish_and_clear();

    write_tables(&stage_dir, &outputs, plan.last_free())?;
    crate::design::write_refinements(&stage_dir, &outputs)?;
    for t in &plan.trials {
        let p = outputs.iter().find(|o| o.group == t.group).map_or(&plan.base, |o| &o.params);
        plot_trial(&stage_dir, t, p, "trial", "fitted model")?;
    }
    let predictions = plan.predict(&outputs);
    for (t, (_, p)) in plan.predicted.iter().zip(&predictions) {
        plot_trial(&stage_dir, t, p, "predict", "predicted by the fit")?;
    }
    let predictions: Vec<_> = predictions.into_iter().map(|(p, _)| p).collect();
    if !predictions.is_empty() {
        let mut csv = String::from("trial,group,rmse,r2\n");
        for p in &predictions {
            writeln!(csv, "{},{},{},{}", p.trial, p.group, p.rmse, p.r2)?;
        }
        fs::write(stage_dir.path("predictions.csv"), csv).context("writing predictions.csv")?;
    }
    let json = serde_json::json!({
        "config": path.display().to_string(),
        "loss": plan.loss,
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
