//! What can go wrong with a fit plan, each kind with its sources.

use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::fit::{FitError, TrialError};
use crate::sensitivity::SensError;

/// A fit file that cannot be used or a fit that cannot be run; the message names the
/// file and the key, trial or group.
#[derive(Debug, Error)]
pub enum PlanError {
    /// FIT.toml is not TOML, or has an unknown or mistyped key: the reader's message (it
    /// names line and column), with a hint where one helps.
    #[error("{}: {message}{hint}", path.display())]
    Parse { path: PathBuf, message: String, hint: &'static str },
    /// A value of a model section outside its documented range.
    #[error("{}: {source}", path.display())]
    Config { path: PathBuf, source: hillfit_model::ConfigError },
    /// A key of `[fit]` whose value breaks its rule.
    #[error("{}: {key} = {value}: {rule}", path.display())]
    Key { path: PathBuf, key: String, value: String, rule: String },
    /// A rule of the file that its keys together break (the message names them).
    #[error("{}: {message}", path.display())]
    Rule { path: PathBuf, message: String },
    /// A `[[trial]]` or `[[predict]]` table (`kind`, 1-based `index`) that breaks a rule.
    #[error("{}: {kind} {index}: {message}", path.display())]
    Table { path: PathBuf, kind: String, index: usize, message: String },
    /// A trial's data file that cannot be read or normalised (the reader's message names
    /// the file).
    #[error(transparent)]
    Read(#[from] hillfit_data::ReadError),
    /// A measured trial that cannot drive the model.
    #[error(transparent)]
    Trial(#[from] TrialError),
    /// A group's fit that cannot be run.
    #[error("group {group}: {source}")]
    Fit { group: String, source: FitError },
    /// One trial's fit of a `per_trial_average` group that cannot be run.
    #[error("trial {trial}: {source}")]
    TrialFit { trial: String, source: FitError },
    /// A group's sensitivities (the polish, profiles) that could not be computed.
    #[error("group {group}: {source}")]
    Sens { group: String, source: SensError },
    /// A fitted group whose result is not finite: the model could not be solved on
    /// every trial.
    #[error(
        "{}: group {group}: the result {what} is not finite ({value}); the model could not be solved on every trial",
        path.display()
    )]
    NotFinite { path: PathBuf, group: String, what: String, value: f64 },
}

impl PlanError {
    /// Whether the input is at fault (exit status 2), not a failed solve (exit status 1).
    /// A non-finite result is the input's (INTERFACE.md: a value that would be written
    /// as NaN or infinity exits 2 naming the input).
    pub fn is_input(&self) -> bool {
        !matches!(self, PlanError::Sens { source: SensError::Solve { .. }, .. })
    }
}

pub(crate) type Result<T> = std::result::Result<T, PlanError>;

/// A [`PlanError::Rule`] of the file at `path`.
pub(crate) fn rule(path: &Path, message: impl Into<String>) -> PlanError {
    PlanError::Rule { path: path.to_owned(), message: message.into() }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The messages are the ones the `format!` calls built before the errors were typed,
    /// and only a failed solve is not the input's fault.
    #[test]
    fn messages_and_kinds() {
        let path = || PathBuf::from("fit.toml");
        let solve = SensError::Solve { name: "k".into(), value: 0.2, msg: "step size".into() };
        let cases = [
            (
                PlanError::Key {
                    path: path(),
                    key: "fit.starts".into(),
                    value: "0".into(),
                    rule: "must be in 1..=1000".into(),
                },
                "fit.toml: fit.starts = 0: must be in 1..=1000",
                true,
            ),
            (
                PlanError::Rule { path: path(), message: "no [[trial]] tables".into() },
                "fit.toml: no [[trial]] tables",
                true,
            ),
            (
                PlanError::Table {
                    path: path(),
                    kind: "trial".into(),
                    index: 2,
                    message: "frequency must be > 0".into(),
                },
                "fit.toml: trial 2: frequency must be > 0",
                true,
            ),
            (
                PlanError::Parse { path: path(), message: "line 3, column 1: unknown key".into(), hint: "" },
                "fit.toml: line 3, column 1: unknown key",
                true,
            ),
            (
                PlanError::Fit { group: "5".into(), source: FitError::NoFreeParameters },
                "group 5: nothing to fit: no free parameters",
                true,
            ),
            (
                PlanError::TrialFit { trial: "a".into(), source: FitError::NoTrials },
                "trial a: nothing to fit: no trials",
                true,
            ),
            (
                PlanError::Sens { group: "5".into(), source: solve },
                "group 5: the forward model could not be solved with k = 0.2: step size",
                false,
            ),
            (
                PlanError::Sens { group: "5".into(), source: SensError::Polish { problem: "singular" } },
                "group 5: polish: singular",
                true,
            ),
            (
                PlanError::NotFinite { path: path(), group: "5".into(), what: "rmse".into(), value: f64::NAN },
                "fit.toml: group 5: the result rmse is not finite (NaN); the model could not be solved on every trial",
                true,
            ),
        ];
        for (e, text, input) in cases {
            assert_eq!(e.to_string(), text);
            assert_eq!(e.is_input(), input, "{text}");
        }
    }
}
