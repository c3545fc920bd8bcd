//! `hillfit isometric DATA…`: twitch and tetanus kinetics as workloopR's
//! `isometric_timing`, one row per file in `isometric.csv`, a plot per file, and the
//! twitch/tetanus force ratio when both kinds are given.

use std::fs;
use std::path::PathBuf;

use anyhow::{Context, Result};
use hillfit_data::isometric::{self, Kind};

use crate::outdir::Staging;
use crate::{Global, bad_input};

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum KindArg {
    /// From the `.ddf` protocol (Stimulus-Twitch / Stimulus-Tetanus); a file without a
    /// protocol is a twitch with one stimulus pulse, a tetanus with more.
    Auto,
    Twitch,
    Tetanus,
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// `.ddf` files or CSVs (time, length, force, stim) of isometric twitches or tetani.
    #[arg(required = true)]
    data: Vec<PathBuf>,
    /// Rising set points, percent of force development, each in (0, 100).
    #[arg(long, value_delimiter = ',', default_value = "10,90", allow_hyphen_values = true)]
    rising: Vec<f64>,
    /// Relaxing set points, percent of relaxation, each in (0, 100); ignored for a
    /// tetanus, as in workloopR.
    #[arg(long, value_delimiter = ',', default_value = "90,50", allow_hyphen_values = true)]
    relaxing: Vec<f64>,
    /// Lever gear ratio: force × ratio.
    #[arg(long, default_value_t = 1.0)]
    gear_ratio: f64,
    /// Experiment type of files whose protocol does not state it (CSVs).
    #[arg(long, value_enum, default_value = "auto")]
    kind: KindArg,
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    isometric::check_set_points("rising", &args.rising).map_err(|e| bad_input(e.to_string()))?;
    isometric::check_set_points("relaxing", &args.relaxing).map_err(|e| bad_input(e.to_string()))?;
    if !(args.gear_ratio > 0.0 && args.gear_ratio.is_finite()) {
        return Err(bad_input(format!("--gear-ratio {} must be > 0", args.gear_ratio)));
    }
    let fallback = match args.kind {
        KindArg::Auto => None,
        KindArg::Twitch => Some(Kind::Twitch),
        KindArg::Tetanus => Some(Kind::Tetanus),
    };
    for (i, p) in args.data.iter().enumerate() {
        let same = |q: &std::path::PathBuf| {
            q == p || (fs::canonicalize(q).ok().is_some_and(|c| fs::canonicalize(p).ok() == Some(c)))
        };
        if let Some(q) = args.data[..i].iter().find(|q| same(q)) {
            return Err(bad_input(format!("{} is given twice (as {})", p.display(), q.display())));
        }
    }
    let files = args
        .data
        .iter()
        .map(|p| isometric::analyze_file(p, fallback, args.gear_ratio, &args.rising, &args.relaxing))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| bad_input(e.to_string()))?;
    let ratios = isometric::ratios(&files);
    let stage = Staging::new(&global.out_dir("isometric"), global.force, &args.data)?;
    let csv = isometric::table_csv(&files, &args.rising, &args.relaxing);
    fs::write(stage.path("isometric.csv"), csv).context("writing isometric.csv")?;
    let inputs: Vec<&std::path::Path> = args.data.iter().map(|p| p.as_path()).collect();
    fs::write(stage.path("run.json"), crate::input::run_json("isometric", &inputs)?).context("writing run.json")?;
    if !ratios.is_empty() {
        fs::write(stage.path("ratio.csv"), isometric::ratio_csv(&ratios)).context("writing ratio.csv")?;
    }
    let stems = isometric::plot_stems(&files);
    for (f, stem) in files.iter().zip(&stems) {
        crate::figures::isometric::kinetics(&stage.path(stem), &f.id, f.unit, &f.time, &f.force, &f.timing)?;
    }
    let dir = stage.commit()?;
    if global.nested {
        return Ok(());
    }
    for (f, stem) in files.iter().zip(&stems) {
        say!("{}", f.summary_text(stem, args.gear_ratio).trim_end())?;
    }
    for (a, b, fa, fb) in &ratios {
        say!("twitch/tetanus force ratio {a} / {b}: {:.4} ({fa:.4} / {fb:.4}, developed force)", fa / fb)?;
    }
    let extra = if ratios.is_empty() { "" } else { ", ratio.csv" };
    say!("wrote {}/isometric.csv{extra} and {} plot(s)", dir.display(), files.len())?;
    Ok(())
}
