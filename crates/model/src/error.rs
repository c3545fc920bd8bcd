//! Typed errors of the forward model.

use thiserror::Error;

/// A config that cannot be used: bad TOML, an unknown or mistyped key, or a value
/// outside its documented range.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    /// TOML syntax, an unknown key or a wrong type; the message names line and column.
    #[error("{0}")]
    Parse(String),
    /// A value outside its documented range.
    #[error("{key} = {value}: {rule}")]
    Invalid { key: String, value: String, rule: String },
}

/// A forward solve that could not be completed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimError {
    /// The adaptive step fell below the floor of floating-point resolution.
    #[error("solver step size too small at t = {time} s (step {step:e} s)")]
    StepSizeTooSmall { time: f64, step: f64 },
    /// The solver met a non-finite value (NaN or infinity).
    #[error("non-finite state at t = {time} s")]
    NonFinite { time: f64 },
    /// The solver exceeded its step budget.
    #[error("more than {max_steps} solver steps before t = {time} s")]
    TooManySteps { time: f64, max_steps: usize },
    /// A run whose span is empty or not finite.
    #[error("invalid input: run span [{t_start}, {t_end}] s is empty or not finite")]
    Span { t_start: f64, t_end: f64 },
    /// A trace step that is not positive.
    #[error("invalid input: trace step {dt} s must be > 0")]
    TraceStep { dt: f64 },
    /// Sample times for the trace that are not in order.
    #[error("invalid input: sample times must be ascending")]
    SampleOrder,
    /// A measured length trace with fewer than two samples or unequal columns.
    #[error(
        "invalid input: a length trace needs at least two samples and as many lengths as times (got {times} times, {lengths} lengths)"
    )]
    LengthSamples { times: usize, lengths: usize },
    /// A measured length trace whose times do not increase at `sample`.
    #[error("invalid input: sample times must increase strictly (sample {sample})")]
    LengthTimes { sample: usize },
    /// A measured length trace with a non-finite time or length at `sample`.
    #[error("invalid input: non-finite time or length at sample {sample}")]
    LengthValue { sample: usize },
}

impl SimError {
    /// Whether the input is at fault (the variants whose message says "invalid input"),
    /// not a solve that failed on valid input (exit status 1 in the CLI).
    pub fn is_input(&self) -> bool {
        !matches!(self, SimError::StepSizeTooSmall { .. } | SimError::NonFinite { .. } | SimError::TooManySteps { .. })
    }
}

/// `Ok` when `ok` and `value` is finite, else the error that names `key`, the value and
/// its `rule`.
pub fn check(key: &str, value: f64, ok: bool, rule: &str) -> Result<(), ConfigError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        // Very large or small values in exponent form: a message stays one readable line.
        let a = value.abs();
        let shown = if a.is_finite() && (a >= 1e15 || (a > 0.0 && a < 1e-6)) {
            format!("{value:e}")
        } else {
            value.to_string()
        };
        Err(ConfigError::Invalid { key: key.to_owned(), value: shown, rule: rule.to_owned() })
    }
}
