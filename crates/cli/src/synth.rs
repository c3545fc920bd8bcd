//! `hillfit synth CONFIG.toml --noise SD --seed S`: a measured-looking CSV from the
//! forward model.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

use anyhow::{Context, Result};
use hillfit_model::ode::{self, Model, Sampling};
use hillfit_model::simulate::protocol_drive;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::simulate::load_config;
use crate::{Global, bad_input};
use hillfit_data::outdir::Staging;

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

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let cfg = load_config(&args.config)?;
    for (flag, v) in [("--noise", args.noise), ("--length-noise", args.length_noise)] {
        if !(v >= 0.0 && v.is_finite()) {
            return Err(bad_input(format!("{flag} {v} must be >= 0")));
        }
    }
    let dt = cfg.output.dt;
    // The stimulus channel can only mark samples: pulses move to the next sample time,
    // and the run uses those times, so the file's rising edges are exactly its pulses.
    let mut drive = protocol_drive(&cfg);
    for tr in &mut drive.trains {
        for p in &mut tr.pulses {
            *p = (*p / dt - 1e-9).ceil() * dt;
        }
        tr.onset = tr.pulses[0];
        if tr.pulses.windows(2).any(|w| w[1] - w[0] < 1.5 * dt) {
            return Err(bad_input(format!(
                "{}: pulses closer than two samples (stim_frequency vs output.dt = {dt} s)",
                args.config.display()
            )));
        }
    }
    let pulses: Vec<f64> = drive.trains.iter().flat_map(|t| t.pulses.iter().copied()).collect();
    let model = Model::new(cfg.muscle.clone(), cfg.activation.clone(), cfg.energetics.clone());
    let mut rows = Vec::new();
    ode::run(&model, &drive, &cfg.solver, Sampling::Every(dt), &mut |r| rows.push((r.t, r.l_mtu, r.force)))
        .map_err(|e| bad_input(format!("{}: the model could not be solved: {e}", args.config.display())))?;
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let force_noise = Normal::new(0.0, args.noise).context("noise")?;
    let length_noise = Normal::new(0.0, args.length_noise).context("noise")?;
    let stage = Staging::new(&global.out_dir("synth"), global.force, std::slice::from_ref(&args.config))?;
    let src = args.config.display().to_string();
    let mut w = BufWriter::new(fs::File::create(stage.path("synth.csv")).context("creating synth.csv")?);
    writeln!(w, "time,length,force,stim").context("writing synth.csv")?;
    let mut next = 0;
    for &(t, l, f) in &rows {
        let on = next < pulses.len() && (pulses[next] - t).abs() < 1e-6 * dt;
        if on {
            next += 1;
        }
        let l = l + if args.length_noise > 0.0 { length_noise.sample(&mut rng) } else { 0.0 };
        let f = f + if args.noise > 0.0 { force_noise.sample(&mut rng) } else { 0.0 };
        if !(l.is_finite() && f.is_finite()) {
            crate::input::finite(&src, &[(&format!("synth.csv row at t = {t} s (noise too large?)"), f64::NAN)])?;
        }
        writeln!(w, "{t},{l},{f},{}", on as u8).context("writing synth.csv")?;
    }
    w.flush().context("writing synth.csv")?;
    fs::copy(&args.config, stage.path("config.toml")).context("copying the config")?;
    let dir = stage.commit()?;
    say!(
        "{} samples every {dt} s, {} pulse(s), force noise SD {} P0, seed {}",
        rows.len(),
        pulses.len(),
        args.noise,
        args.seed
    )?;
    say!("wrote {}/synth.csv (time s, length L0, force P0, stim) and config.toml", dir.display())?;
    Ok(())
}
