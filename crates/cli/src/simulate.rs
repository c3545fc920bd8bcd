//! `hillfit simulate CONFIG.toml`: the forward model on a config's protocol.

use std::fs;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use hillfit_model::columns::{self, TraceColumns};
use hillfit_model::params::GateModel;
use hillfit_model::simulate;

use crate::outdir::Staging;
use crate::{Global, bad_input};
use hillfit_data::csvout::CsvWriter;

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
pub fn load_config(path: &Path) -> Result<hillfit_config::Config> {
    let text = crate::input::read_text(path)?;
    hillfit_config::parse(&text).map_err(|e| bad_input(format!("{}: {e}", path.display())))
}

/// Units of `trace.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Units {
    /// P0, L0 and s only.
    Normalised,
    /// Also SI columns, from `[muscle] p0` (N) and `l0` (mm).
    Si,
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let cfg = load_config(&args.config)?;
    let stage = Staging::new(&global.out_dir("simulate"), global.force, std::slice::from_ref(&args.config))?;
    let source = args.config.display().to_string();
    let trace_path = stage.path("trace.csv");
    let file = BufWriter::new(fs::File::create(&trace_path).context("creating trace.csv")?);
    let cols = TraceColumns::of(&cfg, args.units == Units::Si);
    let mut trace = CsvWriter::with_header(file, cols.names()).context("writing trace.csv")?;
    let mut io_err = None;
    let mut bad_row = None;
    let mut kept: Vec<(f64, f64, f64, u8)> = Vec::new();
    let summary = simulate(&cfg, true, &mut |row| {
        if args.plot {
            kept.push((row.t, row.l_mtu, row.force, row.gate));
        }
        if bad_row.is_none() && !columns::row_is_finite(row) {
            bad_row = Some(row.t);
        }
        if io_err.is_none()
            && let Err(e) = trace.row_of(cols.row(row).iter())
        {
            io_err = Some(e);
        }
    })
    .map_err(|e| {
        let msg = format!("{source}: the model could not be solved: {e}");
        if e.is_input() { bad_input(msg) } else { anyhow::anyhow!(msg) }
    })?;
    if let Some(e) = io_err {
        return Err(e).context("writing trace.csv");
    }
    if let Some(t) = bad_row {
        crate::input::finite(&source, &[(&format!("trace.csv row at t = {t} s"), f64::NAN)])?;
    }
    if let Some(bad) = summary.first_non_finite() {
        crate::input::finite(&source, &[bad])?;
    }
    trace
        .into_inner()
        .context("writing trace.csv")?
        .into_inner()
        .map_err(|e| e.into_error())
        .context("writing trace.csv")?
        .sync_all()?;
    #[derive(serde::Serialize)]
    struct Json<'a> {
        #[serde(flatten)]
        summary: &'a hillfit_model::Summary,
        #[serde(flatten)]
        provenance: crate::input::Provenance,
    }
    let provenance = crate::input::provenance(Some(&args.config), Some(&cfg.energetics))?;
    let json = serde_json::to_string_pretty(&Json { summary: &summary, provenance })?;
    fs::write(stage.path("summary.json"), json + "\n").context("writing summary.json")?;
    if args.plot {
        let name = if cfg.muscle.name.is_empty() { "simulation" } else { &cfg.muscle.name };
        // The pulses as the protocol delivers them (MODEL.md §5, §12), marked on the time plot.
        let p = &cfg.protocol;
        let trains = if p.is_ramp() {
            vec![p.ramp.train(p.stim_frequency)]
        } else {
            hillfit_model::protocol::protocol_trains(p)
        };
        let pulses: Vec<f64> = trains.iter().flat_map(|t| t.pulses.iter().copied()).collect();
        let si = crate::figures::runs::Si { p0_n: cfg.muscle.p0, l0_mm: cfg.muscle.l0 };
        crate::figures::runs::simulation(stage.dir(), name, &kept, &pulses, si)?;
    }
    let dir = stage.commit()?;

    let name = if cfg.muscle.name.is_empty() { args.config.display().to_string() } else { cfg.muscle.name.clone() };
    let p = &cfg.protocol;
    // The model by its config value; L&W's gates keep the words the README shows.
    let model = match cfg.activation.model {
        GateModel::Twitch => "Twitch",
        GateModel::Block => "Block",
        m => m.name(),
    };
    if p.is_ramp() {
        let r = &p.ramp;
        say!(
            "{name}: isovelocity ramp of {} L0/s for {} s from {} s, {} pulse(s) at {} Hz, {model} activation",
            r.velocity,
            r.duration,
            r.start,
            summary.n_pulses,
            p.stim_frequency
        )?;
    } else {
        say!("{name}: {} cycle(s) at {} Hz, {} pulse(s), {model} activation", p.cycles, p.frequency, summary.n_pulses)?;
    }
    say!("  work        {:>12.6} P0·L0     {:>12.6} mJ", summary.work, summary.si.work_j * 1e3)?;
    say!("  heat        {:>12.6} P0·L0     {:>12.6} mJ", summary.heat, summary.si.heat_j * 1e3)?;
    say!("  energy      {:>12.6} P0·L0     {:>12.6} mJ", summary.energy, summary.si.energy_j * 1e3)?;
    match summary.efficiency {
        Some(e) => say!("  efficiency  {e:>12.6}")?,
        None => say!("  efficiency     undefined (energy <= 0)")?,
    }
    if let (Some(pw), Some(w)) = (summary.power, summary.si.power_w) {
        say!("  power       {pw:>12.6} P0·L0/s   {:>12.6} mW", w * 1e3)?;
    }
    if let (Some(f), Some(v)) = (summary.ramp_force, summary.ramp_ce_velocity) {
        // MODEL.md §12: at the ramp's end t_r + T_r.
        say!("  ramp force  {f:>12.6} P0        {:>12.6} N", f * cfg.muscle.p0)?;
        say!("  ramp V_CE   {v:>12.6} L0/s")?;
    }
    say!("  peak force  {:>12.6} P0        {:>12.6} N", summary.peak_force, summary.peak_force * cfg.muscle.p0)?;
    if !cfg.activation.model.is_gate() {
        // The calcium model's activation is not capped at 1/(1 + Kⁿ) (MODEL.md §11.1).
        say!("  peak Act    {:>12.6}", summary.peak_act)?;
    }
    say!(
        "wrote {}/summary.json and trace.csv{}",
        dir.display(),
        if args.plot {
            let ext = hillfit_plot::formats().names();
            format!(", time.{ext}, workloop.{ext}")
        } else {
            String::new()
        }
    )?;
    Ok(())
}
