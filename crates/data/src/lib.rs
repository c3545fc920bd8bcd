//! # hillfit-data
//!
//! Measured muscle data in and out: the CSV format and Aurora Scientific `.ddf` files of
//! INTERFACE.md, conversion to the model's normalised units, pulse and train detection
//! (MODEL.md §8), and work-loop cycle analysis as workloopR does it.

pub mod batch;
pub mod csvout;
pub mod ddf;
pub mod error;
pub mod folder;
pub mod isometric;
pub mod lines;
pub mod options;
pub mod protocol;
pub mod provenance;
pub mod pulses;
pub mod table;
pub mod text;
pub mod toml_file;
pub mod trace;
pub mod workloop;

pub use ddf::read_ddf;
pub use error::ReadError;
pub use options::{DataOptions, ForceUnit, LengthUnit, Offset};
pub use table::{CsvLayout, Row, read_csv, read_csv_threads, scan_csv, scan_csv_layout};
pub use trace::{ForceFlag, LengthFlag, Measured, Trace, quantisation};

/// Read a measured trace by its extension: `.ddf` ([`read_ddf`]) or CSV ([`read_csv`],
/// anything else).
///
/// ```
/// let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/workloopR/workloop.ddf");
/// let tr = hillfit_data::read_trace(&path)?;
/// assert_eq!(tr.time_s.len(), tr.force.len());
/// assert!(tr.stim.iter().any(|&on| on)); // the stimulus channel
/// # Ok::<(), hillfit_data::ReadError>(())
/// ```
///
/// # Errors
///
/// A [`ReadError`] naming the file, and the line or column where one is at fault: a file
/// that cannot be opened, a header that names no time, length or force column, a value
/// that is not a number, times that do not increase, a line over 1 MiB or a NUL byte.
pub fn read_trace(path: &std::path::Path) -> Result<Trace, ReadError> {
    let is_ddf = path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("ddf"));
    if is_ddf { read_ddf(path) } else { read_csv(path) }
}
