//! What every output records (INTERFACE.md "Additions"): the hillfit version, the
//! SHA-256 of each input file, and, for a config-driven run, the energetics contract
//! (MODEL.md §7) its numbers follow.

use std::path::Path;

use crate::text::InputError;

/// The SHA-256 of a file's bytes, in hex.
///
/// # Errors
///
/// [`InputError::Io`] naming the file when it cannot be read.
pub fn sha256_file(path: &Path) -> Result<String, InputError> {
    use sha2::{Digest, Sha256};
    let bytes = std::fs::read(path).map_err(|source| InputError::Io { path: path.to_owned(), source })?;
    Ok(Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect())
}

/// The provenance fields of `summary.json`, `estimate.json`, `fit.json` and `run.json`.
#[derive(serde::Serialize)]
pub struct Provenance {
    pub hillfit_version: &'static str,
    /// SHA-256 of the config (or fit, sweep, design file) the run read.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub config_sha256: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub energetics: Option<serde_json::Value>,
}

impl Provenance {
    /// For a run of `config` whose heat follows `energetics`.
    ///
    /// # Errors
    ///
    /// [`InputError::Io`] when the config cannot be read.
    pub fn of(config: Option<&Path>, energetics: Option<&impl serde::Serialize>) -> Result<Self, InputError> {
        Ok(Provenance {
            hillfit_version: env!("CARGO_PKG_VERSION"),
            config_sha256: config.map(sha256_file).transpose()?,
            energetics: energetics
                .map(serde_json::to_value)
                .transpose()
                .map_err(|source| InputError::Json { what: "the energetics contract", source })?,
        })
    }

    /// `run.json` beside CSV-only outputs: the provenance, the command and its inputs
    /// (the files among them) with their SHA-256.
    ///
    /// # Errors
    ///
    /// [`InputError::Io`] when an input file cannot be read.
    pub fn run_json(&self, command: &str, inputs: &[&Path]) -> Result<String, InputError> {
        let files: Vec<serde_json::Value> = inputs
            .iter()
            .filter(|p| p.is_file())
            .map(|p| Ok(serde_json::json!({ "path": p.display().to_string(), "sha256": sha256_file(p)? })))
            .collect::<Result<_, InputError>>()?;
        let json = |source| InputError::Json { what: "run.json", source };
        let mut v = serde_json::to_value(self).map_err(json)?;
        if let Some(m) = v.as_object_mut() {
            m.insert("command".into(), command.into());
            m.insert("inputs".into(), files.into());
        }
        serde_json::to_string_pretty(&v).map(|s| s + "\n").map_err(json)
    }
}
