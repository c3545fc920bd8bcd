//! Integration tests of the estimator on forward-model traces.

mod covariance;
mod estimator;
mod fitting;
