//! DESIGN.toml's schema (INTERFACE.md `hillfit design`): the prior's config sections and
//! `[design]` with its grid, baseline trials and isovelocity candidates.

use hillfit_model::params::{RAMP_STIM_FREQUENCY, RampKeys};
use serde::Deserialize;

use crate::sweep::Axis;

hillfit_model::config_sections! {
    /// DESIGN.toml: the prior's config sections (with the passive element of MODEL.md
    /// §9.2 when `[passive]` is present; no `[output]`: a design's traces are sampled at
    /// `sample_rate`) and `[design]`.
    pub struct DesignFile
    sections [muscle, activation, protocol, energetics, passive, solver]
    {
        pub design: DesignTable,
    }
}

fn default_criterion() -> String {
    "D".into()
}
fn default_tetanus() -> f64 {
    0.5
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignTable {
    pub free: Vec<String>,
    /// Force noise SD, `P0`.
    pub sigma: f64,
    /// Samples per second.
    pub sample_rate: f64,
    #[serde(deserialize_with = "whole_n_trials")]
    pub n_trials: i64,
    #[serde(default = "default_criterion")]
    pub criterion: String,
    #[serde(default)]
    pub isometric: Vec<String>,
    #[serde(default = "default_tetanus")]
    pub tetanus_duration: f64,
    pub grid: GridTable,
    #[serde(default)]
    pub baseline: Vec<BaselineTable>,
    /// Isovelocity ramp candidates (MODEL.md §12), ranked after the grid and the
    /// isometric candidates.
    pub isovelocity: Option<IsovelocityTable>,
}

/// `[design.isovelocity]`: a ramp candidate per speed, the other ramp keys shared (their
/// defaults as MODEL.md §12's).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IsovelocityTable {
    /// `ramp_velocity` of each candidate, `L0/s` (shortening positive).
    pub speeds: Vec<f64>,
    pub ramp_start: Option<f64>,
    pub ramp_duration: Option<f64>,
    pub stim_duration: Option<f64>,
    pub duration: Option<f64>,
    pub length_start: Option<f64>,
    pub stim_frequency: Option<f64>,
}

impl IsovelocityTable {
    /// The shared ramp keys (the speed is each candidate's) and the pulse frequency.
    pub fn keys(&self) -> (RampKeys, f64) {
        let d = RampKeys::default();
        let keys = RampKeys {
            velocity: d.velocity,
            start: self.ramp_start.unwrap_or(d.start),
            duration: self.ramp_duration.unwrap_or(d.duration),
            stim_duration: self.stim_duration.unwrap_or(d.stim_duration),
            run_duration: self.duration.unwrap_or(d.run_duration),
            length_start: self.length_start,
        };
        (keys, self.stim_frequency.unwrap_or(RAMP_STIM_FREQUENCY))
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridTable {
    pub frequency: Axis,
    pub duty: Axis,
    pub phase: Axis,
    pub stim_frequency: Option<Axis>,
}

/// A baseline trial: a work loop (`frequency`, `duty`, `phase`, optional
/// `stim_frequency`) or an isometric trial (`isometric = "twitch"`, `"tetanus"`,
/// `"train:N"`, as the candidates).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaselineTable {
    pub frequency: Option<f64>,
    pub duty: Option<f64>,
    pub phase: Option<f64>,
    pub stim_frequency: Option<f64>,
    pub isometric: Option<String>,
}

/// Most trials in a design.
pub const MAX_TRIALS: usize = 1000;

/// `design.n_trials` as read: a whole number, its range checked against the candidates.
fn whole_n_trials<'de, D: serde::Deserializer<'de>>(d: D) -> Result<i64, D::Error> {
    let rule = "must be in 1..=1000 (at most the number of candidates)";
    hillfit_model::whole::whole(d, "design.n_trials", rule, MAX_TRIALS as u64).map(|n| n as i64)
}
