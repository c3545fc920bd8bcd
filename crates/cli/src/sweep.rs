//! `hillfit sweep SWEEP.toml` and `hillfit merge`: power and efficiency over a grid of
//! frequency × duty × phase ([`hillfit_study`]), in parallel, streamed to `sweep.csv` in
//! grid order, with optima and plots.

use std::fs;
use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use hillfit_data::outdir::Staging;
use hillfit_plot::{self as plot, Chart, Series, Style};
use hillfit_study::optima::{self, Block, OPTIMA_HEADER, Optimum, Point};
use hillfit_study::run::{HEADER, parse_shard, run_chunks, run_range, shard_range};
use hillfit_study::{Grid, MAX_CONDITIONS};
use indicatif::{ProgressBar, ProgressStyle};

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

/// Share of the largest energy below which a condition's efficiency is not shown: `W/E`
/// of a run that hardly spent energy is noise (−406 at 5 Hz with `E` = 1.2e-4).
pub const NEGLIGIBLE_ENERGY: f64 = 0.01;

/// Heat maps (power on a diverging scale with its zero contour; efficiency where it is
/// meaningful) with the best phase per duty and the maximum marked, and Fig. 7-style
/// curves, from the rows of a sweep.
pub fn plots(dir: &Path, points: &[Point], blocks: &[Block], freqs: &[f64]) -> Result<()> {
    for &f in freqs {
        let pts: Vec<&Point> = points.iter().filter(|p| p.frequency == f).collect();
        let here: Vec<&Block> = blocks.iter().filter(|b| b.frequency == f).collect();
        let marks = |pick: fn(&Optimum) -> Option<f64>| -> Vec<(f64, f64)> {
            here.iter().filter_map(|b| pick(&b.optimum).map(|ph| (ph, b.duty))).collect()
        };
        let best = |v: &dyn Fn(&Point) -> Option<f64>| {
            pts.iter().filter_map(|p| v(p).map(|x| (x, (p.phase, p.duty)))).max_by(|a, b| a.0.total_cmp(&b.0))
        };
        let limit = pts.iter().map(|p| p.power.abs()).fold(0.0, f64::max);
        let cells: Vec<(f64, f64, Option<f64>)> = pts.iter().map(|p| (p.phase, p.duty, Some(p.power))).collect();
        plot::heatmap(
            &dir.join(format!("heatmap_power_{f}Hz")),
            &plot::HeatMap {
                title: &format!("Power at {f} Hz"),
                x_label: "Phase (% of cycle)",
                y_label: "Duty (fraction of cycle)",
                value_label: "Power (P0·L0/s)",
                cells: &cells,
                scale: plot::Scale::Diverging { limit },
                mask_label: "no result",
                marks: &marks(|o| o.best_power.map(|b| b.0)),
                star: best(&|p| Some(p.power)).map(|b| b.1),
            },
        )?;
        let e_max = pts.iter().map(|p| p.energy).fold(0.0, f64::max);
        let shown = |p: &Point| p.efficiency.filter(|_| p.work > 0.0 && p.energy > NEGLIGIBLE_ENERGY * e_max);
        let cells: Vec<(f64, f64, Option<f64>)> = pts.iter().map(|p| (p.phase, p.duty, shown(p))).collect();
        let hi = pts.iter().filter_map(|p| shown(p)).fold(0.0, f64::max);
        plot::heatmap(
            &dir.join(format!("heatmap_efficiency_{f}Hz")),
            &plot::HeatMap {
                title: &format!("Efficiency at {f} Hz"),
                x_label: "Phase (% of cycle)",
                y_label: "Duty (fraction of cycle)",
                value_label: "Efficiency (W/E)",
                cells: &cells,
                scale: plot::Scale::Sequential { lo: 0.0, hi },
                mask_label: "undefined: work <= 0 or energy < 1 % of max",
                marks: &marks(|o| o.best_eff.map(|b| b.0)),
                star: best(&|p| shown(p)).map(|b| b.1),
            },
        )?;
    }
    // Fig. 7: at each duty, the best phase; one line per frequency.
    let mut power = Vec::new();
    let mut eff = Vec::new();
    for (k, &f) in freqs.iter().enumerate() {
        let mut by_duty: Vec<(f64, Optimum)> =
            blocks.iter().filter(|b| b.frequency == f).map(|b| (b.duty, b.optimum)).collect();
        by_duty.sort_by(|a, b| a.0.total_cmp(&b.0));
        let color = plot::PALETTE[k % (plot::PALETTE.len() - 1)];
        power.push(Series {
            name: format!("{f} Hz"),
            points: by_duty.iter().filter_map(|(d, m)| m.best_power.map(|(_, p, _)| (*d, p))).collect(),
            style: Style::Line,
            color,
        });
        eff.push(Series {
            name: format!("{f} Hz"),
            points: by_duty.iter().filter_map(|(d, m)| m.best_eff.map(|(_, e, _)| (*d, e))).collect(),
            style: Style::Line,
            color,
        });
    }
    plot::write(
        &dir.join("fig7_power"),
        &Chart {
            title: "Maximum power against duty (best phase)".into(),
            x_label: "Duty (fraction of cycle)".into(),
            y_label: "Power (P0·L0/s)".into(),
            series: power,
        },
    )?;
    plot::write(
        &dir.join("fig7_efficiency"),
        &Chart {
            title: "Maximum efficiency against duty (best phase)".into(),
            x_label: "Duty (fraction of cycle)".into(),
            y_label: "Efficiency (W/E)".into(),
            series: eff,
        },
    )
    .map_err(Into::into)
}

fn progress(global: &Global, len: u64) -> ProgressBar {
    if global.quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} conditions [{elapsed} < {eta}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb
}

/// Grids this large keep their CSVs only: no plots, and nothing held in memory.
const PLOT_LIMIT: usize = 200_000;

/// Write optima and plots from a finished `sweep.csv` in `dir`: the optima stream
/// (memory stays bounded for any grid); points are kept for the plots of small grids.
/// Returns the row count and the best condition of each frequency.
pub fn finish(dir: &Path) -> Result<(u64, Vec<optima::FrequencyBest>)> {
    let mut points = Vec::new();
    let mut blocks: Vec<Block> = Vec::new();
    let mut best: Vec<optima::FrequencyBest> = Vec::new();
    let mut freqs: Vec<f64> = Vec::new();
    let mut w = BufWriter::new(fs::File::create(dir.join("optima.csv")).context("creating optima.csv")?);
    writeln!(w, "{OPTIMA_HEADER}").context("writing optima.csv")?;
    let path = dir.join("sweep.csv");
    let file = fs::File::open(&path).context("reading sweep.csv")?;
    let rows = optima::scan(
        BufReader::new(file),
        "sweep.csv",
        &mut |p| {
            if freqs.len() < PLOT_LIMIT && !freqs.contains(&p.frequency) {
                freqs.push(p.frequency);
            }
            if points.len() < PLOT_LIMIT {
                points.push(*p);
            }
        },
        &mut |b| {
            if blocks.len() < PLOT_LIMIT {
                blocks.push(*b);
            }
            if best.len() < PLOT_LIMIT {
                optima::add_best(&mut best, b);
            }
            optima::optima_row(&mut w, b)
        },
    )
    .map_err(|e| study_error("sweep.csv", e))?;
    w.flush().context("writing optima.csv")?;
    if rows < PLOT_LIMIT as u64 {
        plots(dir, &points, &blocks, &freqs)?;
    }
    Ok((rows, best))
}

/// Run conditions `[start, end)` of `g` into `dir/sweep.csv` (`src` names the sweep
/// file in messages).
pub fn write_sweep(dir: &Path, g: &Grid, (start, end): (u64, u64), src: &str, pb: &ProgressBar) -> Result<()> {
    let mut w = BufWriter::new(fs::File::create(dir.join("sweep.csv")).context("creating sweep.csv")?);
    writeln!(w, "{HEADER}").context("writing sweep.csv")?;
    run_range(g, start, end, &mut |text| w.write_all(text.as_bytes()), &|n| pb.inc(n))
        .map_err(|e| study_error(src, e))?;
    w.flush().context("writing sweep.csv")
}

/// [`write_sweep`] through chunk files (`chunks/K.csv`, each renamed into place when
/// whole), skipping those already there, then joined into `sweep.csv`: byte for byte the
/// file of an uninterrupted run.
fn write_chunked(dir: &Path, g: &Grid, (start, end): (u64, u64), src: &str, pb: &ProgressBar) -> Result<()> {
    let chunks = dir.join("chunks");
    fs::create_dir_all(&chunks).context("creating chunks")?;
    let file = |k: u64| chunks.join(format!("{k:010}.csv"));
    let have = |k: u64| file(k).is_file();
    let mut write = |k: u64, text: &str| -> std::io::Result<()> {
        let part = chunks.join(format!("{k:010}.part"));
        fs::write(&part, text)?;
        fs::rename(&part, file(k))
    };
    run_chunks(g, start, end, &have, &mut write, &|n| pb.inc(n)).map_err(|e| study_error(src, e))?;
    let mut w = BufWriter::new(fs::File::create(dir.join("sweep.csv")).context("creating sweep.csv")?);
    writeln!(w, "{HEADER}").context("writing sweep.csv")?;
    for k in 0..(end - start).div_ceil(hillfit_study::run::CHUNK) {
        let mut r = fs::File::open(file(k)).with_context(|| format!("reading chunk {k}"))?;
        std::io::copy(&mut r, &mut w).context("writing sweep.csv")?;
    }
    w.flush().context("writing sweep.csv")?;
    fs::remove_dir_all(&chunks).context("removing chunks")
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let g = load(&args.config, args.max_conditions)?;
    let src = args.config.display().to_string();
    let (start, end) = match &args.shard {
        Some(s) => {
            let (i, n) = parse_shard(s).map_err(|e| study_error(&src, e))?;
            shard_range(g.len(), i, n)
        }
        None => (0, g.len()),
    };
    let inputs = std::slice::from_ref(&args.config);
    let pb = progress(global, end - start);
    let stage = if args.resume {
        let key = format!("{}|{}", crate::input::sha256_file(&args.config)?, args.shard.as_deref().unwrap_or("all"));
        let (stage, resumed) = Staging::resumable(&global.out_dir("sweep"), global.force, inputs, &key)?;
        if resumed {
            pb.println("resuming from the chunks an interrupted run of this sweep left");
        }
        write_chunked(stage.dir(), &g, (start, end), &src, &pb)?;
        stage
    } else {
        let stage = Staging::new(&global.out_dir("sweep"), global.force, inputs)?;
        write_sweep(stage.dir(), &g, (start, end), &src, &pb)?;
        stage
    };
    pb.finish_and_clear();
    if let Some(s) = &args.shard {
        fs::write(stage.path("shard.txt"), format!("{s}\n{start}\n{end}\n{}\n", g.len()))
            .context("writing shard.txt")?;
    }
    let (n, best) = finish(stage.dir())?;
    let run = crate::input::Provenance::of(Some(&args.config), Some(&g.base().energetics))?;
    fs::write(stage.path("run.json"), run.run_json("sweep", &[&args.config])?).context("writing run.json")?;
    let dir = stage.commit()?;
    if global.nested {
        return Ok(());
    }
    say!(
        "{n} condition(s) of {} ({} frequencies × {} duties × {} phases)",
        g.len(),
        g.freqs.len(),
        g.duties.len(),
        g.phases.len()
    )?;
    for b in &best {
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

pub fn merge(args: &MergeArgs, global: &Global) -> Result<()> {
    if args.shards.is_empty() {
        return Err(bad_input("merge: name the shard folders"));
    }
    // Order shards by their index; all must come from the same N and cover the grid.
    let mut parts: Vec<(u64, PathBuf)> = Vec::new();
    let mut total = None;
    let mut count = None;
    for dir in &args.shards {
        let meta = crate::input::read_text(&dir.join("shard.txt"))
            .map_err(|e| bad_input(format!("{}: not a shard folder ({e:#})", dir.display())))?;
        let l: Vec<&str> = meta.lines().collect();
        let bad = || bad_input(format!("{}/shard.txt: malformed", dir.display()));
        let (i, n) = parse_shard(l.first().ok_or_else(bad)?).map_err(|_| bad())?;
        let len: u64 = l.get(3).and_then(|v| v.parse().ok()).ok_or_else(bad)?;
        if *count.get_or_insert(n) != n || *total.get_or_insert(len) != len {
            return Err(bad_input(format!("{}: from a different sweep or shard count", dir.display())));
        }
        parts.push((i, dir.clone()));
    }
    parts.sort();
    let n = count.unwrap_or(0);
    if parts.len() as u64 != n || parts.iter().enumerate().any(|(k, (i, _))| *i != k as u64) {
        return Err(bad_input(format!("merge: need each of the {n} shards exactly once")));
    }
    let stage = Staging::new(&global.out_dir("sweep"), global.force, &args.shards)?;
    {
        let mut w = BufWriter::new(fs::File::create(stage.path("sweep.csv")).context("creating sweep.csv")?);
        writeln!(w, "{HEADER}").context("writing sweep.csv")?;
        for (_, dir) in &parts {
            let path = dir.join("sweep.csv");
            let file = fs::File::open(&path).map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
            let mut r = BufReader::new(file);
            let mut head = String::new();
            r.by_ref().take(HEADER.len() as u64 + 2).read_line(&mut head).context("reading a shard")?;
            if head.trim_end_matches('\n') != HEADER {
                return Err(bad_input(format!("{}, line 1: not a sweep.csv header", path.display())));
            }
            std::io::copy(&mut r, &mut w).with_context(|| format!("copying {} into sweep.csv", path.display()))?;
        }
        w.flush().context("writing sweep.csv")?;
    }
    let (rows, _) = finish(stage.dir())?;
    let run = crate::input::Provenance::of(None, None::<&()>)?;
    let shards: Vec<PathBuf> = args.shards.iter().map(|d| d.join("sweep.csv")).collect();
    let shard_refs: Vec<&Path> = shards.iter().map(PathBuf::as_path).collect();
    fs::write(stage.path("run.json"), run.run_json("merge", &shard_refs)?).context("writing run.json")?;
    if Some(rows) != total {
        return Err(bad_input(format!("merge: {rows} rows, the grid has {}", total.unwrap_or(0))));
    }
    let dir = stage.commit()?;
    say!("merged {n} shards: {rows} conditions into {}/sweep.csv", dir.display())?;
    Ok(())
}
