//! `hillfit estimate DATA --config MUSCLE.toml`: activation and energy from a measured
//! trace (MODEL.md §8).

use std::fs;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

use anyhow::{Context, Result};
use hillfit_data::csvout::CsvWriter;
use hillfit_data::read_trace;
use hillfit_inverse::estimate;
use hillfit_model::Model;
use serde::Serialize;

use crate::outdir::Staging;
use crate::simulate::load_config;
use crate::{Global, bad_input};
use hillfit_inverse::outputs::{self, ESTIMATE_HEADER, EstimateJson, EstimateSi};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A `.ddf` file or a CSV (time, length, force, stim).
    data: PathBuf,
    /// Muscle properties, `[data]` units and `[estimate]` options (TOML).
    #[arg(long)]
    config: PathBuf,
    /// Lever gear ratio: position ÷ ratio, force × ratio (as `analyze`); overrides the
    /// config's `[data] gear_ratio`.
    #[arg(long)]
    gear_ratio: Option<f64>,
}

#[derive(Serialize)]
struct Json<'a> {
    #[serde(flatten)]
    figures: EstimateJson<'a>,
    #[serde(flatten)]
    provenance: crate::input::Provenance,
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let mut cfg = load_config(&args.config)?;
    if let Some(g) = args.gear_ratio {
        if !(g > 0.0 && g.is_finite()) {
            return Err(bad_input(format!("--gear-ratio {g} must be > 0")));
        }
        cfg.data.gear_ratio = Some(g);
    }
    let mut tr = read_trace(&args.data).map_err(|e| bad_input(e.to_string()))?;
    tr.drop_artefact();
    let m = tr.normalise(&cfg.data, &cfg.muscle, cfg.activation.gate_width).map_err(|e| bad_input(e.to_string()))?;
    let model = Model::from_config(&cfg);
    let (rows, summary) =
        estimate(&model, &m, &cfg.estimate).map_err(|e| bad_input(format!("{}: {e}", args.data.display())))?;
    let src = args.data.display().to_string();
    let si = EstimateSi::of(&summary, cfg.muscle.p0, cfg.muscle.l0);
    if let Some((name, v)) = outputs::estimate_non_finite(&rows, &summary, &si, "estimate.csv row") {
        crate::input::finite(&src, &[(&name, v)])?;
    }
    let stage = Staging::new(&global.out_dir("estimate"), global.force, &[args.data.clone(), args.config.clone()])?;
    let file = BufWriter::new(fs::File::create(stage.path("estimate.csv")).context("creating estimate.csv")?);
    let mut w = CsvWriter::with_header(file, ESTIMATE_HEADER.split(',')).context("writing estimate.csv")?;
    for r in &rows {
        w.row_of(r.columns()).context("writing estimate.csv")?;
    }
    w.into_inner().context("writing estimate.csv")?.flush().context("writing estimate.csv")?;
    let json = Json {
        figures: EstimateJson { summary: &summary, si },
        provenance: crate::input::provenance(Some(&args.config), Some(&cfg.energetics))?,
    };
    fs::write(stage.path("estimate.json"), serde_json::to_string_pretty(&json)? + "\n")
        .context("writing estimate.json")?;
    let name = args.data.file_name().map_or(args.data.display().to_string(), |n| n.to_string_lossy().into_owned());
    let counts = (summary.clamped_samples, summary.samples);
    crate::figures::runs::activation(&stage.path("activation"), &name, &rows, counts)?;
    let dir = stage.commit()?;
    say!("{}: {} samples, {} clamped", args.data.display(), summary.samples, summary.clamped_samples)?;
    for n in &tr.notes {
        say!("  note: {n}")?;
    }
    say!("  work    {:>12.6} P0·L0  {:>12.6} mJ", summary.work, si.work_j * 1e3)?;
    say!("  heat    {:>12.6} P0·L0  {:>12.6} mJ", summary.heat, si.heat_j * 1e3)?;
    say!("  energy  {:>12.6} P0·L0  {:>12.6} mJ", summary.energy, si.energy_j * 1e3)?;
    match summary.efficiency {
        Some(e) => say!("  efficiency {e:.4}")?,
        // The true reason: no pulse (MODEL.md §7), or no energy spent.
        None if m.pulses.is_empty() && tr.stim.is_empty() => say!(
            "  efficiency undefined: the file has no stimulus column, so no pulse (head it stim, stimulus or ttl)"
        )?,
        None if m.pulses.is_empty() => {
            say!("  efficiency undefined: the stimulus column has no rising edge (no pulse)")?
        }
        None => say!("  efficiency undefined (energy <= 0)")?,
    }
    say!("wrote {}/estimate.csv, estimate.json and activation.{}", dir.display(), hillfit_plot::formats().names())?;
    Ok(())
}
