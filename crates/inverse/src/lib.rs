//! # hillfit-inverse
//!
//! From measured data back to the model: the estimator of MODEL.md §8 (activation and
//! energy from force and length, L&W Eqs. 4 and 12), and fitting activation constants
//! to measured force traces with Nelder–Mead.

pub mod covariance;
pub mod design;
pub mod estimate;
pub mod fit;
pub mod outputs;
pub mod param;
pub mod plan;
pub mod polish;
pub mod sensitivity;
pub mod sg;
pub mod trial;
pub mod twitch;

pub use estimate::{EstimateError, EstimateRow, EstimateSummary, estimate};
/// `[estimate]`'s schema lives with the other file schemas (`hillfit-config`).
pub use hillfit_config::estimate as options;
pub use hillfit_config::estimate::{EstimateOptions, SeeExtension};
