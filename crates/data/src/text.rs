//! The user's text inputs and the run's numbers, checked the same way by every front
//! end (the `hillfit` command and the Python package): configs read with a size bound
//! and their first non-UTF-8 byte named, results refused unless finite, worker counts
//! bounded by the machine.

use std::io::Read;
use std::path::Path;

/// Largest config, fit, sweep or design file read (TOML files are a few kB).
pub const MAX_CONFIG_BYTES: u64 = 16 << 20;

/// Most worker threads per available core: more only adds overhead.
pub const THREADS_PER_CORE: usize = 4;

/// The text of a TOML file; the message names the file when it cannot be read, is
/// larger than [`MAX_CONFIG_BYTES`] (e.g. `/dev/zero`), or is not UTF-8 (naming the
/// line of the first bad byte).
pub fn read_text(path: &Path) -> Result<String, String> {
    let shown = path.display();
    let file = std::fs::File::open(path).map_err(|e| format!("{shown}: {e}"))?;
    let mut bytes = Vec::new();
    file.take(MAX_CONFIG_BYTES + 1).read_to_end(&mut bytes).map_err(|e| format!("{shown}: {e}"))?;
    if bytes.len() as u64 > MAX_CONFIG_BYTES {
        return Err(format!("{shown}: larger than {} MiB; not a config file", MAX_CONFIG_BYTES >> 20));
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        format!("{shown}, line {line}: not UTF-8 text (byte {at}); save the file as UTF-8")
    })
}

/// An error unless every `(name, value)` is finite: outputs never carry NaN or
/// infinity. `source` names the input that produced them.
pub fn finite(source: &str, values: &[(&str, f64)]) -> Result<(), String> {
    match values.iter().find(|(_, v)| !v.is_finite()) {
        None => Ok(()),
        Some((name, v)) => Err(format!(
            "{source}: the result {name} is not finite ({v}); the input's values or units are out of a usable range"
        )),
    }
}

/// Check a worker count against the machine's `cores`: at least 1, at most
/// [`THREADS_PER_CORE`] × `cores`; `flag` names the argument (`--threads`, `threads =`).
pub fn check_threads(flag: &str, n: usize, cores: usize) -> Result<(), String> {
    let max = THREADS_PER_CORE * cores;
    if n == 0 {
        Err(format!("{} must be at least 1", flag.trim_end_matches(" =")))
    } else if n > max {
        Err(format!("{flag} {n}: at most {max} ({THREADS_PER_CORE} × the {cores} core(s) available)"))
    } else {
        Ok(())
    }
}
