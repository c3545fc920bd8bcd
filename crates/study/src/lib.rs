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
//! | [`ramps`] | a sweep of isovelocity ramps over `ramp_velocity` (MODEL.md §12) |
//! | [`synth`] | synthetic measured traces with seeded noise |

pub mod files;
pub mod grid;
pub mod optima;
pub mod ramps;
pub mod run;
pub mod synth;

use std::path::PathBuf;

use hillfit_model::{ConfigError, SimError};
use thiserror::Error;

pub use grid::{Axis, Grid, MAX_CONDITIONS, Sweep, load_str, load_sweep};
pub use hillfit_config::sweep::AxisError;

/// A study that cannot be run. Every message is built here, from the variant's fields.
#[derive(Debug, Error)]
pub enum StudyError {
    /// A sweep file that is not valid TOML or has an unknown or mistyped key (the TOML
    /// reader's message, which names line and column).
    #[error("{0}")]
    Parse(String),
    /// A bad axis `sweep.{key}` (`frequency`, `duty` or `phase`).
    #[error("sweep.{key}: {problem}")]
    SweepKey { key: String, problem: AxisError },
    /// A grid with more conditions than the limit (`--max-conditions`).
    #[error(
        "the grid has {count} conditions ({frequencies} frequencies × {duties} duties × {phases} phases), more than \
         the limit of {max}; raise it with --max-conditions if you mean it"
    )]
    TooManyConditions { count: u128, frequencies: u64, duties: u64, phases: u64, max: u64 },
    /// A key of a `[sweep.activation."F"]` table that is no activation parameter.
    #[error("sweep.activation: unknown key {key:?}")]
    UnknownOverride { key: String },
    /// A key of a `[sweep.activation."F"]` table that the base's activation model does
    /// not use (MODEL.md §11.1).
    #[error(
        "sweep.activation: {key} does not apply with activation.model = \"{model}\" (MODEL.md §11.1): \
         override the keys of that model"
    )]
    OverrideModel { key: String, model: &'static str },
    /// A `[sweep.activation."F"]` table whose key is not a frequency.
    #[error("sweep.activation.{key:?}: the key must be a frequency in Hz")]
    OverrideKey { key: String },
    /// A `[sweep.activation."F"]` table for a frequency that is not swept.
    #[error("sweep.activation.{key:?} names no swept frequency")]
    NoSuchFrequency { key: String },
    /// A sweep axis of the other protocol kind than the base config's.
    #[error(
        "sweep.{key} is an axis of the other protocol kind; with protocol.kind = \"{kind}\" a sweep's axes are {}",
        if *kind == "isovelocity" { "ramp_velocity (and stim_frequency), MODEL.md §12" } else { "frequency, duty and phase" }
    )]
    AxisOfOtherKind { key: String, kind: &'static str },
    /// A sweep without an axis its protocol kind needs.
    #[error("sweep.{key} is missing (protocol.kind = \"{kind}\")")]
    MissingAxis { key: String, kind: &'static str },
    /// A ramp sweep (MODEL.md §12) where only a work-loop grid is taken.
    #[error(
        "a sweep of isovelocity ramps (MODEL.md §12) is run by `hillfit sweep` whole; here (shards, optima, \
         this front end) only a work-loop grid of frequency × duty × phase is taken"
    )]
    RampSweep,
    /// A ramp sweep with more conditions than the limit.
    #[error(
        "the sweep has {count} ramps, more than the limit of {max} (--max-conditions, and at most 10^6 ramps, \
         whose results are held in memory)"
    )]
    TooManyRamps { count: u128, max: u64 },
    /// A ramp of the sweep whose config is out of the config ranges.
    #[error("{condition}: {source}")]
    Ramp { condition: String, source: ConfigError },
    /// A condition of the grid whose config is out of the config ranges.
    #[error("frequency {frequency}, duty {duty}, phase {phase}: {source}")]
    Condition { frequency: f64, duty: f64, phase: f64, source: ConfigError },
    /// A noise SD (`flag` names its option) that is negative or not finite.
    #[error("{flag} {value} must be >= 0")]
    Noise { flag: &'static str, value: f64 },
    /// A noise distribution that cannot be built.
    #[error("noise: {0}")]
    NoiseDistribution(#[source] rand_distr::NormalError),
    /// Stimulus pulses closer than two output samples (`dt` is `output.dt`).
    #[error("pulses closer than two samples (stim_frequency vs output.dt = {dt} s)")]
    PulseSpacing { dt: f64 },
    /// A `sweep.csv` whose first line is not the header.
    #[error("{}, line 1: not a sweep.csv header", path.display())]
    Header { path: PathBuf },
    /// A bad row of a `sweep.csv` (`line` counts from 1).
    #[error("{}, line {line}: {problem}", path.display())]
    Line { path: PathBuf, line: usize, problem: RowError },
    /// A shard spec that is not `I/N` with 0 ≤ I < N.
    #[error("--shard {spec:?}: expected I/N with 0 <= I < N")]
    ShardSpec { spec: String },
    /// A folder to merge without a readable `shard.txt` (at `path`).
    #[error("{}: not a shard folder ({}: {source})", dir.display(), path.display())]
    ShardFolder { dir: PathBuf, path: PathBuf, source: std::io::Error },
    /// A `shard.txt` that cannot be read as one.
    #[error("{}: malformed", path.display())]
    Malformed { path: PathBuf },
    /// A merge of no shard folders.
    #[error("merge: name the shard folders")]
    NoShards,
    /// A shard folder from another grid or shard count than the first.
    #[error("{}: from a different sweep or shard count", dir.display())]
    ShardMismatch { dir: PathBuf },
    /// A shard folder whose `shard.txt` does not identify its sweep (written before
    /// shards recorded it).
    #[error("{}: shard.txt does not record which sweep it is from (config_sha256 and the grid); run the shard again", dir.display())]
    ShardUnidentified { dir: PathBuf },
    /// A shard folder from another sweep than the `first` shard: `what` differs.
    #[error("{}: from a different sweep than {}: {what}", dir.display(), first.display())]
    ShardOtherSweep { dir: PathBuf, first: PathBuf, what: String },
    /// Shards to merge that are not each of the `n` shards exactly once.
    #[error("merge: need each of the {n} shards exactly once")]
    ShardCount { n: u64 },
    /// A shard's `sweep.csv` that cannot be opened.
    #[error("{}: {source}", path.display())]
    Open { path: PathBuf, source: std::io::Error },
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

/// What is wrong with a `sweep.csv` row (the message after `{file}, line {n}: `).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum RowError {
    /// A row without exactly 10 columns.
    #[error("expected 10 columns")]
    Columns,
    /// A column (counted from 1) that is not a number.
    #[error("bad value in column {column}")]
    Value { column: usize },
}

impl StudyError {
    /// Whether the input is at fault (exit status 2), not the machine or a failed solve
    /// (exit status 1). A non-finite result is the input's (INTERFACE.md: a value that
    /// would be written as NaN or infinity exits 2 naming the input).
    pub fn is_input(&self) -> bool {
        match self {
            StudyError::Io { .. } => false,
            StudyError::Solve { source, .. } => source.is_input(),
            _ => true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The messages are the ones the `format!` calls built before the errors were typed.
    #[test]
    fn messages() {
        let io = || std::io::Error::new(std::io::ErrorKind::NotFound, "gone");
        let cases = [
            (
                StudyError::TooManyConditions { count: 24, frequencies: 2, duties: 3, phases: 4, max: 10 },
                "the grid has 24 conditions (2 frequencies × 3 duties × 4 phases), more than the limit of 10; \
                 raise it with --max-conditions if you mean it",
            ),
            (
                StudyError::SweepKey { key: "duty".into(), problem: AxisError::Twice(0.5) },
                "sweep.duty: 0.5 appears twice",
            ),
            (
                StudyError::SweepKey { key: "phase".into(), problem: AxisError::OneStep { from: 0.0, to: 1.0 } },
                "sweep.phase: steps = 1 with from = 0 != to = 1: give steps >= 2, or from = to for one value",
            ),
            (StudyError::UnknownOverride { key: "x".into() }, "sweep.activation: unknown key \"x\""),
            (
                StudyError::OverrideModel { key: "tau1".into(), model: "calcium" },
                "sweep.activation: tau1 does not apply with activation.model = \"calcium\" (MODEL.md §11.1): \
                 override the keys of that model",
            ),
            (StudyError::OverrideKey { key: "a".into() }, "sweep.activation.\"a\": the key must be a frequency in Hz"),
            (
                StudyError::Line { path: "s.csv".into(), line: 3, problem: RowError::Value { column: 2 } },
                "s.csv, line 3: bad value in column 2",
            ),
            (StudyError::Header { path: "s.csv".into() }, "s.csv, line 1: not a sweep.csv header"),
            (
                StudyError::ShardFolder { dir: "d".into(), path: "d/shard.txt".into(), source: io() },
                "d: not a shard folder (d/shard.txt: gone)",
            ),
            (StudyError::Open { path: "d/sweep.csv".into(), source: io() }, "d/sweep.csv: gone"),
            (StudyError::ShardSpec { spec: "3/2".into() }, "--shard \"3/2\": expected I/N with 0 <= I < N"),
            (StudyError::Noise { flag: "--noise", value: -1.0 }, "--noise -1 must be >= 0"),
        ];
        for (e, want) in cases {
            assert!(e.is_input(), "{e}");
            assert_eq!(e.to_string(), want);
        }
        // A solve that fails on a valid condition is not the input's fault.
        let failed = SimError::StepSizeTooSmall { time: 0.1, step: 1e-17 };
        assert!(!StudyError::Solve { condition: "frequency 5".into(), source: failed }.is_input());
        assert!(StudyError::Solve { condition: "frequency 5".into(), source: SimError::SampleOrder }.is_input());
    }
}
