//! A measured trial in model units, and the forward model's force at its sample times.

use hillfit_data::Measured;
use hillfit_model::activation::Train;
use hillfit_model::ode::{self, Drive, Integrator, Model, Sampling};
use hillfit_model::protocol::SampledLength;
use hillfit_model::registry::ModelParams;
use thiserror::Error;

/// The form of a trial's name in its output files (`trial_<stem>.csv`, `.png`, …):
/// ASCII letters, digits, `.` and `-` kept, anything else `_`.
pub fn file_stem(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '.' || c == '-' { c } else { '_' }).collect()
}

/// A measured trial that cannot drive the model.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("trial {trial}: {msg}")]
pub struct TrialError {
    pub trial: String,
    pub msg: String,
}

/// One measured trial in model units, ready to drive the model.
#[derive(Clone, Debug)]
pub struct Trial {
    pub name: String,
    pub group: String,
    /// Cycle frequency, Hz (for tables).
    pub frequency: f64,
    pub time_s: Vec<f64>,
    pub force_p0: Vec<f64>,
    pub length: SampledLength,
    pub trains: Vec<Train>,
    /// The `p0` (N) that normalised a force recorded in physical units (N or mN);
    /// `None` for data already in `P0`. With it, a model whose `p0` differs predicts
    /// `p0 / p0_ref` times its normalised force, so `p0` can be fitted (MODEL.md §9.5):
    /// residuals stay in units of `p0_ref` (multiply by it for N).
    pub p0_ref: Option<f64>,
}

impl Trial {
    pub fn new(name: &str, group: &str, frequency: f64, m: &Measured) -> Result<Trial, TrialError> {
        let err = |msg: String| TrialError { trial: name.to_owned(), msg };
        let length = SampledLength::new(m.time_s.clone(), m.length_l0.clone()).map_err(|e| err(e.to_string()))?;
        if m.trains.is_empty() {
            return Err(err("no stimulus pulses: there is nothing to fit activation to".into()));
        }
        Ok(Trial {
            name: name.to_owned(),
            group: group.to_owned(),
            frequency,
            time_s: m.time_s.clone(),
            force_p0: m.force_p0.clone(),
            length,
            trains: m.trains.clone(),
            p0_ref: None,
        })
    }
}

/// Step budget of one forward solve inside a fit: a solve that needs more is a region
/// of parameter space where the model is pathological, and is penalised.
pub const STEP_BUDGET: usize = 200_000;

/// Model force at a trial's sample times; `None` if the solve fails.
pub fn model_force(p: &ModelParams, trial: &Trial) -> Option<Vec<f64>> {
    let model =
        Model::new(p.muscle.clone(), p.activation.clone(), p.energetics.clone()).with_passive(p.passive.clone());
    let drive = Drive {
        length: trial.length.clone(),
        trains: trial.trains.clone(),
        t_start: trial.time_s[0],
        t_end: *trial.time_s.last()?,
        boundaries: vec![],
    };
    let mut integrator = Integrator::new(&p.solver).with_max_steps(STEP_BUDGET);
    let mut out = Vec::with_capacity(trial.time_s.len());
    // 1 exactly when p0 is not fitted (x / x), so plain fits are unchanged.
    let scale = trial.p0_ref.map_or(1.0, |r| p.muscle.p0 / r);
    ode::run_with(&model, &drive, &mut integrator, Sampling::ForceAt(&trial.time_s), &mut |r| {
        out.push(scale * r.total_force)
    })
    .ok()?;
    (out.len() == trial.time_s.len() && out.iter().all(|f| f.is_finite())).then_some(out)
}
