//! # hillfit-study
//!
//! Studies built on the forward model (MODEL.md §1–7), as library calls that the
//! `hillfit` commands, `reproduce` and scripts share:
//!
//! | module | what |
//! |---|---|
//! | [`grid`] | the sweep grid of frequency × duty × phase, parsed, counted and checked |
//! | [`run`] | running a range of conditions in parallel into `sweep.csv` rows; shards |
//! | [`files`] | a sweep's `sweep.csv` (at once or in resumable chunks), `optima.csv`, merged shards |
//! | [`optima`] | the best phase per (frequency, duty), streamed from `sweep.csv` rows |
//! | [`synth`] | synthetic measured traces with seeded noise |

pub mod files;
pub mod grid;
pub mod optima;
pub mod run;
pub mod synth;

use hillfit_model::SimError;
use thiserror::Error;

pub use grid::{Axis, Grid, MAX_CONDITIONS, load_str};

/// The model crate, for the paths [`study_file!`] writes.
#[doc(hidden)]
pub use hillfit_model as __model;

/// A study that cannot be run.
#[derive(Debug, Error)]
pub enum StudyError {
    /// A bad sweep file, axis, shard or condition: the input's fault.
    #[error("{0}")]
    Input(String),
    /// A condition whose forward solve failed.
    #[error("{condition}: the model could not be solved: {source}")]
    Solve { condition: String, source: SimError },
    /// A condition whose result is not finite.
    #[error("{condition}: the result {what} is not finite ({value}); the input's values are out of a usable range")]
    NonFinite { condition: String, what: &'static str, value: f64 },
    /// Reading or writing failed.
    #[error("{what}: {source}")]
    Io { what: String, source: std::io::Error },
}

impl StudyError {
    /// Whether the input (not the machine) is at fault.
    pub fn is_input(&self) -> bool {
        !matches!(self, StudyError::Io { .. })
    }
}
