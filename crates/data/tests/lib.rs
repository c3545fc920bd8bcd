//! Integration tests of the readers and the work-loop analysis on the workloopR files.

mod batch;
mod dialects;
mod hostile;
mod isometric;
mod readers;
mod workloop;

use std::path::PathBuf;

/// A file under `fixtures/`.
pub fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(format!("{}/../../fixtures/{rel}", env!("CARGO_MANIFEST_DIR")))
}
