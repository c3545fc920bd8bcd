//! Integration tests of the forward model: physics checks against closed forms, an
//! independent reference solve, conservation, convergence, and config validation.

mod calcium;
mod configs;
mod extensions;
mod golden;
pub mod physics;
mod properties;
mod ramps;
mod reference;
mod validation;

use hillfit_model::Config;

/// A bundled config from `configs/`.
pub fn bundled(name: &str) -> Config {
    let path = format!("{}/../../configs/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    hillfit_config::parse(&text).unwrap_or_else(|e| panic!("{path}: {e}")).model
}

/// Relative difference, guarded near zero.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}
