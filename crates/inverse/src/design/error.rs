//! What can go wrong with a design, its limits and its criterion.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::sensitivity::SensError;

/// A design that cannot be set up or evaluated.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DesignError {
    /// A bad DESIGN.toml: the message names the key.
    #[error("{0}")]
    Input(String),
    /// A candidate whose sensitivities could not be computed.
    #[error("candidate {candidate}: {source}")]
    Sensitivity { candidate: String, source: SensError },
    /// A replicate fit of `--verify` that could not be set up.
    #[error("verify: {0}")]
    Verify(String),
    /// The caller asked the evaluation to stop (its `cancelled` hook said so).
    #[error("cancelled")]
    Cancelled,
    /// Free parameters that change no candidate's force: the message names them and why.
    #[error("design.free: {0}")]
    NoInformation(String),
    /// A trial with fewer force samples than free parameters: its information has a rank
    /// below their number, so no SE would be defined.
    #[error(
        "design.sample_rate = {rate}: the {span} s record of {candidate} has {samples} sample(s), fewer than \
         the {free} free parameters, so no SE could be defined (a sample rate of at least {need} Hz gives {free})"
    )]
    TooFewSamples { candidate: String, span: f64, rate: f64, samples: usize, free: usize, need: f64 },
}

pub(crate) fn bad(msg: impl Into<String>) -> DesignError {
    DesignError::Input(msg.into())
}

/// Most candidates (grid conditions plus isometric trials): each costs ~16 tight solves.
pub const MAX_CANDIDATES: u64 = 100_000;
pub use hillfit_config::design::MAX_TRIALS;
/// Most force samples of one trial (`sample_rate` × record length).
pub const MAX_SAMPLES: f64 = 1e7;
/// Most baseline trials.
pub const MAX_BASELINE: usize = 1000;

/// Most ramp candidates in `[design.isovelocity] speeds`.
pub const MAX_RAMPS: usize = 1000;

/// The selection criterion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Criterion {
    /// Maximise `log det I`.
    D,
    /// Minimise `tr I⁻¹` (the sum of the relative variances).
    A,
}
