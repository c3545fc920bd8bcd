//! End-to-end tests of the `hillfit` binary: outputs, exit statuses, messages, and
//! output folders that appear whole or not at all.

mod calcium;
mod data;
mod design;
mod fit;
mod guide;
mod inform;
mod isometric;
mod keys;
mod labfiles;
mod layering;
mod measured;
mod messages;
mod paths;
mod ramps;
mod safety;
mod simulate;
mod sweep;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A fresh scratch folder for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hillfit-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Run `hillfit` with `args` in `dir`.
pub fn hillfit(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hillfit")).args(args).current_dir(dir).output().unwrap()
}

/// Run `hillfit` with `args` in `dir` and `env` set, killed (and the test failed) after
/// `limit_s` seconds: a longer run is a hang.
pub fn run_env(dir: &Path, args: &[&str], env: &[(&str, &str)], limit_s: u64) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_hillfit"));
    cmd.args(args).current_dir(dir).stdout(Stdio::piped()).stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd.spawn().unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(limit_s) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("hillfit {args:?} ran longer than {limit_s} s");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().unwrap()
}

/// [`run_env`] without extra environment.
pub fn run_within(dir: &Path, args: &[&str], limit_s: u64) -> Output {
    run_env(dir, args, &[], limit_s)
}

/// A bundled file under the workspace root.
pub fn workspace(rel: &str) -> String {
    format!("{}/../../{rel}", env!("CARGO_MANIFEST_DIR"))
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The records of a CSV output read by the `csv` crate (an independent reader): every
/// row must have the header's number of fields. Lines starting with `#` (the units line
/// of `synth.csv`) are comments.
pub fn csv_records(path: &Path) -> Vec<Vec<String>> {
    let mut r = csv::ReaderBuilder::new().has_headers(false).comment(Some(b'#')).from_path(path).unwrap();
    r.records()
        .map(|rec| rec.unwrap_or_else(|e| panic!("{}: {e}", path.display())).iter().map(String::from).collect())
        .collect()
}
