//! Synthetic measured traces (INTERFACE.md `hillfit synth`): the forward model sampled
//! every `output.dt`, with seeded Gaussian noise on force and length, and a stimulus
//! channel whose rising edges are exactly the pulses that made the trace.

use hillfit_model::Config;
use hillfit_model::ode::{self, Drive, Model, Sampling};
use hillfit_model::params::ProtocolKind;
use hillfit_model::protocol::LengthInput;
use hillfit_model::simulate::{protocol_drive, ramp_drive};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::StudyError;

/// Noise and seed of a synthetic trace.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SynthOptions {
    /// Standard deviation of the force noise, `P0`.
    pub noise: f64,
    /// Standard deviation of the length noise, `L0`.
    pub length_noise: f64,
    /// Seed of the noise (ChaCha8): the same seed gives the same trace.
    pub seed: u64,
}

/// One sample: time (s), length (`L0`), force (`P0`), stimulus on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SynthRow {
    pub t: f64,
    pub length: f64,
    pub force: f64,
    pub stim: bool,
}

/// A synthetic trace of `cfg`'s protocol (a work loop, or an isovelocity ramp, MODEL.md
/// §12) and its number of pulses. The stimulus channel can only mark samples, so pulses
/// move to the next sample time before the run, and the run uses those times. Noise SDs
/// must be finite and ≥ 0; a non-finite sample (noise too large) is an error.
pub fn synth(cfg: &Config, opts: &SynthOptions) -> Result<(Vec<SynthRow>, usize), StudyError> {
    for (flag, v) in [("--noise", opts.noise), ("--length-noise", opts.length_noise)] {
        if !(v >= 0.0 && v.is_finite()) {
            return Err(StudyError::Noise { flag, value: v });
        }
    }
    match cfg.protocol.kind {
        ProtocolKind::Sine => synth_on(cfg, protocol_drive(cfg), opts),
        ProtocolKind::Isovelocity => synth_on(cfg, ramp_drive(cfg), opts),
    }
}

/// [`synth`] on a drive.
fn synth_on<L: LengthInput>(
    cfg: &Config,
    mut drive: Drive<L>,
    opts: &SynthOptions,
) -> Result<(Vec<SynthRow>, usize), StudyError> {
    let dt = cfg.output.dt;
    for tr in &mut drive.trains {
        for p in &mut tr.pulses {
            *p = (*p / dt - 1e-9).ceil() * dt;
        }
        tr.onset = tr.pulses[0];
        if tr.pulses.windows(2).any(|w| w[1] - w[0] < 1.5 * dt) {
            return Err(StudyError::PulseSpacing { dt });
        }
    }
    let pulses: Vec<f64> = drive.trains.iter().flat_map(|t| t.pulses.iter().copied()).collect();
    let model = Model::from_config(cfg);
    let mut samples = Vec::new();
    ode::run(&model, &drive, &cfg.solver, Sampling::Every(dt), &mut |r| samples.push((r.t, r.l_mtu, r.total_force)))
        .map_err(|source| StudyError::Solve { condition: "the config's protocol".into(), source })?;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let bad = StudyError::NoiseDistribution;
    let force_noise = Normal::new(0.0, opts.noise).map_err(bad)?;
    let length_noise = Normal::new(0.0, opts.length_noise).map_err(bad)?;
    let mut next = 0;
    let mut rows = Vec::with_capacity(samples.len());
    for &(t, l, f) in &samples {
        let stim = next < pulses.len() && (pulses[next] - t).abs() < 1e-6 * dt;
        if stim {
            next += 1;
        }
        let length = l + if opts.length_noise > 0.0 { length_noise.sample(&mut rng) } else { 0.0 };
        let force = f + if opts.noise > 0.0 { force_noise.sample(&mut rng) } else { 0.0 };
        if !(length.is_finite() && force.is_finite()) {
            return Err(StudyError::NonFinite {
                condition: format!("the sample at t = {t} s (noise too large?)"),
                what: if force.is_finite() { "length" } else { "force" },
                value: if force.is_finite() { length } else { force },
            });
        }
        rows.push(SynthRow { t, length, force, stim });
    }
    Ok((rows, pulses.len()))
}
