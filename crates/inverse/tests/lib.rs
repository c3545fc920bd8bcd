//! Integration tests of the estimator on forward-model traces.

mod design;
mod estimator;
mod fitting;
