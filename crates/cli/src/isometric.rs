//! `hillfit isometric DATA…`: twitch and tetanus kinetics as workloopR's
//! `isometric_timing`, one row per file in `isometric.csv`, a plot per file, and the
//! twitch/tetanus force ratio when both kinds are given.

use std::fmt::Write as _;
use std::fs;
use std::path::PathBuf;

use anyhow::{Context, Result};
use hillfit_data::isometric::{self, Kind, SetPoint, Timing};
use hillfit_data::read_trace;

use crate::{Global, bad_input};
use hillfit_data::outdir::Staging;
use hillfit_plot::{self as plot, Chart, Series, Style};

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

fn cell(x: f64) -> String {
    if x.is_finite() { format!("{x}") } else { String::new() }
}

fn point_cells(s: Option<&SetPoint>) -> [String; 2] {
    match s {
        Some(s) if s.index.is_some() => [cell(s.time), cell(s.force)],
        _ => [String::new(), String::new()],
    }
}

/// File names as workloopR's `file_id` (the base name), made unique for plot names.
fn plot_stems(ids: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for id in ids {
        let base: String = id.chars().map(|c| if c.is_alphanumeric() || "._-".contains(c) { c } else { '_' }).collect();
        let mut stem = base.clone();
        let mut k = 2;
        while out.contains(&stem) {
            stem = format!("{base}-{k}");
            k += 1;
        }
        out.push(stem);
    }
    out
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    isometric::check_set_points("rising", &args.rising).map_err(bad_input)?;
    isometric::check_set_points("relaxing", &args.relaxing).map_err(bad_input)?;
    if !(args.gear_ratio > 0.0 && args.gear_ratio.is_finite()) {
        return Err(bad_input(format!("--gear-ratio {} must be > 0", args.gear_ratio)));
    }
    let fallback = match args.kind {
        KindArg::Auto => None,
        KindArg::Twitch => Some(Kind::Twitch),
        KindArg::Tetanus => Some(Kind::Tetanus),
    };
    struct File {
        id: String,
        unit: String,
        time: Vec<f64>,
        force: Vec<f64>,
        timing: Timing,
    }
    let mut files = Vec::new();
    for path in &args.data {
        let tr = read_trace(path).map_err(|e| bad_input(e.to_string()))?;
        let timing = isometric::analyze_trace(&tr, fallback, args.gear_ratio, &args.rising, &args.relaxing)
            .map_err(|e| bad_input(e.to_string()))?;
        let time = isometric::workloopr_times(&tr).map_err(|e| bad_input(e.to_string()))?;
        let unit = match tr.force_unit {
            Some(hillfit_model::params::ForceUnit::MN) => "mN",
            Some(hillfit_model::params::ForceUnit::N) => "N",
            _ => "file units",
        };
        files.push(File {
            id: path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned()),
            unit: unit.to_owned(),
            force: tr.force.iter().map(|f| f * args.gear_ratio).collect(),
            time,
            timing,
        });
    }
    // Relaxing columns are present when any file is a twitch; a tetanus leaves them empty.
    let any_twitch = files.iter().any(|f| f.timing.kind == Kind::Twitch);
    let relaxing: &[f64] = if any_twitch { &args.relaxing } else { &[] };
    let mut csv = String::from("file_id,time_stim,force_stim,time_peak,force_peak");
    for p in &args.rising {
        let l = isometric::label(*p);
        write!(csv, ",time_rising_{l},force_rising_{l}")?;
    }
    for p in relaxing {
        let l = isometric::label(*p);
        write!(csv, ",time_relaxing_{l},force_relaxing_{l}")?;
    }
    csv.push_str(",type,time_to_peak,half_relaxation_time,developed_force\n");
    for f in &files {
        let t = &f.timing;
        write!(csv, "{},{},{},{},{}", f.id, t.time_stim, t.force_stim, t.time_peak, t.force_peak)?;
        for s in &t.rising {
            let [a, b] = point_cells(Some(s));
            write!(csv, ",{a},{b}")?;
        }
        for i in 0..relaxing.len() {
            let [a, b] = point_cells(t.relaxing.get(i));
            write!(csv, ",{a},{b}")?;
        }
        writeln!(
            csv,
            ",{},{},{},{}",
            t.kind.name(),
            t.time_to_peak(),
            t.half_relaxation_time().map_or(String::new(), cell),
            t.developed_force()
        )?;
    }
    // Twitch/tetanus ratio of developed force, for every twitch–tetanus pair.
    let twitches: Vec<&File> = files.iter().filter(|f| f.timing.kind == Kind::Twitch).collect();
    let tetani: Vec<&File> = files.iter().filter(|f| f.timing.kind == Kind::Tetanus).collect();
    let mut ratios = Vec::new();
    for tw in &twitches {
        for te in &tetani {
            ratios.push((tw.id.clone(), te.id.clone(), tw.timing.developed_force(), te.timing.developed_force()));
        }
    }

    let stage = Staging::new(&global.out_dir("isometric"), global.force, &args.data)?;
    fs::write(stage.path("isometric.csv"), csv).context("writing isometric.csv")?;
    let run = crate::input::Provenance::of(None, None::<&()>)?;
    let inputs: Vec<&std::path::Path> = args.data.iter().map(|p| p.as_path()).collect();
    fs::write(stage.path("run.json"), run.run_json("isometric", &inputs)?).context("writing run.json")?;
    if !ratios.is_empty() {
        let mut r = String::from("twitch_file,tetanus_file,twitch_force,tetanus_force,twitch_tetanus_ratio\n");
        for (a, b, fa, fb) in &ratios {
            writeln!(r, "{a},{b},{fa},{fb},{}", fa / fb)?;
        }
        fs::write(stage.path("ratio.csv"), r).context("writing ratio.csv")?;
    }
    let stems = plot_stems(&files.iter().map(|f| f.id.clone()).collect::<Vec<_>>());
    for (f, stem) in files.iter().zip(&stems) {
        plot::write(&stage.path(stem), &chart(f.id.as_str(), &f.unit, &f.time, &f.force, &f.timing))?;
    }
    let dir = stage.commit()?;
    if global.nested {
        return Ok(());
    }
    for (f, stem) in files.iter().zip(&stems) {
        let t = &f.timing;
        println!("{} ({}, force in {}, gear ratio {}):", f.id, t.kind.name(), f.unit, args.gear_ratio);
        println!("  stimulus        {:>9.4} s  {:>12.4}", t.time_stim, t.force_stim);
        println!("  peak            {:>9.4} s  {:>12.4}", t.time_peak, t.force_peak);
        for s in &t.rising {
            println!(
                "  rising {:<8} {:>9.4} s  {:>12.4}",
                format!("{}%", isometric::label(s.percent)),
                s.time,
                s.force
            );
        }
        for s in &t.relaxing {
            println!(
                "  relaxing {:<6} {:>9.4} s  {:>12.4}",
                format!("{}%", isometric::label(s.percent)),
                s.time,
                s.force
            );
        }
        print!("  time to peak {:.4} s", t.time_to_peak());
        if let Some(h) = t.half_relaxation_time() {
            print!(", half-relaxation {h:.4} s");
        }
        println!(", developed force {:.4}   plot {stem}.svg", t.developed_force());
        if t.last_row_used {
            println!("  note: a relaxing point is the record's last sample (force never fell below it)");
        }
    }
    for (a, b, fa, fb) in &ratios {
        println!("twitch/tetanus force ratio {a} / {b}: {:.4} ({fa:.4} / {fb:.4}, developed force)", fa / fb);
    }
    let extra = if ratios.is_empty() { "" } else { ", ratio.csv" };
    println!("wrote {}/isometric.csv{extra} and {} plot(s)", dir.display(), files.len());
    Ok(())
}

/// Force against time around the contraction, with the points marked.
fn chart(id: &str, unit: &str, time: &[f64], force: &[f64], t: &Timing) -> Chart {
    let marks: Vec<(String, f64, f64)> = std::iter::once(("stimulus".to_owned(), t.time_stim, t.force_stim))
        .chain(std::iter::once(("peak".to_owned(), t.time_peak, t.force_peak)))
        .chain(
            t.rising
                .iter()
                .filter(|s| s.index.is_some())
                .map(|s| (format!("rising {}%", isometric::label(s.percent)), s.time, s.force)),
        )
        .chain(
            t.relaxing
                .iter()
                .filter(|s| s.index.is_some())
                .map(|s| (format!("relaxing {}%", isometric::label(s.percent)), s.time, s.force)),
        )
        .collect();
    // A window from a little before the stimulus to well after the last marked point.
    let last = marks.iter().map(|m| m.1).fold(t.time_stim, f64::max);
    let span = (last - t.time_stim).max(1e-3);
    let (t0, t1) = (t.time_stim - 0.3 * span, last + 0.8 * span);
    let trace: Vec<(f64, f64)> =
        time.iter().zip(force).filter(|(x, _)| **x >= t0 && **x <= t1).map(|(x, y)| (*x, *y)).collect();
    let floor = trace.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let tick = 0.012 * (t1 - t0);
    let mut series = vec![Series { name: "force".into(), points: trace, style: Style::Line, color: plot::PALETTE[0] }];
    // Each point: a drop line from the lowest force up to it (in the legend), a short
    // horizontal tick on it, and the sample itself.
    for (k, (name, x, y)) in marks.into_iter().enumerate() {
        let color = plot::PALETTE[1 + k % (plot::PALETTE.len() - 1)];
        let lo = if floor.is_finite() { floor.min(y) } else { y };
        series.push(Series { name, points: vec![(x, lo), (x, y)], style: Style::Line, color });
        series.push(Series {
            name: String::new(),
            points: vec![(x - tick, y), (x + tick, y)],
            style: Style::Line,
            color,
        });
        series.push(Series { name: String::new(), points: vec![(x, y)], style: Style::Points, color });
    }
    Chart {
        title: format!("{} kinetics: {id}", if t.kind == Kind::Twitch { "Twitch" } else { "Tetanus" }),
        x_label: "Time (s)".into(),
        y_label: format!("Force ({unit})"),
        series,
    }
}
