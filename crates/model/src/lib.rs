//! # hillfit-model
//!
//! The forward model of Lichtwark & Wilson (2005, J Exp Biol 208:2831): a Hill
//! contractile element with a force–velocity relation (lengthening branch included) in
//! series with a nonlinear elastic element, a twitch-by-twitch calcium activation model,
//! and a heat model giving power output and efficiency during sinusoidal length changes.
//!
//! Modules follow the sections of the physics contract, `MODEL.md`:
//!
//! | module | MODEL.md |
//! |---|---|
//! | [`see`] | §2 series elastic element |
//! | [`force_velocity`] | §3 contractile element |
//! | [`activation`] | §4 activation |
//! | [`protocol`] | §5 protocol and length inputs |
//! | [`ramp`] | §12 isovelocity ramps |
//! | [`ode`], [`solver`] | §6 the ODE and its stiff solver |
//! | `extended` (private) | §9.1 force–length, §9.3 velocity-dependent `K` in the ODE |
//! | [`energetics`] | §7 heat, work, efficiency |
//! | [`passive`] | §9.2 passive parallel element |
//! | [`mod@simulate`] | §5–7 a config's work-loop run and its summary |
//! | [`columns`] | the columns of `trace.csv` |
//! | [`registry`] | §9.5 every numeric parameter: key, section, unit, bounds, accessors |
//!
//! Units are normalised throughout (`P0`, `L0`, s), velocities shortening-positive.
//! No files are opened here ([`columns`] writes rows to any `io::Write`), and no TOML is
//! parsed: the config's schema is the `serde` structs of [`params`], read from text by
//! the `hillfit-config` crate.

pub mod activation;
pub mod calcium;
pub mod columns;
pub mod energetics;
pub mod error;
mod extended;
pub mod force_velocity;
pub mod ode;
pub mod params;
pub mod passive;
mod piece;
mod plain;
pub mod protocol;
mod protocol_keys;
pub mod quad;
pub mod ramp;
pub mod real;
pub mod registry;
mod schedule;
pub mod see;
pub mod simulate;
pub mod solver;
#[cfg(test)]
mod test_problems;
mod validate;
pub mod whole;

pub use error::{ConfigError, SimError};
pub use ode::{Drive, Model, Outcome, Sampling, TraceRow};
pub use params::Config;
pub use simulate::{PassiveSummary, Summary, simulate, simulate_summary};
