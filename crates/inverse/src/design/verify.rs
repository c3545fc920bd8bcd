//! `--verify`: synthetic replicates of a design, fitted, against its predicted SEs.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::error::DesignError;
use super::file::{Candidate, DesignPlan};
use crate::fit::{self, FitOptions, Loss, Trial};

// ---------------------------------------------------------------------------------------
// --verify

/// What `--verify` measured for one design and parameter.
#[derive(Clone, Debug, Serialize)]
pub struct VerifyRow {
    pub design: String,
    pub parameter: String,
    pub predicted_se: Option<f64>,
    pub empirical_sd: f64,
    /// Fraction of replicates whose `θ̂ ± 1.96·SE` (the replicate fit's own Gauss–Newton
    /// SE) holds the true value.
    pub coverage: f64,
    /// Mean of `θ̂ − θ0`.
    pub bias: f64,
    /// Replicates whose fit succeeded.
    pub replicates: usize,
}

/// One replicate fit: values and Gauss–Newton SEs.
pub(crate) type Replicate = (Vec<f64>, Vec<Option<f64>>);

/// Fit options of the verify replicates.
#[derive(Clone, Copy, Debug)]
pub struct VerifyOptions {
    pub replicates: usize,
    pub seed: u64,
    /// Half-width of the start perturbation in log units.
    pub spread: f64,
    pub max_iters: u64,
}

/// `R` synthetic replicates of a design: synthetic force with noise σ at the sample
/// rate, fitted from perturbed starts with Nelder–Mead ([`fit::fit`]); returns each
/// parameter's empirical SD and coverage beside the predicted SE. Replicate `r` draws from
/// stream `r` of the seed's ChaCha8 generator, so results do not depend on the thread
/// count and different seeds give independent replicates.
pub fn verify(
    plan: &DesignPlan,
    name: &str,
    design: &[Candidate],
    predicted: &[Option<f64>],
    opts: &VerifyOptions,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<VerifyRow>, DesignError> {
    if opts.replicates < 2 {
        return Err(DesignError::Verify("--verify needs at least 2 replicates".into()));
    }
    let k = plan.free.len();
    let truth: Vec<f64> = plan.free.iter().map(|q| q.get(&plan.prior)).collect();
    let fits: Vec<Result<Option<Replicate>, DesignError>> = (0..opts.replicates)
        .into_par_iter()
        .map(|r| {
            // Replicate r is stream r of the seed's generator: seeds 1 and 2 share no
            // replicate (seed + r would), and no thread count changes a replicate.
            let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
            rng.set_stream(r as u64);
            let trials: Vec<Trial> = design
                .iter()
                .enumerate()
                .map(|(i, c)| plan.synth_trial(c, &format!("{name}{i}"), &mut rng))
                .collect::<Result<_, _>>()?;
            let start: Vec<f64> = truth
                .iter()
                .zip(&plan.free)
                .map(|(v, q)| {
                    let (lo, hi) = q.bounds();
                    q.from_search(q.to_search(*v) + rng.random_range(-1.0..=1.0) * opts.spread).clamp(lo, hi)
                })
                .collect();
            let base = plan.prior.with(&plan.free, &start);
            let fo = FitOptions {
                free: plan.free.clone(),
                loss: Loss::Sse,
                starts: 1,
                seed: opts.seed.wrapping_add(r as u64),
                max_iters: opts.max_iters,
                spread: 0.0,
            };
            let refs: Vec<&Trial> = trials.iter().collect();
            let out = fit::fit(&base, &fo, &refs, &|_| {}).ok().map(|f| (f.values, f.se));
            tick();
            Ok(out)
        })
        .collect();
    let fits: Vec<Replicate> = fits.into_iter().collect::<Result<Vec<_>, _>>()?.into_iter().flatten().collect();
    let n = fits.len();
    Ok((0..k)
        .map(|j| {
            let vals: Vec<f64> = fits.iter().map(|f| f.0[j]).collect();
            let mean = vals.iter().sum::<f64>() / n.max(1) as f64;
            let var = vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n.max(2) - 1) as f64;
            let covered = fits
                .iter()
                .filter(|f| {
                    let se = f.1[j].or(predicted[j]).unwrap_or(0.0);
                    (f.0[j] - truth[j]).abs() <= 1.96 * se
                })
                .count();
            VerifyRow {
                design: name.to_owned(),
                parameter: plan.free[j].name().to_owned(),
                predicted_se: predicted[j],
                empirical_sd: var.sqrt(),
                coverage: covered as f64 / n.max(1) as f64,
                bias: mean - truth[j],
                replicates: n,
            }
        })
        .collect())
}
