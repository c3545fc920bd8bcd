//! Integration tests of the estimator on forward-model traces.

mod covariance;
mod design;
mod estimator;
mod extras;
mod fitting;
mod informed;
mod real;
mod recovery;
mod twitch;
