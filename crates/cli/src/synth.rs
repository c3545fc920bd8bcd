//! `hillfit synth CONFIG.toml --noise SD --seed S`: a measured-looking CSV from the
//! forward model ([`hillfit_study::synth`]).

use std::fs;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

use crate::outdir::Staging;
use anyhow::{Context, Result};
use hillfit_data::csvout::CsvWriter;
use hillfit_study::synth::{SynthOptions, synth};

use crate::simulate::load_config;
use crate::{Global, study_error};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The config (TOML) whose protocol is simulated; sampled every `output.dt`.
    config: PathBuf,
    /// Standard deviation of Gaussian noise added to force, in P0.
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    /// Standard deviation of Gaussian noise added to length, in L0.
    #[arg(long, default_value_t = 0.0)]
    length_noise: f64,
    /// Seed of the noise (ChaCha8): the same seed gives the same file.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// The first line of `synth.csv`: `# hillfit synth: …` with the units of its columns and
/// the muscle's `L0` and `P0` (read back by `hillfit_data`'s CSV reader).
fn synth_line(cfg: &hillfit_config::Config) -> String {
    format!(
        "{} time in s, length in L0 (L0 = {} mm) from the mean length, force in P0 (P0 = {} N), stim 1 at each \
         pulse",
        hillfit_data::table::SYNTH_LINE,
        cfg.muscle.l0,
        cfg.muscle.p0
    )
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let cfg = load_config(&args.config)?;
    let src = args.config.display().to_string();
    let opts = SynthOptions { noise: args.noise, length_noise: args.length_noise, seed: args.seed };
    let (rows, pulses) = synth(&cfg, &opts).map_err(|e| study_error(&src, e))?;
    let stage = Staging::new(&global.out_dir("synth"), global.force, std::slice::from_ref(&args.config))?;
    let mut file = BufWriter::new(fs::File::create(stage.path("synth.csv")).context("creating synth.csv")?);
    // The header stays `time,length,force,stim`; the line before it says the units, so
    // that a command without a config reads them (and converts to SI with L0 and P0).
    writeln!(file, "{}", synth_line(&cfg)).context("writing synth.csv")?;
    let mut w = CsvWriter::with_header(file, ["time", "length", "force", "stim"]).context("writing synth.csv")?;
    for r in &rows {
        w.row_of([r.t, r.length, r.force, f64::from(u8::from(r.stim))]).context("writing synth.csv")?;
    }
    w.into_inner().context("writing synth.csv")?.flush().context("writing synth.csv")?;
    fs::copy(&args.config, stage.path("config.toml")).context("copying the config")?;
    let run = crate::input::provenance(Some(&args.config), Some(&cfg.energetics))?;
    fs::write(stage.path("run.json"), run.run_json("synth", &[&args.config])?).context("writing run.json")?;
    let dir = stage.commit()?;
    say!(
        "{} samples every {} s, {pulses} pulse(s), force noise SD {} P0, seed {}",
        rows.len(),
        cfg.output.dt,
        args.noise,
        args.seed
    )?;
    say!(
        "wrote {}/synth.csv (time s, length L0, force P0, stim; its first line says so) and config.toml",
        dir.display()
    )?;
    Ok(())
}
