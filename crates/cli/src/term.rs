//! Writing to the terminal without panicking: a closed pipe on standard output ends the
//! run quietly (status 0, as Unix tools do), any other write error is reported with
//! status 1, and a failing standard error is ignored.

use std::fmt;
use std::io::{self, Write};

/// A failed write to standard output.
#[derive(Debug)]
pub struct StdoutError(pub io::Error);

impl fmt::Display for StdoutError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "writing to standard output: {}", self.0)
    }
}

impl std::error::Error for StdoutError {}

impl StdoutError {
    /// Whether the reader has gone away (`| head -1`, `| true`).
    pub fn is_broken_pipe(&self) -> bool {
        self.0.kind() == io::ErrorKind::BrokenPipe
    }
}

/// Write one line to standard output.
pub fn say(args: fmt::Arguments<'_>) -> Result<(), StdoutError> {
    let mut out = io::stdout().lock();
    out.write_fmt(args).and_then(|()| out.write_all(b"\n")).map_err(StdoutError)
}

/// Flush standard output (at the end of a run, so that buffered lines fail here).
pub fn flush() -> Result<(), StdoutError> {
    io::stdout().lock().flush().map_err(StdoutError)
}

/// Write one line to standard error, ignoring failure (there is nowhere left to say it).
pub fn warn(args: fmt::Arguments<'_>) {
    let mut err = io::stderr().lock();
    let _ = err.write_fmt(args).and_then(|()| err.write_all(b"\n"));
}

/// `say!(...)?`: a line on standard output, as `println!` but returning an error.
macro_rules! say {
    ($($t:tt)*) => { $crate::term::say(format_args!($($t)*)) };
}

/// `warn!(...)`: a line on standard error that never panics.
macro_rules! warn {
    ($($t:tt)*) => { $crate::term::warn(format_args!($($t)*)) };
}

/// A progress bar of `len` steps drawn with `template` (hidden when `hidden`).
pub fn bar(hidden: bool, len: u64, template: &str) -> indicatif::ProgressBar {
    if hidden {
        return indicatif::ProgressBar::hidden();
    }
    let style =
        indicatif::ProgressStyle::with_template(template).unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    indicatif::ProgressBar::new(len).with_style(style)
}
