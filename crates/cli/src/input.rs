//! Reading the user's text files (configs, fit and sweep files) with bounds, and
//! checking that what a run is about to write is finite.

use std::io::Read;
use std::path::Path;

use anyhow::Result;

use crate::bad_input;

/// Largest config, fit or sweep file read (TOML files are a few kB).
pub const MAX_CONFIG_BYTES: u64 = 16 << 20;

/// The text of a TOML file: bad input naming the file when it cannot be read, is larger
/// than [`MAX_CONFIG_BYTES`] (e.g. `/dev/zero`), or is not UTF-8 (naming the line of the
/// first bad byte).
pub fn read_text(path: &Path) -> Result<String> {
    let shown = path.display();
    let file = std::fs::File::open(path).map_err(|e| bad_input(format!("{shown}: {e}")))?;
    let mut bytes = Vec::new();
    file.take(MAX_CONFIG_BYTES + 1).read_to_end(&mut bytes).map_err(|e| bad_input(format!("{shown}: {e}")))?;
    if bytes.len() as u64 > MAX_CONFIG_BYTES {
        return Err(bad_input(format!("{shown}: larger than {} MiB; not a config file", MAX_CONFIG_BYTES >> 20)));
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        bad_input(format!("{shown}, line {line}: not UTF-8 text (byte {at}); save the file as UTF-8"))
    })
}

/// Bad input unless every `(name, value)` is finite: outputs never carry NaN or
/// infinity. `source` names the input that produced them.
pub fn finite(source: &str, values: &[(&str, f64)]) -> Result<()> {
    match values.iter().find(|(_, v)| !v.is_finite()) {
        None => Ok(()),
        Some((name, v)) => Err(bad_input(format!(
            "{source}: the result {name} is not finite ({v}); the input's values or units are out of a usable range"
        ))),
    }
}

/// The SHA-256 of a file's bytes, in hex (provenance of the configs a run used).
pub fn sha256_file(path: &Path) -> Result<String> {
    use sha2::{Digest, Sha256};
    let bytes = std::fs::read(path).map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
    Ok(Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect())
}

/// What every output records (INTERFACE.md "Additions"): the hillfit version, the
/// SHA-256 of each input file, and, for a config-driven run, the energetics contract
/// (MODEL.md §7) its numbers follow.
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
    pub fn of(config: Option<&Path>, energetics: Option<&impl serde::Serialize>) -> Result<Self> {
        Ok(Provenance {
            hillfit_version: env!("CARGO_PKG_VERSION"),
            config_sha256: config.map(sha256_file).transpose()?,
            energetics: energetics.map(serde_json::to_value).transpose()?,
        })
    }

    /// `run.json` beside CSV-only outputs: the provenance, the command and its inputs
    /// with their SHA-256.
    pub fn run_json(&self, command: &str, inputs: &[&Path]) -> Result<String> {
        let files: Vec<serde_json::Value> = inputs
            .iter()
            .filter(|p| p.is_file())
            .map(|p| Ok(serde_json::json!({ "path": p.display().to_string(), "sha256": sha256_file(p)? })))
            .collect::<Result<_>>()?;
        let mut v = serde_json::to_value(self)?;
        if let Some(m) = v.as_object_mut() {
            m.insert("command".into(), command.into());
            m.insert("inputs".into(), files.into());
        }
        Ok(serde_json::to_string_pretty(&v)? + "\n")
    }
}
