//! `hillfit sweep SWEEP.toml` and `hillfit merge`: power and efficiency over a grid of
//! frequency × duty × phase ([`hillfit_study`]), in parallel, streamed to `sweep.csv` in
//! grid order, with optima and plots.

use std::fs;
use std::path::{Path, PathBuf};

use crate::figures;
use crate::outdir::Staging;
use anyhow::{Context, Result};
use hillfit_study::files::{self, Finished};
use hillfit_study::ramps::RampSweep;
use hillfit_study::run::{parse_shard, shard_range};
use hillfit_study::{Grid, MAX_CONDITIONS, Sweep};

use crate::{Global, bad_input, study_error};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The sweep file: a base config plus a `[sweep]` table.
    config: PathBuf,
    /// Run share I of N (0-based), e.g. `--shard 3/8`; `hillfit merge` joins the shares.
    #[arg(long)]
    shard: Option<String>,
    /// Refuse grids with more conditions than this (frequency × duty × phase).
    #[arg(long, default_value_t = MAX_CONDITIONS)]
    max_conditions: u64,
    /// Keep finished chunks when interrupted, and continue from those an interrupted
    /// run of the same sweep file (same SHA-256) left.
    #[arg(long)]
    resume: bool,
}

#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// Output folders of `hillfit sweep --shard I/N`, any order.
    shards: Vec<PathBuf>,
}

/// Read and check a sweep file (messages name the file).
pub fn load(path: &Path, max_conditions: u64) -> Result<Grid> {
    let text = crate::input::read_text(path)?;
    hillfit_study::load_str(&text, max_conditions).map_err(|e| study_error(&path.display().to_string(), e))
}

/// `optima.csv` and, for grids small enough, the plots of a finished `sweep.csv` in `dir`.
pub fn finish(dir: &Path) -> Result<Finished> {
    let done = files::finish(dir).map_err(|e| study_error("sweep.csv", e))?;
    if let Some((points, blocks, freqs)) = &done.plot {
        crate::interrupt::test_point("plots");
        figures::sweep::plots(dir, points, blocks, freqs)?;
    }
    Ok(done)
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let text = crate::input::read_text(&args.config)?;
    let src = args.config.display().to_string();
    let g = match hillfit_study::load_sweep(&text, args.max_conditions).map_err(|e| study_error(&src, e))? {
        Sweep::Grid(g) => g,
        Sweep::Ramps(r) => return ramps(args, global, &r),
    };
    let (start, end) = match &args.shard {
        Some(s) => {
            let (i, n) = parse_shard(s).map_err(|e| study_error(&src, e))?;
            shard_range(g.len(), i, n)
        }
        None => (0, g.len()),
    };
    let inputs = std::slice::from_ref(&args.config);
    let pb = crate::term::bar(global.quiet, end - start, "{bar:40} {pos}/{len} conditions [{elapsed} < {eta}]");
    let tick = |n| pb.inc(n);
    let sha256 = crate::input::sha256_file(&args.config)?;
    let stage = if args.resume {
        let key = format!("{sha256}|{}", args.shard.as_deref().unwrap_or("all"));
        let (stage, resumed) = Staging::resumable(&global.out_dir("sweep"), global.force, inputs, &key)?;
        if resumed {
            pb.println("resuming from the chunks an interrupted run of this sweep left");
        }
        files::write_chunked(stage.dir(), &g, (start, end), &tick).map_err(|e| study_error(&src, e))?;
        stage
    } else {
        let stage = Staging::new(&global.out_dir("sweep"), global.force, inputs)?;
        files::write_sweep(stage.dir(), &g, (start, end), &tick).map_err(|e| study_error(&src, e))?;
        stage
    };
    pb.finish_and_clear();
    if let Some(s) = &args.shard {
        fs::write(stage.path("shard.txt"), files::shard_txt(s, (start, end), &g, &sha256))
            .context("writing shard.txt")?;
    }
    let done = finish(stage.dir())?;
    let run = crate::input::provenance(Some(&args.config), Some(&g.base().energetics))?;
    let mut json = run.run_json("sweep", &[&args.config])?;
    if let Some(s) = &args.shard {
        json = shard_run_json(&json, s, &g)?;
    }
    fs::write(stage.path("run.json"), json).context("writing run.json")?;
    let dir = stage.commit()?;
    if global.nested {
        return Ok(());
    }
    let (f, d, p) = (g.freqs.len(), g.duties.len(), g.phases.len());
    say!("{} condition(s) of {} ({f} frequencies × {d} duties × {p} phases)", done.rows, g.len())?;
    for b in &done.best {
        let at = |(v, d, p): (f64, f64, f64), unit: &str| format!("{v:.4}{unit} at duty {d:.3}, phase {p:.1} %");
        say!(
            "  {} Hz: max power {}; max efficiency {}",
            b.frequency,
            b.power.map_or("—".into(), |x| at(x, " P0·L0/s")),
            b.efficiency.map_or("—".into(), |x| at(x, ""))
        )?;
    }
    say!("wrote {}/sweep.csv, optima.csv and plots", dir.display())?;
    Ok(())
}

/// A sweep of isovelocity ramps (MODEL.md §12): `sweep.csv`, the force–velocity figure
/// and `run.json`. It runs whole (a few ramps; no shards, no resume).
fn ramps(args: &Args, global: &Global, r: &RampSweep) -> Result<()> {
    let src = args.config.display().to_string();
    if args.shard.is_some() || args.resume {
        return Err(bad_input(format!(
            "{src}: --shard and --resume take a work-loop grid; a sweep of {} isovelocity ramps runs whole",
            r.len()
        )));
    }
    let inputs = std::slice::from_ref(&args.config);
    let stage = Staging::new(&global.out_dir("sweep"), global.force, inputs)?;
    let pb = crate::term::bar(global.quiet, r.len(), "{bar:40} {pos}/{len} ramps [{elapsed} < {eta}]");
    let points = r.run(&|n| pb.inc(n)).map_err(|e| study_error(&src, e))?;
    pb.finish_and_clear();
    fs::write(stage.path("sweep.csv"), r.csv(&points).context("writing sweep.csv")?).context("writing sweep.csv")?;
    let rows: Vec<(f64, f64, f64)> = points.iter().map(|p| (p.stim_frequency, p.ramp_velocity, p.ramp_force)).collect();
    figures::sweep::force_velocity(stage.dir(), &rows, &r.steady_curves(&points))?;
    let run = crate::input::provenance(Some(&args.config), Some(&r.base().energetics))?;
    fs::write(stage.path("run.json"), run.run_json("sweep", &[&args.config])?).context("writing run.json")?;
    let dir = stage.commit()?;
    if global.nested {
        return Ok(());
    }
    say!("{} isovelocity ramp(s) (MODEL.md §12)", points.len())?;
    say!("  {:>10}  {:>10}  {:>12}  {:>12}", "v_r (L0/s)", "stim (Hz)", "force (P0)", "V_CE (L0/s)")?;
    for p in &points {
        say!(
            "  {:>10}  {:>10}  {:>12.6}  {:>12.6}",
            p.ramp_velocity,
            p.stim_frequency,
            p.ramp_force,
            p.ramp_ce_velocity
        )?;
    }
    say!("wrote {}/sweep.csv, force_velocity.{} and run.json", dir.display(), hillfit_plot::formats().names())?;
    Ok(())
}

/// A shard's `run.json`: the sweep's with the share (`shard`) and the grid's axes
/// (`grid`: `frequency`, `duty`, `phase` as the sweep file gives them), beside the sweep
/// file's `config_sha256`, which `merge` checks through `shard.txt`.
fn shard_run_json(json: &str, spec: &str, g: &Grid) -> Result<String> {
    let mut v: serde_json::Value = serde_json::from_str(json)?;
    let grid = serde_json::json!({ "frequency": g.freqs, "duty": g.duties, "phase": g.phases });
    if let Some(m) = v.as_object_mut() {
        m.insert("shard".into(), spec.into());
        m.insert("grid".into(), grid);
    }
    Ok(serde_json::to_string_pretty(&v)? + "\n")
}

pub fn merge(args: &MergeArgs, global: &Global) -> Result<()> {
    if args.shards.is_empty() {
        return Err(bad_input("merge: name the shard folders"));
    }
    let stage = Staging::new(&global.out_dir("sweep"), global.force, &args.shards)?;
    let (n, total) = files::merge(&args.shards, stage.dir()).map_err(|e| study_error("", e))?;
    let rows = finish(stage.dir())?.rows;
    let shards: Vec<PathBuf> = args.shards.iter().map(|d| d.join("sweep.csv")).collect();
    let shard_refs: Vec<&Path> = shards.iter().map(PathBuf::as_path).collect();
    fs::write(stage.path("run.json"), crate::input::run_json("merge", &shard_refs)?).context("writing run.json")?;
    if rows != total {
        return Err(bad_input(format!("merge: {rows} rows, the grid has {total}")));
    }
    let dir = stage.commit()?;
    say!("merged {n} shards: {rows} conditions into {}/sweep.csv", dir.display())?;
    Ok(())
}
