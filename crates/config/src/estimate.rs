//! The estimator's options (`[estimate]` of a config; MODEL.md §8).

use hillfit_model::error::{ConfigError, check};
use serde::{Deserialize, Serialize};

/// How the SEE extension is computed from force in the estimator (MODEL.md §2, §8).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SeeExtension {
    /// The exact inverse `x(P)` of the forward model's tangent stiffness.
    #[default]
    Exact,
    /// L&W's Eq. 12, `P/S(P)`.
    Secant,
}

/// The estimator of MODEL.md §8 (`[estimate]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimateOptions {
    pub see_extension: SeeExtension,
    /// Savitzky–Golay window, samples. Range: odd, ≥ 3, > `poly_order`.
    #[serde(deserialize_with = "hillfit_model::whole::window")]
    pub window: u32,
    /// Savitzky–Golay polynomial order. Range: 1 ..= 8.
    #[serde(deserialize_with = "hillfit_model::whole::poly_order")]
    pub poly_order: u32,
    /// Keep differentiation windows from straddling the gate edges implied by the
    /// pulses and `[activation]` (`delay`, `gate_width`, `model`), where `Act` has kinks.
    pub split_at_gate_edges: bool,
}

impl Default for EstimateOptions {
    fn default() -> Self {
        Self { see_extension: SeeExtension::Exact, window: 7, poly_order: 3, split_at_gate_edges: true }
    }
}

impl EstimateOptions {
    /// Check every value against its documented range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let (w, k) = (self.window, self.poly_order);
        check("estimate.poly_order", k as f64, (1..=8).contains(&k), "must be in 1..=8")?;
        check(
            "estimate.window",
            w as f64,
            w >= 3 && w % 2 == 1 && w > k && w <= 100_001,
            "must be odd, >= 3 and > poly_order",
        )
    }
}
