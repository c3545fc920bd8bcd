//! The registry of fittable parameters lives with the model's config
//! ([`hillfit_model::registry`]); re-exported here where fitting reads it.

pub use hillfit_model::registry::{Info, Param, REGISTRY, Scale, UnknownParam};
