//! Experiment design (MODEL.md §10, INTERFACE.md `hillfit design`): which trials pin
//! the free parameters best. Each candidate trial (a sinusoidal work loop of the
//! `[design.grid]`, an isometric twitch, tetanus or train of N pulses) gives a Fisher
//! information `I = JᵀJ/σ²` in log-parameter space from the sensitivities of
//! [`crate::sensitivity`] at the prior values; a design adds its trials' `I`.
//! Selection is greedy without replacement, then best-improvement exchange; criterion
//! D (maximise `log det I`) or A (minimise `tr I⁻¹`, the sum of relative variances).
//! While `I` is singular the greedy step maximises its rank first, then
//! `log det(I + 1e-9·tr(I)/p·𝟙)`; ties go to the earlier candidate in grid order.

mod criterion;
mod error;
mod file;
mod grid;
mod verify;

pub use criterion::*;
pub use error::*;
pub use file::*;
pub use grid::*;
pub use verify::*;
