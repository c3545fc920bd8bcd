//! A fit plan (INTERFACE.md `hillfit fit`): FIT.toml (its schema is
//! `hillfit_config::fit`), its trials read and normalised (paths relative to the file, optional length smoothing), groups with
//! their starting values, and stages run in order, each group's result carrying into
//! the next stage; `mode = "per_trial_average"` fits each trial and averages per group
//! (L&W's procedure). The CLI only writes what [`FitPlan::run`] returns.

mod checks;
mod error;

mod fit_plan;
mod run;
mod tables;

pub use checks::*;
pub use error::PlanError;
pub use fit_plan::FitPlan;
pub use hillfit_config::fit::*;
pub use run::*;
pub use tables::*;
