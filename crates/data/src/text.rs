//! The user's text inputs and the run's numbers, checked the same way by every front
//! end (the `hillfit` command and the Python package): configs read with a size bound
//! and their first non-UTF-8 byte named, results refused unless finite, worker counts
//! bounded by the machine.

use std::io::Read;
use std::path::{Path, PathBuf};

use thiserror::Error;

/// Largest config, fit, sweep or design file read (TOML files are a few kB).
pub const MAX_CONFIG_BYTES: u64 = 16 << 20;

/// Most worker threads per available core: more only adds overhead.
pub const THREADS_PER_CORE: usize = 4;

/// A text input or a run's figure that every front end refuses the same way; the
/// message names the file, the value or the argument.
#[derive(Debug, Error)]
pub enum InputError {
    /// A file that cannot be opened or read.
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    /// A file larger than [`MAX_CONFIG_BYTES`] (e.g. `/dev/zero`).
    #[error("{}: larger than {} MiB; not a config file", path.display(), MAX_CONFIG_BYTES >> 20)]
    TooLarge { path: PathBuf },
    /// A file that is not UTF-8: the line and byte of the first bad byte.
    #[error("{}, line {line}: not UTF-8 text (byte {byte}); save the file as UTF-8", path.display())]
    NotUtf8 { path: PathBuf, line: usize, byte: usize },
    /// A result that is not finite; `input` names what produced it.
    #[error(
        "{input}: the result {name} is not finite ({value}); the input's values or units are out of a usable range"
    )]
    NotFinite { input: String, name: String, value: f64 },
    /// A worker count of 0 (`flag` names the argument).
    #[error("{} must be at least 1", flag.trim_end_matches(" ="))]
    NoThreads { flag: String },
    /// A worker count above [`THREADS_PER_CORE`] × the cores.
    #[error("{flag} {n}: at most {max} ({THREADS_PER_CORE} × the {cores} core(s) available)")]
    TooManyThreads { flag: String, n: usize, max: usize, cores: usize },
    /// A record that could not be written as JSON (`what` names it).
    #[error("writing {what}: {source}")]
    Json { what: &'static str, source: serde_json::Error },
}

impl InputError {
    /// Whether the input is at fault (exit status 2); a record that could not be written
    /// is not (exit status 1).
    pub fn is_input(&self) -> bool {
        !matches!(self, InputError::Json { .. })
    }
}

/// The text of a TOML file.
///
/// # Errors
///
/// [`InputError::Io`] when it cannot be read, [`InputError::TooLarge`] above
/// [`MAX_CONFIG_BYTES`], [`InputError::NotUtf8`] naming the line of the first bad byte.
pub fn read_text(path: &Path) -> Result<String, InputError> {
    let io = |source| InputError::Io { path: path.to_owned(), source };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::new();
    file.take(MAX_CONFIG_BYTES + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > MAX_CONFIG_BYTES {
        return Err(InputError::TooLarge { path: path.to_owned() });
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        InputError::NotUtf8 { path: path.to_owned(), line, byte: at }
    })
}

/// An error unless every `(name, value)` is finite: outputs never carry NaN or
/// infinity. `source` names the input that produced them.
///
/// # Errors
///
/// [`InputError::NotFinite`] naming the first value that is not.
pub fn finite(source: &str, values: &[(&str, f64)]) -> Result<(), InputError> {
    match values.iter().find(|(_, v)| !v.is_finite()) {
        None => Ok(()),
        Some((name, v)) => Err(InputError::NotFinite { input: source.to_owned(), name: (*name).to_owned(), value: *v }),
    }
}

/// Check a worker count against the machine's `cores`: at least 1, at most
/// [`THREADS_PER_CORE`] × `cores`; `flag` names the argument (`--threads`, `threads =`).
///
/// # Errors
///
/// [`InputError::NoThreads`] for 0, [`InputError::TooManyThreads`] above the bound.
pub fn check_threads(flag: &str, n: usize, cores: usize) -> Result<(), InputError> {
    let max = THREADS_PER_CORE * cores;
    if n == 0 {
        Err(InputError::NoThreads { flag: flag.to_owned() })
    } else if n > max {
        Err(InputError::TooManyThreads { flag: flag.to_owned(), n, max, cores })
    } else {
        Ok(())
    }
}
