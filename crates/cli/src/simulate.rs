//! `hillfit simulate CONFIG.toml`: the forward model on a config's protocol.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use hillfit_model::{Config, TraceRow, simulate};

use crate::{Global, bad_input};
use hillfit_data::outdir::Staging;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The config (TOML, INTERFACE.md "Config").
    config: PathBuf,
    /// `si` appends SI columns to trace.csv (mm, mm/s, N, W, J from `[muscle] p0, l0`).
    #[arg(long, value_enum, default_value = "normalised")]
    units: Units,
    /// Also plot force and length against time, and the work loop (SVG and PNG).
    #[arg(long)]
    plot: bool,
}

/// Read and validate a config; every failure is bad input naming the file.
pub fn load_config(path: &Path) -> Result<Config> {
    let text = crate::input::read_text(path)?;
    Config::from_toml_str(&text).map_err(|e| bad_input(format!("{}: {e}", path.display())))
}

const TRACE_HEADER: &str = "t,l_mtu,v_mtu,gate,a,act,force,x_see,l_ce,v_ce,work_rate,heat_rate,work,heat,energy";

/// Units of `trace.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Units {
    /// P0, L0 and s only.
    Normalised,
    /// Also SI columns, from `[muscle] p0` (N) and `l0` (mm).
    Si,
}

/// SI columns appended with `--units si`.
const SI_HEADER: &str =
    ",l_mtu_mm,v_mtu_mm_s,force_n,x_see_mm,l_ce_mm,v_ce_mm_s,work_rate_w,heat_rate_w,work_j,heat_j,energy_j";

fn write_si(w: &mut impl Write, r: &TraceRow, p0_n: f64, l0_mm: f64) -> std::io::Result<()> {
    let (mm, n, j) = (l0_mm, p0_n, p0_n * l0_mm * 1e-3);
    write!(
        w,
        ",{},{},{},{},{},{},{},{},{},{},{}",
        r.l_mtu * mm,
        r.v_mtu * mm,
        r.force * n,
        r.x_see * mm,
        r.l_ce * mm,
        r.v_ce * mm,
        r.work_rate * j,
        r.heat_rate * j,
        r.work * j,
        r.heat * j,
        r.energy * j
    )
}

/// Columns added with a `[passive]` element (MODEL.md §9.2).
const PASSIVE_HEADER: &str = ",passive_force,total_force";

fn write_row(w: &mut impl Write, r: &TraceRow, passive: bool, si: Option<(f64, f64)>) -> std::io::Result<()> {
    write!(
        w,
        "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
        r.t,
        r.l_mtu,
        r.v_mtu,
        r.gate,
        r.a,
        r.act,
        r.force,
        r.x_see,
        r.l_ce,
        r.v_ce,
        r.work_rate,
        r.heat_rate,
        r.work,
        r.heat,
        r.energy
    )?;
    if passive {
        write!(w, ",{},{}", r.passive_force, r.total_force)?;
    }
    if let Some((p0, l0)) = si {
        write_si(w, r, p0, l0)?;
    }
    writeln!(w)
}

fn row_is_finite(r: &TraceRow) -> bool {
    [r.t, r.l_mtu, r.v_mtu, r.a, r.act, r.force, r.x_see, r.l_ce, r.v_ce, r.work_rate, r.heat_rate, r.work, r.heat]
        .iter()
        .all(|v| v.is_finite())
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let cfg = load_config(&args.config)?;
    let stage = Staging::new(&global.out_dir("simulate"), global.force, std::slice::from_ref(&args.config))?;
    let source = args.config.display().to_string();
    let trace_path = stage.path("trace.csv");
    let mut trace = BufWriter::new(fs::File::create(&trace_path).context("creating trace.csv")?);
    let passive = cfg.passive.is_some();
    let si = (args.units == Units::Si).then_some((cfg.muscle.p0, cfg.muscle.l0));
    writeln!(
        trace,
        "{TRACE_HEADER}{}{}",
        if passive { PASSIVE_HEADER } else { "" },
        if si.is_some() { SI_HEADER } else { "" }
    )
    .context("writing trace.csv")?;
    let mut io_err = None;
    let mut bad_row = None;
    let mut kept: Vec<(f64, f64, f64, u8)> = Vec::new();
    let summary = simulate(&cfg, true, &mut |row| {
        if args.plot {
            kept.push((row.t, row.l_mtu, row.force, row.gate));
        }
        if bad_row.is_none() && !row_is_finite(row) {
            bad_row = Some(row.t);
        }
        if io_err.is_none()
            && let Err(e) = write_row(&mut trace, row, passive, si)
        {
            io_err = Some(e);
        }
    })
    .map_err(|e| bad_input(format!("{source}: the model could not be solved: {e}")))?;
    if let Some(e) = io_err {
        return Err(e).context("writing trace.csv");
    }
    if let Some(t) = bad_row {
        crate::input::finite(&source, &[(&format!("trace.csv row at t = {t} s"), f64::NAN)])?;
    }
    if let Some(bad) = summary.first_non_finite() {
        crate::input::finite(&source, &[bad])?;
    }
    trace.into_inner().map_err(|e| e.into_error()).context("writing trace.csv")?.sync_all()?;
    #[derive(serde::Serialize)]
    struct Json<'a> {
        #[serde(flatten)]
        summary: &'a hillfit_model::Summary,
        #[serde(flatten)]
        provenance: crate::input::Provenance,
    }
    let provenance = crate::input::Provenance::of(Some(&args.config), Some(&cfg.energetics))?;
    let json = serde_json::to_string_pretty(&Json { summary: &summary, provenance })?;
    fs::write(stage.path("summary.json"), json + "\n").context("writing summary.json")?;
    if args.plot {
        plots(&stage, &cfg, &kept)?;
    }
    let dir = stage.commit()?;

    let name = if cfg.muscle.name.is_empty() { args.config.display().to_string() } else { cfg.muscle.name.clone() };
    let p = &cfg.protocol;
    say!(
        "{name}: {} cycle(s) at {} Hz, {} pulse(s), {:?} activation",
        p.cycles,
        p.frequency,
        summary.n_pulses,
        cfg.activation.model
    )?;
    say!("  work        {:>12.6} P0·L0     {:>12.6} mJ", summary.work, summary.si.work_j * 1e3)?;
    say!("  heat        {:>12.6} P0·L0     {:>12.6} mJ", summary.heat, summary.si.heat_j * 1e3)?;
    say!("  energy      {:>12.6} P0·L0     {:>12.6} mJ", summary.energy, summary.si.energy_j * 1e3)?;
    match summary.efficiency {
        Some(e) => say!("  efficiency  {e:>12.6}")?,
        None => say!("  efficiency     undefined (energy <= 0)")?,
    }
    say!("  power       {:>12.6} P0·L0/s   {:>12.6} mW", summary.power, summary.si.power_w * 1e3)?;
    say!("  peak force  {:>12.6} P0        {:>12.6} N", summary.peak_force, summary.peak_force * cfg.muscle.p0)?;
    say!(
        "wrote {}/summary.json and trace.csv{}",
        dir.display(),
        if args.plot { ", time.svg/png, workloop.svg/png" } else { "" }
    )?;
    Ok(())
}

/// Force and length against time; force against length with the gate-open part marked.
fn plots(stage: &Staging, cfg: &Config, rows: &[(f64, f64, f64, u8)]) -> Result<()> {
    use hillfit_plot::{self as plot, Chart, Series, Style};
    let name = if cfg.muscle.name.is_empty() { "simulation".to_owned() } else { cfg.muscle.name.clone() };
    plot::write(
        &stage.path("time"),
        &Chart {
            title: format!("{name}: force and MTU length"),
            x_label: "Time (s)".into(),
            y_label: "Force (P0); length change (L0)".into(),
            series: vec![
                Series {
                    name: "force (P0)".into(),
                    points: rows.iter().map(|r| (r.0, r.2)).collect(),
                    style: Style::Line,
                    color: plot::PALETTE[1],
                },
                Series {
                    name: "L_MTU (L0)".into(),
                    points: rows.iter().map(|r| (r.0, r.1)).collect(),
                    style: Style::Line,
                    color: plot::PALETTE[0],
                },
            ],
        },
    )?;
    plot::write(
        &stage.path("workloop"),
        &Chart {
            title: format!("{name}: work loop"),
            x_label: "MTU length change (L0)".into(),
            y_label: "Force (P0)".into(),
            series: vec![
                Series {
                    name: "force".into(),
                    points: rows.iter().map(|r| (r.1, r.2)).collect(),
                    style: Style::Arrows,
                    color: plot::PALETTE[0],
                },
                Series {
                    name: "Ca²⁺ gate open".into(),
                    points: rows.iter().filter(|r| r.3 == 1).map(|r| (r.1, r.2)).collect(),
                    style: Style::Points,
                    color: plot::MARK,
                },
            ],
        },
    )
    .map_err(Into::into)
}
