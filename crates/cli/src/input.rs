//! The user's text files and the run's numbers, checked by [`hillfit_data::text`]; here
//! only turned into the command's errors (`main` chooses the exit status by the kind).

use std::path::Path;

use anyhow::Result;
pub use hillfit_data::provenance::Provenance;

/// The text of a config, fit, sweep or design file ([`hillfit_data::text::read_text`]).
pub fn read_text(path: &Path) -> Result<String> {
    hillfit_data::text::read_text(path).map_err(anyhow::Error::new)
}

/// Bad input unless every `(name, value)` is finite ([`hillfit_data::text::finite`]).
pub fn finite(source: &str, values: &[(&str, f64)]) -> Result<()> {
    hillfit_data::text::finite(source, values).map_err(anyhow::Error::new)
}

/// The SHA-256 of a file's bytes, in hex.
pub fn sha256_file(path: &Path) -> Result<String> {
    hillfit_data::provenance::sha256_file(path).map_err(anyhow::Error::new)
}

/// [`Provenance::of`] with the command's errors.
pub fn provenance(config: Option<&Path>, energetics: Option<&impl serde::Serialize>) -> Result<Provenance> {
    Provenance::of(config, energetics).map_err(anyhow::Error::new)
}

/// `run.json` of a run of `command` on `inputs` with no config.
pub fn run_json(command: &str, inputs: &[&Path]) -> Result<String> {
    provenance(None, None::<&()>)?.run_json(command, inputs).map_err(anyhow::Error::new)
}
